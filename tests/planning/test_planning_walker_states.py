"""Next-touchdown states looked up among recorded walkers (planning.models.WalkerStates)."""

import json
from pathlib import Path

import numpy as np
import pytest

from cassie_warp.planning.models import LearnedStepModel, WalkerStates
from cassie_warp.td2td import GridSpec
from cassie_warp.td2td.dataset import load_data

GRID = GridSpec()
ASSETS = Path(__file__).resolve().parents[2] / "assets" / "td2td"


def walker(left: bool, length: float, theta: float, tag: float) -> np.ndarray:
    obs = np.zeros(42, np.float32)
    obs[35:37] = (0.1, 0.99) if left else (-0.1, -0.99)  # sin, cos of the left leg's phase
    obs[40:42] = (length, theta)
    obs[0] = tag
    return obs


def test_the_same_foot_and_the_nearest_command_are_picked():
    walkers = np.stack([
        walker(True, 0.3, 0.0, 0),
        walker(True, 0.6, 0.0, 1),
        walker(False, 0.3, 0.0, 2),
        walker(False, 0.6, 0.6, 3),  # offset (0.50, 0.34): farther from (0.6, 0) than (0.3, 0) is
    ])
    model = WalkerStates(walkers, GRID, batch_size=1)
    cell = int(GRID.xy_to_cell([0.6, 0.0]))
    left, right = walker(True, 0.0, 0.0, -1), walker(False, 0.0, 0.0, -1)
    out = model.predict(np.stack([left, right, left]), [cell, cell, int(GRID.xy_to_cell([0.3, 0.0]))])
    np.testing.assert_array_equal(out[:, 0], [1, 2, 0])
    # The lookup hands back copies: a caller writing into them leaves the table as it was.
    out[:] = 7
    assert model.obs[1, 0] == 1
    # The other foot's next touchdown: the walker of the opposite foot nearest the same command.
    other = model.predict(np.stack([left, right, left]), [cell, cell, int(GRID.xy_to_cell([0.3, 0.0]))], same_foot=False)
    np.testing.assert_array_equal(other[:, 0], [2, 1, 2])


