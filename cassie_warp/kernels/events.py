"""Episode resets: randomized initial states, clock and commands, and per-world dynamics."""

from __future__ import annotations

import warp as wp

from cassie_warp.kernels.commands import (
    GAMMA_EXTERNAL,
    GAMMA_SAMPLED,
    MODE_TRAIN,
    CommandParams,
    command_offset,
    sample_command,
)
from cassie_warp.kernels.rng import STREAM_RESET, element_draw, stream

wp.set_module_options({"enable_backward": False})


@wp.struct
class ResetParams:
    randomize: int
    mass_lo: float
    mass_hi: float
    damping_lo: float
    damping_hi: float
    friction_lo: float
    friction_hi: float
    com_lo: float
    com_hi: float
    # Torque delay [fractional physics steps]: range and the value without randomization.
    delay_lo: float
    delay_hi: float
    joint_noise: float
    pelvis_vel_noise: float
    yaw_lo: float
    yaw_hi: float
    nominal_delay: float
    pelvis_body: int
    free_base: int


@wp.func
def half_angle_yaw_wxyz(yaw: float) -> wp.vec4:
    return wp.vec4(wp.cos(0.5 * yaw), 0.0, 0.0, wp.sin(0.5 * yaw))


@wp.kernel
def flag_unstable(
    # Params:
    max_abs_qpos: float,
    max_abs_qvel: float,
    # Inputs:
    qpos_in: wp.array2d[float],
    qvel_in: wp.array2d[float],
    # Out:
    unstable_out: wp.array[int],
):
    """Flag worlds whose state is non-finite or physically implausible: a diverging simulation
    stays finite for a while (|qpos| ~ 1e6 was seen), and such values must reach neither the
    step error, the reward nor the observation normaliser."""
    w = wp.tid()
    bad = int(0)
    for i in range(qpos_in.shape[1]):
        x = qpos_in[w, i]
        if not (wp.isfinite(x) and wp.abs(x) <= max_abs_qpos):
            bad = 1
    for i in range(qvel_in.shape[1]):
        v = qvel_in[w, i]
        if not (wp.isfinite(v) and wp.abs(v) <= max_abs_qvel):
            bad = 1
    unstable_out[w] = bad


@wp.kernel
def select_resets(
    # Inputs:
    terminated_in: wp.array[float],
    time_out_in: wp.array[float],
    unstable_in: wp.array[int],
    # Out:
    world_mask_out: wp.array[wp.bool],
    stats_out: wp.array[int],
):
    """Mark finished worlds for reset; count episodes, falls and unstable states (stats 0, 1, 2)."""
    w = wp.tid()
    done = terminated_in[w] > 0.0 or time_out_in[w] > 0.0
    world_mask_out[w] = done
    if done:
        wp.atomic_add(stats_out, 0, 1)
        if unstable_in[w] != 0:
            wp.atomic_add(stats_out, 2, 1)
        elif terminated_in[w] > 0.0:
            wp.atomic_add(stats_out, 1, 1)


