"""The heuristic's bounds keep it a continuous rule on the paper's tests, not a three-way switch."""

import math

from helpers import load_script
from test_train import REPO

from cassie_warp.config import CommandCfg

tool = load_script("heuristic_gamma", REPO / "tools" / "heuristic_gamma.py")
TEST_COMMANDS = {"mode": "random_increment", "increment_length": 0.3, "increment_angle": math.radians(20)}


def test_bounds_of_the_training_range_make_a_switch_and_the_configured_ones_do_not():
    narrow = tool.shares(tool.touchdown_gammas(TEST_COMMANDS, (0.9, 1.3), 512, 200), (0.9, 1.3))
    bounds = tuple(CommandCfg().heuristic_gamma)
    wide = tool.shares(tool.touchdown_gammas(TEST_COMMANDS, bounds, 512, 200), bounds)
    assert narrow["touchdowns"] > 1000 and wide["touchdowns"] > 1000
    assert narrow["strictly_between_not_1"] < 0.2 and narrow["at_low_bound"] > 0.3
    assert wide["strictly_between_not_1"] > 0.4
    assert wide["at_low_bound"] < 0.1 and wide["at_high_bound"] < 0.2
