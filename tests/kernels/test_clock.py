"""Clock: von Mises indicators against numerical integration, touchdown timing, leg offsets."""

import numpy as np
import pytest

from cassie_warp.kernels import clock


def vonmises_cdf_reference(x: float, kappa: float) -> float:
    grid = np.linspace(-np.pi, np.pi, 200001)
    pdf = np.exp(kappa * np.cos(grid))
    cdf = np.cumsum(pdf)
    cdf /= cdf[-1]
    return float(np.interp(x, grid, cdf))


@pytest.mark.parametrize("kappa", [25.0, 100.0])
def test_vonmises_cdf_matches_integrated_density(kappa):
    b = clock.vonmises_cdf_gain(kappa)
    for x in np.linspace(-np.pi, np.pi, 41):
        assert clock.vonmises_cdf(float(x), b) == pytest.approx(vonmises_cdf_reference(x, kappa), abs=2e-3)
    assert clock.vonmises_cdf(-10.0, b) == pytest.approx(0.0, abs=1e-6)
    assert clock.vonmises_cdf(10.0, b) == pytest.approx(1.0, abs=1e-6)


def expected_swing_reference(phase: float, ratio: float, kappa: float) -> float:
    """P(A < x) (1 - P(B < x)) with A, B von Mises at the swing interval's ends, on the circle.

    With sharp boundaries this equals the box [1 - r, 1) smoothed at both ends.
    """
    x = 2 * np.pi * phase
    total = 0.0
    for k in (-1, 0, 1):
        xs = x + 2 * np.pi * k
        up = vonmises_cdf_reference(np.clip(xs - 2 * np.pi * (1 - ratio), -np.pi, np.pi), kappa)
        down = vonmises_cdf_reference(np.clip(xs - 2 * np.pi, -np.pi, np.pi), kappa)
        total += up - down
    return float(np.clip(total, 0, 1))


@pytest.mark.parametrize("ratio", [0.45, 0.6])
def test_expected_swing(ratio):
    kappa = 25.0
    b = clock.vonmises_cdf_gain(kappa)
    for phase in np.linspace(0, 0.999, 37):
        assert clock.expected_swing(float(phase), ratio, b) == pytest.approx(
            expected_swing_reference(phase, ratio, kappa), abs=3e-3
        )
    # Deep in stance and deep in swing; half at the boundaries.
    assert clock.expected_swing(0.25, ratio, b) < 0.01
    assert clock.expected_swing(1.0 - ratio / 2, ratio, b) > 0.99
    assert clock.expected_swing(1.0 - ratio, ratio, b) == pytest.approx(0.5, abs=0.02)
    assert clock.expected_swing(0.0, ratio, b) == pytest.approx(0.5, abs=0.02)


def test_clock_signal_is_continuous_across_the_wrap():
    before = clock.clock_signal(0.9999)
    after = clock.clock_signal(0.0)
    assert np.allclose(np.array(before), np.array(after), atol=1e-3)
    s = np.array(clock.clock_signal(0.25))
    assert np.allclose(s, [1.0, 0.0], atol=1e-6)


def test_legs_half_a_cycle_apart():
    for phase in (0.0, 0.1, 0.7):
        left, right = clock.leg_phase(phase, 0), clock.leg_phase(phase, 1)
        assert (right - left) % 1.0 == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize("gamma", [0.9, 1.0, 1.3])
def test_touchdown_times(gamma):
    """Touchdowns come every cycle_steps / gamma steps per foot, alternating feet half a cycle apart."""
    cycle_steps = 30.0
    phase = 0.0
    events = {0: [], 1: []}
    for step in range(1, 301):
        new = clock.advance_phase(phase, gamma, cycle_steps)
        for leg in (0, 1):
            if clock.crossed_touchdown(clock.leg_phase(phase, leg), clock.leg_phase(new, leg)):
                events[leg].append(step)
        phase = new
    period = cycle_steps / gamma
    for leg in (0, 1):
        assert np.allclose(np.diff(events[leg]), period, atol=1.0)
    expected_left = int(np.floor(300 * gamma / cycle_steps + 1e-6))
    assert abs(len(events[0]) - expected_left) <= 1
    # The right foot lands half a cycle after the left.
    assert events[1][0] == pytest.approx(np.ceil(0.5 * period - 1e-6), abs=1)
    assert len(events[0]) + len(events[1]) >= 2 * expected_left - 1
