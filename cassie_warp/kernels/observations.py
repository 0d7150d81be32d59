"""The policy's 42-number observation and the critic's privileged observation.

Policy observation, in order (``POLICY_OBS_LAYOUT``):
  0:3    pelvis angular velocity, pelvis frame [rad/s]
  3:7    pelvis orientation (w, x, y, z), relative to the reference heading
  7:21   measured joint positions [rad]: 10 motors (left roll, yaw, pitch, knee, foot, then right),
         then left shin, left tarsus, right shin, right tarsus
  21:35  the same joints' velocities [rad/s]
  35:37  clock: sin, cos of 2 pi phi (phi the left leg's phase)
  37:39  swing ratio r and 1 - r
  39     turn rate [rad/s]
  40:42  footstep command U = (L [m], theta [rad]), the latest issued
The critic also sees, noise-free (``CRITIC_EXTRA_LAYOUT``): pelvis velocity in the heading frame,
pelvis height, each foot's position relative to the pelvis and its target relative to the foot
(heading frame), both feet's active commands, mean foot forces / 250 N and speeds, each leg's
expected swing indicator, and gamma.
"""

from __future__ import annotations

import warp as wp

from cassie_warp.kernels.clock import clock_signal, expected_swing, leg_phase
from cassie_warp.kernels.rng import STREAM_OBSERVATIONS, stream
from cassie_warp.kernels.wmath import quat_from_wxyz, rotate2, yaw_quat

wp.set_module_options({"enable_backward": False})

POLICY_OBS_LAYOUT = (
    ("pelvis_ang_vel", 3),
    ("pelvis_quat", 4),
    ("joint_pos", 14),
    ("joint_vel", 14),
    ("clock", 2),
    ("swing_ratio", 2),
    ("turn_rate", 1),
    ("command", 2),
)
CRITIC_EXTRA_LAYOUT = (
    ("pelvis_lin_vel", 3),
    ("pelvis_height", 1),
    ("foot_rel_pos", 6),
    ("target_rel_foot", 4),
    ("foot_commands", 4),
    ("foot_force", 2),
    ("foot_speed", 2),
    ("expected_swing", 2),
    ("gamma", 1),
)
NUM_POLICY_OBS = wp.constant(sum(n for _, n in POLICY_OBS_LAYOUT))
NUM_CRITIC_OBS = wp.constant(NUM_POLICY_OBS + sum(n for _, n in CRITIC_EXTRA_LAYOUT))


@wp.struct
class ObsParams:
    noise: int
    ang_vel_noise: float
    quat_noise: float
    joint_pos_noise: float
    joint_vel_noise: float
    kappa_gain: float
    force_scale: float
    substeps: float
    clip: float


@wp.func
def heading_relative_quat(q: wp.quat, heading: float) -> wp.quat:
    """The pelvis orientation with the reference heading's yaw removed."""
    return wp.mul(wp.quat_inverse(yaw_quat(heading)), q)


@wp.func
def write_policy_obs(
    w: int,
    qpos: wp.array2d[float],
    qvel: wp.array2d[float],
    measured_qpos: wp.array[int],
    measured_qvel: wp.array[int],
    phase: float,
    swing_ratio: float,
    turn_rate: float,
    heading: float,
    command: wp.vec2,
    obs: wp.array2d[float],
):
    """Fill the 42 policy entries of row ``w`` of ``obs`` from a MuJoCo state (no noise)."""
    obs[w, 0] = qvel[w, 3]
    obs[w, 1] = qvel[w, 4]
    obs[w, 2] = qvel[w, 5]
    q = heading_relative_quat(quat_from_wxyz(qpos[w, 3], qpos[w, 4], qpos[w, 5], qpos[w, 6]), heading)
    # Quaternions q and -q are the same rotation; keep w >= 0 so the input is continuous.
    s = wp.where(q[3] < 0.0, -1.0, 1.0)
    obs[w, 3] = s * q[3]
    obs[w, 4] = s * q[0]
    obs[w, 5] = s * q[1]
    obs[w, 6] = s * q[2]
    n = measured_qpos.shape[0]
    for i in range(n):
        obs[w, 7 + i] = qpos[w, measured_qpos[i]]
        obs[w, 7 + n + i] = qvel[w, measured_qvel[i]]
    c = clock_signal(phase)
    obs[w, 35] = c[0]
    obs[w, 36] = c[1]
    obs[w, 37] = swing_ratio
    obs[w, 38] = 1.0 - swing_ratio
    obs[w, 39] = turn_rate
    obs[w, 40] = command[0]
    obs[w, 41] = command[1]


