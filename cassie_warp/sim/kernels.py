"""Per-physics-step kernels: joint PD with torque limits and delay, foot sensors, state resets."""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def torque_speed_limit(tmax: float, motor_speed: float, no_load_speed: float) -> float:
    """Full torque up to half the no-load speed, falling linearly to zero at the no-load speed."""
    return wp.clamp(2.0 * tmax * (1.0 - wp.abs(motor_speed) / no_load_speed), 0.0, tmax)


@wp.kernel
def pd_control(
    # Model:
    motor_qpos_adr: wp.array[int],
    motor_qvel_adr: wp.array[int],
    gear: wp.array[float],
    motor_torque_limit: wp.array[float],
    motor_no_load_speed: wp.array[float],
    use_torque_speed_limit: int,
    # State in:
    qpos_in: wp.array2d[float],
    qvel_in: wp.array2d[float],
    target_in: wp.array2d[float],
    kp_in: wp.array2d[float],
    kd_in: wp.array2d[float],
    delay_in: wp.array[float],
    # Out:
    delay_line_out: wp.array3d[float],
    ctrl_out: wp.array[float],
    joint_torque_out: wp.array2d[float],
):
    """Joint-space PD, converted to a motor-side command; the command leaves a delay line.

    ``delay_line_out[world, k, motor]`` holds the command issued ``k`` physics steps ago, and
    ``delay_in[world]`` is the delay in fractional physics steps, clamped to the line's depth.
    """
    world, motor = wp.tid()
    nu = gear.shape[0]
    q = qpos_in[world, motor_qpos_adr[motor]]
    qd = qvel_in[world, motor_qvel_adr[motor]]
    joint_torque = kp_in[world, motor] * (target_in[world, motor] - q) - kd_in[world, motor] * qd
    g = gear[motor]
    tmax = motor_torque_limit[motor]
    if use_torque_speed_limit != 0:
        tmax = torque_speed_limit(tmax, g * qd, motor_no_load_speed[motor])
    command = wp.clamp(joint_torque / g, -tmax, tmax)

    depth = delay_line_out.shape[1]
    for k in range(depth - 1, 0, -1):
        delay_line_out[world, k, motor] = delay_line_out[world, k - 1, motor]
    delay_line_out[world, 0, motor] = command
    # Commands hold for a whole physics step. Shifted by k + f steps, the delayed command switches
    # a fraction f into the step, so over this step it is the command k + 1 steps old for f of the
    # time and the one k steps old for the rest: the blend gives the step the same impulse.
    delay = wp.clamp(delay_in[world], 0.0, float(depth - 1))
    k = int(delay)
    f = delay - float(k)
    applied = delay_line_out[world, k, motor]
    if f > 0.0:
        applied = (1.0 - f) * applied + f * delay_line_out[world, k + 1, motor]
    ctrl_out[world * nu + motor] = applied
    joint_torque_out[world, motor] = applied * g


@wp.func
def foot_index(geom: int, left_foot_geom: int, right_foot_geom: int) -> int:
    if geom == left_foot_geom:
        return 0
    if geom == right_foot_geom:
        return 1
    return -1


@wp.kernel
def accumulate_foot_forces(
    # Model:
    left_foot_geom: int,
    right_foot_geom: int,
    geom_bodyid: wp.array[int],
    # Data in:
    nacon_in: wp.array[int],
    contact_geom_in: wp.array[wp.vec2i],
    contact_dim_in: wp.array[int],
    contact_worldid_in: wp.array[int],
    contact_efc_address_in: wp.array2d[int],
    efc_force_in: wp.array2d[float],
    # Out:
    foot_force_out: wp.array2d[float],
):
    """Add each foot's normal force from the ground [N] to ``foot_force_out[world, foot]``.

    The ground is every geom of the world body (floor, terrain). With a pyramidal cone the normal
    force of a contact is the sum of its pyramid-edge forces.
    """
    c = wp.tid()
    if c >= nacon_in[0]:
        return
    geoms = contact_geom_in[c]
    foot = foot_index(geoms[0], left_foot_geom, right_foot_geom)
    other = geoms[1]
    if foot < 0:
        foot = foot_index(geoms[1], left_foot_geom, right_foot_geom)
        other = geoms[0]
    if foot < 0 or geom_bodyid[other] != 0:
        return
    dim = contact_dim_in[c]
    nrow = 1
    if dim > 1:
        nrow = 2 * (dim - 1)
    world = contact_worldid_in[c]
    total = float(0.0)
    for k in range(nrow):
        adr = contact_efc_address_in[c, k]
        if adr >= 0:
            total += efc_force_in[world, adr]
    wp.atomic_add(foot_force_out, world, foot, total)


