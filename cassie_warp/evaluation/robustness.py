"""Robustness in simulation: pushes (pelvis velocity impulses) and uneven ground (terrain tiles)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from cassie_warp import robot
from cassie_warp.evaluation import plots
from cassie_warp.evaluation.context import Context
from cassie_warp.evaluation.experiments import skipped_text, walk_constant
from cassie_warp.evaluation.protocol import maneuver_directions, ramp_tables
from cassie_warp.evaluation.runner import make_env, rollout, summary_stats
from cassie_warp.sim.config import SimCfg


@dataclass
class PushCfg:
    speeds: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
    """Sizes of the push: the pelvis's horizontal velocity change [m/s] (impulse = robot mass x this)."""
    directions: int = 8
    """Push directions, evenly spaced around the heading (0: from behind, 90: from the right)."""
    walk_lengths: tuple[float, ...] = (0.0, 0.3)
    """Walks during which to push: stepping in place, and forward steps of this length [m]."""
    phases: int = 2
    """Pushes at this many evenly spaced points of the gait cycle."""
    lead_in: int = 4
    """Gait cycles of walking before the push."""
    ramp_steps: int = 2
    """Steps per foot from stepping in place up to the walk's step length."""
    observe_s: float = 3.0
    """A push is survived if no fall follows within this time [s]."""


def run_push(ctx: Context, cfg: PushCfg) -> dict:
    t0 = time.perf_counter()
    dirs = maneuver_directions(cfg.directions)
    trials = [(wl, v, d, k) for wl in cfg.walk_lengths for v in cfg.speeds for d in dirs for k in range(cfg.phases)]
    n = len(trials)
    walk, speed, direction, phase = (np.array(c, dtype=float) for c in zip(*trials))
    cycle = int(round(ctx.settings.cycle))
    push_step = (cfg.lead_in * cycle + np.round(phase * cycle / cfg.phases)).astype(int)
    observe = int(round(cfg.observe_s / SimCfg().policy_dt))
    max_steps = int(push_step.max()) + observe + 1
    env = make_env(ctx.settings, n, max_steps, mode="sequence", gamma_mode="fixed")
    commands = np.stack([walk, np.zeros(n)], axis=1)
    env.set_sequence_commands(ramp_tables(commands, cfg.ramp_steps))
    env.set_constant_commands(np.zeros((n, 2)))
    env.reset()
    angle = env.buf.heading.numpy().astype(float) + np.radians(direction)
    dv = speed[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)

    applied = np.full((n, 2), np.nan)

    def push(t: int) -> None:
        hit = push_step == t
        if hit.any():
            dq = np.zeros((n, robot.NV), np.float32)
            dq[hit, :2] = dv[hit]
            before = env.sim.qvel.numpy()[:, :2].copy()
            env.sim.perturb_velocity(dq)
            applied[hit] = (env.sim.qvel.numpy()[:, :2] - before)[hit]

    roll = rollout(
        env, ctx.policy, min_steps=max_steps, max_steps=max_steps, before_step=push, chunk=ctx.settings.sync_every,
        progress=ctx.progress("push"),
    )  # fmt: skip
    fs = roll.fall_step
    before = (fs >= 0) & (fs < push_step)
    survived = (fs < 0) | (fs > push_step + observe)
    mass = float(env.sim.solver.mj_model.body_mass.sum())
    rows = []
    for wl in cfg.walk_lengths:
        for v in cfg.speeds:
            m = (walk == wl) & (speed == v) & ~before
            by_dir = {str(d): _rate(survived[m & (direction == d)]) for d in dirs}
            rows.append(
                {
                    "walk_length": wl,
                    "speed": v,
                    "impulse_Ns": v * mass,
                    "trials": int(m.sum()),
                    "survival": _rate(survived[m]),
                    "by_direction": by_dir,
                }
            )
    fig = plots.push_survival(rows, cfg.walk_lengths, dirs)
    payload = {
        "meta": ctx.meta("push", env, time.perf_counter() - t0, steps_run=roll.steps),
        "config": asdict(cfg),
        "summary": {"rows": rows, "robot_mass_kg": mass, "fell_before_push": int(before.sum())},
        "trials": {
            "walk_length": walk,
            "speed": speed,
            "direction_deg": direction,
            "push_step": push_step,
            "fall_step": fs,
            "survived": survived,
            "dv_world": dv,
            "dv_applied": applied,
        },
        "touchdowns": roll.touchdowns.to_json(),
    }
    ctx.write("push", payload, fig)
    return payload


