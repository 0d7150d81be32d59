"""The TD2TD network, its predict API and save/load, and the dataset's shards, manifest and split."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from cassie_warp.td2td import GridSpec, TD2TDModel, TD2TDNet
from cassie_warp.td2td.dataset import (
    Manifest,
    load_data,
    read_shard,
    shard_name,
    split_states,
    write_sample,
    write_shard,
)
from cassie_warp.td2td.evaluate import reachable_sets, score
from cassie_warp.td2td.train import labels, masked_mse


@pytest.mark.parametrize("shape", [(30, 30), (4, 4), (7, 5), (1, 9)])
def test_network_output_matches_the_grid(shape):
    net = TD2TDNet(*shape, hidden=16, channels=(8, 4, 4))
    assert net(torch.randn(3, 42)).shape == (3, *shape)
    assert any(isinstance(m, torch.nn.ConvTranspose2d) for m in net.modules())


def test_predict_api_batched_single_numpy_torch(tmp_path):
    g = GridSpec()
    net = TD2TDNet(g.nx, g.ny, hidden=32, channels=(16, 8, 8))
    net.set_normalisation(np.full(42, 0.5), np.r_[np.ones(41), 0.0])
    model = TD2TDModel(net, g, {"note": "test"})
    states = np.random.default_rng(0).normal(size=(5, 42)).astype(np.float32)
    out = model.predict(states)
    assert isinstance(out, np.ndarray) and out.shape == (5, 30, 30) and (out >= 0).all()
    assert np.allclose(model.predict(states[2]), out[2], atol=1e-6)
    t = model.predict(torch.as_tensor(states))
    assert isinstance(t, torch.Tensor) and torch.allclose(t, torch.as_tensor(out), atol=1e-6)
    assert model.predict(np.zeros((0, 42))).shape == (0, 30, 30)
    assert np.array_equal(model.reachable(states), out < 0.15)
    # Chunked batches give the same answer.
    assert np.allclose(model.predict(states, batch_size=2), out, atol=1e-6)
    # A constant input keeps a floor on its scale rather than dividing by zero.
    assert float(net.obs_std[-1]) == pytest.approx(1e-2)

    path = tmp_path / "m.pt"
    model.save(path)
    loaded = TD2TDModel.load(path)
    assert loaded.grid == g and loaded.info == {"note": "test"}
    assert np.allclose(loaded.predict(states), out, atol=1e-6)
    with pytest.raises(ValueError):
        torch.save({"format": "other"}, tmp_path / "bad.pt")
        TD2TDModel.load(tmp_path / "bad.pt")


def _fake_shard(ids, grid, seed=0):
    rng = np.random.default_rng(seed)
    s = len(ids)
    err = rng.uniform(0, 0.5, (s, grid.nx, grid.ny)).astype(np.float32)
    fell = np.zeros_like(err, dtype=bool)
    fell[:, 0, 0] = True
    err[fell] = np.nan
    err[:, -1, -1] = np.nan  # never collected
    return {
        "state_id": np.asarray(ids, dtype=np.int64),
        "obs": rng.normal(size=(s, 42)).astype(np.float32),
        "pelvis_vel": rng.normal(size=(s, 3)).astype(np.float32),
        "foot": rng.integers(0, 2, s).astype(np.int8),
        "walker_command": rng.uniform(0, 0.8, (s, 2)).astype(np.float32),
        "error": err,
        "fell": fell,
    }


def test_shards_manifest_and_adoption(tmp_path):
    g = GridSpec(nx=6, ny=4)
    meta = {"grid": g.to_dict(), "collection": "abc"}
    config = {"a": 1}
    m = Manifest.open(tmp_path, config, {"grid": g.to_dict()})
    for k in range(2):
        arrays = _fake_shard(range(3 * k, 3 * k + 3), g, seed=k)
        write_shard(tmp_path / shard_name(k), arrays, meta)
        m.add(k, arrays, seconds=1.0)
    # Shard 2 reached the disk but the manifest was not updated (a crash in between): adopted.
    write_shard(tmp_path / shard_name(2), _fake_shard(range(6, 9), g, seed=2), meta)
    m = Manifest.open(tmp_path, config, {})
    assert m.is_done(0) and m.is_done(2) and not m.is_done(3)
    assert json.loads((tmp_path / "manifest.json").read_text())["shards"]["2"]["states"] == 3
    # A torn shard file is not adopted.
    (tmp_path / shard_name(3)).write_bytes(b"PK\x03\x04garbage")
    assert not m.is_done(3)
    with pytest.raises(SystemExit, match="another configuration"):
        Manifest.open(tmp_path, {"a": 2}, {})
    assert not list(tmp_path.glob("*.tmp"))

    data = load_data(tmp_path)
    assert len(data) == 9 and data.grid == g and list(data["state_id"]) == list(range(9))

    # Elsewhere, the manifest alone with empty stand-ins for its listed shards: those count as
    # finished (the collection goes on after them) and an unlisted empty file does not.
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "manifest.json").write_text((tmp_path / "manifest.json").read_text())
    for k in (0, 1, 2, 3):
        (other / shard_name(k)).touch()
    m = Manifest.open(other, config, {})
    assert [m.is_done(k) for k in range(4)] == [True, True, True, False]
    arrays, meta_back = read_shard(tmp_path / shard_name(1))
    assert meta_back == meta and arrays["error"].shape == (3, 6, 4)

    y, mask = labels(data, fall_error=0.25, error_clip=0.3)
    assert (y[:, 0, 0] == 0.25).all() and mask[:, 0, 0].all()  # fell -> fall_error
    assert (labels(data, fall_error=1.0, error_clip=0.3)[0][:, 0, 0] == 0.3).all()  # and clipped
    assert not mask[:, -1, -1].any()  # not collected -> no loss
    assert y[mask & ~data["fell"]].max() <= 0.3
    pred = torch.as_tensor(y) + 1.0
    assert masked_mse(pred, torch.as_tensor(y), torch.as_tensor(mask, dtype=torch.float32)).item() == pytest.approx(1.0)

    n = write_sample(data, np.arange(9), tmp_path / "sample.npz", max_bytes=10**6)
    assert n == 9 and len(load_data(tmp_path / "sample.npz")) == 9


def test_split_is_by_state_and_stable():
    ids = np.arange(1000)
    parts = split_states(ids, (0.8, 0.1, 0.1), seed=3)
    rows = np.concatenate(list(parts.values()))
    assert np.array_equal(np.sort(rows), ids)
    assert 700 < len(parts["train"]) < 900 and 50 < len(parts["test"]) < 150
    # Reordering or dropping states does not move any state to another part.
    perm = np.random.default_rng(0).permutation(1000)[:600]
    again = split_states(ids[perm], (0.8, 0.1, 0.1), seed=3)
    for name in parts:
        assert set(perm[again[name]]) == set(parts[name]) & set(perm)
    assert not np.array_equal(split_states(ids, (0.8, 0.1, 0.1), seed=4)["test"], parts["test"])
    with pytest.raises(ValueError):
        split_states(ids, (0.8, 0.1, 0.2), seed=0)


ASSETS = Path(__file__).resolve().parents[2] / "assets" / "td2td"


@pytest.mark.skipif(not (ASSETS / "td2td_model.pt").is_file(), reason="no committed TD2TD model yet")
def test_committed_model_predicts_its_sample():
    model = TD2TDModel.load(ASSETS / "td2td_model.pt")
    data = load_data(ASSETS / "sample_shard.npz")
    assert data.grid == model.grid and (ASSETS / "sample_shard.npz").stat().st_size < 2_000_000
    pred = model.predict(data["obs"])
    assert pred.shape == (len(data), *model.grid.shape) and np.isfinite(pred).all()
    record = json.loads((ASSETS / "td2td_model.json").read_text())
    assert "evaluation" in record and "collection" in record
    recorded = record["evaluation"]
    if record["sample_states"] == recorded["states"]:
        # The sample is the whole test split: scoring it again gives the recorded numbers.
        again = score(model, data, recorded["threshold_m"], (0.1,))["metrics"]
        assert again["iou_mean"] == pytest.approx(recorded["iou_mean"], abs=1e-4)
        assert again["iou_by_threshold"]["0.1"] == pytest.approx(recorded["iou_by_threshold"]["0.1"], abs=1e-4)


def test_reachable_set_iou_against_counted_cells():
    y = np.full((2, 3, 3), 0.5)
    y[0, 0, :] = 0.05  # state 0 reaches three cells at 0.1 m
    y[1] = 0.12  # state 1 reaches none at 0.1 m, all nine at 0.15 m
    pred = y.copy()
    pred[0, 0, 0] = 0.3  # one of state 0's three predicted unreachable
    pred[0, 1, 1] = 0.01  # and one more predicted reachable
    mask = np.ones_like(y, dtype=bool)
    mask[1, 2, 2] = False
    _, _, ious, pooled = reachable_sets(pred, y, mask, 0.1)
    # State 0: intersection 2, union 4; state 1: both sets empty.
    np.testing.assert_allclose(ious, [0.5, 1.0])
    assert pooled == pytest.approx(2 / 4)
    _, true15, ious15, _ = reachable_sets(pred, y, mask, 0.15)
    assert true15[1].sum() == 8 and ious15[1] == 1.0


def test_next_obs_sample_keeps_reached_branches_and_repeats_per_state():
    from cassie_warp.td2td.collect import BranchResult, CollectCfg, sample_next_obs

    cells = np.array([3, 8, 11, 20, 31])
    nxt = np.arange(2 * 5 * 42, dtype=np.float32).reshape(2, 5, 42)
    nxt[0, [1, 3]] = np.nan  # state 0: two branches fell
    nxt[1, :4] = np.nan  # state 1: one branch reached its touchdown
    result = BranchResult(np.zeros((2, 5)), np.isnan(nxt[..., 0]), np.zeros((2, 5, 2)), 10, nxt)
    cfg = CollectCfg(policy=Path("p.pt"), next_obs_cells=2)
    cell, obs = sample_next_obs(result, cells, [7, 9], cfg)
    assert cell.shape == (2, 2) and obs.shape == (2, 2, 42)
    assert set(cell[0]) <= {3, 11, 31} and len(set(cell[0])) == 2
    assert list(cell[1]) == [31, -1] and np.isnan(obs[1, 1]).all()
    for row in range(2):
        for slot, c in enumerate(cell[row]):
            if c >= 0:
                np.testing.assert_array_equal(obs[row, slot], nxt[row, list(cells).index(c)])
    again, _ = sample_next_obs(result, cells, [7, 9], cfg)
    np.testing.assert_array_equal(cell, again)
    other, _ = sample_next_obs(result, cells, [8, 9], CollectCfg(policy=Path("p.pt"), next_obs_cells=5))
    assert sorted(other[0][other[0] >= 0]) == [3, 11, 31]


def test_a_shard_keeps_the_miss_and_gives_back_the_reached_offset(tmp_path):
    grid = GridSpec(nx=3, ny=2)
    target = grid.cell_xy().reshape(3, 2, 2)
    miss = np.random.default_rng(1).normal(0, 0.1, (1, 3, 2, 2))
    arrays = {
        "state_id": np.array([0]), "obs": np.zeros((1, 42), np.float32), "pelvis_vel": np.zeros((1, 3), np.float32),
        "foot": np.zeros(1, np.int8), "error": np.zeros((1, 3, 2), np.float32), "fell": np.zeros((1, 3, 2), bool),
        "miss": miss.astype(np.float16),
    }  # fmt: skip
    write_shard(tmp_path / "s.npz", arrays, {"grid": grid.to_dict()})
    back, _ = read_shard(tmp_path / "s.npz")
    assert "miss" not in back and back["reached"].dtype == np.float32
    np.testing.assert_allclose(back["reached"], target + miss, atol=2e-4)
