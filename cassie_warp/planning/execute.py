"""Walking stepping-stone fields in Newton: a controller picks each footstep at each touchdown.

Every world gets its own field (``stones.field_layout``) and walks from the start platform with
the policy in constant-command mode. After ``warmup_touchdowns`` in place, at every touchdown
of either foot the controller sees that world's measured touchdown state and returns the command
for that foot, which replaces the one the environment issued (as a TD2TD branch switches). A
world fails when it falls or a touchdown lands off every stone; it succeeds when a touchdown
lands on the goal platform.

Controllers: ``PlannerController`` (re-plans from the measured state every touchdown and walks
the plan's first command), ``StraightController`` (fixed-length steps straight at the goal) and
``GreedyController`` (the one-step choice from the TD2TD map alone).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from cassie_warp.planning.footholds import Footholds
from cassie_warp.planning.models import StepModel
from cassie_warp.planning.planner import (
    NoPath,
    PlannerCfg,
    PlanResult,
    TouchdownState,
    first_step_cells,
    required_margin,
    search,
)
from cassie_warp.planning.stones import StoneField, StoneFieldCfg
from cassie_warp.planning.terrain import apply_fields, stone_model_xml

RUNNING, SUCCESS, FELL, OFF_STONE, TIMED_OUT = 0, 1, -1, -2, -3
OUTCOMES = {SUCCESS: "success", FELL: "fell", OFF_STONE: "off_stone", TIMED_OUT: "timed_out"}
# How a controller chose a command (its ``last_choice``; ``last_error`` is the map's predicted error
# of that command, NaN where none); NO_CHOICE marks a target no controller set.
NO_CHOICE, PLANNED, SAFE_STEP, NO_SAFE_STEP, PARTIAL_PLAN, FIXED_STEP = -1, 0, 1, 2, 3, 4
CHOICES = {
    PLANNED: "plan",
    SAFE_STEP: "greedy_safe",
    NO_SAFE_STEP: "greedy_no_safe",
    PARTIAL_PLAN: "partial_plan",
    FIXED_STEP: "fixed",
}
"""A plan's first step; the one-step choice among the commands predicted safe, or with none safe
the fallback; a partial plan's first step; a fixed rule's step."""
LOG_SUFFIXES = ("_outcome", "_choice", "_predicted")
"""Keys of an evaluation's ``touchdowns.npz`` beside each condition's rows: ``<key>`` plus one of
these (``planning.evaluate``)."""


@dataclass
class CrossingCfg:
    max_touchdowns: int = 40
    """Touchdowns (both feet) a world gets to reach the goal."""
    warmup_touchdowns: int = 2
    """Touchdowns stepping in place on the start platform before the controller takes over."""
    cycle_steps: float | None = None
    """Gait cycle [policy steps] (None: the environment's default)."""
    contacts_per_world: int = 48
    """Contact capacity per world (feet across stone edges touch several boxes)."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when present)."""


def make_stone_env(field_cfg: StoneFieldCfg, num_worlds: int, cfg: CrossingCfg, folder: Path, seed: int = 0):
    """The play environment on a stepping-stone model: constant commands, fixed gamma, the robot
    facing +x at the origin, episodes longer than any crossing."""
    from cassie_warp.config import footstep_env_cfg
    from cassie_warp.env import CassieFootstepEnv

    env_cfg = footstep_env_cfg(play=True, num_envs=num_worlds)
    env_cfg.seed = seed
    env_cfg.commands.mode = "constant"
    env_cfg.commands.gamma_mode = "fixed"
    env_cfg.observations.noise = False
    env_cfg.randomization.init_yaw = (0.0, 0.0)
    if cfg.cycle_steps is not None:
        env_cfg.clock.cycle_steps = cfg.cycle_steps
    env_cfg.sim.model_xml = stone_model_xml(field_cfg, folder)
    env_cfg.sim.nconmax = cfg.contacts_per_world
    env_cfg.sim.njmax = 4 * cfg.contacts_per_world + 48
    steps = int(np.ceil((cfg.max_touchdowns + cfg.warmup_touchdowns + 2) * env_cfg.clock.cycle_steps / 2))
    env_cfg.termination.episode_steps = steps + 10
    device = cfg.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    return CassieFootstepEnv(env_cfg, device=device), steps


def issue_commands(env, worlds: np.ndarray, foot: np.ndarray, command: np.ndarray) -> None:
    """Make ``command`` (k, 2) the one just issued at the touchdown of ``foot`` in ``worlds``
    (``td2td.branching.switch_commands`` for those worlds, from their touchdown positions)."""
    import warp as wp

    from cassie_warp.td2td.branching import switch_commands

    dev = env.device
    rows = torch.as_tensor(np.asarray(worlds), device=dev, dtype=torch.long)
    f = torch.as_tensor(np.asarray(foot), device=dev, dtype=torch.long)
    cmd = torch.as_tensor(np.asarray(command), device=dev, dtype=torch.float32)
    switch_commands(env, f, wp.to_torch(env.buf.touchdown_pos)[rows, f], cmd, rows=rows)


class StraightController:
    """Fixed-length steps straight at the goal."""

    name = "straight"
    last_choice = FIXED_STEP
    last_error = float("nan")

    def __init__(self, length: float = 0.3):
        self.length = length

    def __call__(self, world: int, state: TouchdownState, field: StoneField) -> tuple[float, float]:
        d = field.goal - state.stance_xy
        return self.length, float(np.angle(np.exp(1j * (np.arctan2(d[1], d[0]) - state.heading))))


class GreedyController:
    """One step of the TD2TD map: of the commands predicted safe, the one landing nearest the goal;
    with none, the best by ``fallback_rule`` (of the reachable ones with
    ``fallback_within_limits``). ``cfg`` gives the threshold, the length limit and which feet must
    land on stones (the planner's rule for the first step)."""

    name = "greedy"

    def __init__(self, model: StepModel, cfg: PlannerCfg | None = None):
        self.model, self.cfg = model, cfg or PlannerCfg()
        self.last_choice, self.last_error = NO_CHOICE, float("nan")

    def __call__(self, world: int, state: TouchdownState, field: StoneField) -> tuple[float, float]:
        fh = field.footholds()
        err, land, reach, ok = first_step_cells(state, fh, self.model, self.cfg)
        self.last_choice = SAFE_STEP if ok.any() else NO_SAFE_STEP
        if ok.any():
            k = np.flatnonzero(ok)[np.argmin(np.linalg.norm(land[ok] - field.goal, axis=1))]
        else:
            slack = fh.margin(land)
            if self.cfg.fallback_rule == "slack":
                slack = slack - required_margin(err, self.cfg)
            if self.cfg.fallback_within_limits and reach.any():
                slack[~reach] = -np.inf
            k = int(np.argmax(slack))
        self.last_error = float(err[k])
        L, theta = self.model.grid.cell_commands()[k]
        return float(L), float(theta)


class PlannerController:
    """Re-plans from the measured touchdown state and walks the plan's first command; without a
    plan, the greedy choice (with ``partial_plans``, the first command of the deepest plan found
    while there is one)."""

    name = "planner"

    def __init__(self, model: StepModel, cfg: PlannerCfg | None = None):
        self.model, self.cfg = model, cfg or PlannerCfg()
        self.greedy = GreedyController(model, self.cfg)
        self.plans: dict[int, list[PlanResult]] = {}
        # Per world: an evaluation walks several densities at once and reports each one's count.
        self.no_path: dict[int, int] = {}
        self.last_choice, self.last_error = NO_CHOICE, float("nan")

    def __call__(self, world: int, state: TouchdownState, field: StoneField) -> tuple[float, float]:
        try:
            result = search(state, field.goal, field.footholds(), self.model, self.cfg)
        except NoPath as e:
            self.no_path[world] = self.no_path.get(world, 0) + 1
            if self.cfg.partial_plans and e.partial is not None and e.partial.commands:
                self.last_choice, self.last_error = PARTIAL_PLAN, float(e.partial.errors[0])
                return e.partial.commands[0]
            command = self.greedy(world, state, field)
            self.last_choice, self.last_error = self.greedy.last_choice, self.greedy.last_error
            return command
        self.plans.setdefault(world, []).append(result)
        self.last_choice = PLANNED
        self.last_error = float(result.errors[0]) if len(result.errors) else float("nan")
        return result.commands[0] if result.commands else (0.0, 0.0)


@dataclass
class CrossingResult:
    outcome: np.ndarray
    """(N,) SUCCESS, FELL, OFF_STONE or TIMED_OUT."""
    touchdowns: list[list[tuple[int, float, float, float, float]]] = field(default_factory=list)
    """Per world: (foot, x, y, target x, target y) of every touchdown, in order; the target is
    the one that touchdown aimed at."""
    choices: list[list[int]] | None = None
    """Per world and touchdown: how the controller chose the command of that touchdown's target
    (``CHOICES``; NO_CHOICE where none did); None when not recorded."""
    predicted: list[list[float]] | None = None
    """Per world and touchdown: the map's predicted error of that command [m] (NaN where none
    was predicted); None when not recorded."""

    def progress(self, fields: list[StoneField]) -> np.ndarray:
        """(N,) how far each world got: its furthest touchdown on a foothold, from the start
        platform's front edge (0) to the goal platform's (1); 1 for a crossing."""
        out = np.zeros(len(self.outcome))
        for w, (f, tds) in enumerate(zip(fields, self.touchdowns)):
            if self.outcome[w] == SUCCESS:
                out[w] = 1.0
                continue
            xy = np.array([t[1:3] for t in tds], dtype=np.float64).reshape(-1, 2)
            held = xy[f.footholds().contains(xy)] if len(xy) else xy
            if len(held):
                out[w] = (held[:, 0].max() - f.cfg.start_x) / (f.cfg.goal_x - f.cfg.start_x)
        return np.clip(out, 0.0, 1.0)

    def landings(self, fields: list[StoneField], skip: int, worlds=None) -> dict:
        """How the controller's touchdowns landed, over ``worlds`` (default all): the touchdowns
        after the first ``skip`` of each world (those whose targets the controller set), each one's
        miss of its target and its target's margin on the stones (signed: negative off them), and
        the same for the touchdown that ended each off-stone walk. Says whether walks end on
        targets near edges or on landings that scatter. ``by_width``, ``by_length``, ``by_change``,
        ``by_target_margin`` and ``by_previous_margin`` bin the touchdowns by the stance width their
        targets ask for (``target_widths``), by their stride (``step_offsets``), by how far that
        stride moved from the previous touchdown's (``command_changes``), by how far inside a
        stone's edge their target lay and by how far inside one the touchdown before landed (the
        foot it pushes off from). With ``choices`` recorded, ``by_choice`` splits them by how the
        controller chose each command (``CHOICES``); with ``predicted``, ``predicted_error`` sets
        the map's predicted errors beside the misses: how far the map's scale fits the policy
        (``PlannerCfg.error_scale``) and whether it tells the steps apart."""
        worlds = range(len(self.outcome)) if worlds is None else np.asarray(worlds)
        miss, margin, width, length, change, previous, ended, last_index = [], [], [], [], [], [], [], []
        choice, predicted = [], []
        for w in worlds:
            if self.choices is not None:
                choice.append(np.asarray(self.choices[w], dtype=np.int64)[skip:])
            if self.predicted is not None:
                predicted.append(np.asarray(self.predicted[w], dtype=np.float64)[skip:])
            tds = np.array(self.touchdowns[w], dtype=np.float64).reshape(-1, 5)
            widths = target_widths(tds)[skip:]
            lengths = np.linalg.norm(step_offsets(tds), axis=1)[skip:]
            changes = command_changes(tds)[skip:]
            footholds = fields[w].footholds()
            before = np.concatenate([[np.nan], footholds.margin(tds[:-1, 1:3])])[skip:]
            tds = tds[skip:]
            if not len(tds):
                continue
            miss.append(np.linalg.norm(tds[:, 1:3] - tds[:, 3:5], axis=1))
            margin.append(footholds.margin(tds[:, 3:5]))
            width.append(widths)
            length.append(lengths)
            change.append(changes)
            previous.append(before)
            ended.append((np.arange(len(tds)) == len(tds) - 1) & (self.outcome[w] == OFF_STONE))
            if self.outcome[w] == OFF_STONE:
                last_index.append(len(tds))

        def stats(v):
            v = np.asarray(v, dtype=np.float64)
            if not len(v):
                return None
            return {"mean": float(np.mean(v)), "q10": float(np.quantile(v, 0.1)), "q90": float(np.quantile(v, 0.9))}

        miss, margin, width, length, change, previous = (
            np.concatenate(v) if v else np.zeros(0) for v in (miss, margin, width, length, change, previous)
        )
        ended = np.concatenate(ended) if ended else np.zeros(0, dtype=bool)

        def binned(values, edges, key):
            out = []
            for lo, hi in zip((-np.inf, *edges), (*edges, np.inf)):
                k = (values >= lo) & (values < hi)
                out.append(
                    {
                        key: [None if np.isinf(lo) else lo, None if np.isinf(hi) else hi],
                        "touchdowns": int(k.sum()),
                        "ended_walk": int(ended[k].sum()),
                        "miss_m": float(np.mean(miss[k])) if k.any() else None,
                        "over_large_miss": float(np.mean(miss[k] > LARGE_MISS_M)) if k.any() else None,
                    }
                )
            return out

        def by_choice():
            c = np.concatenate(choice) if choice else np.zeros(0, dtype=np.int64)
            out = []
            for k, name in CHOICES.items():
                sel = c == k
                if sel.any():
                    out.append(
                        {
                            "choice": name,
                            "touchdowns": int(sel.sum()),
                            "ended_walk": int(ended[sel].sum()),
                            "miss_m": float(np.mean(miss[sel])),
                            "over_large_miss": float(np.mean(miss[sel] > LARGE_MISS_M)),
                            "target_margin_m": float(np.mean(margin[sel])),
                        }
                    )
            return out

        report = {
            "touchdowns": len(miss),
            "miss_m": stats(miss),
            "target_margin_m": stats(margin),
            "off_stone_walks": int(ended.sum()),
            "last_miss_m": stats(miss[ended]),
            "last_target_margin_m": stats(margin[ended]),
            "last_touchdown": stats(last_index),
            "by_width": binned(width, WIDTH_BINS, "width_m"),
            "by_length": binned(length, LENGTH_BINS, "length_m"),
            "by_change": binned(change, CHANGE_BINS, "change_m"),
            "by_target_margin": binned(margin, TARGET_MARGIN_BINS, "target_margin_m"),
            "by_previous_margin": binned(previous, PREVIOUS_MARGIN_BINS, "previous_margin_m"),
        }
        if self.choices is not None:
            report["by_choice"] = by_choice()
        if self.predicted is not None:
            report["predicted_error"] = predicted_against_missed(
                np.concatenate(predicted) if predicted else np.zeros(0), miss
            )
        return report

    def success_rate(self, worlds=None) -> float:
        o = self.outcome if worlds is None else self.outcome[np.asarray(worlds)]
        return float(np.mean(o == SUCCESS)) if len(o) else float("nan")


def predicted_against_missed(predicted: np.ndarray, miss: np.ndarray) -> dict | None:
    """The map's predicted errors (T,) of the touchdowns that have one, against their misses (T,):
    the means, the ratio of mean miss to mean prediction and their correlation."""
    k = np.isfinite(predicted)
    if not k.any():
        return None
    p, m = predicted[k], miss[k]
    corr = float(np.corrcoef(p, m)[0, 1]) if k.sum() > 2 and p.std() > 0 and m.std() > 0 else None
    return {
        "touchdowns": int(k.sum()),
        "predicted_m": float(p.mean()),
        "miss_m": float(m.mean()),
        "miss_over_predicted": float(m.mean() / p.mean()) if p.mean() > 0 else None,
        "correlation": corr,
    }


LARGE_MISS_M = 0.1
"""A miss [m] past which a landing is counted large (each bin's ``over_large_miss`` share): past
the margin of most targets on 0.3 m stones."""
WIDTH_BINS = (0.3, 0.4, 0.5, 0.6)
"""Edges [m] of the stance-width bins of ``CrossingResult.landings``."""
LENGTH_BINS = (0.3, 0.5, 0.7)
"""Edges [m] of its stride bins."""
CHANGE_BINS = (0.1, 0.2, 0.3)
"""Edges [m] of its command-change bins."""
TARGET_MARGIN_BINS = (0.03, 0.06, 0.09, 0.12)
"""Edges [m] of its bins of the target's margin on the stones."""
PREVIOUS_MARGIN_BINS = (0.03, 0.06, 0.09)
"""Edges [m] of its bins of the previous landing's margin on the stones."""


def step_offsets(tds: np.ndarray) -> np.ndarray:
    """(T, 2) for a world's touchdown log (T, 5): each touchdown's target less where the same foot
    last touched down, the stride it was commanded (world frame); NaN for each foot's first."""
    out = np.full((len(tds), 2), np.nan)
    latest = {}
    for i, (foot, x, y, tx, ty) in enumerate(tds):
        prev = latest.get(int(foot))
        if prev is not None:
            out[i] = (tx - prev[0], ty - prev[1])
        latest[int(foot)] = (x, y)
    return out


def command_changes(tds: np.ndarray) -> np.ndarray:
    """(T,) how far [m] each touchdown's commanded stride (``step_offsets``) lies from the one
    before it, the change the policy saw at that touchdown's command; NaN where either is unknown."""
    s = step_offsets(tds)
    out = np.full(len(tds), np.nan)
    out[1:] = np.linalg.norm(s[1:] - s[:-1], axis=1)
    return out


def target_widths(tds: np.ndarray) -> np.ndarray:
    """(T,) for a world's touchdown log (T, 5): how far across the field (+y, the fields run
    along +x) each touchdown's target lies from the other foot's latest target, positive on the
    touchdown foot's own side (foot 0 the left); NaN before the other foot has touched down."""
    out = np.full(len(tds), np.nan)
    latest = {}
    for i, (foot, *_, ty) in enumerate(tds):
        other = latest.get(1 - int(foot))
        if other is not None:
            out[i] = (1.0 if int(foot) == 0 else -1.0) * (ty - other)
        latest[int(foot)] = ty
    return out


class StatusLine:
    """Progress lines on stderr (stdout keeps the result), each starting with ``label``; ``due()``
    says when the next periodic one is, every ``every_s`` seconds. Quiet: none at all."""

    def __init__(self, label: str, quiet: bool = False, every_s: float = 5.0):
        self.label, self.quiet, self.every_s = label, quiet, every_s
        self.t0 = self.last = time.perf_counter()

    def due(self) -> bool:
        return not self.quiet and time.perf_counter() - self.last >= self.every_s

    def __call__(self, text: str) -> None:
        if self.quiet:
            return
        self.last = time.perf_counter()
        print(f"{self.label}: {text}, {self.last - self.t0:.0f} s", file=sys.stderr, flush=True)


def outcome_text(outcome: np.ndarray) -> str:
    """How many worlds crossed, fell, stepped off or ran out of touchdowns, and how many still walk."""
    counts = [f"{int(np.sum(outcome == k))} {v.replace('_', ' ')}" for k, v in OUTCOMES.items()]
    walking = int(np.sum(outcome == RUNNING))
    return ", ".join(counts) + (f", {walking} still walking" if walking else "") + f" of {len(outcome)}"


def cross(
    env,
    policy,
    fields: list[StoneField],
    controller,
    cfg: CrossingCfg,
    max_steps: int,
    status: StatusLine | None = None,
) -> CrossingResult:
    """Every world walks its field with ``controller``; see the module docstring. ``status``
    gets a line every few seconds."""
    import warp as wp

    n = env.num_envs
    if len(fields) != n:
        raise ValueError(f"{len(fields)} fields for {n} worlds")
    apply_fields(env.sim, fields)
    footholds = [f.footholds() for f in fields]
    env.set_constant_commands(np.zeros((n, 2)))
    env.reset()
    policy.reset(n)
    b = env.buf
    outcome = np.full(n, RUNNING)
    count = np.zeros(n, dtype=np.int64)
    log: list[list] = [[] for _ in range(n)]
    choices: list[list[int]] = [[] for _ in range(n)]
    # How each foot's pending target was chosen: a command issued at a foot's touchdown aims that
    # foot's next one.
    pending = np.full((n, 2), NO_CHOICE)
    predicted: list[list[float]] = [[] for _ in range(n)]
    pending_error = np.full((n, 2), np.nan)
    obs = env.get_observations()["policy"]
    # The targets the next touchdowns aim at: a touchdown step replaces them (and the controller
    # may again), so the host copy is refreshed after each such step rather than before every one.
    aimed = b.target.numpy().copy()
    for t in range(max_steps):
        if status is not None and status.due():
            status(f"step {t} of at most {max_steps}: {outcome_text(outcome)}")
        obs, _, dones, _ = env.step(policy.act(obs))
        obs = obs["policy"]
        policy.reset_done(dones)
        outcome[(outcome == RUNNING) & (b.terminated.numpy() > 0)] = FELL
        td = b.touchdown.numpy()
        worlds = np.flatnonzero((outcome == RUNNING) & (td.sum(1) > 0))
        if len(worlds):
            pos, target = b.touchdown_pos.numpy(), b.target.numpy()
            heading, state_obs = b.heading.numpy(), b.policy_obs.numpy()
            chosen = []
            for w in worlds:
                foot = int(np.argmax(td[w]))
                p = pos[w, foot].astype(np.float64)
                log[w].append((foot, *p, *aimed[w, foot]))
                choices[w].append(int(pending[w, foot]))
                predicted[w].append(float(pending_error[w, foot]))
                pending[w, foot], pending_error[w, foot] = NO_CHOICE, np.nan
                count[w] += 1
                if not footholds[w].contains(p):
                    outcome[w] = OFF_STONE
                elif fields[w].on_goal(p):
                    outcome[w] = SUCCESS
                elif count[w] >= cfg.max_touchdowns + cfg.warmup_touchdowns:
                    outcome[w] = TIMED_OUT
                elif count[w] > cfg.warmup_touchdowns:
                    other = 1 - foot
                    state = TouchdownState(
                        state_obs[w], p, float(heading[w]), pos[w, other].astype(np.float64),
                        target[w, other].astype(np.float64), foot,
                    )  # fmt: skip
                    chosen.append((w, foot, controller(int(w), state, fields[w])))
                    pending[w, foot], pending_error[w, foot] = controller.last_choice, controller.last_error
            if chosen:
                w_, f_, c_ = zip(*chosen)
                with wp.ScopedDevice(env.wp_device):
                    issue_commands(env, np.array(w_), np.array(f_), np.array(c_))
                obs = env.get_observations()["policy"]
        if td.any():
            aimed = b.target.numpy().copy()
        if not (outcome == RUNNING).any():
            break
    outcome[outcome == RUNNING] = TIMED_OUT
    return CrossingResult(outcome, log, choices, predicted)
