"""The paper's simulation experiments: the constant-command sweep, random commands, and the
hardware-style runs (constant step length, the varying sequence, one- and two-step maneuvers).

Each ``run_*`` builds one environment with one world per grid cell or trial (the random-command
test builds one per gamma mode and range: those are global settings of the command stage), rolls
the policy out, writes ``<out>/<name>.json`` and ``<out>/<name>.png`` and returns the JSON.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from cassie_warp.config import ClockCfg, CommandCfg
from cassie_warp.evaluation import plots
from cassie_warp.evaluation.context import Context
from cassie_warp.evaluation.protocol import (
    FOOT_NAMES,
    HIT_THRESHOLD,
    LEFT,
    PAPER_HARDWARE,
    PAPER_RANDOM,
    RANDOM_GAMMA_MODES,
    RANDOM_RANGES,
    SEQUENCE_LEFT,
    SEQUENCE_RIGHT,
    first_full_index,
    grid_axes,
    maneuver_directions,
    maneuver_steps,
    paper_sequence_steps,
    polar,
    ramp_tables,
    step_schedule,
)
from cassie_warp.evaluation.runner import Touchdowns, make_env, rollout, steps_for, summary_stats

CYCLE_STEPS = ClockCfg().cycle_steps
GAMMA_MIN = CommandCfg().gamma[0]


def slot_of(td: Touchdowns) -> np.ndarray:
    """Touchdown slot after the reset (right 0, left 1, right 2, ...; ``protocol.step_schedule``)."""
    return 2 * td.index + (td.foot == LEFT)


def window(td: Touchdowns, first_index: int, skip: int, take: int) -> np.ndarray:
    """Mask of each world's touchdowns number ``skip`` to ``skip + take - 1`` (both feet, in time
    order) among those with a per-foot index of at least ``first_index``."""
    keep = np.zeros(len(td), bool)
    eligible = td.index >= first_index
    for w in np.unique(td.world[eligible]):
        idx = np.flatnonzero(eligible & (td.world == w))
        keep[idx[skip : skip + take]] = True
    return keep


def walk_constant(ctx: Context, commands, ramp_steps: int, settle: int, steps: int, prepare=None, **env_kw):
    """Walk every world to its own constant command through a ramp and keep ``steps`` consecutive
    touchdowns after ``settle`` more at the full command. Returns the environment, the rollout,
    the kept touchdowns and their same-side step lengths."""
    commands = np.asarray(commands, dtype=np.float32).reshape(-1, 2)
    n = len(commands)
    first = first_full_index(ramp_steps)
    per_foot = first + (settle + steps + 1) // 2 + 1
    max_steps = steps_for(2 * per_foot, CYCLE_STEPS)
    env = make_env(ctx.settings, n, max_steps, mode="sequence", gamma_mode="fixed", **env_kw)
    env.set_sequence_commands(ramp_tables(commands, ramp_steps))
    env.set_constant_commands(np.zeros_like(commands) if ramp_steps > 0 else commands)
    if prepare is not None:
        prepare(env)
    env.reset()
    roll = rollout(env, ctx.policy, min_touchdowns=2 * per_foot, max_steps=max_steps)
    td = roll.touchdowns
    lengths = td.same_side_length()
    keep = window(td, first, settle, steps)
    return env, roll, td.select(keep), lengths[keep]


def skipped_text(ramp_steps: int, settle: int, steps: int) -> str:
    first = first_full_index(ramp_steps)
    ramp = (
        f"the reset's in-place step and a ramp of {ramp_steps} steps per foot up to the command "
        f"({2 * first} touchdowns)"
        if ramp_steps
        else "nothing before the command (it starts at the reset)"
    )
    return f"Skipped per world: {ramp}, then {settle} touchdowns at the command; recorded: the next {steps} touchdowns (both feet)."


# ---------------------------------------------------------------------- constant-command sweep
@dataclass
class SweepCfg:
    x_min: float = 0.0
    """Smallest forward offset of the next same-side footstep [m]."""
    x_max: float = 0.8
    """Largest forward offset [m]."""
    y_max: float = 0.8
    """Largest lateral offset, to either side [m]."""
    spacing: float = 0.05
    """Grid spacing [m] (0.05: 17 x 33 = 561 cells, one world each)."""
    ramp_steps: int = 3
    """Steps per foot from stepping in place up to the cell's command."""
    settle: int = 2
    """Touchdowns at the cell's command before recording starts."""
    steps: int = 20
    """Consecutive touchdowns (both feet) recorded per cell."""


