"""planning.replay: the commands a crossing's controller issued, recovered and issued again."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cassie_warp.planning.execute import OFF_STONE, SUCCESS, CrossingResult
from cassie_warp.planning.replay import ReplayController, logged_commands, logged_walks

REPO = Path(__file__).resolve().parents[2]


def walk(commands, heading=0.0, miss=0.02):
    """Touchdowns of alternating feet: two warm-up touchdowns, then each command issued at a
    touchdown sets that foot's next target, which it lands ``miss`` m to the left of."""
    feet = {0: np.array([0.0, 0.1]), 1: np.array([0.0, -0.1])}
    rows = [(0, *feet[0], *feet[0]), (1, *feet[1], *feet[1])]
    for i, (length, theta) in enumerate(commands):
        f = i % 2
        a = heading + theta
        target = feet[f] + length * np.array([math.cos(a), math.sin(a)])
        feet[f] = target + miss * np.array([-math.sin(heading), math.cos(heading)])
        rows.append((f, *feet[f], *target))
    return rows


@pytest.mark.parametrize("heading", [0.0, 0.7])
def test_logged_commands_recover_what_the_controller_issued(heading):
    cmds = [(0.4, 0.1), (0.35, -0.2), (0.5, 0.0), (0.3, 0.3)]
    rows = walk(cmds, heading)
    # Command i was issued at touchdown i (the moving foot's previous one), so from the first
    # touchdown on the log gives back every command, landing misses and heading notwithstanding;
    # the last two touchdowns have no later one of their foot.
    result = CrossingResult(np.array([SUCCESS, OFF_STONE]), [rows, rows[:4]])
    got = logged_commands(result, first_call=0, heading=heading)
    np.testing.assert_allclose(got[0], cmds, atol=1e-9)
    np.testing.assert_allclose(got[1], cmds[:2], atol=1e-9)
    np.testing.assert_allclose(logged_commands(result, first_call=2, heading=heading)[0], cmds[2:], atol=1e-9)


def test_replay_controller_issues_each_worlds_commands_in_order_then_stands():
    ctl = ReplayController([[(0.4, 0.1), (0.3, 0.0)], [(0.5, -0.2)]])
    assert ctl(0, None, None) == (0.4, 0.1) and ctl(1, None, None) == (0.5, -0.2)
    assert ctl(0, None, None) == (0.3, 0.0)
    assert ctl(0, None, None) == (0.0, 0.0) and ctl(1, None, None) == (0.0, 0.0)


def test_tool_refuses_a_folder_without_a_log(tmp_path):
    tool = REPO / "tools" / "replay_commands.py"
    cmd = [sys.executable, str(tool), "--runs", str(tmp_path), "--policy", "x.pt", "--device", "cpu"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode != 0 and "not found" in res.stderr


def test_logged_walks_start_on_the_first_calls_foot():
    cmds = [(0.4, 0.1), (0.35, -0.2), (0.5, 0.0), (0.3, 0.3)]
    rows = walk(cmds)
    result = CrossingResult(np.array([SUCCESS, OFF_STONE]), [rows, rows[:2]])
    (foot0, seq0), (foot1, seq1) = logged_walks(result, first_call=1)
    assert foot0 == 1 and len(seq0) == 3 and (foot1, seq1) == (-1, [])


def test_bank_tool_keeps_the_chosen_controllers_walks(tmp_path):
    import json

    from cassie_warp.command_bank import CommandBank
    from cassie_warp.planning.stones import StoneFieldCfg

    cmds = [(0.4, 0.1), (0.35, -0.2), (0.5, 0.0), (0.3, 0.3)]
    run = tmp_path / "run"
    run.mkdir()
    config = {"stones": vars(StoneFieldCfg(density=1.0, gap=0.1)), "crossing": {"warmup_touchdowns": 0}, "seed": 0}
    (run / "metrics.json").write_text(json.dumps({"config": config}))
    logs = {}
    for name, n in (("planner", 2), ("greedy", 1)):
        rows = [(w, *r) for w in range(n) for r in walk(cmds)]
        logs[f"{name}_d1_g0.1"] = np.array(rows, np.float32)
        logs[f"{name}_d1_g0.1_outcome"] = np.array([SUCCESS] * n, np.int8)
    np.savez(run / "touchdowns.npz", **logs)
    tool = REPO / "tools" / "command_bank.py"
    out = tmp_path / "bank.npz"
    res = subprocess.run([sys.executable, str(tool), "--runs", str(run), str(tmp_path), "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "2 walks, 8 commands from 1 folders" in res.stdout and f"skipped {tmp_path}" in res.stdout
    bank = CommandBank.load(out)
    # Warm-up 0: the controller's first call is the first touchdown, the left foot's.
    np.testing.assert_allclose(bank.commands[0], cmds, atol=1e-5)
    assert bank.first_foot.tolist() == [0, 0] and bank.source["walks_by_condition"] == {"planner_d1_g0.1": 2}
    # Successive commands 0.4 m at 0.1 rad -> 0.35 m at -0.2 rad -> 0.5 m -> 0.3 m at 0.3 rad.
    xy = np.array([(r * np.cos(t), r * np.sin(t)) for r, t in cmds])
    large = int((np.linalg.norm(np.diff(xy, axis=0), axis=1) >= 0.15).sum())
    res = subprocess.run([sys.executable, str(tool), "--runs", str(run), "--out", str(out), "--window-change", "0.15", "--window-lead", "0"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert 0 < large < 3 and f"added {2 * large} windows" in res.stdout
    assert CommandBank.load(out).lengths.size == 2 + 2 * large
    res = subprocess.run([sys.executable, str(tool), "--runs", str(run), "--out", str(out), "--min-commands", "5"], capture_output=True, text=True, timeout=300)
    assert res.returncode != 0 and "no planner walk of 5+ commands" in res.stderr


def test_tool_miss_stats_count_the_tail():
    from helpers import load_script

    tool = load_script("replay_commands_tool", REPO / "tools" / "replay_commands.py")
    misses = [0.01] * 16 + [0.15, 0.15, 0.3, 0.4]
    s = tool.miss_stats(misses)
    assert s["touchdowns"] == 20 and s["over_0.1m"] == 0.2 and s["over_0.2m"] == 0.1
    np.testing.assert_allclose(s["mean"], np.mean(misses))
    assert 0.3 < s["q99"] <= 0.4 and tool.miss_stats([]) is None
