"""Configuration of the footstep-constrained environment, one dataclass per MDP role.

Variants are factory functions (``footstep_env_cfg(play=True)``); ``validate()`` rejects bad values
before anything is allocated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path

from cassie_warp import robot
from cassie_warp.sim.config import SimCfg


def _check_range(name: str, lo_hi: tuple[float, float], lower: float | None = None, upper: float | None = None):
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{name} must be finite, got {lo_hi}")
    if lo > hi:
        raise ValueError(f"{name} is reversed: low {lo} > high {hi}")
    if lower is not None and lo < lower:
        raise ValueError(f"{name} must not go below {lower}, got {lo_hi}")
    if upper is not None and hi > upper:
        raise ValueError(f"{name} must not go above {upper}, got {lo_hi}")


@dataclass
class ClockCfg:
    cycle_steps: float = 30.0
    """Policy steps per gait cycle at gamma = 1 (0.75 s at 40 Hz: ~10 touchdowns per foot in 300 steps)."""
    kappa: float = 25.0
    """Von Mises concentration of the phase boundaries (std ~ 1/sqrt(kappa) rad of the cycle's 2 pi)."""

    def validate(self) -> None:
        if not self.cycle_steps > 1:
            raise ValueError(f"clock.cycle_steps must exceed 1, got {self.cycle_steps}")
        if self.kappa < 10.5:
            raise ValueError(f"clock.kappa must be >= 10.5 (sharp phase boundaries), got {self.kappa}")


COMMAND_MODES = ("train", "constant", "sequence", "random_increment", "disc_increment", "bank")
GAMMA_MODES = ("sampled", "fixed", "linear", "heuristic", "external", "learned")


@dataclass
class CommandCfg:
    mode: str = "train"
    """Where a touchdown's next command comes from: train (random, resampled w.p. `resample_prob`
    per step), constant (per-world buffer), sequence (per-world, per-foot table) or
    random_increment (previous command plus a random increment of L and theta) or disc_increment
    (the previous command's point moved anywhere within a disc of radius `increment_length`, the
    change a footstep planner's `max_change` allows) or bank (an episode walks one of the recorded
    command walks in `bank`, or else takes disc increments)."""
    gamma_mode: str = "sampled"
    """Step frequency: sampled (with the command), fixed, linear in L, heuristic, external (per
    world), or learned: the policy outputs gamma as an 11th action (docs/learned_gamma.md)."""
    learn_swing_ratio: bool = False
    """learned: the policy also chooses the swing ratio, as a 12th action within ``swing_ratio``
    (otherwise the ratio is that of the fixed mode, resampled with the command in training)."""
    resample_prob: float = 1.0 / 50.0
    """Chance per policy step of resampling swing ratio, gamma and the pending command."""
    step_length: tuple[float, float] = (0.0, 0.8)
    """Range of the command's length L [m]."""
    step_angle: tuple[float, float] = (-math.pi, math.pi)
    """Range of the command's direction theta [rad], positive to the left of the heading; also the
    directions disc_increment may move a command to (a narrower range keeps its walks forward)."""
    swing_ratio: tuple[float, float] = (0.45, 0.6)
    """Range of the swing-to-stance ratio (fraction of the cycle a leg swings)."""
    gamma: tuple[float, float] = (0.9, 1.3)
    """Range of the phase multiplier gamma (step frequency)."""
    turn_rate: tuple[float, float] = (0.0, 0.0)
    """Range of the heading's turn rate [rad/s] (the reference heading integrates it)."""
    fixed_gamma: float = 1.0
    """Gamma of the fixed mode."""
    fixed_swing_ratio: float = 0.45
    """Swing ratio of the fixed, linear and heuristic modes."""
    increment_length: float = 0.3
    """random_increment: half-width of the increment of L [m]; disc_increment: the disc's radius [m]."""
    increment_angle: float = 0.0
    """random_increment: half-width of the increment of theta [rad]."""
    min_increment: float = 0.01
    """random_increment, disc_increment: increments moving the commanded point less than this [m] are redrawn."""
    heuristic_avg_weight: float = 0.3
    """heuristic: weight of the newest command in the moving average U_avg."""
    heuristic_gamma: tuple[float, float] = (0.5, 1.5)
    """heuristic: bounds on its gamma. Under training commands the raw rule is below 0.9 at 71 %
    of touchdowns and 1.0 at 22 %, so bounds of [0.9, 1.3] would leave a switch between three
    values (docs/RESULTS.md); a policy trained with the heuristic learns this wider range."""
    small_step: float = 0.1
    """Commands shorter than this [m] count as stepping in place for the progress reward."""
    bank: str = ""
    """bank: the recorded command walks, an ``.npz`` of ``command_bank.CommandBank``
    (``tools/command_bank.py`` makes one from a planner's crossings)."""
    bank_fraction: float = 0.5
    """bank: share of episodes that walk a recorded walk; the others take disc increments
    (``increment_length``), so that the random walks the policy learned from stay in its data."""

    def validate(self) -> None:
        if self.mode not in COMMAND_MODES:
            raise ValueError(f"commands.mode must be one of {COMMAND_MODES}, got {self.mode!r}")
        if self.gamma_mode not in GAMMA_MODES:
            raise ValueError(f"commands.gamma_mode must be one of {GAMMA_MODES}, got {self.gamma_mode!r}")
        if self.learn_swing_ratio and self.gamma_mode != "learned":
            raise ValueError("commands.learn_swing_ratio needs commands.gamma_mode learned")
        if not 0.0 <= self.resample_prob <= 1.0:
            raise ValueError(f"commands.resample_prob must be in [0, 1], got {self.resample_prob}")
        _check_range("commands.step_length", self.step_length, lower=0.0)
        _check_range("commands.step_angle", self.step_angle, lower=-math.pi, upper=math.pi)
        _check_range("commands.swing_ratio", self.swing_ratio, lower=0.05, upper=0.95)
        _check_range("commands.gamma", self.gamma, lower=1e-3)
        _check_range("commands.heuristic_gamma", self.heuristic_gamma, lower=1e-3)
        _check_range("commands.turn_rate", self.turn_rate)
        for name in ("fixed_gamma", "increment_length", "min_increment"):
            if getattr(self, name) < 0:
                raise ValueError(f"commands.{name} must be non-negative, got {getattr(self, name)}")
        if not 0.05 <= self.fixed_swing_ratio <= 0.95:
            raise ValueError(f"commands.fixed_swing_ratio must be in [0.05, 0.95], got {self.fixed_swing_ratio}")
        if not 0.0 <= self.bank_fraction <= 1.0:
            raise ValueError(f"commands.bank_fraction must be in [0, 1], got {self.bank_fraction}")
        if self.mode == "bank" and not self.bank:
            raise ValueError("commands.mode bank needs commands.bank, a file of recorded walks (tools/command_bank.py)")
        if self.mode == "bank" and not Path(self.bank).is_file():
            raise ValueError(f"commands.bank {self.bank} not found (tools/command_bank.py makes one)")
        if not 0.0 < self.heuristic_avg_weight <= 1.0:
            raise ValueError(f"commands.heuristic_avg_weight must be in (0, 1], got {self.heuristic_avg_weight}")

    @property
    def clock_actions(self) -> int:
        """Actions after the motors' that set the clock: gamma, then the swing ratio if learned."""
        if self.gamma_mode != "learned":
            return 0
        return 2 if self.learn_swing_ratio else 1


@dataclass
class RewardCfg:
    """Weights of the reward terms (the paper's table); every dense term lies in [0, 1]."""

    left_foot_force: float = 0.155
    right_foot_force: float = 0.155
    left_foot_speed: float = 0.125
    right_foot_speed: float = 0.125
    orientation: float = 0.125
    pelvis_stability: float = 0.125
    action_smoothness: float = 0.0325
    torque_smoothness: float = 0.0325
    pelvis_progress: float = 0.125
    step: float = 3.0
    """Sparse reward exp(-step_error_scale * f) at each clock touchdown, f the step error [m]."""
    force_scale: float = 250.0
    """Foot force [N] at which the swing-force penalty saturates."""
    speed_scale: float = 2.0
    """Foot speed [m/s] at which the stance-speed penalty saturates."""
    step_error_scale: float = 10.0
    """Decay of the sparse step reward per metre of step error. The progress term pays about
    6 per metre a straight step lands long; the paper's decay of 2 takes back at most 6, so
    overshooting never costs and training drifts to ever longer steps (docs/RESULTS.md)."""
    step_tail_slope: float = 0.0
    """Where positive, a clock touchdown also costs this per metre of step error beyond
    ``step_tail_start``, inside the step reward (same column, same weight). exp(-10 f) flattens
    in its tail: halving a 0.2 m miss earns less than removing a 0.05 m one, and walks over
    stepping stones end on misses of 0.1 m and more (docs/planning.md, "How the walks end")."""
    step_tail_start: float = 0.05
    """Step error [m] beyond which ``step_tail_slope`` applies."""
    progress_gain: float = 100.0
    """The progress term is this times the distance gained toward the target in one policy step [m]."""
    progress_charges_jump: bool = True
    """Take the distance before each policy step to the previous step's target, so that a target's
    jump at a touchdown is charged back: progress becomes a difference of potentials and a step
    landing long earns no extra progress. False: both distances to the current target (the paper),
    under which steps already about 0.15 m long gain by growing (docs/RESULTS.md)."""
    step_per_time: bool = True
    """Where the policy chooses gamma (``commands.gamma_mode = "learned"``), divide the step reward by
    the gamma held over the half cycle that the touchdown ends. A faster cadence brings gamma times
    as many touchdowns, so the step reward earned per second no longer grows with it: the policy is
    paid for landing on target, not for landing often (docs/learned_gamma.md). No effect in the
    other gamma modes, where gamma is not the policy's choice."""

    def validate(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool):
                continue
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"rewards.{f.name} must be finite and non-negative, got {v}")
        for name in ("force_scale", "speed_scale"):
            if getattr(self, name) <= 0:
                raise ValueError(f"rewards.{name} must be positive")


