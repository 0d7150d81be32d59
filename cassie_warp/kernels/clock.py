"""Gait clock: phase, leg phases half a cycle apart, von Mises phase indicators, touchdowns.

Phase phi lies in [0, 1) (one gait cycle). Each leg is in stance on [0, 1 - r) and in swing on
[1 - r, 1) of its own phase, r being the swing ratio; a leg touches down when its phase wraps
past 1. The left leg's phase is phi, the right leg's phi + 1/2.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from cassie_warp.kernels.wmath import PI, TWO_PI, normal_cdf

wp.set_module_options({"enable_backward": False})


def vonmises_cdf_gain(kappa: float) -> float:
    """Gain b of the von Mises CDF's normal form F(x) = Phi(b sin(x / 2)), x in [-pi, pi].

    This is the large-kappa form (accurate to ~1e-3 at kappa = 25, better above).
    """
    return float(math.sqrt(2.0 / math.pi) * math.exp(kappa) / np.i0(kappa))


@wp.func
def vonmises_cdf(x: float, b: float) -> float:
    """CDF at x of a zero-mean von Mises variable, saturating outside [-pi, pi]."""
    d = wp.clamp(x, -PI, PI)
    return normal_cdf(b * wp.sin(0.5 * d))


@wp.func
def leg_phase(phase: float, leg: int) -> float:
    p = phase + 0.5 * float(leg)
    return p - wp.floor(p)


@wp.func
def advance_phase(phase: float, gamma: float, cycle_steps: float) -> float:
    p = phase + gamma / cycle_steps
    return p - wp.floor(p)


@wp.func
def crossed_touchdown(old_leg_phase: float, new_leg_phase: float) -> bool:
    """The leg's phase wrapped past 1 (the end of its swing) during this step."""
    return new_leg_phase < old_leg_phase


@wp.func
def expected_swing(leg_phase_value: float, swing_ratio: float, b: float) -> float:
    """E[I_swing]: the probability that the leg is in swing, with von Mises phase boundaries.

    The swing interval [1 - r, 1) is a difference of two smoothed steps, summed over the
    neighbouring cycles so that the indicator wraps smoothly.
    """
    x = TWO_PI * leg_phase_value
    start = TWO_PI * (1.0 - swing_ratio)
    total = float(0.0)
    for k in range(-1, 2):
        xs = x + TWO_PI * float(k)
        total += vonmises_cdf(xs - start, b) - vonmises_cdf(xs - TWO_PI, b)
    return wp.clamp(total, 0.0, 1.0)


@wp.func
def clock_signal(phase: float) -> wp.vec2:
    """(sin, cos) of the gait phase, the policy's clock input."""
    return wp.vec2(wp.sin(TWO_PI * phase), wp.cos(TWO_PI * phase))
