"""The protocol's geometry: command grids, ramps, and touchdown schedules (no simulation)."""

import math

import numpy as np
import pytest

from cassie_warp.evaluation import protocol
from cassie_warp.evaluation.protocol import LEFT, RIGHT


def test_grid_and_polar_commands():
    xs, ys = protocol.grid_axes(0.0, 0.8, 0.8, 0.05)
    assert len(xs) == 17 and len(ys) == 33
    assert xs[0] == 0.0 and xs[-1] == pytest.approx(0.8) and ys[0] == pytest.approx(-0.8) and ys[16] == 0.0
    cmd = protocol.polar([0.6, 0.0, 0.3], [0.0, 0.5, -0.3])
    assert np.allclose(cmd[0], [0.6, 0.0])  # straight ahead
    assert np.allclose(cmd[1], [0.5, math.pi / 2])  # to the left: theta > 0
    assert np.allclose(cmd[2], [math.hypot(0.3, 0.3), -math.pi / 4])


def test_ramp_reaches_the_command_at_the_stated_touchdown():
    commands = np.array([[0.6, 0.3], [0.0, 0.0]])
    table = protocol.ramp_tables(commands, 3)
    assert table.shape == (2, 2, 3, 2)
    # Entry k is issued at a foot's touchdown k and is what its touchdown k + 1 is measured against.
    assert np.allclose(table[0, 0, :, 0], [0.2, 0.4, 0.6]) and np.allclose(table[0, :, :, 1], 0.3)
    assert np.allclose(table[0, 0], table[0, 1])
    assert protocol.first_full_index(3) == 3
    # Without a ramp the command is the table's only entry (and the reset's initial command).
    assert np.allclose(protocol.ramp_tables(commands, 0)[:, :, 0], commands[:, None])
    assert protocol.first_full_index(0) == 0


def test_touchdown_order_after_reset():
    # Phase starts at 0: the right leg (phase + 1/2) wraps first.
    assert [protocol.touchdown_foot(s) for s in range(4)] == [RIGHT, LEFT, RIGHT, LEFT]


def test_paper_sequence_schedule_starts_with_the_left_foot():
    steps = protocol.paper_sequence_steps()
    assert [f for f, _ in steps] == [LEFT, RIGHT] * 4
    assert [c[0] for f, c in steps if f == LEFT] == list(protocol.SEQUENCE_LEFT)
    assert [c[0] for f, c in steps if f == RIGHT] == list(protocol.SEQUENCE_RIGHT)
    table, slots = protocol.step_schedule(steps, lead_in=3)
    # Six touchdowns (three cycles) in place first; the left foot's first touchdown after that is slot 7.
    assert slots == list(range(7, 15))
    for slot, (foot, command) in zip(slots, steps):
        assert protocol.touchdown_foot(slot) == foot
        # The command is issued at the same foot's previous touchdown (slot - 2).
        assert np.allclose(table[foot, slot // 2 - 1], command)
    issued = {(foot, slot // 2 - 1) for slot, (foot, _) in zip(slots, steps)}
    for foot in (0, 1):
        for k in range(table.shape[1]):
            if (foot, k) not in issued:
                assert np.allclose(table[foot, k], 0.0)  # stepping in place before and after
    assert table.shape[1] == slots[-1] // 2 + 1


def test_schedule_rejects_steps_of_one_foot_twice_in_a_row():
    with pytest.raises(ValueError, match="alternate"):
        protocol.step_schedule([(LEFT, (0.3, 0.0)), (LEFT, (0.3, 0.0))], lead_in=1)


@pytest.mark.parametrize(
    ("direction", "lead"), [(0.0, LEFT), (90.0, LEFT), (135.0, LEFT), (180.0, LEFT), (-90.0, RIGHT), (-45.0, RIGHT)]
)
def test_maneuver_leads_with_the_foot_on_the_side_of_the_motion(direction, lead):
    one = protocol.maneuver_steps(direction, 0.4, 1)
    two = protocol.maneuver_steps(direction, 0.4, 2)
    assert len(one) == 1 and one[0][0] == lead
    assert np.allclose(one[0][1], [0.4, math.radians(direction)])
    assert [f for f, _ in two] == [lead, 1 - lead] and two[1][1] == two[0][1]
    _, slots = protocol.step_schedule(two, lead_in=2)
    assert protocol.touchdown_foot(slots[0]) == lead


def test_maneuver_directions():
    assert protocol.maneuver_directions(8) == [0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0]


def test_paper_numbers_cover_every_test():
    assert set(protocol.PAPER_RANDOM) == set(protocol.RANDOM_GAMMA_MODES)
    assert all(len(v) == len(protocol.RANDOM_RANGES) for v in protocol.PAPER_RANDOM.values())
    assert protocol.PAPER_RANDOM["heuristic"] == ((0.09, 0.05), (0.14, 0.10), (0.17, 0.09), (0.17, 0.10))
    assert sorted(protocol.PAPER_HARDWARE) == [0.3, 0.5, 0.8]
