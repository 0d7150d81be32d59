"""Actions to PD setpoints, and the step counter that advances every random stream."""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def actions_to_targets(
    # Inputs:
    action_in: wp.array2d[float],
    neutral_in: wp.array[float],
    scale: float,
    clip: float,
    # Out:
    pd_target_out: wp.array2d[float],
):
    """PD setpoint = neutral motor position + scale x clipped action [rad]."""
    w, m = wp.tid()
    a = action_in[w, m]
    if not wp.isfinite(a):
        a = 0.0
    pd_target_out[w, m] = neutral_in[m] + scale * wp.clamp(a, -clip, clip)


@wp.kernel
def increment_counter(counter_out: wp.array[int]):
    counter_out[0] = counter_out[0] + 1
