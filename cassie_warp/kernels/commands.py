"""Footstep commands U = (L, theta), step frequency, and the per-step clock/command stage.

A command is the offset from a foot's touchdown to that foot's next touchdown, in polar form
relative to the reference heading (theta > 0 to the left). At a foot's clock touchdown its step
error is measured against its target, and its next command takes effect: target = touchdown
position + offset(U).
"""

from __future__ import annotations

import math

import warp as wp

from cassie_warp.kernels.clock import advance_phase, crossed_touchdown, leg_phase
from cassie_warp.kernels.rng import STREAM_COMMANDS, stream
from cassie_warp.kernels.wmath import PI, rotate2, wrap_angle

wp.set_module_options({"enable_backward": False})

# Command modes (CommandCfg.mode) and gamma modes (CommandCfg.gamma_mode), as kernel integers.
MODE_TRAIN = wp.constant(0)
MODE_CONSTANT = wp.constant(1)
MODE_SEQUENCE = wp.constant(2)
MODE_RANDOM_INCREMENT = wp.constant(3)
MODE_DISC_INCREMENT = wp.constant(4)
MODE_BANK = wp.constant(5)
# Candidate entries a bank world draws when its walk runs out, keeping the one nearest its last command.
BANK_CHAIN_DRAWS = wp.constant(8)
GAMMA_SAMPLED = wp.constant(0)
GAMMA_FIXED = wp.constant(1)
GAMMA_LINEAR = wp.constant(2)
GAMMA_HEURISTIC = wp.constant(3)
GAMMA_EXTERNAL = wp.constant(4)
GAMMA_LEARNED = wp.constant(5)


@wp.struct
class CommandParams:
    mode: int
    resample_prob: float
    length_lo: float
    length_hi: float
    angle_lo: float
    angle_hi: float
    ratio_lo: float
    ratio_hi: float
    gamma_lo: float
    gamma_hi: float
    turn_lo: float
    turn_hi: float
    fixed_gamma: float
    fixed_ratio: float
    min_increment: float
    avg_weight: float
    heuristic_lo: float
    heuristic_hi: float
    learn_ratio: int
    gamma_mid: float
    gamma_half: float
    ratio_mid: float
    ratio_half: float
    cycle_steps: float
    policy_dt: float
    bank_fraction: float


@wp.func
def command_offset(command: wp.vec2, heading: float) -> wp.vec2:
    """World-frame ground-plane offset of a polar command (L, theta) under a heading."""
    return wp.vec2(command[0] * wp.cos(heading + command[1]), command[0] * wp.sin(heading + command[1]))


@wp.func
def command_point(command: wp.vec2) -> wp.vec2:
    """Cartesian point (x forward, y left) of a command, heading-relative."""
    return rotate2(wp.vec2(command[0], 0.0), command[1])


@wp.func
def gamma_linear(length: float, length_max: float, gamma_min: float, gamma_max: float) -> float:
    """gamma = (1 - L / L_max)(gamma_max - gamma_min) + gamma_min: longer steps, slower clock."""
    return (1.0 - wp.clamp(length / length_max, 0.0, 1.0)) * (gamma_max - gamma_min) + gamma_min


@wp.func
def gamma_heuristic(average: wp.vec2, target: wp.vec2) -> float:
    """The paper's step-frequency heuristic from the moving-average command and the new target
    (both polar, (L, theta); the angle difference is wrapped, so that -pi and pi are one direction)."""
    delta = wp.length(wp.vec2(target[0] - average[0], wrap_angle(target[1] - average[1])))
    if delta < 0.2:
        return 1.0
    if average[0] >= target[0] and wp.abs(wrap_angle(average[1] - target[1])) <= PI / 10.0:
        return (average[0] / wp.max(target[0], 1e-3)) * (average[0] / wp.max(target[0], 1e-3))
    return 1.0 / ((0.8 + delta) * (0.8 + delta))


@wp.func
def squash(action: float, mid: float, half: float, lo: float, hi: float) -> float:
    """An unbounded action mapped smoothly into [lo, hi] = [mid - half, mid + half] (0 -> mid); a
    non-finite one -> mid. The middle and half-width come from the host in double precision, so
    that a value such as gamma = 1 is reached exactly (``unsquash``); the clamp keeps the rounding
    of a saturated action inside the range."""
    a = action
    if not wp.isfinite(a):
        a = 0.0
    return wp.clamp(mid + half * wp.tanh(a), lo, hi)


