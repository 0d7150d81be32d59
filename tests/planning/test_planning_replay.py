"""planning.replay: the commands a crossing's controller issued, recovered and issued again."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cassie_warp.planning.execute import OFF_STONE, SUCCESS, CrossingResult
from cassie_warp.planning.replay import ReplayController, logged_commands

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
