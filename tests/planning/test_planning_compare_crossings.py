"""tools/compare_crossings.py: groups of evaluation folders compared seed by seed."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from logged_runs import write_run

from cassie_warp.planning.execute import OFF_STONE, SUCCESS

REPO = Path(__file__).resolve().parents[2]
TOOL = REPO / "tools" / "compare_crossings.py"
# warmup 0: the first two touchdowns of every world are not aimed (evaluate.first_aimed).
SKIPPED = [(0.3, 0.3)] * 2


def run_tool(*args):
    return subprocess.run([sys.executable, str(TOOL), *map(str, args)], capture_output=True, text=True, timeout=300)


def walk(*misses_x):
    return SKIPPED + [(m, 0.0) for m in misses_x]


@pytest.fixture
def runs(tmp_path):
    """Group a: seed 0 crosses 1 of 2 (the other walk ends on a 0.15 m miss), seed 1 crosses 0 of 2
    (ends on 0.05 and 0.25 m). Group b: seed 0 crosses 2, seed 1 crosses 1; b also walked seed 2,
    which a did not."""
    write_run(tmp_path / "a_seed0", [walk(0.0, 0.02), walk(0.04, 0.15)], [SUCCESS, OFF_STONE], seed=0)
    write_run(tmp_path / "a_seed1", [walk(0.05), walk(0.01, 0.25)], [OFF_STONE, OFF_STONE], seed=1)
    write_run(tmp_path / "b_seed0", [walk(0.0, 0.0), walk(0.02, 0.02)], [SUCCESS, SUCCESS], seed=0)
    write_run(tmp_path / "b_seed1", [walk(0.12), walk(0.0, 0.0)], [OFF_STONE, SUCCESS], seed=1)
    write_run(tmp_path / "b_seed2", [walk(0.3)], [OFF_STONE], seed=2)
    return tmp_path


def test_groups_are_totalled_and_paired_on_their_common_seeds(runs):
    folders = sorted(runs.glob("*_seed*"))
    res = run_tool("--runs", *folders, "--out", runs / "cmp.json")
    assert res.returncode == 0, res.stderr
    cond = json.loads((runs / "cmp.json").read_text())["conditions"]["d1_g0.1"]
    assert cond["seeds"] == [0, 1] and cond["baseline"] == "a"
    a, b = cond["groups"]["a"], cond["groups"]["b"]
    # b's seed 2 is left out: only seeds both groups walked are counted.
    assert (a["crossed"], a["fields"], b["crossed"], b["fields"]) == (1, 4, 3, 4)
    assert (a["aimed_touchdowns"], a["off_stone_walks"]) == (7, 3)
    np.testing.assert_allclose(a["ended_share"], 3 / 7)
    np.testing.assert_allclose(a["miss_mean_m"], (0.02 + 0.04 + 0.15 + 0.05 + 0.01 + 0.25) / 7, atol=1e-6)
    assert a["over_m"] == pytest.approx({"0.1": 2 / 7, "0.2": 1 / 7})
    assert [x["walks"] for x in a["last_miss_bins"]] == [1, 1, 1]
    assert [x["walks"] for x in b["last_miss_bins"]] == [0, 1, 0]
    assert "against_baseline" not in a
    crossed = b["against_baseline"]["crossed"]
    # Per seed, b − a: +1 and +1.
    assert (crossed["mean"], crossed["se"], crossed["above"], crossed["below"]) == (1.0, 0.0, 2, 0)
    miss = b["against_baseline"]["miss_mean_m"]
    a_means = np.array([(0.02 + 0.04 + 0.15) / 4, (0.05 + 0.01 + 0.25) / 3])
    b_means = np.array([0.04 / 4, 0.12 / 3])
    np.testing.assert_allclose(miss["mean"], np.mean(b_means - a_means), atol=1e-6)
    np.testing.assert_allclose(miss["se"], np.std(b_means - a_means, ddof=1) / np.sqrt(2), atol=1e-6)
    assert "| b | 3 of 4 (75.0 %) |" in res.stdout


def test_baseline_and_parents_name_the_groups(runs):
    other = runs / "gpu2"
    write_run(other / "a_seed0", [walk(0.0, 0.0), walk(0.0, 0.0)], [SUCCESS, SUCCESS], seed=0)
    res = run_tool("--runs", runs / "a_seed0", other / "a_seed0", "--baseline", "gpu2/a", "--out", runs / "cmp.json")
    assert res.returncode == 0, res.stderr
    groups = json.loads((runs / "cmp.json").read_text())["conditions"]["d1_g0.1"]["groups"]
    assert set(groups) == {runs.name + "/a", "gpu2/a"}
    assert groups[runs.name + "/a"]["against_baseline"]["crossed"]["mean"] == -1.0


def test_refusals(runs):
    res = run_tool("--runs", runs / "a_seed0", "--baseline", "c")
    assert res.returncode != 0 and "--baseline c" in res.stderr and "groups: a" in res.stderr
    res = run_tool("--runs", runs / "a_seed0", runs / "b_seed2")
    assert res.returncode != 0 and "no seed walked by every group" in res.stderr
    res = run_tool("--runs", runs / "a_seed0", "--tail", "0.2", "0.1")
    assert res.returncode != 0 and "increasing" in res.stderr
    # The seed is the evaluation's, not the folder name's.
    write_run(runs / "a_seed5", [walk(0.0)], [SUCCESS], seed=0)
    res = run_tool("--runs", runs / "a_seed0", runs / "a_seed5")
    assert res.returncode != 0 and "already has seed 0" in res.stderr
    res = run_tool("--runs", runs / "missing_seed0")
    assert res.returncode != 0 and "not found" in res.stderr


def test_misses_in_runs_are_counted_by_the_miss_before(tmp_path):
    # Aimed misses 0.15, 0.12, 0.0, 0.2, 0.3: after a miss over 0.1 m the next is over it 2 of 3
    # times; after the one under, 1 of 1.
    write_run(tmp_path / "c_seed0", [walk(0.15, 0.12, 0.0, 0.2, 0.3)], [SUCCESS])
    write_run(tmp_path / "d_seed0", [walk(0.0)], [SUCCESS])
    res = run_tool("--runs", tmp_path / "c_seed0", tmp_path / "d_seed0", "--out", tmp_path / "cmp.json")
    assert res.returncode == 0, res.stderr
    groups = json.loads((tmp_path / "cmp.json").read_text())["conditions"]["d1_g0.1"]["groups"]
    after = groups["c"]["next_over_after"]
    assert after["over"]["pairs"] == 3 and after["over"]["share"] == pytest.approx(2 / 3)
    assert after["not_over"] == {"pairs": 1, "share": 1.0}
    assert groups["d"]["next_over_after"]["over"] == {"pairs": 0, "share": None}
    assert "| c | 1 of 1 (100.0 %) |" in res.stdout and "66.7 % / 100.0 %" in res.stdout
