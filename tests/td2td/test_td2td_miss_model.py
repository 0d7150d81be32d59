"""The landing-offset (miss) model: it recovers a miss that is linear in the state, keeps unfitted
cells neutral, scores the aimed landings and survives a save and load."""

from __future__ import annotations

import numpy as np
import pytest

from cassie_warp.td2td.dataset import TD2TDData
from cassie_warp.td2td.grid import GridSpec
from cassie_warp.td2td.miss_model import MissModel, fit_miss_model, score_miss_model

GRID = GridSpec(nx=4, ny=3)


def synthetic(n=600, seed=0, noise=0.01):
    """States whose first two entries shift every landing: miss = 0.1 * s[0:2] + noise; cell 0
    always falls, so it cannot be fitted."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, 42)).astype(np.float32)
    miss = 0.1 * obs[:, None, None, :2] + noise * rng.normal(size=(n, GRID.nx, GRID.ny, 2))
    reached = GRID.cell_xy().reshape(GRID.nx, GRID.ny, 2)[None] + miss
    reached[:, 0, 0] = np.nan
    error = np.linalg.norm(miss, axis=-1)
    error[:, 0, 0] = np.nan
    arrays = {"obs": obs, "reached": reached.astype(np.float32), "error": error.astype(np.float32),
              "state_id": np.arange(n)}  # fmt: skip
    return TD2TDData(arrays, GRID, {"grid": GRID.to_dict()})


def test_fit_recovers_a_linear_miss_and_leaves_unfitted_cells_neutral():
    data = synthetic()
    model = fit_miss_model(data, ridge=1e-3)
    s = np.zeros((2, 42))
    s[0, 0], s[1, 1] = 1.0, -2.0
    pred = model.predict(s)
    assert pred.shape == (2, GRID.num_cells, 2)
    np.testing.assert_allclose(pred[:, 1:], np.broadcast_to([[[0.1, 0.0]], [[0.0, -0.2]]], (2, GRID.num_cells - 1, 2)), atol=5e-3)
    # The cell that always fell: no weights, ratio 1 (aiming off leaves its error as it was).
    assert np.all(model.weights[0] == 0) and model.ratio[0] == 1.0 and np.isnan(model.spread[0])
    assert np.all(model.ratio[1:] < 0.2) and np.all(np.abs(model.spread[1:] - 0.0125) < 0.005)


def test_aimed_landings_score_better_than_walked_ones():
    data = synthetic(noise=0.02)
    model = fit_miss_model(data)
    score = score_miss_model(model, data, np.arange(len(data)), half_width=0.05, max_median_error=0.2)
    assert score["cells"] == GRID.num_cells - 1
    assert score["within_aimed"] > 0.9 > score["within_walked"]
    assert score["rms_aimed_m"] < 0.5 * score["rms_walked_m"]


def test_save_and_load_round_trip(tmp_path):
    model = fit_miss_model(synthetic())
    model.save(tmp_path / "m.npz")
    back = MissModel.load(tmp_path / "m.npz")
    s = np.random.default_rng(1).normal(size=(3, 42))
    np.testing.assert_allclose(back.predict(s), model.predict(s), atol=1e-6)
    assert back.grid == GRID and back.info == model.info
    np.testing.assert_array_equal(back.ratio, model.ratio)
    with pytest.raises(FileNotFoundError, match="train-miss"):
        MissModel.load(tmp_path / "none.npz")
    np.savez(tmp_path / "other.npz", weights=np.zeros(3))
    with pytest.raises(ValueError, match="not a TD2TD miss model"):
        MissModel.load(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="ridge must be"):
        fit_miss_model(synthetic(n=50), ridge=-1)