def run_sweep(ctx: Context, cfg: SweepCfg) -> dict:
    t0 = time.perf_counter()
    xs, ys = grid_axes(cfg.x_min, cfg.x_max, cfg.y_max, cfg.spacing)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    commands = polar(gx.ravel(), gy.ravel())
    env, roll, td, _ = walk_constant(ctx, commands, cfg.ramp_steps, cfg.settle, cfg.steps)
    n = len(commands)
    count = np.bincount(td.world, minlength=n)
    mean = np.bincount(td.world, weights=td.error, minlength=n) / np.maximum(count, 1)
    mean[count == 0] = np.nan
    complete = count >= cfg.steps
    hits = complete & (np.nan_to_num(mean, nan=np.inf) < HIT_THRESHOLD)
    summary = {
        "cells": n,
        "cells_complete": int(complete.sum()),
        "cells_fell": int(roll.fell.sum()),
        "share_below_0.1m": float(hits.sum() / n),
        "share_below_0.1m_of_complete": float(hits.sum() / max(complete.sum(), 1)),
        "mean_of_cell_means": float(np.nanmean(mean)) if np.isfinite(mean).any() else None,
        "errors": summary_stats(td.error),
        "inside_training_range": float(np.mean(commands[:, 0] <= CommandCfg().step_length[1] + 1e-9)),
    }
    shape = gx.shape
    fig = plots.sweep_heatmap(xs, ys, mean.reshape(shape), ~complete.reshape(shape), HIT_THRESHOLD)
    payload = {
        "meta": ctx.meta("sweep", env, time.perf_counter() - t0, steps_run=roll.steps),
        "config": asdict(cfg),
        "skipped": skipped_text(cfg.ramp_steps, cfg.settle, cfg.steps),
        "summary": summary,
        "grid": {"x": xs, "y": ys, "command": commands.reshape(*shape, 2), "mean_error": mean.reshape(shape),
                 "count": count.reshape(shape), "fell": roll.fell.reshape(shape)},  # fmt: skip
        "fall_step": roll.fall_step,
        "touchdowns": td.to_json(),
    }
    ctx.write("sweep", payload, fig)
    return payload


# ---------------------------------------------------------------------- random commands
@dataclass
class RandomCfg:
    gamma_modes: tuple[str, ...] = RANDOM_GAMMA_MODES
    """Step-frequency rules to test (fixed, linear, heuristic)."""
    ranges: tuple[int, ...] = (0, 1, 2, 3)
    """Which increment ranges to test (indices of protocol.RANDOM_RANGES, the paper's order)."""
    worlds: int = 16
    """Worlds per test; each walks its own chain of commands and the errors are pooled."""
    footsteps: int = 200
    """Footsteps recorded per world (the paper's test length)."""
    settle: int = 4
    """Touchdowns per world before recording (the start from standing)."""
    min_increment: float = 0.01
    """Increments that move the commanded point by less than this [m] are redrawn."""
    initial_length: float = 0.0
    """L of each chain's first command (theta starts at 0: straight ahead)."""


def random_test_commands(gamma_mode: str, range_index: int, min_increment: float = 0.01) -> dict:
    """CommandCfg settings of one random-command test: the environment's random-increment sampler
    with one of the paper's ranges, and one of its step-frequency rules."""
    _, d_length, d_angle = RANDOM_RANGES[range_index]
    return {"mode": "random_increment", "gamma_mode": gamma_mode, "increment_length": d_length,
            "increment_angle": math.radians(d_angle), "min_increment": min_increment}  # fmt: skip