def _rate(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if len(x) else None


@dataclass
class TerrainCfg:
    heights: tuple[float, ...] = (0.0, 0.025, 0.05, 0.075, 0.1, 0.125, 0.15)
    """Largest tile height [m] of each test; a world's tiles rise uniformly between 0 and it."""
    repeats: int = 8
    """Worlds per height (each with its own random tiles)."""
    tiles: int = 18
    """Tiles per side of the square of terrain around the start (the middle stays flat)."""
    tile_size: float = 0.4
    """Edge of a tile [m]."""
    walk_length: float = 0.25
    """Commanded step length, straight ahead [m]."""
    ramp_steps: int = 2
    """Steps per foot from stepping in place up to the walk's step length."""
    settle: int = 2
    """Touchdowns at the walk's step length before measuring starts."""
    steps: int = 16
    """Touchdowns (both feet) measured per world."""
    contacts_per_world: int = 48
    """Contact capacity per world (the flat-ground default is 24)."""


def run_terrain(ctx: Context, cfg: TerrainCfg) -> dict:
    t0 = time.perf_counter()
    amplitude = np.repeat(np.asarray(cfg.heights, dtype=float), cfg.repeats)
    n = len(amplitude)
    commands = np.tile([cfg.walk_length, 0.0], (n, 1))
    rng = np.random.default_rng(ctx.settings.seed)
    state = {}

    def prepare(env) -> None:
        state["heights"] = rng.uniform(0.0, 1.0, (n, len(env.sim.tile_geoms))) * amplitude[:, None]
        env.sim.set_terrain_heights(state["heights"])

    # A foot across tile edges touches several tiles and the floor: room for more contacts.
    env, roll, td, _ = walk_constant(
        ctx,
        commands,
        cfg.ramp_steps,
        cfg.settle,
        cfg.steps,
        prepare=prepare,
        label="terrain",
        sim_terrain_tiles=cfg.tiles,
        sim_terrain_tile_size=cfg.tile_size,
        sim_nconmax=cfg.contacts_per_world,
        sim_njmax=4 * cfg.contacts_per_world + 48,
    )
    heights = state["heights"]
    centres = env.sim.solver.mj_model.geom_pos[env.sim.tile_geoms, :2]
    ground = _ground_height(td.position, td.world, centres, heights, 0.5 * cfg.tile_size)
    count = np.bincount(td.world, minlength=n)
    complete = count >= cfg.steps
    rows = []
    for h in cfg.heights:
        worlds = amplitude == h
        m = worlds[td.world]
        rows.append(
            {
                "max_height": h,
                "worlds": int(worlds.sum()),
                "survival": float(np.mean(complete[worlds])),
                "error": summary_stats(td.error[m]),
                "on_raised_tiles": float(np.mean(ground[m] > 0.005)) if m.any() else None,
            }
        )
    fig = plots.terrain(rows)
    payload = {
        "meta": ctx.meta(
            "terrain", env, time.perf_counter() - t0, steps_run=roll.steps, seeds={"tile_heights": ctx.settings.seed}
        ),
        "config": asdict(cfg),
        "skipped": skipped_text(cfg.ramp_steps, cfg.settle, cfg.steps),
        "summary": {"rows": rows, "tiles_per_world": int(heights.shape[1])},
        "tiles": {"centres": centres, "heights": np.round(heights, 5)},
        "fall_step": roll.fall_step,
        "ground_height": np.round(ground, 5),
        "touchdowns": td.to_json(),
    }
    ctx.write("terrain", payload, fig)
    return payload


def _ground_height(points, world, centres, heights, half) -> np.ndarray:
    """Top of the tile under each point (0 off the tiles: the floor)."""
    inside = np.all(np.abs(points[:, None, :] - centres[None]) <= half, axis=2)
    tops = np.where(inside, heights[world], 0.0)
    return tops.max(axis=1) if tops.shape[1] else np.zeros(len(points))
