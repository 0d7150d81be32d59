"""The paper's simulation experiments, the constant-command sweep and random commands, and the
helpers every experiment shares (touchdown windows, walking to constant commands).

Each ``run_*`` builds one environment with one world per grid cell or trial (the random-command
test builds one per gamma mode and range: those are global settings of the command stage), rolls
the policy out, writes ``<out>/<name>.json`` and ``<out>/<name>.png`` and returns the JSON.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from cassie_warp.config import CommandCfg
from cassie_warp.evaluation import plots
from cassie_warp.evaluation.context import Context
from cassie_warp.evaluation.protocol import (
    HIT_THRESHOLD,
    LEFT,
    PAPER_RANDOM,
    RANDOM_GAMMA_MODES,
    RANDOM_RANGES,
    first_full_index,
    grid_axes,
    polar,
    ramp_tables,
)
from cassie_warp.evaluation.runner import Touchdowns, make_env, rollout, steps_for, summary_stats

GAMMA_MIN = CommandCfg().gamma[0]


def report_pm(stats: dict) -> str:
    return "–" if stats["mean"] is None else f"{stats['mean']:.3f} ± {stats['std']:.3f}"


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


def walk_constant(
    ctx: Context, commands, ramp_steps: int, settle: int, steps: int, prepare=None, label: str = "walk", **env_kw
):
    """Walk every world to its own constant command through a ramp and keep ``steps`` consecutive
    touchdowns after ``settle`` more at the full command. Returns the environment, the rollout,
    the kept touchdowns and their same-side step lengths."""
    commands = np.asarray(commands, dtype=np.float32).reshape(-1, 2)
    n = len(commands)
    first = first_full_index(ramp_steps)
    per_foot = first + (settle + steps + 1) // 2 + 1
    max_steps = steps_for(ctx.settings, 2 * per_foot)
    env = make_env(ctx.settings, n, max_steps, mode="sequence", gamma_mode="fixed", **env_kw)
    env.set_sequence_commands(ramp_tables(commands, ramp_steps))
    env.set_constant_commands(np.zeros_like(commands) if ramp_steps > 0 else commands)
    if prepare is not None:
        prepare(env)
    env.reset()
    roll = rollout(
        env, ctx.policy, min_touchdowns=2 * per_foot, max_steps=max_steps, chunk=ctx.settings.sync_every,
        progress=ctx.progress(label),
    )  # fmt: skip
    td = roll.touchdowns
    lengths = td.same_side_length()
    keep = window(td, first, settle, steps)
    return env, roll, td.select(keep), lengths[keep]


def skipped_text(ramp_steps: int, settle: int, steps: int) -> str:
    first = first_full_index(ramp_steps)
    ramp = (
        f"the reset's in-place step and a ramp of {ramp_steps} step{'s' * (ramp_steps != 1)} per foot up to "
        f"the command ({2 * first} touchdowns)"
        if ramp_steps
        else "nothing before the command (it starts at the reset)"
    )
    return (
        f"Skipped per world: {ramp}, then {settle} touchdowns at the command; "
        f"recorded: the next {steps} touchdowns (both feet)."
    )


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
    env, roll, td, _ = walk_constant(ctx, commands, cfg.ramp_steps, cfg.settle, cfg.steps, label="sweep")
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
        "grid": {
            "x": xs,
            "y": ys,
            "command": commands.reshape(*shape, 2),
            "mean_error": mean.reshape(shape),
            "count": count.reshape(shape),
            "fell": roll.fell.reshape(shape),
        },
        "fall_step": roll.fall_step,
        "touchdowns": td.to_json(),
    }
    ctx.write("sweep", payload, fig)
    return payload


# ---------------------------------------------------------------------- random commands
@dataclass
class RandomCfg:
    gamma_modes: tuple[Literal["fixed", "linear", "heuristic"], ...] = RANDOM_GAMMA_MODES
    """Step-frequency rules to test (fixed, linear, heuristic); a learned-gamma policy is also
    tested choosing its own (the "learned" row), the rules overriding its choice in theirs."""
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
    return {
        "mode": "random_increment",
        "gamma_mode": gamma_mode,
        "increment_length": d_length,
        "increment_angle": math.radians(d_angle),
        "min_increment": min_increment,
    }


def check_experiment_cfg(section: str, cfg) -> None:
    """Refuse an experiment's configuration before anything runs: every count is positive (or, for
    warm-up counts, non-negative) and the random test's ranges exist."""
    from dataclasses import fields

    for f in fields(cfg):
        value = getattr(cfg, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        lowest = 0 if f.name in ("settle", "ramp_steps", "initial_length", "min_increment", "x_min") else None
        if lowest is not None:
            if value < lowest:
                raise ValueError(f"{section}.{f.name} must be >= {lowest}, got {value}")
        elif not (math.isfinite(value) and value > 0):
            raise ValueError(f"{section}.{f.name} must be positive, got {value}")
    bad = [r for r in getattr(cfg, "ranges", ()) if not 0 <= r < len(RANDOM_RANGES)]
    if bad:
        raise ValueError(f"{section}.ranges: {bad} are not indices of the {len(RANDOM_RANGES)} ranges {RANDOM_RANGES}")


def run_random(ctx: Context, cfg: RandomCfg) -> dict:
    check_experiment_cfg("random", cfg)
    t0 = time.perf_counter()
    need = cfg.settle + cfg.footsteps
    modes = tuple(cfg.gamma_modes)
    if ctx.settings.clock_actions and "learned" not in modes:
        modes += ("learned",)
    # Every test in one environment: a block of worlds per (gamma rule, range), each world with
    # its own rule and increment widths.
    conditions = [(g, r) for g in modes for r in cfg.ranges]
    n = cfg.worlds * len(conditions)
    slowest = 1.0 if set(modes) == {"fixed"} else GAMMA_MIN
    max_steps = steps_for(ctx.settings, need + 2, slowest)
    env = make_env(ctx.settings, n, max_steps, **random_test_commands("fixed", 0, cfg.min_increment))
    gammas = [g for g, _ in conditions for _ in range(cfg.worlds)]
    widths = [
        (RANDOM_RANGES[r][1], math.radians(RANDOM_RANGES[r][2])) for _, r in conditions for _ in range(cfg.worlds)
    ]
    env.set_command_rules(gammas, widths)
    env.set_constant_commands(np.tile([cfg.initial_length, 0.0], (n, 1)))
    env.reset()
    roll = rollout(
        env, ctx.policy, min_touchdowns=need, max_steps=max_steps, chunk=ctx.settings.sync_every,
        progress=ctx.progress("random"),
    )  # fmt: skip
    td_all = roll.touchdowns.select(window(roll.touchdowns, 0, cfg.settle, cfg.footsteps))
    tests, table = [], {}
    for k, (gamma_mode, r) in enumerate(conditions):
        label, d_length, d_angle = RANDOM_RANGES[r]
        block = np.arange(k * cfg.worlds, (k + 1) * cfg.worlds)
        td = td_all.select(np.isin(td_all.world, block))
        stats = summary_stats(td.error)
        paper = PAPER_RANDOM.get(gamma_mode, [None] * 4)[r]
        per_world = [float(td.error[td.world == w].mean()) if (td.world == w).any() else None for w in block]
        falls = int(roll.fell[block].sum())
        planned = cfg.worlds * cfg.footsteps
        # A fallen world's touchdowns that never happened count as misses: a policy cannot score
        # by falling before its hard steps.
        hits = int((td.error < HIT_THRESHOLD).sum())
        tests.append(
            {
                "gamma_mode": gamma_mode,
                "range": label,
                "range_index": r,
                "increment_length": d_length,
                "increment_angle_deg": d_angle,
                "worlds": block.tolist(),
                "stats": stats,
                "paper": paper,
                "falls": falls,
                "survival": 1.0 - falls / cfg.worlds,
                "planned_touchdowns": planned,
                "recorded_touchdowns": int(len(td.error)),
                "hit_rate_of_planned": hits / planned,
                "steps_run": roll.steps,
                "per_world_mean": per_world,
                "touchdowns": td.to_json(),
            }
        )
        table.setdefault(gamma_mode, {})[label] = {
            "mean": stats["mean"],
            "std": stats["std"],
            "paper": paper,
            "survival": 1.0 - falls / cfg.worlds,
            "hit_rate_of_planned": hits / planned,
        }
        ctx.log(
            f"  random {gamma_mode:9s} {label}: {report_pm(stats)} m, survival {1.0 - falls / cfg.worlds:.3f}, "
            f"hits {hits / planned:.3f} of planned"
        )
    ctx.log(f"  random: {len(conditions)} tests x {cfg.worlds} worlds, {roll.steps} steps, {roll.wall_s:.0f} s")
    meta = ctx.meta("random", env, 0.0)
    meta["wall_s"] = time.perf_counter() - t0
    fig = plots.random_bars(tests)
    payload = {
        "meta": meta,
        "config": {**asdict(cfg), "gamma_modes": list(modes)},
        "skipped": f"Skipped per world: the first {cfg.settle} touchdowns; recorded: the next {cfg.footsteps}.",
        "summary": {"table": table},
        "tests": tests,
    }
    if "learned" in modes:
        shown = [m for m in ("heuristic", "learned") if m in modes]
        choices = {}
        for m in shown:
            blocks = [k for k, (g, _) in enumerate(conditions) if g == m]
            worlds = np.concatenate([np.arange(k * cfg.worlds, (k + 1) * cfg.worlds) for k in blocks])
            choices[m] = chosen_gamma(td_all.select(np.isin(td_all.world, worlds)))
        gamma_fig = plots.chosen_gamma(choices, CommandCfg().gamma)
        ctx.write("random_gamma", {"meta": {**meta, "experiment": "random_gamma"}, "choices": choices}, gamma_fig)
        payload["gamma_plot"] = "random_gamma.png"
    ctx.write("random", payload, fig)
    return payload


def chosen_gamma(td: Touchdowns) -> dict:
    """The step frequency chosen after each touchdown, against the command that touchdown issued.

    A touchdown's record carries the gamma of the half cycle that ended with it, chosen at (a rule)
    or one policy step after (a policy) the previous touchdown, which issued the command that the
    next record of its foot completes. So for consecutive records i, i + 1 of a world: length =
    L of command[i + 1], turn = its change of direction from command[i] (issued one touchdown
    earlier) [rad], gamma = gamma[i]."""
    length, turn, gamma = [], [], []
    for w in np.unique(td.world):
        idx = np.flatnonzero(td.world == w)
        for i, j in zip(idx[:-1], idx[1:]):
            if td.foot[i] == td.foot[j]:
                continue  # a touchdown missing between them (none is in the window)
            length.append(td.command[j, 0])
            turn.append((td.command[j, 1] - td.command[i, 1] + math.pi) % (2 * math.pi) - math.pi)
            gamma.append(td.gamma[i])
    return {"length": np.asarray(length), "turn": np.asarray(turn), "gamma": np.asarray(gamma)}
