"""The random-command tests' settings, run through the environment's command stage: the
random-increment sampler (ranges, rejection of tiny increments) and the three step-frequency rules
(hand-computed values, every branch of the heuristic)."""

import math

import numpy as np
import pytest
import warp as wp

from cassie_warp.evaluation.experiments import random_test_commands
from cassie_warp.evaluation.protocol import RANDOM_RANGES
from cassie_warp.kernels import commands


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def point(c):
    return c[:, :1] * np.stack([np.cos(c[:, 1]), np.sin(c[:, 1])], axis=1)


def sample_increments(stage, n: int, steps: int, **settings):
    """Previous and new command at every touchdown of ``n`` worlds over ``steps`` policy steps."""
    s = stage(n, **settings)
    rng = np.random.default_rng(1)
    # Spread the worlds over the cycle and over command space.
    s.b.phase.assign(rng.uniform(0, 1, n).astype(np.float32))
    start = np.stack([rng.uniform(0, 0.8, n), rng.uniform(-np.pi, np.pi, n)], axis=1).astype(np.float32)
    s.b.last_cmd.assign(start)
    before, after = [], []
    for _ in range(steps):
        prev = s.b.last_cmd.numpy().copy()
        s.launch()
        hit = s.b.touchdown.numpy().any(axis=1)
        before.append(prev[hit])
        after.append(s.b.last_cmd.numpy()[hit])
    return s, np.concatenate(before).astype(float), np.concatenate(after).astype(float)


@pytest.mark.parametrize("range_index", range(4))
def test_increments_stay_in_their_range_and_tiny_ones_are_redrawn(stage, range_index):
    _, d_length, d_angle = RANDOM_RANGES[range_index]
    settings = random_test_commands("fixed", range_index)
    assert settings["increment_length"] == d_length and settings["increment_angle"] == pytest.approx(
        math.radians(d_angle)
    )
    s, prev, new = sample_increments(stage, 3000, 60, **settings)
    assert len(new) > 5000
    lo, hi = s.cfg.commands.step_length
    assert np.all(new[:, 0] >= lo - 1e-6) and np.all(new[:, 0] <= hi + 1e-6)
    dl, dth = new[:, 0] - prev[:, 0], wrap(new[:, 1] - prev[:, 1])
    assert np.all(np.abs(dl) <= d_length + 1e-5)
    assert np.all(np.abs(dth) <= math.radians(d_angle) + 1e-5)
    # No command moves the commanded point by less than 1 cm.
    assert np.linalg.norm(point(new) - point(prev), axis=1).min() >= 0.01 - 1e-6
    if d_angle:
        y = dth / math.radians(d_angle)
        assert abs(y.mean()) < 0.03 and y.std() == pytest.approx(1 / math.sqrt(3), rel=0.05)
    else:
        assert np.allclose(dth, 0.0, atol=1e-6)
    if lo + d_length <= hi - d_length:
        # From where no increment can reach the clamps at 0 and 0.8 m, dL is uniform on [-d, d].
        free = (prev[:, 0] >= lo + d_length) & (prev[:, 0] <= hi - d_length)
        x = dl[free] / d_length
        assert free.sum() > 1000
        assert abs(x.mean()) < 0.04 and x.std() == pytest.approx(1 / math.sqrt(3), rel=0.05)
        hist, _ = np.histogram(x, bins=10, range=(-1, 1))
        assert hist.min() > 0.7 * hist.mean()
    else:
        assert np.abs(dl).max() > 0.9 * d_length


def test_rejection_leaves_a_hole_of_the_minimum_size(stage):
    # A 10 cm minimum makes the rule visible: along a fixed direction, |dL| < 0.1 never appears and
    # the accepted increments are uniform on the rest of [-0.3, 0.3].
    settings = {**random_test_commands("fixed", 0), "min_increment": 0.1}
    _, prev, new = sample_increments(stage, 3000, 60, **settings)
    dl = new[:, 0] - prev[:, 0]
    # From L in [0.3, 0.5] no increment reaches a clamp, so none can be forced short.
    free = (prev[:, 0] >= 0.3) & (prev[:, 0] <= 0.5)
    assert free.sum() > 1000
    assert np.all(np.abs(dl[free]) >= 0.1 - 1e-5)
    assert np.abs(dl[free]).mean() == pytest.approx(0.2, abs=0.01)


def touchdown_gamma(stage, gamma_mode: str, average, target):
    """Gamma set at one left-foot touchdown whose new command is ``target`` (one world per row)."""
    average, target = np.asarray(average, np.float32), np.asarray(target, np.float32)
    n = len(target)
    s = stage(n, mode="constant", gamma_mode=gamma_mode)
    s.b.constant_cmd.assign(target)
    s.b.cmd_average.assign(average)
    s.b.phase.fill_(0.999)  # the left leg wraps on this step
    s.launch()
    assert s.b.touchdown.numpy()[:, 0].all()
    return s.b.gamma.numpy(), s.b.cmd_average.numpy(), s


def test_heuristic_gamma_every_branch(stage):
    average = [(0.5, 0.0), (0.7, 0.0), (0.4, 0.0), (0.6, 0.0)]
    target = [(0.6, 0.05), (0.65, 0.25), (0.62, 0.0), (0.5, 0.4)]
    expected = [
        1.0,  # delta = hypot(0.1, 0.05) = 0.112 < 0.2
        (0.7 / 0.65) ** 2,  # delta = hypot(0.05, 0.25) = 0.255, shorter, |dtheta| = 0.25 <= pi/10: 1.1598
        1 / (0.8 + 0.22) ** 2,  # delta = 0.22, longer: 0.9612
        1 / (0.8 + math.hypot(0.1, 0.4)) ** 2,  # shorter but |dtheta| = 0.4 > pi/10: 0.601, inside [0.5, 1.5]
    ]
    gamma, avg, s = touchdown_gamma(stage, "heuristic", average, target)
    lo, hi = s.cfg.commands.heuristic_gamma
    assert lo < expected[3] < 0.9  # the third case, below the training range, kept by the heuristic's bounds
    assert np.allclose(gamma, np.clip(expected, lo, hi), atol=1e-5)
    for a, t, e in zip(average, target, expected):
        assert commands.gamma_heuristic(wp.vec2(*a), wp.vec2(*t)) == pytest.approx(e, rel=1e-5)
    # The moving average takes the new command in after gamma is set.
    w = s.cfg.commands.heuristic_avg_weight
    assert np.allclose(avg, (1 - w) * np.asarray(average) + w * np.asarray(target), atol=1e-6)


def test_linear_and_fixed_gamma(stage):
    target = [(0.0, 0.0), (0.2, 1.0), (0.6, 0.0), (0.8, -2.0)]
    gamma, _, s = touchdown_gamma(stage, "linear", target, target)
    expected = [(1 - length / 0.8) * (1.3 - 0.9) + 0.9 for length, _ in target]  # 1.3, 1.2, 1.0, 0.9
    assert np.allclose(gamma, expected, atol=1e-5)
    for (length, _), e in zip(target, expected):
        assert commands.gamma_linear(length, 0.8, 0.9, 1.3) == pytest.approx(e, abs=1e-6)
    gamma, _, s = touchdown_gamma(stage, "fixed", target, target)
    assert np.allclose(gamma, 1.0) and np.allclose(s.b.swing_ratio.numpy(), 0.45)
