"""Configuration to kernel parameter structs; shared by the Newton environment and the C MuJoCo
pipeline, so both run the kernels with identical parameters."""

from __future__ import annotations

from cassie_warp.config import REWARD_TERMS, EnvCfg
from cassie_warp.kernels import commands, events, observations, rewards
from cassie_warp.kernels.clock import vonmises_cdf_gain

COMMAND_MODES = {"train": 0, "constant": 1, "sequence": 2, "random_increment": 3, "disc_increment": 4, "bank": 5}
GAMMA_MODES = {"sampled": 0, "fixed": 1, "linear": 2, "heuristic": 3, "external": 4, "learned": 5}


def command_params(cfg: EnvCfg) -> commands.CommandParams:
    c = cfg.commands
    p = commands.CommandParams()
    p.mode = COMMAND_MODES[c.mode]
    p.resample_prob = c.resample_prob
    p.length_lo, p.length_hi = c.step_length
    p.angle_lo, p.angle_hi = c.step_angle
    p.ratio_lo, p.ratio_hi = c.swing_ratio
    p.gamma_lo, p.gamma_hi = c.gamma
    p.turn_lo, p.turn_hi = c.turn_rate
    p.fixed_gamma, p.fixed_ratio = c.fixed_gamma, c.fixed_swing_ratio
    p.min_increment, p.avg_weight = c.min_increment, c.heuristic_avg_weight
    p.heuristic_lo, p.heuristic_hi = c.heuristic_gamma
    p.learn_ratio = int(c.learn_swing_ratio)
    p.gamma_mid, p.gamma_half = 0.5 * (c.gamma[0] + c.gamma[1]), 0.5 * (c.gamma[1] - c.gamma[0])
    p.ratio_mid, p.ratio_half = 0.5 * (c.swing_ratio[0] + c.swing_ratio[1]), 0.5 * (c.swing_ratio[1] - c.swing_ratio[0])
    p.cycle_steps, p.policy_dt = cfg.clock.cycle_steps, cfg.sim.policy_dt
    p.bank_fraction = c.bank_fraction
    return p


def reward_params(cfg: EnvCfg, substeps: int) -> rewards.RewardParams:
    r, t = cfg.rewards, cfg.termination
    p = rewards.RewardParams()
    p.weights = rewards.vec10(*[getattr(r, name) for name in REWARD_TERMS])
    p.force_scale, p.speed_scale = r.force_scale, r.speed_scale
    p.step_error_scale, p.progress_gain = r.step_error_scale, r.progress_gain
    p.step_tail_start, p.step_tail_slope = r.step_tail_start, r.step_tail_slope
    p.progress_charges_jump = int(r.progress_charges_jump)
    p.step_per_time = int(r.step_per_time and cfg.commands.gamma_mode == "learned")
    p.small_step, p.kappa_gain = cfg.commands.small_step, vonmises_cdf_gain(cfg.clock.kappa)
    p.substeps, p.policy_dt = float(substeps), cfg.sim.policy_dt
    p.min_height, p.max_tilt, p.episode_steps = t.min_pelvis_height, t.max_tilt, t.episode_steps
    return p


def observation_params(cfg: EnvCfg, substeps: int) -> observations.ObsParams:
    o = cfg.observations
    p = observations.ObsParams()
    p.noise = int(o.noise)
    p.ang_vel_noise, p.quat_noise = o.ang_vel_noise, o.quat_noise
    p.joint_pos_noise, p.joint_vel_noise = o.joint_pos_noise, o.joint_vel_noise
    p.kappa_gain, p.force_scale, p.substeps = vonmises_cdf_gain(cfg.clock.kappa), cfg.rewards.force_scale, float(substeps)
    p.clip = o.clip
    return p


def torque_delay_steps(cfg: EnvCfg) -> tuple[float, float, float]:
    """(shortest, longest, nominal) torque delay in fractional physics steps; nominal is the
    range's middle. Seconds over the timestep, not rounded: the same delays at every timestep."""
    dt, (lo, hi) = cfg.sim.physics_dt, cfg.randomization.torque_delay
    return lo / dt, hi / dt, 0.5 * (lo + hi) / dt


def reset_params(cfg: EnvCfg, pelvis_body: int) -> events.ResetParams:
    d = cfg.randomization
    p = events.ResetParams()
    p.randomize = int(d.enabled)
    p.mass_lo, p.mass_hi = d.mass_scale
    p.damping_lo, p.damping_hi = d.damping_scale
    p.friction_lo, p.friction_hi = d.friction_scale
    p.com_lo, p.com_hi = d.pelvis_com_offset
    p.delay_lo, p.delay_hi, p.nominal_delay = torque_delay_steps(cfg)
    p.joint_noise, p.pelvis_vel_noise = d.init_joint_noise, d.init_pelvis_vel
    p.yaw_lo, p.yaw_hi = d.init_yaw
    p.pelvis_body = pelvis_body
    # On a test stand the pelvis pose is the weld's, so the start keeps it.
    p.free_base = int(not cfg.sim.test_stand)
    return p
