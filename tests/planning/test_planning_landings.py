"""tools/landings.py: the landings of several evaluation folders, pooled per condition."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from logged_runs import write_run

from cassie_warp.planning.execute import NO_CHOICE, NO_SAFE_STEP, OFF_STONE, PLANNED, SUCCESS

REPO = Path(__file__).resolve().parents[2]
TOOL = REPO / "tools" / "landings.py"


def run_tool(*args):
    return subprocess.run([sys.executable, str(TOOL), *map(str, args)], capture_output=True, text=True, timeout=300)


def test_tool_pools_the_folders_walks(tmp_path):
    # Two skipped touchdowns per world, then the aimed ones: a crossing on target, and a walk
    # whose second aimed touchdown lands 0.2 m long, in the gap.
    write_run(tmp_path / "a", [[(0, 0)] * 2 + [(0.0, 0.0), (0.0, 0.05)]], [SUCCESS])
    write_run(tmp_path / "b", [[(0, 0)] * 2 + [(0.0, 0.0), (0.2, 0.0)]], [OFF_STONE])
    res = run_tool("--runs", tmp_path / "a", tmp_path / "b", "--out", tmp_path / "landings.json")
    assert res.returncode == 0, res.stderr
    assert "1 of 2 crossed" in res.stdout
    out = json.loads((tmp_path / "landings.json").read_text())["conditions"]["planner_d1_g0.1"]
    assert out["touchdowns"] == 4 and out["off_stone_walks"] == 1
    np.testing.assert_allclose(out["miss_m"]["mean"], (0.05 + 0.2) / 4, atol=1e-6)
    inner = {tuple(b["target_margin_m"]): b for b in out["by_target_margin"]}[(0.12, None)]
    assert (inner["touchdowns"], inner["ended_walk"]) == (4, 1)
    # Of the four, the one 0.2 m long is past 0.1 m, in the table as well.
    np.testing.assert_allclose(inner["over_large_miss"], 0.25)
    assert "| ≥ 0.12 m | 4 | 1 (25.0 %) | 0.062 m | 25.0 % |" in res.stdout


def test_tool_splits_the_landings_by_how_each_command_was_chosen(tmp_path):
    # After the two skipped touchdowns: a planned one on target, then a fallback without a safe
    # command that lands 0.2 m long and ends the walk.
    choices = [[NO_CHOICE, NO_CHOICE, PLANNED, NO_SAFE_STEP]]
    predicted = [[np.nan, np.nan, 0.04, 0.12]]
    misses = [[(0, 0)] * 2 + [(0.0, 0.0), (0.2, 0.0)]]
    write_run(tmp_path / "a", misses, [OFF_STONE], choices=choices, predicted=predicted)
    res = run_tool("--runs", tmp_path / "a", "--out", tmp_path / "landings.json")
    assert res.returncode == 0, res.stderr
    out = json.loads((tmp_path / "landings.json").read_text())["conditions"]["planner_d1_g0.1"]
    by = {b["choice"]: b for b in out["by_choice"]}
    assert set(by) == {"plan", "greedy_no_safe"}
    assert (by["plan"]["touchdowns"], by["plan"]["ended_walk"]) == (1, 0)
    assert (by["greedy_no_safe"]["touchdowns"], by["greedy_no_safe"]["ended_walk"]) == (1, 1)
    np.testing.assert_allclose(by["greedy_no_safe"]["miss_m"], 0.2, atol=1e-6)
    assert "| greedy_no_safe | 1 | 1 (100.0 %) | 0.200 m | 100.0 % |" in res.stdout
    # The map predicted 0.08 m on average where the two missed by 0.1 m; the larger prediction
    # went with the larger miss.
    fit = out["predicted_error"]
    assert fit["touchdowns"] == 2 and fit["correlation"] is None
    np.testing.assert_allclose([fit["predicted_m"], fit["miss_m"], fit["miss_over_predicted"]], [0.08, 0.1, 1.25], atol=1e-6)
    assert "predicted error over 2 touchdowns: 0.080 m against a miss of 0.100 m (miss / predicted 1.25" in res.stdout
    # Pooled with a folder that logged neither, both are left out.
    write_run(tmp_path / "b", [[(0, 0)] * 4], [SUCCESS])
    res = run_tool("--runs", tmp_path / "a", tmp_path / "b", "--out", tmp_path / "pooled.json")
    assert res.returncode == 0, res.stderr
    pooled = json.loads((tmp_path / "pooled.json").read_text())["conditions"]["planner_d1_g0.1"]
    assert "by_choice" not in pooled and "predicted_error" not in pooled


def test_tool_refuses_folders_it_cannot_pool(tmp_path):
    res = run_tool("--runs", tmp_path)
    assert res.returncode != 0 and "not found" in res.stderr
    write_run(tmp_path / "a", [[(0, 0)] * 3], [SUCCESS])
    write_run(tmp_path / "b", [[(0, 0)] * 3], [SUCCESS], warmup=1)
    res = run_tool("--runs", tmp_path / "a", tmp_path / "b")
    assert res.returncode != 0 and "warm-ups differ" in res.stderr