# Column order of the reward terms in logs and buffers; RewardCfg's weight fields match it.
REWARD_TERMS = (
    "left_foot_force",
    "right_foot_force",
    "left_foot_speed",
    "right_foot_speed",
    "orientation",
    "pelvis_stability",
    "action_smoothness",
    "torque_smoothness",
    "pelvis_progress",
    "step",
)


@dataclass
class ObservationCfg:
    noise: bool = True
    """Add uniform noise to the policy's observation (the critic's stays clean)."""
    ang_vel_noise: float = 0.05
    """Half-width of the noise on pelvis angular velocity [rad/s]."""
    quat_noise: float = 0.01
    """Half-width of the noise on the orientation quaternion's components."""
    joint_pos_noise: float = 0.01
    """Half-width of the noise on joint positions [rad] (encoder noise)."""
    joint_vel_noise: float = 0.3
    """Half-width of the noise on joint velocities [rad/s]."""
    clip: float = 100.0
    """Every observation entry is clipped to +- this before it reaches the network (and its
    normaliser); far above what a walking robot measures."""

    def validate(self) -> None:
        for name in ("ang_vel_noise", "quat_noise", "joint_pos_noise", "joint_vel_noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"observations.{name} must be non-negative")
        if not self.clip > 0:
            raise ValueError(f"observations.clip must be positive, got {self.clip}")


@dataclass
class RandomizationCfg:
    enabled: bool = True
    """Draw new dynamics for a world at each of its resets."""
    mass_scale: tuple[float, float] = (0.75, 1.25)
    """Factor on every body's mass (and inertia)."""
    damping_scale: tuple[float, float] = (0.5, 1.5)
    """Factor on every joint's damping."""
    friction_scale: tuple[float, float] = (0.8, 1.2)
    """Factor on the feet's and floor's friction."""
    pelvis_com_offset: tuple[float, float] = (-0.02, 0.02)
    """Offset [m] added to each coordinate of the pelvis's centre of mass."""
    torque_delay: tuple[float, float] = (0.002, 0.004)
    """Range of the torque delay [s] (the real robot: 6 steps of its 2 kHz controller, 3 ms).
    Each reset draws a world's delay uniformly from it, continuously: a delay that is not a whole
    number of physics steps is applied as a fractional one, so every timestep draws the same
    delays. Without randomization the delay is the range's middle."""
    init_yaw: tuple[float, float] = (-math.pi, math.pi)
    """Range of the initial heading [rad] (commands and the observed orientation are heading-relative)."""
    init_joint_noise: float = 0.05
    """Half-width of the noise on the initial motor positions [rad]."""
    init_pelvis_vel: float = 0.1
    """Half-width of the noise on the initial pelvis velocity [m/s]."""

    def validate(self) -> None:
        _check_range("randomization.mass_scale", self.mass_scale, lower=0.1)
        _check_range("randomization.damping_scale", self.damping_scale, lower=0.0)
        _check_range("randomization.friction_scale", self.friction_scale, lower=0.05)
        _check_range("randomization.pelvis_com_offset", self.pelvis_com_offset)
        _check_range("randomization.torque_delay", self.torque_delay, lower=0.0)
        _check_range("randomization.init_yaw", self.init_yaw, lower=-math.pi, upper=math.pi)
        if self.init_joint_noise < 0 or self.init_pelvis_vel < 0:
            raise ValueError("randomization noise half-widths must be non-negative")


@dataclass
class TerminationCfg:
    min_pelvis_height: float = 0.55
    """A world whose pelvis falls below this height [m] has fallen."""
    max_tilt: float = 0.7
    """A world whose pelvis tilts more than this [rad] from upright has fallen."""
    episode_steps: int = 300
    """Policy steps per episode (7.5 s at 40 Hz); reaching it is a time-out, not a failure."""
    max_abs_qpos: float = 100.0
    """A world with any |qpos| entry above this (m or rad) is unstable: reset and counted, never
    learned from. A walking Cassie stays within a few metres/radians per episode."""
    max_abs_qvel: float = 1000.0
    """... or with any |qvel| entry above this (m/s or rad/s); normal motion stays far below."""

    def validate(self) -> None:
        if not (self.max_abs_qpos > 0 and self.max_abs_qvel > 0):
            raise ValueError("termination.max_abs_qpos and max_abs_qvel must be positive")
        if self.episode_steps < 1:
            raise ValueError(f"termination.episode_steps must be at least 1, got {self.episode_steps}")
        if not 0 < self.max_tilt <= math.pi:
            raise ValueError(f"termination.max_tilt must be in (0, pi], got {self.max_tilt}")


@dataclass
class EnvCfg:
    num_envs: int = 4096
    """Number of parallel worlds."""
    seed: int = 0
    """Seed of every random draw in the environment."""
    action_scale: float = 0.5
    """PD setpoint = neutral pose + action_scale * action [rad]."""
    action_clip: float = 2.0
    """Actions are clipped to +- this before scaling."""
    sim: SimCfg = field(default_factory=SimCfg)
    clock: ClockCfg = field(default_factory=ClockCfg)
    commands: CommandCfg = field(default_factory=CommandCfg)
    rewards: RewardCfg = field(default_factory=RewardCfg)
    observations: ObservationCfg = field(default_factory=ObservationCfg)
    randomization: RandomizationCfg = field(default_factory=RandomizationCfg)
    termination: TerminationCfg = field(default_factory=TerminationCfg)

    @property
    def num_actions(self) -> int:
        """The policy's actions: the motors' PD setpoints, then the clock's (``commands.clock_actions``)."""
        return robot.NU + self.commands.clock_actions

    def validate(self) -> None:
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {self.num_envs}")
        if not self.action_scale > 0 or not self.action_clip > 0:
            raise ValueError("action_scale and action_clip must be positive")
        self.sim.validate()
        for part in (self.clock, self.commands, self.rewards, self.observations, self.randomization, self.termination):
            part.validate()
        longest = self.sim.delay_line_steps(self.randomization.torque_delay[1])
        if longest > self.sim.torque_delay_max:
            raise ValueError(
                f"randomization.torque_delay {self.randomization.torque_delay} s needs a delay line of "
                f"{longest} physics steps, more than sim.torque_delay_max {self.sim.torque_delay_max}"
            )


TRAINING_PHYSICS = {"physics_dt": 0.00125, "iterations": 4, "ls_iterations": 4}
"""Physics settings for training: Euler at 800 Hz with 4 solver iterations. Scripted motions stay
within a few millimetres of the 2 kHz reference up to 2.5 ms (timestep study), but the falls and
flailing of a learning policy diverge at 2.5 ms and not at 1.25 ms (tools/stability_study.py,
docs/RESULTS.md); sim-to-sim validation runs at 2 kHz."""


def footstep_env_cfg(
    play: bool = False, num_envs: int = 4096, fast_physics: bool = True, learned_gamma: bool = False
) -> EnvCfg:
    """The paper's training task; ``play`` turns off observation noise and dynamics randomization,
    ``fast_physics`` selects the training physics settings instead of the 2 kHz reference.

    ``learned_gamma``: the policy chooses the step frequency (``commands.gamma_mode = "learned"``),
    with the paper's observation and reward. No cost on changing gamma is added: gamma is held from
    one policy step after a touchdown to one after the next, so it cannot chatter within a step,
    the sparse step reward already pays for what a choice of gamma achieves, and a cost would pull
    the policy toward a constant gamma, the baseline it is meant to beat."""
    cfg = EnvCfg(num_envs=num_envs)
    if learned_gamma:
        cfg.commands.gamma_mode = "learned"
    if fast_physics:
        for name, value in TRAINING_PHYSICS.items():
            setattr(cfg.sim, name, value)
    if play:
        cfg.observations.noise = False
        cfg.randomization.enabled = False
    return cfg


def clean_start(cfg: EnvCfg) -> EnvCfg:
    """Start every episode from the standing pose at rest, facing +x: no hip-joint or pelvis
    velocity noise and zero yaw. Driven command modes already start at phase 0."""
    cfg.randomization.init_joint_noise = 0.0
    cfg.randomization.init_pelvis_vel = 0.0
    cfg.randomization.init_yaw = (0.0, 0.0)
    return cfg