def run_random(ctx: Context, cfg: RandomCfg) -> dict:
    t0 = time.perf_counter()
    tests, table, meta = [], {}, None
    need = cfg.settle + cfg.footsteps
    for gamma_mode in cfg.gamma_modes:
        for r in cfg.ranges:
            label, d_length, d_angle = RANDOM_RANGES[r]
            max_steps = steps_for(need + 2, CYCLE_STEPS, 1.0 if gamma_mode == "fixed" else GAMMA_MIN)
            env = make_env(ctx.settings, cfg.worlds, max_steps, **random_test_commands(gamma_mode, r, cfg.min_increment))
            env.set_constant_commands(np.tile([cfg.initial_length, 0.0], (cfg.worlds, 1)))
            env.reset()
            roll = rollout(env, ctx.policy, min_touchdowns=need, max_steps=max_steps)
            td = roll.touchdowns.select(window(roll.touchdowns, 0, cfg.settle, cfg.footsteps))
            stats = summary_stats(td.error)
            paper = PAPER_RANDOM.get(gamma_mode, [None] * 4)[r]
            per_world = [float(td.error[td.world == w].mean()) if (td.world == w).any() else None for w in range(cfg.worlds)]
            tests.append({
                "gamma_mode": gamma_mode, "range": label, "range_index": r, "increment_length": d_length,
                "increment_angle_deg": d_angle, "stats": stats, "paper": paper, "falls": int(roll.fell.sum()),
                "steps_run": roll.steps, "per_world_mean": per_world, "touchdowns": td.to_json(),
            })  # fmt: skip
            table.setdefault(gamma_mode, {})[label] = {"mean": stats["mean"], "std": stats["std"], "paper": paper}
            if meta is None:
                meta = ctx.meta("random", env, 0.0)
            del env
            gc.collect()
    meta["wall_s"] = time.perf_counter() - t0
    fig = plots.random_bars(tests)
    payload = {
        "meta": meta,
        "config": asdict(cfg),
        "skipped": f"Skipped per world: the first {cfg.settle} touchdowns; recorded: the next {cfg.footsteps}.",
        "summary": {"table": table},
        "tests": tests,
    }
    ctx.write("random", payload, fig)
    return payload


# ---------------------------------------------------------------------- constant step length
@dataclass
class ConstantCfg:
    lengths: tuple[float, ...] = (0.3, 0.5, 0.8)
    """Commanded same-side step lengths, straight ahead [m]."""
    repeats: int = 4
    """Worlds per length (different initial joint noise and heading)."""
    steps: int = 50
    """Touchdowns (both feet) measured per world."""
    ramp_steps: int = 3
    settle: int = 2


