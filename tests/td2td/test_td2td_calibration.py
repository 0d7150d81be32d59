"""Landing calibration against a per-branch NumPy count."""

import numpy as np
import pytest

from cassie_warp.td2td.calibration import box_distance, calibration_table, table_markdown
from cassie_warp.td2td.grid import GridSpec


def test_box_distance_is_the_larger_axis_offset_and_falls_are_infinite():
    grid = GridSpec(nx=3, ny=2, x_range=(0.0, 0.4), y_range=(-0.2, 0.2))
    target = grid.cell_xy().reshape(3, 2, 2)
    reached = target + np.array([0.03, -0.08])
    reached = np.broadcast_to(reached, (2, 3, 2, 2)).copy()
    reached[1, 0, 0] = np.nan
    fell = np.zeros((2, 3, 2), dtype=bool)
    fell[0, 2, 1] = True
    d = box_distance(reached, fell, grid)
    assert d[0, 0, 0] == pytest.approx(0.08)
    assert np.isinf(d[0, 2, 1]) and np.isnan(d[1, 0, 0])
    assert np.nanmax(np.where(np.isfinite(d), d, np.nan)) == pytest.approx(0.08)


def test_table_matches_counted_branches():
    rng = np.random.default_rng(3)
    pred = rng.uniform(0.0, 0.2, 4000)
    box = np.abs(rng.normal(0.0, pred + 0.02))
    box[rng.random(4000) < 0.01] = np.inf  # falls
    box[rng.random(4000) < 0.05] = np.nan  # not collected
    error = np.where(np.isinf(box), 1.0, box * 1.2)
    edges = (0.0, 0.05, 0.1, 0.15)
    rows = calibration_table(pred, box, error, 0.15, edges=edges, quantiles=(0.5, 0.9), half_widths=(0.1,))
    assert [r["predicted_m"] for r in rows] == [[0.0, 0.05], [0.05, 0.1], [0.1, 0.15]]
    valid = ~np.isnan(box)
    for row, (lo, hi) in zip(rows, zip(edges[:-1], edges[1:])):
        picked = [i for i in range(len(pred)) if valid[i] and lo <= pred[i] < hi]
        b = np.sort(box[picked])
        assert row["branches"] == len(picked)
        assert row["share"] == pytest.approx(len(picked) / valid.sum())
        assert row["within"]["0.1"] == pytest.approx(np.mean(b <= 0.1))
        assert row["under_threshold"] == pytest.approx(np.mean(error[picked] < 0.15))
        assert row["mean_error_m"] == pytest.approx(error[picked].mean())
        for q in (0.5, 0.9):
            k = int(np.ceil(q * (len(b) - 1)))  # the "higher" quantile: the next order statistic up
            assert row["box_quantiles_m"][f"{q:g}"] == pytest.approx(b[k])
    # Branches predicted past the last edge belong to no row.
    assert sum(r["branches"] for r in rows) == int((valid & (pred < 0.15)).sum())


def test_quantiles_reached_by_falls_are_none_and_the_markdown_says_fall():
    pred = np.full(10, 0.06)
    box = np.array([0.01] * 5 + [np.inf] * 5)
    rows = calibration_table(pred, box, np.where(np.isinf(box), 1.0, 0.01), 0.15, quantiles=(0.4, 0.9))
    assert rows[0]["box_quantiles_m"] == {"0.4": pytest.approx(0.01), "0.9": None}
    assert rows[0]["within"]["0.15"] == pytest.approx(0.5)
    text = table_markdown(rows)
    assert "| 0.05–0.075 | 100.0 % |" in text and text.rstrip().endswith("fall |")


def test_bad_bins_and_sizes_are_refused():
    with pytest.raises(ValueError, match="increase"):
        calibration_table(np.zeros(3), np.zeros(3), np.zeros(3), 0.15, edges=(0.1, 0.05))
    with pytest.raises(ValueError, match="differ in size"):
        calibration_table(np.zeros(3), np.zeros(4), np.zeros(3), 0.15)
