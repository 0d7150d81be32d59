"""Reward terms (one ``@wp.func`` each, every dense term in [0, 1]), termination, and the fused stage.

Weighted terms follow the paper's table; the sparse step reward is paid at each clock touchdown.
"""

from __future__ import annotations

import warp as wp

from cassie_warp.kernels.clock import expected_swing, leg_phase
from cassie_warp.kernels.wmath import quat_from_wxyz, rotate2, tilt_angle, yaw_quat

wp.set_module_options({"enable_backward": False})

NUM_TERMS = wp.constant(10)
vec10 = wp.types.vector(length=10, dtype=float)
# Column indices, in the order of config.REWARD_TERMS.
T_LEFT_FORCE = wp.constant(0)
T_RIGHT_FORCE = wp.constant(1)
T_LEFT_SPEED = wp.constant(2)
T_RIGHT_SPEED = wp.constant(3)
T_ORIENTATION = wp.constant(4)
T_STABILITY = wp.constant(5)
T_ACTION_SMOOTH = wp.constant(6)
T_TORQUE_SMOOTH = wp.constant(7)
T_PROGRESS = wp.constant(8)
T_STEP = wp.constant(9)


@wp.struct
class RewardParams:
    weights: vec10
    force_scale: float
    speed_scale: float
    step_error_scale: float
    step_tail_start: float
    step_tail_slope: float
    progress_gain: float
    progress_charges_jump: int
    step_per_time: int
    small_step: float
    kappa_gain: float
    substeps: float
    policy_dt: float
    min_height: float
    max_tilt: float
    episode_steps: int


@wp.func
def foot_force_term(force: float, e_swing: float, scale: float) -> float:
    """1 minus the expected-swing-weighted foot force (normalised, saturating at ``scale``)."""
    return 1.0 - e_swing * wp.min(force / scale, 1.0)


@wp.func
def foot_speed_term(speed: float, e_stance: float, scale: float) -> float:
    """1 minus the expected-stance-weighted foot speed (normalised, saturating at ``scale``)."""
    return 1.0 - e_stance * wp.min(speed / scale, 1.0)


@wp.func
def orientation_term(q: wp.quat, heading: float) -> float:
    """Pelvis upright and facing the reference heading: exp(-30 (1 - <q, q_ref>^2))."""
    d = wp.dot(q, yaw_quat(heading))
    return wp.exp(-30.0 * (1.0 - d * d))


@wp.func
def pelvis_stability_term(ang_vel: wp.vec3, lin_acc: wp.vec3) -> float:
    """Penalise pelvis rotation rate [rad/s] and linear acceleration [m/s^2] (L1 norms)."""
    w = wp.abs(ang_vel[0]) + wp.abs(ang_vel[1]) + wp.abs(ang_vel[2])
    a = wp.abs(lin_acc[0]) + wp.abs(lin_acc[1]) + wp.abs(lin_acc[2])
    return wp.exp(-(0.25 * w + 0.05 * a))


@wp.func
def smoothness_term(l1_change: float, gain: float) -> float:
    return wp.exp(-gain * l1_change)


@wp.func
def pelvis_progress_term(
    pelvis_prev: wp.vec2,
    pelvis_now: wp.vec2,
    target_prev: wp.vec2,
    target: wp.vec2,
    heading_vel: wp.vec2,
    small_step: bool,
    gain: float,
    charges_jump: int,
) -> float:
    """gain x (distance to the target gained this step); stepping in place rewards a still pelvis.

    With ``charges_jump`` the distance before the step is taken to the previous step's target, so
    the term is a difference of potentials: the jump of the target at a touchdown is charged back,
    and a step that lands long earns no more progress than one on target. Otherwise both distances
    are taken to the current target and clamped, as in the paper."""
    if small_step:
        return 0.5 * (wp.exp(-3.0 * wp.abs(heading_vel[0])) + wp.exp(-3.0 * wp.abs(heading_vel[1])))
    if charges_jump != 0:
        return gain * (wp.length(pelvis_prev - target_prev) - wp.length(pelvis_now - target))
    gained = wp.length(pelvis_prev - target) - wp.length(pelvis_now - target)
    return wp.clamp(gain * gained, -2.0, 4.0)


@wp.func
def step_term(touchdown: int, step_error: float, scale: float) -> float:
    """exp(-scale f) at a clock touchdown with step error f [m]; nothing between touchdowns."""
    if touchdown == 0:
        return 0.0
    return wp.exp(-scale * step_error)


@wp.func
def step_tail_term(touchdown: int, step_error: float, start: float, slope: float) -> float:
    """-slope (f - start) at a clock touchdown whose step error f [m] exceeds ``start``; else 0."""
    if touchdown == 0:
        return 0.0
    return -slope * wp.max(step_error - start, 0.0)