def run_constant(ctx: Context, cfg: ConstantCfg) -> dict:
    t0 = time.perf_counter()
    lengths = np.repeat(np.asarray(cfg.lengths, dtype=float), cfg.repeats)
    commands = np.stack([lengths, np.zeros_like(lengths)], axis=1)
    env, roll, td, measured = walk_constant(ctx, commands, cfg.ramp_steps, cfg.settle, cfg.steps)
    rows = []
    for k, target in enumerate(cfg.lengths):
        mask = (td.world // cfg.repeats) == k
        rows.append({
            "target": target, "measured": summary_stats(measured[mask]), "error": summary_stats(td.error[mask]),
            "paper_hardware": PAPER_HARDWARE.get(round(target, 3)),
            "falls": int(roll.fell[k * cfg.repeats : (k + 1) * cfg.repeats].sum()),
        })  # fmt: skip
    fig = plots.constant_lengths(cfg.lengths, [measured[(td.world // cfg.repeats) == k] for k in range(len(cfg.lengths))], PAPER_HARDWARE)
    payload = {
        "meta": ctx.meta("constant", env, time.perf_counter() - t0, steps_run=roll.steps),
        "config": asdict(cfg),
        "skipped": skipped_text(cfg.ramp_steps, cfg.settle, cfg.steps),
        "summary": {"rows": rows},
        "same_side_length": measured,
        "fall_step": roll.fall_step,
        "touchdowns": td.to_json(),
    }
    ctx.write("constant", payload, fig)
    return payload


# ---------------------------------------------------------------------- scheduled steps
def run_schedules(ctx: Context, schedules: list, lead_in: int, tail: int):
    """Roll out one world per (foot, command) step list; each world's steps land on consecutive
    touchdowns after ``lead_in`` cycles in place, followed by stepping in place."""
    built = [step_schedule(s, lead_in) for s in schedules]
    length = max(t.shape[1] for t, _ in built)
    tables = np.zeros((len(built), 2, length, 2), np.float32)
    for w, (t, _) in enumerate(built):
        tables[w, :, : t.shape[1]] = t
    need = max(s[-1] for _, s in built) + 1 + 2 * tail
    max_steps = steps_for(need, CYCLE_STEPS)
    env = make_env(ctx.settings, len(built), max_steps, mode="sequence", gamma_mode="fixed")
    env.set_sequence_commands(tables)
    env.set_constant_commands(np.zeros((len(built), 2)))
    env.reset()
    roll = rollout(env, ctx.policy, min_touchdowns=need, max_steps=max_steps)
    return env, roll, [s for _, s in built]


def heading_offsets(roll, td: Touchdowns, mask: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Target and touchdown of the masked records relative to ``origin`` (one world-frame point per
    record), rotated into the world's starting heading frame (x forward, y left)."""
    h = roll.start_heading[td.world[mask]]
    c, s = np.cos(h), np.sin(h)
    out = []
    for p in (td.target[mask], td.position[mask]):
        d = p - origin
        out.append(np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1))
    return out[0], out[1]


@dataclass
class SequenceCfg:
    left: tuple[float, ...] = SEQUENCE_LEFT
    """Left foot's step lengths [m], walked straight ahead."""
    right: tuple[float, ...] = SEQUENCE_RIGHT
    """Right foot's step lengths [m]; the left foot steps first."""
    lead_in: int = 3
    """Gait cycles of stepping in place before the sequence."""
    tail: int = 4
    """Touchdowns per foot of stepping in place after it."""
    repeats: int = 4
    """Worlds (different initial joint noise and heading)."""


def _previous_position(td: Touchdowns, mask: np.ndarray) -> np.ndarray:
    """Position of each masked record's foot at its previous touchdown (NaN if none)."""
    out = np.full((int(mask.sum()), 2), np.nan)
    for i, j in enumerate(np.flatnonzero(mask)):
        prev = np.flatnonzero((td.world == td.world[j]) & (td.foot == td.foot[j]) & (td.index == td.index[j] - 1))
        if len(prev):
            out[i] = td.position[prev[0]]
    return out


def run_sequence(ctx: Context, cfg: SequenceCfg) -> dict:
    t0 = time.perf_counter()
    steps = paper_sequence_steps(cfg.left, cfg.right)
    env, roll, slot_lists = run_schedules(ctx, [steps] * cfg.repeats, cfg.lead_in, cfg.tail)
    slots, td = slot_lists[0], roll.touchdowns
    lengths, slot = td.same_side_length(), slot_of(td)
    rows = []
    for i, (s, (foot, command)) in enumerate(zip(slots, steps)):
        m = slot == s
        rows.append({"step": i + 1, "foot": FOOT_NAMES[foot], "commanded": command[0], "measured": summary_stats(lengths[m]),
                     "error": summary_stats(td.error[m]), "worlds": int(m.sum())})  # fmt: skip
    before = (slot >= 2) & (slot < slots[0])
    after = (slot > slots[-1]) & (slot <= slots[-1] + 2 * cfg.tail)
    travel = {}
    for foot in (0, 1):
        moving = [s for s, (f, _) in zip(slots, steps) if f == foot]
        per_world = []
        for w in range(cfg.repeats):
            ends = [td.position[(td.world == w) & (slot == s)] for s in (moving[0] - 2, moving[-1])]
            if all(len(e) for e in ends):
                per_world.append(float(np.linalg.norm(ends[1][0] - ends[0][0])))
        commanded = float(sum(c[0] for f, c in steps if f == foot))
        travel[FOOT_NAMES[foot]] = {"commanded": commanded, "measured": summary_stats(per_world)}
    origin = roll.start_feet.mean(axis=1)
    shown = (td.world == 0) & (slot >= 2) & (slot <= slots[-1] + 2 * cfg.tail)
    target, position = heading_offsets(roll, td, shown, origin[td.world[shown]])
    fig = plots.footprints(target, position, td.foot[shown], td.command[shown, 0], "Varying sequence (world 0)")
    payload = {
        "meta": ctx.meta("sequence", env, time.perf_counter() - t0, steps_run=roll.steps),
        "config": asdict(cfg),
        "schedule": {"steps": [[FOOT_NAMES[f], c] for f, c in steps], "slots": slots},
        "summary": {"rows": rows, "in_place_before": summary_stats(td.error[before]),
                    "in_place_after": summary_stats(td.error[after]), "travel": travel, "falls": int(roll.fell.sum())},  # fmt: skip
        "fall_step": roll.fall_step,
        "touchdowns": td.to_json(),
    }
    ctx.write("sequence", payload, fig)
    return payload


@dataclass
class ManeuverCfg:
    length: float = 0.4
    """Length of the commanded step [m]."""
    directions: int = 8
    """Directions, evenly spaced from straight ahead."""
    step_counts: tuple[int, ...] = (1, 2)
    """1: only the foot on the side of the motion steps; 2: the other foot follows."""
    lead_in: int = 3
    tail: int = 3
    repeats: int = 1


def run_maneuvers(ctx: Context, cfg: ManeuverCfg) -> dict:
    t0 = time.perf_counter()
    trials = [(d, c, r) for d in maneuver_directions(cfg.directions) for c in cfg.step_counts for r in range(cfg.repeats)]
    schedules = [maneuver_steps(d, cfg.length, c) for d, c, _ in trials]
    env, roll, slot_lists = run_schedules(ctx, schedules, cfg.lead_in, cfg.tail)
    td = roll.touchdowns
    slot = slot_of(td)
    rows, offsets = [], {c: ([], [], []) for c in cfg.step_counts}
    for w, ((d, c, r), slots) in enumerate(zip(trials, slot_lists)):
        mine = td.world == w
        errors = [float(td.error[mine & (slot == s)][0]) if (mine & (slot == s)).any() else None for s in slots]
        after = mine & (slot > slots[-1]) & (slot <= slots[-1] + 2 * cfg.tail)
        rows.append({"direction_deg": d, "steps": c, "repeat": r, "errors": errors,
                     "in_place_after": summary_stats(td.error[after]), "fell": bool(roll.fell[w])})  # fmt: skip
        m = mine & (slot == slots[0])
        if m.any():
            target, position = heading_offsets(roll, td, m, _previous_position(td, m))
            offsets[c][0].append(target[0])
            offsets[c][1].append(position[0])
            offsets[c][2].append(d)
    fig = plots.maneuvers({c: tuple(np.asarray(v) for v in o) for c, o in offsets.items()}, cfg.length)
    first = [row["errors"][0] for row in rows if row["errors"][0] is not None]
    payload = {
        "meta": ctx.meta("maneuvers", env, time.perf_counter() - t0, steps_run=roll.steps),
        "config": asdict(cfg),
        "summary": {"rows": rows, "first_step_error": summary_stats(first), "falls": int(roll.fell.sum()), "trials": len(trials)},
        "fall_step": roll.fall_step,
        "touchdowns": td.to_json(),
    }
    ctx.write("maneuvers", payload, fig)
    return payload
