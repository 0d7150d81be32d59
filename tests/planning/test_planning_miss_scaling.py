import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cassie_warp.planning.execute import FELL, OFF_STONE, SUCCESS
from cassie_warp.planning.miss_scaling import scaled_misses
from cassie_warp.planning.stones import StoneFieldCfg, field_layout

REPO = Path(__file__).resolve().parents[2]
CFG = StoneFieldCfg(density=1.0, gap=0.1)
# Full field: the first grid column's stones span x in [0.45, 0.75], the second [0.85, 1.15].
CENTRE = (0.6, 0.0)


def rows(world, misses, target=CENTRE):
    return np.array([(world, i % 2, target[0] + mx, target[1] + my, *target) for i, (mx, my) in enumerate(misses)])


def test_scaled_misses_moves_landings_toward_targets():
    fields = [field_layout(CFG, 0, w) for w in range(2)]
    # World 0: two aimed touchdowns, the second 0.2 m long into the gap (off), then it ends.
    # World 1: a skipped touchdown far off (not counted), then three on target: a crossing.
    t = np.concatenate([rows(0, [(0.0, 0.0), (0.2, 0.0)]), rows(1, [(0.5, 0.5), (0.0, 0.05), (0.05, 0.0), (0.0, 0.0)])])
    outcome = np.array([OFF_STONE, SUCCESS])
    out = scaled_misses(t, outcome, fields, scales=(1.0, 0.5), skip=1)
    full, half = out
    assert full["touchdowns"] == half["touchdowns"] == 4
    assert full["off_stone"] == 1 and half["off_stone"] == 0
    assert full["off_stone_rate"] == pytest.approx(0.25)
    assert full["touchdowns_per_crossing"] == pytest.approx(3.0)
    assert full["crossing_estimate"] == pytest.approx(0.75**3)
    assert half["crossing_estimate"] == pytest.approx(1.0)
    np.testing.assert_allclose(full["miss_m"], np.mean([0.2, 0.05, 0.05, 0.0]))
    np.testing.assert_allclose(half["miss_m"], 0.5 * full["miss_m"])


def test_scaled_misses_without_crossings_and_bad_input():
    fields = [field_layout(CFG, 0, 0)]
    t = rows(0, [(0.0, 0.0), (0.0, 0.2)])
    (row,) = scaled_misses(t, np.array([FELL]), fields, scales=(1.0,), skip=0)
    assert row["crossing_estimate"] is None and row["off_stone"] == 1
    with pytest.raises(ValueError, match="fields"):
        scaled_misses(t, np.array([FELL, FELL]), fields, scales=(1.0,), skip=0)
    with pytest.raises(ValueError, match="non-negative"):
        scaled_misses(t, np.array([FELL]), fields, scales=(-1.0,), skip=0)


def test_tool_reads_an_evaluation_folder(tmp_path):
    config = {"stones": vars(StoneFieldCfg()), "crossing": {"warmup_touchdowns": 0}, "seed": 3}
    (tmp_path / "metrics.json").write_text(json.dumps({"config": config}))
    t = rows(0, [(0.0, 0.0), (0.0, 0.0), (0.0, 0.0)])
    np.savez(tmp_path / "touchdowns.npz", **{"planner_d1_g0.1": t, "planner_d1_g0.1_outcome": np.array([SUCCESS], np.int8)})
    cmd = [sys.executable, str(REPO / "tools" / "miss_scaling.py"), "--run", str(tmp_path), "--scales", "1", "0"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "miss_scaling.json").read_text())
    as_walked, on_target = report["conditions"]["planner_d1_g0.1"]
    assert report["skip"] == 2 and as_walked["touchdowns"] == 1 and as_walked["off_stone"] == 0
    assert on_target["miss_m"] == 0.0 and on_target["crossing_estimate"] == 1.0


def test_tool_refuses_a_folder_without_a_log(tmp_path):
    res = subprocess.run([sys.executable, str(REPO / "tools" / "miss_scaling.py"), "--run", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert res.returncode != 0 and "not found" in res.stderr
