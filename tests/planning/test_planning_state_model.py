"""The next-touchdown state model: data format, training on a known map, and chaining it."""

import numpy as np
import pytest
from planning_toy import LinearToyModel

from cassie_warp.planning.models import LearnedStepModel
from cassie_warp.planning.reachability import reachable_sets
from cassie_warp.td2td import GridSpec, TD2TDModel, TD2TDNet
from cassie_warp.td2td.dataset import TD2TDData, load_data, write_shard
from cassie_warp.td2td.state_model import StateModel, StateNet, StateTrainCfg, train_state_model, transitions

GRID = GridSpec(nx=6, ny=6)


def synthetic(states: int, rng, with_next: bool = True) -> dict:
    """Shard arrays whose next state is a known linear function of (state, command offset); two
    coordinates of the state vary (a few states then cover them)."""
    obs = np.zeros((states, 42), np.float32)
    obs[:, :2] = rng.normal(size=(states, 2))
    u = GRID.cell_xy().astype(np.float32)
    nxt = 0.5 * obs[:, None, :] + np.pad(u, ((0, 0), (0, 40)))[None]
    fell = np.zeros((states, GRID.num_cells), bool)
    fell[:, 0] = True
    nxt[fell] = np.nan
    arrays = {
        "state_id": np.arange(states),
        "obs": obs,
        "pelvis_vel": np.zeros((states, 3), np.float32),
        "foot": np.zeros(states, np.int8),
        "error": np.zeros((states, *GRID.shape), np.float32),
        "fell": fell.reshape(states, *GRID.shape),
    }
    if with_next:
        arrays["next_obs"] = nxt.reshape(states, *GRID.shape, 42).astype(np.float32)
    return arrays


def test_data_without_next_states_is_refused_by_name(tmp_path):
    rng = np.random.default_rng(0)
    write_shard(tmp_path / "old.npz", synthetic(3, rng, with_next=False), {"grid": GRID.to_dict()})
    with pytest.raises(ValueError, match="next-touchdown states"):
        transitions(load_data(tmp_path / "old.npz"))


def test_transitions_skip_falls():
    rng = np.random.default_rng(0)
    data = TD2TDData(synthetic(2, rng), GRID, {})
    rows, cells, x, y = transitions(data)
    assert len(rows) == 2 * (GRID.num_cells - 1) and 0 not in cells
    np.testing.assert_allclose(y[:, :2], 0.5 * x[:, :2] + GRID.cell_xy()[cells], atol=1e-6)


def test_state_model_learns_a_linear_map_and_round_trips(tmp_path):
    rng = np.random.default_rng(1)
    write_shard(tmp_path / "shard.npz", synthetic(40, rng), {"grid": GRID.to_dict()})
    cfg = StateTrainCfg(
        data=tmp_path / "shard.npz", out=tmp_path / "m", epochs=30, batch_size=128, hidden=64, layers=2, lr=3e-3,
        device="cpu", quiet=True,
    )
    model = StateModel.load(train_state_model(cfg))
    # In units of the change's own spread: near 1 would know nothing.
    assert model.info["test_mse"] < 0.1
    x = np.zeros((5, 42), np.float32)
    x[:, :2] = rng.normal(size=(5, 2))
    cells = np.array([1, 7, 14, 20, 35])
    want = 0.5 * x + np.pad(GRID.cell_xy()[cells], ((0, 0), (0, 40)))
    assert np.abs(model.predict(x, cells) - want)[:, :2].max() < 0.2


def test_learned_models_chain(tmp_path):
    # Untrained networks: the chain runs end to end and the sets have the lattice's shapes.
    g = GridSpec()
    model = LearnedStepModel(TD2TDModel(TD2TDNet(30, 30), g), StateModel(StateNet(), g))
    sets = reachable_sets(model, np.zeros(42, np.float32), 2, threshold=np.inf, max_nodes=50)
    assert sets[0].mask.all() and sets[1].mask.shape == (59, 59)
    with pytest.raises(ValueError, match="state model"):
        LearnedStepModel(TD2TDModel(TD2TDNet(30, 30), g)).next_states(np.zeros((1, 42)), [0])
    assert LinearToyModel().grid == g