def test_a_walker_states_file_holds_the_collections_states(tmp_path):
    from cassie_warp.planning.models import save_walker_states

    data = load_data(ASSETS / "sample_shard.npz")
    assert save_walker_states(data, tmp_path / "w.npz") == len(data)
    from_file = WalkerStates.load(tmp_path / "w.npz", GRID)
    np.testing.assert_array_equal(from_file.obs, WalkerStates.load(ASSETS / "sample_shard.npz", GRID).obs)
    # A tenth of the shard's bytes or less: no branch labels.
    assert (tmp_path / "w.npz").stat().st_size * 10 < (ASSETS / "sample_shard.npz").stat().st_size
    with pytest.raises(FileNotFoundError, match="no walker states"):
        WalkerStates.load(tmp_path / "none.npz", GRID)
    np.savez(tmp_path / "bad.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="no touchdown observations"):
        WalkerStates.load(tmp_path / "bad.npz", GRID)


class CountingErrors:
    """A stand-in error map: the state's first entry is every cell's error; counts rows asked."""

    def __init__(self):
        self.grid, self.rows = GRID, 0
        self.net = type("Net", (), {"in_dim": 42})()

    def predict(self, states):
        self.rows += len(states)
        return np.repeat(states[:, :1], GRID.num_cells, axis=1).reshape(len(states), GRID.nx, GRID.ny)


def test_error_maps_of_repeated_states_are_computed_once():
    maps = CountingErrors()
    model = LearnedStepModel(maps, memo_size=4)
    a, b = walker(True, 0.3, 0.0, 1), walker(False, 0.3, 0.0, 2)
    out = model.errors(np.stack([a, b, a]))
    np.testing.assert_array_equal(out[:, 0], [1, 2, 1])
    assert maps.rows == 2
    model.errors(np.stack([b, a]))
    assert maps.rows == 2
    out[:] = 9  # callers get copies
    np.testing.assert_array_equal(model.errors(a[None])[0], 1)
    # Past its size the memo starts over rather than growing.
    model.errors(np.stack([walker(True, 0.1, 0.0, k) for k in range(3, 7)]))
    assert len(model._memo) <= 4 and maps.rows == 6


def test_walkers_of_one_foot_only_are_refused():
    with pytest.raises(ValueError, match="both feet"):
        WalkerStates(np.stack([walker(True, 0.3, 0.0, 0)] * 3), GRID)
    with pytest.raises(ValueError, match="non-empty"):
        WalkerStates(np.zeros((0, 42)), GRID)
    with pytest.raises(ValueError, match="2 states but 1 cells"):
        WalkerStates(np.stack([walker(True, 0.3, 0, 0), walker(False, 0.3, 0, 1)]), GRID).predict(
            np.zeros((2, 42)), [0]
        )


@pytest.mark.skipif(not (ASSETS / "td2td_model.pt").is_file(), reason="no committed TD2TD model")
def test_chained_states_stay_recorded_states_of_the_stepping_foot():
    model = LearnedStepModel.load(
        str(ASSETS / "td2td_model.pt"), walker_states=str(ASSETS / "sample_shard.npz")
    )
    obs = load_data(ASSETS / "sample_shard.npz")["obs"]
    rng = np.random.default_rng(0)
    states = obs[rng.integers(0, len(obs), 64)]
    for _ in range(3):
        cells = rng.integers(0, GRID.num_cells, len(states))
        nxt = model.next_states(states, cells)
        assert all((row == obs).all(1).any() for row in nxt)
        np.testing.assert_array_equal(np.sign(nxt[:, 36]), np.sign(states[:, 36]))
        assert model.errors(nxt).shape == (len(states), GRID.num_cells)
        states = nxt


def test_missing_walker_states_are_refused_before_anything_is_built(tmp_path):
    from helpers import load_script

    plan_task = load_script("plan_task", Path(__file__).resolve().parents[2] / "tasks" / "plan.py")
    (tmp_path / "em.pt").write_bytes(b"")
    cfg = plan_task.PlanOnceCfg(data=tmp_path, error_model=tmp_path / "em.pt", walker_states=tmp_path / "none")
    with pytest.raises(SystemExit, match="TD2TD walker states not found"):
        plan_task.check(cfg)
    cfg.state_model = tmp_path / "sm.pt"
    with pytest.raises(SystemExit, match="not both"):
        plan_task.check(cfg)
    # The learned state model cannot give the other foot's state, which alternate plans chain.
    cfg.walker_states = None
    with pytest.raises(SystemExit, match="same foot's next touchdown only"):
        plan_task.check(cfg)
    cfg.planner.other_foot = "both"
    with pytest.raises(SystemExit, match="other_foot must be one of"):
        plan_task.check(cfg)


STEPPING = ASSETS / "stepping"
STEPPING_EVAL = Path(__file__).resolve().parents[2] / "docs" / "planning" / "stepping" / "map" / "metrics.json"


@pytest.mark.skipif(not (STEPPING / "td2td_model.pt").is_file(), reason="no committed map of the footstep fine-tune")
def test_the_fine_tunes_map_loads_with_its_own_walkers_as_the_planner_loads_them():
    model = LearnedStepModel.load(str(STEPPING / "td2td_model.pt"), walker_states=str(STEPPING / "walker_states.npz"))
    record = json.loads((STEPPING / "td2td_model.json").read_text())
    manifest = json.loads((STEPPING / "manifest.json").read_text())
    assert record["collection"] == manifest["config_hash"] and manifest["config"]["walker_change"] > 0
    walkers = model.state_model.obs
    assert len(walkers) == manifest["totals"]["states"] == sum(record["states"].values())
    errors = model.errors(walkers)
    assert np.isfinite(errors).all() and errors.min() >= -0.05
    # Its walkers are mostly its training states; their predicted reachable area is the test
    # split's recorded one to within what a different draw of states moves it.
    area = (errors < 0.15).sum(1).mean() * GRID.cell_area
    recorded = json.loads(STEPPING_EVAL.read_text())
    assert area == pytest.approx(recorded["reachable_area_pred_m2"], abs=0.05)


STEPPING_6646 = ASSETS / "stepping_6646"


@pytest.mark.skipif(not (STEPPING_6646 / "td2td_model.pt").is_file(), reason="no committed map of 6646")
def test_a_packaged_map_carries_its_collection_and_evaluation():
    model = LearnedStepModel.load(str(STEPPING_6646 / "td2td_model.pt"), walker_states=str(STEPPING_6646 / "walker_states.npz"))
    record = json.loads((STEPPING_6646 / "td2td_model.json").read_text())
    collection, evaluation = record["collection"], record["evaluation"]
    assert collection["config"]["walker_change"] > 0 and len(collection["policy"]["sha256"]) == 64
    walkers = model.state_model.obs
    assert len(walkers) == record["walker_states"] == collection["totals"]["states"] == sum(record["model"]["states"].values())
    errors = model.errors(walkers)
    assert np.isfinite(errors).all() and errors.min() >= -0.05
    area = (errors < evaluation["threshold_m"]).sum(1).mean() * GRID.cell_area
    assert area == pytest.approx(evaluation["reachable_area_pred_m2"], abs=0.05)
