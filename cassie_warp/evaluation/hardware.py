"""Hardware-style runs in simulation: constant step length, the paper's varying sequence, and one-
and two-step maneuvers in several directions (one world per trial)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from cassie_warp.evaluation import plots
from cassie_warp.evaluation.context import Context
from cassie_warp.evaluation.experiments import skipped_text, slot_of, walk_constant
from cassie_warp.evaluation.protocol import (
    FOOT_NAMES,
    PAPER_HARDWARE,
    SEQUENCE_LEFT,
    SEQUENCE_RIGHT,
    maneuver_directions,
    maneuver_steps,
    paper_sequence_steps,
    step_schedule,
)
from cassie_warp.evaluation.runner import Touchdowns, make_env, rollout, steps_for, summary_stats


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
    """Steps per foot from stepping in place up to the commanded length."""
    settle: int = 2
    """Touchdowns at the commanded length before measuring starts."""


def run_constant(ctx: Context, cfg: ConstantCfg) -> dict:
    t0 = time.perf_counter()
    lengths = np.repeat(np.asarray(cfg.lengths, dtype=float), cfg.repeats)
    commands = np.stack([lengths, np.zeros_like(lengths)], axis=1)
    env, roll, td, measured = walk_constant(ctx, commands, cfg.ramp_steps, cfg.settle, cfg.steps, label="constant")
    rows = []
    for k, target in enumerate(cfg.lengths):
        mask = (td.world // cfg.repeats) == k
        rows.append(
            {
                "target": target,
                "measured": summary_stats(measured[mask]),
                "error": summary_stats(td.error[mask]),
                "paper_hardware": PAPER_HARDWARE.get(round(target, 3)),
                "falls": int(roll.fell[k * cfg.repeats : (k + 1) * cfg.repeats].sum()),
            }
        )
    fig = plots.constant_lengths(
        cfg.lengths, [measured[(td.world // cfg.repeats) == k] for k in range(len(cfg.lengths))], PAPER_HARDWARE
    )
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
def run_schedules(ctx: Context, schedules: list, lead_in: int, tail: int, label: str = "schedules"):
    """Roll out one world per (foot, command) step list; each world's steps land on consecutive
    touchdowns after ``lead_in`` cycles in place, followed by stepping in place."""
    built = [step_schedule(s, lead_in) for s in schedules]
    length = max(t.shape[1] for t, _ in built)
    tables = np.zeros((len(built), 2, length, 2), np.float32)
    for w, (t, _) in enumerate(built):
        tables[w, :, : t.shape[1]] = t
    need = max(s[-1] for _, s in built) + 1 + 2 * tail
    max_steps = steps_for(ctx.settings, need)
    env = make_env(ctx.settings, len(built), max_steps, mode="sequence", gamma_mode="fixed")
    env.set_sequence_commands(tables)
    env.set_constant_commands(np.zeros((len(built), 2)))
    env.reset()
    roll = rollout(
        env, ctx.policy, min_touchdowns=need, max_steps=max_steps, chunk=ctx.settings.sync_every,
        progress=ctx.progress(label),
    )  # fmt: skip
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
    env, roll, slot_lists = run_schedules(ctx, [steps] * cfg.repeats, cfg.lead_in, cfg.tail, "sequence")
    slots, td = slot_lists[0], roll.touchdowns
    lengths, slot = td.same_side_length(), slot_of(td)
    rows = []
    for i, (s, (foot, command)) in enumerate(zip(slots, steps)):
        m = slot == s
        rows.append(
            {
                "step": i + 1,
                "foot": FOOT_NAMES[foot],
                "commanded": command[0],
                "measured": summary_stats(lengths[m]),
                "error": summary_stats(td.error[m]),
                "worlds": int(m.sum()),
            }
        )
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
        "summary": {
            "rows": rows,
            "in_place_before": summary_stats(td.error[before]),
            "in_place_after": summary_stats(td.error[after]),
            "travel": travel,
            "falls": int(roll.fell.sum()),
        },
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
    """Gait cycles of stepping in place before the maneuver."""
    tail: int = 3
    """Touchdowns per foot of stepping in place after it."""
    repeats: int = 1
    """Worlds per maneuver."""


def run_maneuvers(ctx: Context, cfg: ManeuverCfg) -> dict:
    t0 = time.perf_counter()
    trials = [
        (d, c, r) for d in maneuver_directions(cfg.directions) for c in cfg.step_counts for r in range(cfg.repeats)
    ]
    schedules = [maneuver_steps(d, cfg.length, c) for d, c, _ in trials]
    env, roll, slot_lists = run_schedules(ctx, schedules, cfg.lead_in, cfg.tail, "maneuvers")
    td = roll.touchdowns
    slot = slot_of(td)
    rows, offsets = [], {c: ([], [], []) for c in cfg.step_counts}
    for w, ((d, c, r), slots) in enumerate(zip(trials, slot_lists)):
        mine = td.world == w
        errors = [float(td.error[mine & (slot == s)][0]) if (mine & (slot == s)).any() else None for s in slots]
        after = mine & (slot > slots[-1]) & (slot <= slots[-1] + 2 * cfg.tail)
        rows.append(
            {
                "direction_deg": d,
                "steps": c,
                "repeat": r,
                "errors": errors,
                "in_place_after": summary_stats(td.error[after]),
                "fell": bool(roll.fell[w]),
            }
        )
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
        "summary": {
            "rows": rows,
            "first_step_error": summary_stats(first),
            "falls": int(roll.fell.sum()),
            "trials": len(trials),
        },
        "fall_step": roll.fall_step,
        "touchdowns": td.to_json(),
    }
    ctx.write("maneuvers", payload, fig)
    return payload