@wp.func
def foot_point_velocity(body_q: wp.transform, body_qd: wp.spatial_vector, com_local: wp.vec3, point_local: wp.vec3):
    """World velocity of a point fixed to a body; Newton's body_qd is (COM velocity, angular velocity)."""
    rot = wp.transform_get_rotation(body_q)
    v_com = wp.spatial_top(body_qd)
    omega = wp.spatial_bottom(body_qd)
    return v_com + wp.cross(omega, wp.quat_rotate(rot, point_local - com_local))


@wp.kernel
def foot_kinematics(
    # Model:
    bodies_per_world: int,
    foot_body: wp.array[int],
    body_com: wp.array[wp.vec3],
    foot_point: wp.vec3,
    # State in:
    body_q_in: wp.array[wp.transform],
    body_qd_in: wp.array[wp.spatial_vector],
    # Out:
    foot_pos_out: wp.array2d[wp.vec3],
    foot_vel_out: wp.array2d[wp.vec3],
):
    world, foot = wp.tid()
    b = world * bodies_per_world + foot_body[foot]
    x = body_q_in[b]
    foot_pos_out[world, foot] = wp.transform_point(x, foot_point)
    foot_vel_out[world, foot] = foot_point_velocity(x, body_qd_in[b], body_com[b], foot_point)


@wp.kernel
def accumulate_foot_speed(
    # In:
    foot_vel_in: wp.array2d[wp.vec3],
    # Out:
    foot_speed_out: wp.array2d[float],
):
    world, foot = wp.tid()
    foot_speed_out[world, foot] += wp.length(foot_vel_in[world, foot])


@wp.kernel
def set_tile_heights(
    # Model:
    first_tile_geom: int,
    tile_half_height: float,
    # In:
    heights_in: wp.array2d[float],
    # Out:
    geom_pos_out: wp.array2d[wp.vec3],
    geom_xpos_out: wp.array2d[wp.vec3],
):
    """Place terrain tile ``k`` of world ``w`` so that its top is at ``heights_in[w, k]``.

    MuJoCo Warp computes the world pose of geoms fixed to the world body only when its data is
    made, so the collision pose (``geom_xpos``, the same as ``geom_pos`` on the world body) moves too.
    """
    w, k = wp.tid()
    g = first_tile_geom + k
    p = geom_pos_out[w, g]
    moved = wp.vec3(p[0], p[1], heights_in[w, k] - tile_half_height)
    geom_pos_out[w, g] = moved
    geom_xpos_out[w, g] = moved


@wp.kernel
def write_masked_rows(
    # In:
    mask_in: wp.array[wp.bool],
    src_in: wp.array2d[float],
    # Out:
    dst_out: wp.array2d[float],
):
    world, i = wp.tid()
    if mask_in[world]:
        dst_out[world, i] = src_in[world, i]


@wp.kernel
def gather_rows(
    # In:
    mask_in: wp.array[wp.bool],
    index_in: wp.array[int],
    src_in: wp.array2d[float],
    # Out:
    dst_out: wp.array2d[float],
):
    """``dst[w] = src[index[w]]`` for the masked worlds (restoring snapshots)."""
    world, i = wp.tid()
    if mask_in[world]:
        dst_out[world, i] = src_in[index_in[world], i]


@wp.kernel
def clear_masked_rows(
    # In:
    mask_in: wp.array[wp.bool],
    # Out:
    rows_out: wp.array2d[float],
):
    world, i = wp.tid()
    if mask_in[world]:
        rows_out[world, i] = 0.0


@wp.kernel
def zero_nonfinite_masked_rows(
    # In:
    mask_in: wp.array[wp.bool],
    # Out:
    rows_out: wp.array2d[float],
):
    world, i = wp.tid()
    if mask_in[world] and not wp.isfinite(rows_out[world, i]):
        rows_out[world, i] = 0.0


@wp.kernel
def clear_masked_delay_line(
    # In:
    mask_in: wp.array[wp.bool],
    # Out:
    delay_line_out: wp.array3d[float],
):
    world, k, motor = wp.tid()
    if mask_in[world]:
        delay_line_out[world, k, motor] = 0.0