@wp.kernel
def compute_observations(
    # Params:
    p: ObsParams,
    seed: int,
    step_counter_in: wp.array[int],
    measured_qpos: wp.array[int],
    measured_qvel: wp.array[int],
    # Inputs:
    qpos_in: wp.array2d[float],
    qvel_in: wp.array2d[float],
    foot_pos_in: wp.array2d[wp.vec3],
    foot_force_sum_in: wp.array2d[float],
    foot_speed_sum_in: wp.array2d[float],
    phase_in: wp.array[float],
    gamma_in: wp.array[float],
    swing_ratio_in: wp.array[float],
    heading_in: wp.array[float],
    turn_rate_in: wp.array[float],
    last_cmd_in: wp.array[wp.vec2],
    foot_cmd_in: wp.array2d[wp.vec2],
    target_in: wp.array2d[wp.vec2],
    # Out:
    policy_obs_out: wp.array2d[float],
    critic_obs_out: wp.array2d[float],
):
    w = wp.tid()
    heading = heading_in[w]
    write_policy_obs(
        w,
        qpos_in,
        qvel_in,
        measured_qpos,
        measured_qvel,
        phase_in[w],
        swing_ratio_in[w],
        turn_rate_in[w],
        heading,
        last_cmd_in[w],
        critic_obs_out,
    )
    rng = stream(seed, STREAM_OBSERVATIONS, step_counter_in[0], w)
    for i in range(NUM_POLICY_OBS):
        value = critic_obs_out[w, i]
        if p.noise != 0:
            half = float(0.0)
            if i < 3:
                half = p.ang_vel_noise
            elif i < 7:
                half = p.quat_noise
            elif i < 21:
                half = p.joint_pos_noise
            elif i < 35:
                half = p.joint_vel_noise
            value += half * wp.randf(rng, -1.0, 1.0)
        policy_obs_out[w, i] = wp.clamp(value, -p.clip, p.clip)

    k = int(NUM_POLICY_OBS)
    pelvis = wp.vec3(qpos_in[w, 0], qpos_in[w, 1], qpos_in[w, 2])
    v = rotate2(wp.vec2(qvel_in[w, 0], qvel_in[w, 1]), -heading)
    critic_obs_out[w, k + 0] = v[0]
    critic_obs_out[w, k + 1] = v[1]
    critic_obs_out[w, k + 2] = qvel_in[w, 2]
    critic_obs_out[w, k + 3] = pelvis[2]
    k += 4
    for foot in range(2):
        rel = foot_pos_in[w, foot] - pelvis
        rel_xy = rotate2(wp.vec2(rel[0], rel[1]), -heading)
        critic_obs_out[w, k + 0] = rel_xy[0]
        critic_obs_out[w, k + 1] = rel_xy[1]
        critic_obs_out[w, k + 2] = rel[2]
        k += 3
    for foot in range(2):
        d = target_in[w, foot] - wp.vec2(foot_pos_in[w, foot][0], foot_pos_in[w, foot][1])
        d = rotate2(d, -heading)
        critic_obs_out[w, k + 0] = d[0]
        critic_obs_out[w, k + 1] = d[1]
        k += 2
    for foot in range(2):
        critic_obs_out[w, k + 0] = foot_cmd_in[w, foot][0]
        critic_obs_out[w, k + 1] = foot_cmd_in[w, foot][1]
        k += 2
    for foot in range(2):
        critic_obs_out[w, k + foot] = foot_force_sum_in[w, foot] / (p.substeps * p.force_scale)
        critic_obs_out[w, k + 2 + foot] = foot_speed_sum_in[w, foot] / p.substeps
        critic_obs_out[w, k + 4 + foot] = expected_swing(leg_phase(phase_in[w], foot), swing_ratio_in[w], p.kappa_gain)
    critic_obs_out[w, k + 6] = gamma_in[w]
    # A bound on every input keeps one wild value from swamping the running normaliser.
    for i in range(critic_obs_out.shape[1]):
        critic_obs_out[w, i] = wp.clamp(critic_obs_out[w, i], -p.clip, p.clip)