def unsquash(value: float, lo: float, hi: float) -> float:
    """The action that ``squash`` maps to ``value`` in the range [lo, hi] (strictly inside it)."""
    return math.atanh((value - 0.5 * (lo + hi)) / (0.5 * (hi - lo)))


@wp.func
def sample_command(rng: wp.uint32, p: CommandParams, length_max: float):
    """A training command and the advanced random state; ``length_max`` (a curriculum's
    current limit) caps L."""
    hi = wp.max(wp.min(p.length_hi, length_max), p.length_lo)
    length = wp.randf(rng, p.length_lo, hi)
    angle = wp.randf(rng, p.angle_lo, p.angle_hi)
    return wp.vec2(length, angle), rng


@wp.func
def increment_command(previous: wp.vec2, half_width: wp.vec2, rng: wp.uint32, p: CommandParams):
    """U_next = U_prev + dU, dU uniform within +-half_width (L [m], theta [rad]), and the advanced
    random state; an increment that moves the command by less than ``min_increment`` metres is
    redrawn; L stays in range."""
    best = previous
    found = int(0)
    for _ in range(16):
        if found == 0:
            du_length = wp.randf(rng, -half_width[0], half_width[0])
            du_angle = wp.randf(rng, -half_width[1], half_width[1])
            best = wp.vec2(wp.clamp(previous[0] + du_length, p.length_lo, p.length_hi), wrap_angle(previous[1] + du_angle))
            if wp.length(command_point(best) - command_point(previous)) >= p.min_increment:
                found = 1
    return best, rng


@wp.func
def disc_increment_command(previous: wp.vec2, radius: float, rng: wp.uint32, p: CommandParams):
    """The previous command's point (heading frame) moved by a draw uniform in a disc of
    ``radius`` metres, back in polar form with L clipped to its range, and the advanced random
    state; as in ``increment_command``, a move under ``min_increment`` metres is redrawn, and so is
    one whose direction leaves the range of theta (after 16 draws, the last with theta clipped)."""
    start = command_point(previous)
    best = previous
    found = int(0)
    for _ in range(16):
        if found == 0:
            r = radius * wp.sqrt(wp.randf(rng))
            a = wp.randf(rng, -PI, PI)
            point = start + wp.vec2(r * wp.cos(a), r * wp.sin(a))
            length = wp.length(point)
            angle = previous[1]
            if length > 1e-6:
                angle = wp.atan2(point[1], point[0])
            best = wp.vec2(wp.clamp(length, p.length_lo, p.length_hi), angle)
            inside = angle >= p.angle_lo and angle <= p.angle_hi
            if inside and wp.length(command_point(best) - start) >= p.min_increment:
                found = 1
    if found == 0:
        best = wp.vec2(best[0], wp.clamp(best[1], p.angle_lo, p.angle_hi))
    return best, rng


@wp.func
def bank_entry(bank_cmd: wp.array2d[wp.vec2], row: int, k: int, mirror: int) -> wp.vec2:
    """Entry ``k`` of walk ``row``, reflected across the heading where ``mirror`` (feet swapped)."""
    c = bank_cmd[row, k]
    if mirror != 0:
        c = wp.vec2(c[0], -c[1])
    return c


@wp.func
def bank_command(
    world: int,
    foot: int,
    index: int,
    previous: wp.vec2,
    increment: wp.vec2,
    rng: wp.uint32,
    p: CommandParams,
    bank_cmd: wp.array2d[wp.vec2],
    bank_len: wp.array[int],
    bank_foot: wp.array[int],
    bank_walk: wp.array2d[int],
):
    """The command of the episode's touchdown ``index`` (both feet counted) in the bank mode, and
    the advanced random state.

    ``bank_walk[world]`` = (walk, index of its first entry, mirrored). The first touchdown of an
    episode picks a walk with probability ``bank_fraction`` and starts it at its first entry,
    mirrored where that entry belongs to the other foot; otherwise the episode takes disc
    increments (walk -1). A walk that runs out continues at the entry, among a few drawn, whose
    command lies nearest the previous one, so that the change stays like the walks' own."""
    if index == 0:
        bank_walk[world, 0] = -1
        if wp.randf(rng) < p.bank_fraction:
            row = wp.randi(rng, 0, bank_cmd.shape[0])
            bank_walk[world, 0] = row
            bank_walk[world, 1] = 0
            bank_walk[world, 2] = wp.where(bank_foot[row] != foot, 1, 0)
    row = bank_walk[world, 0]
    command = previous
    if row < 0:
        command, rng = disc_increment_command(previous, increment[0], rng, p)
    else:
        k = index - bank_walk[world, 1]
        mirror = bank_walk[world, 2]
        if k >= bank_len[row]:
            best = float(1.0e9)
            for _ in range(BANK_CHAIN_DRAWS):
                r = wp.randi(rng, 0, bank_cmd.shape[0])
                j = wp.randi(rng, 0, bank_len[r])
                m = wp.where((bank_foot[r] + j) % 2 != foot, 1, 0)
                gap = wp.length(command_point(bank_entry(bank_cmd, r, j, m)) - command_point(previous))
                if gap < best:
                    best = gap
                    row = r
                    k = j
                    mirror = m
            bank_walk[world, 0] = row
            bank_walk[world, 1] = index - k
            bank_walk[world, 2] = mirror
        command = bank_entry(bank_cmd, row, k, mirror)
    return command, rng