@wp.kernel
def reset_worlds(
    # Params:
    rp: ResetParams,
    cp: CommandParams,
    seed: int,
    step_counter_in: wp.array[int],
    length_max_in: wp.array[float],
    standing_qpos: wp.array[float],
    motor_qpos_adr: wp.array[int],
    constant_cmd_in: wp.array[wp.vec2],
    external_gamma_in: wp.array[float],
    external_ratio_in: wp.array[float],
    gamma_rule_in: wp.array[int],
    nominal_mass: wp.array[float],
    nominal_inertia: wp.array[wp.vec3],
    nominal_ipos: wp.array[wp.vec3],
    nominal_damping: wp.array[float],
    nominal_friction: wp.array[wp.vec3],
    geom_body: wp.array[int],
    world_mask_in: wp.array[wp.bool],
    # Out (simulator):
    reset_qpos_out: wp.array2d[float],
    reset_qvel_out: wp.array2d[float],
    torque_delay_out: wp.array[float],
    body_mass_out: wp.array2d[float],
    body_inertia_out: wp.array2d[wp.vec3],
    body_ipos_out: wp.array2d[wp.vec3],
    dof_damping_out: wp.array2d[float],
    geom_friction_out: wp.array2d[wp.vec3],
    # Out (environment state):
    phase_out: wp.array[float],
    gamma_out: wp.array[float],
    swing_ratio_out: wp.array[float],
    heading_out: wp.array[float],
    turn_rate_out: wp.array[float],
    pending_cmd_out: wp.array[wp.vec2],
    foot_cmd_out: wp.array2d[wp.vec2],
    last_cmd_out: wp.array[wp.vec2],
    cmd_average_out: wp.array[wp.vec2],
    td_count_out: wp.array2d[int],
    episode_step_out: wp.array[int],
    episode_terms_out: wp.array2d[float],
    prev_action_out: wp.array2d[float],
    prev_torque_out: wp.array2d[float],
):
    w = wp.tid()
    if not world_mask_in[w]:
        return
    rng = stream(seed, STREAM_RESET, step_counter_in[0], w)

    yaw = wp.randf(rng, rp.yaw_lo, rp.yaw_hi)
    for i in range(standing_qpos.shape[0]):
        reset_qpos_out[w, i] = standing_qpos[i]
    if rp.free_base != 0:
        qy = half_angle_yaw_wxyz(yaw)
        for i in range(4):
            reset_qpos_out[w, 3 + i] = qy[i]
    else:
        yaw = 0.0
    # Noise on the hip joints only: the knee and foot sit in the loop closures.
    for leg in range(2):
        for j in range(3):
            adr = motor_qpos_adr[leg * 5 + j]
            reset_qpos_out[w, adr] = standing_qpos[adr] + wp.randf(rng, -rp.joint_noise, rp.joint_noise)
    for i in range(reset_qvel_out.shape[1]):
        reset_qvel_out[w, i] = 0.0
    for i in range(2):
        reset_qvel_out[w, i] = float(rp.free_base) * wp.randf(rng, -rp.pelvis_vel_noise, rp.pelvis_vel_noise)

    # Every body and joint draws its own factor, as on a robot whose parts vary independently; a
    # body's geoms share one friction factor, drawn by body index, so that simulators whose models
    # list different geoms (Newton keeps only the colliding ones) still draw the same factors.
    if rp.randomize != 0:
        torque_delay_out[w] = wp.randf(rng, rp.delay_lo, rp.delay_hi)
        for b in range(nominal_mass.shape[0]):
            mass_scale = wp.randf(rng, rp.mass_lo, rp.mass_hi)
            body_mass_out[w, b] = nominal_mass[b] * mass_scale
            body_inertia_out[w, b] = nominal_inertia[b] * mass_scale
            body_ipos_out[w, b] = nominal_ipos[b]
        com_x = wp.randf(rng, rp.com_lo, rp.com_hi)
        com_y = wp.randf(rng, rp.com_lo, rp.com_hi)
        com_z = wp.randf(rng, rp.com_lo, rp.com_hi)
        body_ipos_out[w, rp.pelvis_body] = nominal_ipos[rp.pelvis_body] + wp.vec3(com_x, com_y, com_z)
        for d in range(nominal_damping.shape[0]):
            dof_damping_out[w, d] = nominal_damping[d] * wp.randf(rng, rp.damping_lo, rp.damping_hi)
        friction_base = wp.randu(rng)
        for g in range(nominal_friction.shape[0]):
            factor = element_draw(friction_base, geom_body[g], rp.friction_lo, rp.friction_hi)
            geom_friction_out[w, g] = nominal_friction[g] * factor
    else:
        torque_delay_out[w] = rp.nominal_delay

    ratio = wp.randf(rng, cp.ratio_lo, cp.ratio_hi)
    gamma = wp.randf(rng, cp.gamma_lo, cp.gamma_hi)
    rule = gamma_rule_in[w]
    if rule == GAMMA_EXTERNAL:
        ratio = external_ratio_in[w]
        gamma = external_gamma_in[w]
    elif rule != GAMMA_SAMPLED:
        ratio = cp.fixed_ratio
        gamma = cp.fixed_gamma
    # Training starts anywhere in the cycle with a random command; driven modes start from the
    # per-world command buffer at phase 0 (the left foot has just touched down).
    command, rng = sample_command(rng, cp, length_max_in[0])
    phase = wp.randf(rng)
    if cp.mode != MODE_TRAIN:
        command = constant_cmd_in[w]
        phase = 0.0
    phase_out[w] = phase
    gamma_out[w] = gamma
    swing_ratio_out[w] = ratio
    heading_out[w] = yaw
    turn_rate_out[w] = wp.randf(rng, cp.turn_lo, cp.turn_hi)
    pending_cmd_out[w] = command
    foot_cmd_out[w, 0] = command
    foot_cmd_out[w, 1] = command
    last_cmd_out[w] = command
    cmd_average_out[w] = command
    td_count_out[w, 0] = 0
    td_count_out[w, 1] = 0
    episode_step_out[w] = 0
    for k in range(episode_terms_out.shape[1]):
        episode_terms_out[w, k] = 0.0
    for i in range(prev_action_out.shape[1]):
        prev_action_out[w, i] = 0.0
        prev_torque_out[w, i] = 0.0


@wp.kernel
def init_targets(
    # Inputs:
    world_mask_in: wp.array[wp.bool],
    foot_pos_in: wp.array2d[wp.vec3],
    foot_cmd_in: wp.array2d[wp.vec2],
    heading_in: wp.array[float],
    qpos_in: wp.array2d[float],
    qvel_in: wp.array2d[float],
    # Out:
    target_out: wp.array2d[wp.vec2],
    prev_pelvis_pos_out: wp.array[wp.vec3],
    prev_pelvis_vel_out: wp.array[wp.vec3],
    prev_mid_target_out: wp.array[wp.vec2],
):
    """After a reset, each foot's target is its position plus its command, as after a touchdown."""
    w = wp.tid()
    if not world_mask_in[w]:
        return
    for foot in range(2):
        xy = wp.vec2(foot_pos_in[w, foot][0], foot_pos_in[w, foot][1])
        target_out[w, foot] = xy + command_offset(foot_cmd_in[w, foot], heading_in[w])
    prev_mid_target_out[w] = 0.5 * (target_out[w, 0] + target_out[w, 1])
    prev_pelvis_pos_out[w] = wp.vec3(qpos_in[w, 0], qpos_in[w, 1], qpos_in[w, 2])
    prev_pelvis_vel_out[w] = wp.vec3(qvel_in[w, 0], qvel_in[w, 1], qvel_in[w, 2])
