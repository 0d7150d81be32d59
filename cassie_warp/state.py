"""Every per-world buffer of the environment, with its shape (N worlds, K reward terms)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import warp as wp

from cassie_warp import robot
from cassie_warp.kernels.observations import NUM_CRITIC_OBS, NUM_POLICY_OBS

# Length of the per-foot command table of the sequence mode.
SEQUENCE_CAPACITY = 64
# Slots of the episode statistics counters (``EnvBuffers.stats``).
STAT_EPISODES, STAT_FALLS, STAT_UNSTABLE, STAT_TOUCHDOWNS = 0, 1, 2, 3


@dataclass
class EnvBuffers:
    # Clock and commands
    phase: wp.array  # (N,) gait phase in [0, 1), the left leg's
    gamma: wp.array  # (N,) phase multiplier (step frequency)
    swing_ratio: wp.array  # (N,) fraction of the cycle a leg swings
    heading: wp.array  # (N,) reference heading [rad], integrates turn_rate
    turn_rate: wp.array  # (N,) [rad/s]
    pending_cmd: wp.array  # (N,) vec2 command (L, theta) the next touchdown takes (training mode)
    foot_cmd: wp.array  # (N, 2) vec2 the command each foot's current target was made from
    last_cmd: wp.array  # (N,) vec2 the latest issued command (the policy's input)
    cmd_average: wp.array  # (N,) vec2 moving average of commands (heuristic gamma)
    target: wp.array  # (N, 2) vec2 world ground-plane target of each foot's next touchdown [m]
    touchdown: wp.array  # (N, 2) int, 1 where a foot touched down (by the clock) this step
    touchdown_pos: wp.array  # (N, 2) vec2 ground-plane foot position at its latest touchdown [m]
    step_error: wp.array  # (N, 2) step error at this step's touchdown [m], else 0
    td_count: wp.array  # (N, 2) int touchdowns per foot this episode
    # External command inputs (evaluation)
    constant_cmd: wp.array  # (N,) vec2 command of the constant mode; initial command of driven modes
    sequence_cmd: wp.array  # (N, 2, SEQUENCE_CAPACITY) vec2 per-foot command table of the sequence mode
    bank_cmd: wp.array  # (B, S) vec2 the bank mode's recorded walks (command_bank.CommandBank), shared by all worlds
    bank_len: wp.array  # (B,) int commands in each walk
    bank_foot: wp.array  # (B,) int foot whose touchdown issued each walk's first command
    bank_walk: wp.array  # (N, 3) int each world's walk, index of its first entry (touchdowns), mirrored
    external_gamma: wp.array  # (N,) gamma of the external gamma mode
    external_ratio: wp.array  # (N,) swing ratio of the external gamma mode
    increment: wp.array  # (N,) vec2: random_increment, half-widths (L [m], theta [rad]) of dU; disc_increment, (radius [m], unused)
    gamma_rule: wp.array  # (N,) int each world's gamma mode (params.GAMMA_MODES)
    # Actions and previous values
    action: wp.array  # (N, 10) the policy's action for the motors
    clock_action: wp.array  # (N, 2) its clock actions (learned gamma, swing ratio), unbounded; else 0
    prev_action: wp.array  # (N, 10)
    prev_torque: wp.array  # (N, 10) joint torque at the end of the previous policy step [N·m]
    prev_pelvis_pos: wp.array  # (N,) vec3
    prev_pelvis_vel: wp.array  # (N,) vec3
    prev_mid_target: wp.array  # (N,) vec2 midpoint of the two feet's targets at the previous policy step
    # Episode
    episode_step: wp.array  # (N,) int policy steps since the reset
    reward: wp.array  # (N,) reward of this step
    terms: wp.array  # (N, K) weighted reward terms of this step
    episode_terms: wp.array  # (N, K) their sums over the episode so far
    terminated: wp.array  # (N,) float, 1 on a fall or a non-finite state
    time_out: wp.array  # (N,) float, 1 at the episode's last step
    unstable: wp.array  # (N,) int, 1 where the state became non-finite or implausible this step
    stats: wp.array  # (4,) int counters: episodes, falls, non-finite resets, touchdowns
    step_error_sum: wp.array  # (1,) float sum of step errors since the counters were read [m]
    near_cap: wp.array  # (2,) float touchdowns and their error sum [m] of commands near the length cap
    # Observations
    policy_obs: wp.array  # (N, 42)
    critic_obs: wp.array  # (N, NUM_CRITIC_OBS)
    # Random streams advance with this counter
    step_counter: wp.array  # (1,) int
    command_length_max: wp.array  # (1,) float cap on sampled command lengths [m] (a curriculum)
    cap_band: wp.array  # (1,) float commands this close below the cap count as near it [m]

    @classmethod
    def allocate(cls, n: int, num_terms: int) -> EnvBuffers:
        vec2 = {"pending_cmd", "last_cmd", "cmd_average", "constant_cmd", "increment", "prev_mid_target"}
        vec2_pair = {"foot_cmd", "target", "touchdown_pos"}
        vec3 = {"prev_pelvis_pos", "prev_pelvis_vel"}
        ints = {"episode_step", "unstable", "gamma_rule"}
        int_pair = {"touchdown", "td_count"}
        float_pair = {"step_error", "clock_action"}
        per_motor = {"action", "prev_action", "prev_torque"}
        per_term = {"terms", "episode_terms"}
        shaped = {
            "sequence_cmd": wp.zeros((n, 2, SEQUENCE_CAPACITY), dtype=wp.vec2),
            "bank_cmd": wp.zeros((1, 1), dtype=wp.vec2),
            "bank_len": wp.ones(1, dtype=int),
            "bank_foot": wp.zeros(1, dtype=int),
            "bank_walk": wp.zeros((n, 3), dtype=int),
            "stats": wp.zeros(4, dtype=int),
            "step_error_sum": wp.zeros(1, dtype=float),
            "near_cap": wp.zeros(2, dtype=float),
            "policy_obs": wp.zeros((n, NUM_POLICY_OBS), dtype=float),
            "critic_obs": wp.zeros((n, NUM_CRITIC_OBS), dtype=float),
            "step_counter": wp.zeros(1, dtype=int),
            "command_length_max": wp.full(1, 1e6, dtype=float),
            "cap_band": wp.full(1, 0.1, dtype=float),
        }
        arrays = {}
        for f in fields(cls):
            name = f.name
            if name in shaped:
                arrays[name] = shaped[name]
            elif name in vec2:
                arrays[name] = wp.zeros(n, dtype=wp.vec2)
            elif name in vec2_pair:
                arrays[name] = wp.zeros((n, 2), dtype=wp.vec2)
            elif name in vec3:
                arrays[name] = wp.zeros(n, dtype=wp.vec3)
            elif name in ints:
                arrays[name] = wp.zeros(n, dtype=int)
            elif name in int_pair:
                arrays[name] = wp.zeros((n, 2), dtype=int)
            elif name in float_pair:
                arrays[name] = wp.zeros((n, 2), dtype=float)
            elif name in per_motor:
                arrays[name] = wp.zeros((n, robot.NU), dtype=float)
            elif name in per_term:
                arrays[name] = wp.zeros((n, num_terms), dtype=float)
            else:
                arrays[name] = wp.zeros(n, dtype=float)
        return cls(**arrays)