@wp.func
def next_command(
    world: int,
    foot: int,
    p: CommandParams,
    rng: wp.uint32,
    pending: wp.vec2,
    previous: wp.vec2,
    increment: wp.vec2,
    constant_cmd: wp.array[wp.vec2],
    sequence_cmd: wp.array3d[wp.vec2],
    sequence_index: int,
    bank_cmd: wp.array2d[wp.vec2],
    bank_len: wp.array[int],
    bank_foot: wp.array[int],
    bank_walk: wp.array2d[int],
    bank_index: int,
):
    """The command a touchdown issues, and the advanced random state."""
    command = pending
    if p.mode == MODE_CONSTANT:
        command = constant_cmd[world]
    elif p.mode == MODE_SEQUENCE:
        n = sequence_cmd.shape[2]
        command = sequence_cmd[world, foot, wp.min(sequence_index, n - 1)]
    elif p.mode == MODE_RANDOM_INCREMENT:
        command, rng = increment_command(previous, increment, rng, p)
    elif p.mode == MODE_DISC_INCREMENT:
        command, rng = disc_increment_command(previous, increment[0], rng, p)
    elif p.mode == MODE_BANK:
        command, rng = bank_command(world, foot, bank_index, previous, increment, rng, p, bank_cmd, bank_len, bank_foot, bank_walk)
    return command, rng