@wp.kernel
def compute_rewards(
    # Params:
    p: RewardParams,
    # Inputs:
    qpos_in: wp.array2d[float],
    qvel_in: wp.array2d[float],
    foot_force_sum_in: wp.array2d[float],
    foot_speed_sum_in: wp.array2d[float],
    action_in: wp.array2d[float],
    joint_torque_in: wp.array2d[float],
    phase_in: wp.array[float],
    swing_ratio_in: wp.array[float],
    gamma_in: wp.array[float],
    heading_in: wp.array[float],
    foot_cmd_in: wp.array2d[wp.vec2],
    target_in: wp.array2d[wp.vec2],
    touchdown_in: wp.array2d[int],
    step_error_in: wp.array2d[float],
    unstable_in: wp.array[int],
    # State (read and updated):
    prev_action: wp.array2d[float],
    prev_torque: wp.array2d[float],
    prev_pelvis_pos: wp.array[wp.vec3],
    prev_pelvis_vel: wp.array[wp.vec3],
    prev_mid_target: wp.array[wp.vec2],
    episode_step: wp.array[int],
    episode_terms: wp.array2d[float],
    # Out:
    reward_out: wp.array[float],
    terms_out: wp.array2d[float],
    terminated_out: wp.array[float],
    time_out_out: wp.array[float],
):
    w = wp.tid()
    episode_step[w] = episode_step[w] + 1
    # An unstable state is no experience to learn from: no reward, and the world is reset.
    if unstable_in[w] != 0:
        terminated_out[w] = 1.0
        time_out_out[w] = 0.0
        reward_out[w] = 0.0
        for k in range(NUM_TERMS):
            terms_out[w, k] = 0.0
        return

    pelvis = wp.vec3(qpos_in[w, 0], qpos_in[w, 1], qpos_in[w, 2])
    q = quat_from_wxyz(qpos_in[w, 3], qpos_in[w, 4], qpos_in[w, 5], qpos_in[w, 6])
    vel = wp.vec3(qvel_in[w, 0], qvel_in[w, 1], qvel_in[w, 2])
    ang_vel = wp.vec3(qvel_in[w, 3], qvel_in[w, 4], qvel_in[w, 5])
    heading = heading_in[w]
    acc = (vel - prev_pelvis_vel[w]) / p.policy_dt

    terms = vec10()
    for foot in range(2):
        e_swing = expected_swing(leg_phase(phase_in[w], foot), swing_ratio_in[w], p.kappa_gain)
        force = foot_force_sum_in[w, foot] / p.substeps
        speed = foot_speed_sum_in[w, foot] / p.substeps
        terms[T_LEFT_FORCE + foot] = foot_force_term(force, e_swing, p.force_scale)
        terms[T_LEFT_SPEED + foot] = foot_speed_term(speed, 1.0 - e_swing, p.speed_scale)
    terms[T_ORIENTATION] = orientation_term(q, heading)
    terms[T_STABILITY] = pelvis_stability_term(ang_vel, acc)

    da = float(0.0)
    dtau = float(0.0)
    for i in range(action_in.shape[1]):
        da += wp.abs(action_in[w, i] - prev_action[w, i])
        dtau += wp.abs(joint_torque_in[w, i] - prev_torque[w, i])
        prev_action[w, i] = action_in[w, i]
        prev_torque[w, i] = joint_torque_in[w, i]
    terms[T_ACTION_SMOOTH] = smoothness_term(da, 0.5)
    terms[T_TORQUE_SMOOTH] = smoothness_term(dtau, 0.025)

    mid = 0.5 * (target_in[w, 0] + target_in[w, 1])
    small = wp.max(foot_cmd_in[w, 0][0], foot_cmd_in[w, 1][0]) < p.small_step
    heading_vel = rotate2(wp.vec2(vel[0], vel[1]), -heading)
    prev_xy = wp.vec2(prev_pelvis_pos[w][0], prev_pelvis_pos[w][1])
    terms[T_PROGRESS] = pelvis_progress_term(
        prev_xy,
        wp.vec2(pelvis[0], pelvis[1]),
        prev_mid_target[w],
        mid,
        heading_vel,
        small,
        p.progress_gain,
        p.progress_charges_jump,
    )
    prev_mid_target[w] = mid
    step_sum = float(0.0)
    for foot in range(2):
        landed = touchdown_in[w, foot]
        miss = step_error_in[w, foot]
        step_sum += step_term(landed, miss, p.step_error_scale)
        step_sum += step_tail_term(landed, miss, p.step_tail_start, p.step_tail_slope)
    terms[T_STEP] = step_sum
    if p.step_per_time != 0:
        # gamma_in still holds the gamma of the half cycle this touchdown ends (the clock takes a
        # learned gamma in the step after), and touchdowns come gamma times as often.
        terms[T_STEP] = terms[T_STEP] / gamma_in[w]

    total = float(0.0)
    for k in range(NUM_TERMS):
        weighted = p.weights[k] * terms[k]
        terms_out[w, k] = weighted
        episode_terms[w, k] = episode_terms[w, k] + weighted
        total += weighted
    reward_out[w] = total

    prev_pelvis_pos[w] = pelvis
    prev_pelvis_vel[w] = vel
    fallen = pelvis[2] < p.min_height or tilt_angle(q) > p.max_tilt
    terminated_out[w] = wp.where(fallen, 1.0, 0.0)
    time_out_out[w] = wp.where(not fallen and episode_step[w] >= p.episode_steps, 1.0, 0.0)
