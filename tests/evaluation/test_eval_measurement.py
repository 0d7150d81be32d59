"""Step-error measurement and touchdown records against a scripted foot trajectory whose answer
is known: every foot lands 5 cm from its target (3 cm ahead in x, 4 cm back in y)."""

import math

import numpy as np
import torch

from cassie_warp.evaluation import protocol
from cassie_warp.evaluation.experiments import slot_of, window
from cassie_warp.evaluation.runner import _Recorder

MISS = np.array([0.03, -0.04])


def offset(command, heading):
    return command[0] * np.array([math.cos(heading + command[1]), math.sin(heading + command[1])])


def test_scripted_sequence_gives_known_errors_targets_and_lengths(stage):
    steps = protocol.paper_sequence_steps()
    table, slots = protocol.step_schedule(steps, lead_in=1)
    headings = np.array([0.0, 0.7, -2.0])
    n = len(headings)
    s = stage(n, mode="sequence", gamma_mode="fixed")
    b = s.b
    s.set_tables(table)
    b.heading.assign(headings.astype(np.float32))
    start = np.stack([np.stack([[0.5 * w, 0.1], [0.5 * w, -0.1]]) for w in range(n)])  # (N, 2 feet, xy)
    b.target.assign(start.astype(np.float32))  # the reset's in-place targets
    recorder = _Recorder(s.fake_env(), chunk=16)
    fall_world, fall_step = 2, 200
    total = 2 * 30 * 8
    for t in range(total):
        # The feet hover 5 cm off their current targets: whenever the clock says touchdown, that
        # is where the foot is.
        s.set_feet(b.target.numpy() + MISS)
        recorder.before_step()
        s.launch()
        falls = torch.zeros(n)
        falls[fall_world] = float(t == fall_step)
        recorder.after_step(falls)
    recorder.flush()
    td = recorder.touchdowns()
    assert recorder.fall_step.tolist() == [-1, -1, fall_step]
    assert np.all(td.step[td.world == fall_world] < fall_step) and (td.world == fall_world).any()
    assert np.allclose(td.error, 0.05, atol=1e-5)

    lengths = td.same_side_length()
    for w in range(n):
        mine = np.flatnonzero(td.world == w)
        # Touchdowns alternate right, left, ... from the right foot, one slot after another.
        assert slot_of(td)[mine].tolist() == list(range(len(mine)))
        target = start[w].copy()
        position = np.full((2, 2), np.nan)
        for j in mine:
            f, k = td.foot[j], td.index[j]
            assert np.allclose(td.target[j], target[f], atol=1e-5)
            assert np.allclose(td.position[j], target[f] + MISS, atol=1e-5)
            if k > 0:
                assert np.isclose(lengths[j], np.linalg.norm(td.position[j] - position[f]), atol=1e-5)
            expected_cmd = table[f, k - 1] if 0 < k <= table.shape[1] else (table[f, -1] if k else [0.0, 0.0])
            assert np.allclose(td.command[j], expected_cmd, atol=1e-6)
            position[f] = td.position[j]
            issued = table[f, min(k, table.shape[1] - 1)]
            target[f] = td.position[j] + offset(issued, headings[w])
    # The scheduled steps landed in the order of the schedule.
    for slot, (foot, command) in zip(slots, steps):
        m = (slot_of(td) == slot) & (td.world == 0)
        assert m.sum() == 1 and td.foot[m][0] == foot and np.allclose(td.command[m][0], command)
        assert np.isclose(lengths[m][0], np.linalg.norm(offset(command, 0.0) + MISS), atol=1e-5)


def test_window_keeps_consecutive_touchdowns_after_the_ramp(stage):
    s = stage(2, mode="sequence", gamma_mode="fixed")
    s.set_tables(protocol.ramp_tables([[0.4, 0.0]], 2))
    recorder = _Recorder(s.fake_env(), chunk=32)
    for _ in range(30 * 6):
        s.set_feet(s.b.target.numpy())
        recorder.before_step()
        s.launch()
        recorder.after_step(torch.zeros(2))
    recorder.flush()
    td = recorder.touchdowns()
    keep = window(td, first_index=2, skip=1, take=5)
    for w in (0, 1):
        kept = td.select(keep & (td.world == w))
        assert len(kept) == 5 and np.all(kept.index >= 2)
        eligible = td.select((td.world == w) & (td.index >= 2))
        assert np.array_equal(kept.step, eligible.step[1:6])