@wp.kernel
def clock_and_commands(
    # Params:
    p: CommandParams,
    seed: int,
    step_counter_in: wp.array[int],
    length_max_in: wp.array[float],
    cap_band_in: wp.array[float],
    # Inputs:
    foot_pos_in: wp.array2d[wp.vec3],
    constant_cmd_in: wp.array[wp.vec2],
    sequence_cmd_in: wp.array3d[wp.vec2],
    bank_cmd_in: wp.array2d[wp.vec2],
    bank_len_in: wp.array[int],
    bank_foot_in: wp.array[int],
    external_gamma_in: wp.array[float],
    increment_in: wp.array[wp.vec2],
    gamma_rule_in: wp.array[int],
    unstable_in: wp.array[int],
    episode_step_in: wp.array[int],
    clock_action_in: wp.array2d[float],
    # State (read and updated):
    phase: wp.array[float],
    gamma: wp.array[float],
    swing_ratio: wp.array[float],
    heading: wp.array[float],
    turn_rate: wp.array[float],
    pending_cmd: wp.array[wp.vec2],
    foot_cmd: wp.array2d[wp.vec2],
    last_cmd: wp.array[wp.vec2],
    cmd_average: wp.array[wp.vec2],
    target: wp.array2d[wp.vec2],
    td_count: wp.array2d[int],
    bank_walk: wp.array2d[int],
    # Out:
    touchdown_out: wp.array2d[int],
    touchdown_pos_out: wp.array2d[wp.vec2],
    step_error_out: wp.array2d[float],
    stats_out: wp.array[int],
    step_error_sum_out: wp.array[float],
    near_cap_out: wp.array[float],
):
    """Advance the clock; at each foot's touchdown measure its step error and issue its next command.

    ``near_cap_out`` accumulates (touchdowns, error sum) of commands within ``cap_band_in`` of the
    longest length now sampled: a length curriculum's evidence. An unstable world (reset in this
    step) measures nothing.

    A learned-gamma world takes the policy's gamma (and swing ratio) in the first step of an
    episode and in the step after each touchdown, the first whose action has seen the command
    that touchdown issued, and holds it until the next: the clock integrates one gamma per half
    cycle. ``touchdown_out`` still holds the previous step's touchdowns when the kernel starts."""
    w = wp.tid()
    rng = stream(seed, STREAM_COMMANDS, step_counter_in[0], w)
    if gamma_rule_in[w] == GAMMA_LEARNED:
        if episode_step_in[w] == 0 or touchdown_out[w, 0] + touchdown_out[w, 1] > 0:
            gamma[w] = squash(clock_action_in[w, 0], p.gamma_mid, p.gamma_half, p.gamma_lo, p.gamma_hi)
            if p.learn_ratio != 0:
                swing_ratio[w] = squash(clock_action_in[w, 1], p.ratio_mid, p.ratio_half, p.ratio_lo, p.ratio_hi)
    heading[w] = heading[w] + turn_rate[w] * p.policy_dt
    old_phase = phase[w]
    new_phase = advance_phase(old_phase, gamma[w], p.cycle_steps)
    phase[w] = new_phase
    for foot in range(2):
        touchdown_out[w, foot] = 0
        step_error_out[w, foot] = 0.0
        if unstable_in[w] != 0 or not crossed_touchdown(leg_phase(old_phase, foot), leg_phase(new_phase, foot)):
            continue
        xy = wp.vec2(foot_pos_in[w, foot][0], foot_pos_in[w, foot][1])
        error = wp.length(xy - target[w, foot])
        touchdown_out[w, foot] = 1
        touchdown_pos_out[w, foot] = xy
        step_error_out[w, foot] = error
        wp.atomic_add(stats_out, 3, 1)
        wp.atomic_add(step_error_sum_out, 0, error)
        if foot_cmd[w, foot][0] >= wp.min(length_max_in[0], p.length_hi) - cap_band_in[0]:
            wp.atomic_add(near_cap_out, 0, 1.0)
            wp.atomic_add(near_cap_out, 1, error)
        command, rng = next_command(
            w,
            foot,
            p,
            rng,
            pending_cmd[w],
            last_cmd[w],
            increment_in[w],
            constant_cmd_in,
            sequence_cmd_in,
            td_count[w, foot],
            bank_cmd_in,
            bank_len_in,
            bank_foot_in,
            bank_walk,
            td_count[w, 0] + td_count[w, 1],
        )
        td_count[w, foot] = td_count[w, foot] + 1
        rule = gamma_rule_in[w]
        if rule == GAMMA_FIXED:
            gamma[w] = p.fixed_gamma
        elif rule == GAMMA_LINEAR:
            gamma[w] = gamma_linear(command[0], p.length_hi, p.gamma_lo, p.gamma_hi)
        elif rule == GAMMA_HEURISTIC:
            gamma[w] = wp.clamp(gamma_heuristic(cmd_average[w], command), p.heuristic_lo, p.heuristic_hi)
            cmd_average[w] = (1.0 - p.avg_weight) * cmd_average[w] + p.avg_weight * command
        elif rule == GAMMA_EXTERNAL:
            gamma[w] = external_gamma_in[w]
        foot_cmd[w, foot] = command
        last_cmd[w] = command
        target[w, foot] = xy + command_offset(command, heading[w])

    if p.mode == MODE_TRAIN and wp.randf(rng) < p.resample_prob:
        # Drawn even where the policy sets the ratio, so that every rule consumes one stream alike.
        ratio = wp.randf(rng, p.ratio_lo, p.ratio_hi)
        if not (gamma_rule_in[w] == GAMMA_LEARNED and p.learn_ratio != 0):
            swing_ratio[w] = ratio
        if gamma_rule_in[w] == GAMMA_SAMPLED:
            gamma[w] = wp.randf(rng, p.gamma_lo, p.gamma_hi)
        pending, rng = sample_command(rng, p, length_max_in[0])
        pending_cmd[w] = pending
        turn_rate[w] = wp.randf(rng, p.turn_lo, p.turn_hi)


def clock_and_commands_inputs(p: CommandParams, seed: int, buffers, foot_pos: wp.array) -> list:
    """The stage's arguments in kernel order, for running it without a simulator (tests, tools):
    the buffer of each argument is the ``EnvBuffers`` field of its name without ``_in``/``_out``."""
    named = {"p": p, "seed": seed, "length_max": buffers.command_length_max, "foot_pos": foot_pos}
    args = []
    for arg in clock_and_commands.adj.args:
        name = arg.label.removesuffix("_in").removesuffix("_out")
        args.append(named[name] if name in named else getattr(buffers, name))
    return args
