"""Small math helpers shared by the kernels. Quaternions from qpos are (w, x, y, z)."""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})

TWO_PI = wp.constant(6.283185307179586)
PI = wp.constant(3.141592653589793)


@wp.func
def quat_from_wxyz(w: float, x: float, y: float, z: float) -> wp.quat:
    return wp.quat(x, y, z, w)


@wp.func
def yaw_quat(yaw: float) -> wp.quat:
    return wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), yaw)


@wp.func
def quat_yaw(q: wp.quat) -> float:
    """Heading of the body's x axis projected on the ground plane."""
    x_axis = wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0))
    return wp.atan2(x_axis[1], x_axis[0])


@wp.func
def tilt_angle(q: wp.quat) -> float:
    """Angle between the body's z axis and the world's."""
    z_axis = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
    return wp.acos(wp.clamp(z_axis[2], -1.0, 1.0))


@wp.func
def wrap_angle(a: float) -> float:
    """Wrap to [-pi, pi)."""
    return a - TWO_PI * wp.floor((a + PI) / TWO_PI)


@wp.func
def normal_cdf(x: float) -> float:
    return 0.5 * (1.0 + wp.erf(x * 0.7071067811865476))


@wp.func
def rotate2(v: wp.vec2, angle: float) -> wp.vec2:
    c = wp.cos(angle)
    s = wp.sin(angle)
    return wp.vec2(c * v[0] - s * v[1], s * v[0] + c * v[1])

