"""Footstep planning over allowed footholds with a chained step model.

    from cassie_warp.planning import plan, TouchdownState
    commands = plan(TouchdownState(obs, stance_xy, heading, other_xy), goal_xy, footholds, model)

A breadth-first beam search over the command grid: layer k holds plans of k touchdowns. A command
is allowed when its predicted step error is under the reachability threshold and under the margin
of the foothold its target lands on, so that the touchdown stays on that stone. The first layer
with a plan whose target is within ``goal_radius`` of the goal gives the answer, which therefore
has the fewest touchdowns the search saw (among them, the smallest summed error). Without a beam
limit and with a state-independent model this is exact.

How the other foot enters (``PlannerCfg.other_foot``):
- ``alternate``: the feet take turns, each with its own command from its own touchdown, as
  execution walks them. The other foot first lands on its pending target; the next layer plans
  its step from there, from the state at its touchdown (``StepModel.other_foot_states``).
- ``same_command``: the other foot's touchdown in between repeats the stance foot's command (the
  TD2TD data's convention) and must land on a foothold by the same margin rule; layers are steps
  of the stance foot.
- ``ignore``: the stance foot alone, as every rule does when the other foot's position is unknown.

Execution re-plans at every touchdown from the measured state (``cassie_warp.planning.execute``),
so only each plan's first command is ever walked.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cassie_warp.planning.footholds import Footholds
from cassie_warp.planning.models import WALKED_COMMAND, StepModel
from cassie_warp.td2td.grid import polar_to_cartesian, rotate
from cassie_warp.td2td.model import REACHABLE_ERROR


class NoPath(RuntimeError):
    """No plan within the step budget reaches the goal over the footholds. ``partial``: the plan
    of the search's deepest layer that got nearest the goal, every step of it safe; None when
    not even a first step was."""

    def __init__(self, message: str, partial: PlanResult | None = None):
        super().__init__(message)
        self.partial = partial


@dataclass
class TouchdownState:
    obs: np.ndarray
    """(42,) the policy observation at the touchdown (the step model's input)."""
    stance_xy: np.ndarray
    """World position of the foot that touched down [m]."""
    heading: float = 0.0
    """Reference heading [rad]: the command frame's x axis."""
    other_xy: np.ndarray | None = None
    """World position of the other foot's last touchdown [m]; None skips its checks."""
    other_target: np.ndarray | None = None
    """Where the other foot, now in swing, lands next [m] (its target); None: at ``other_xy``."""
    foot: int | None = None
    """Which foot touched down (0 left, 1 right); None when unknown."""

    def other_landing(self) -> np.ndarray | None:
        return self.other_xy if self.other_target is None else self.other_target


OTHER_FOOT_RULES = ("alternate", "same_command", "ignore")
FALLBACK_RULES = ("slack", "margin")


@dataclass
class PlannerCfg:
    threshold: float = REACHABLE_ERROR
    """A step is allowed only with a predicted error below this [m] (and below its margin)."""
    other_foot: str = "alternate"
    """How the other foot is planned: alternate, same_command or ignore (module docstring)."""
    max_steps: int = 16
    """Longest plan searched: touchdowns of either foot (alternate), else of the stance foot."""
    beam: int | None = 256
    """Plans kept per layer, nearest the goal first (None: all; exact but slow)."""
    resolution: float = 0.02
    """Plans whose feet land within the same cells of this size [m] are merged (the cheapest kept)."""
    goal_radius: float = 0.2
    """A plan ends when the stance foot's target is this close to the goal [m]."""
    max_length: float | None = 0.8
    """Commands longer than this [m] are never chosen (the policy's training range); None: any."""
    min_length: float = 0.0
    """Commands shorter than this [m], or than the command the state walks where that is shorter
    (so that a walk can start from standing), are never chosen: mid-walk the policy's short
    strides miss more often than its longer ones (docs/planning.md, "Short strides"). 0: any."""
    safety: float = 0.0
    """A step is allowed only when its predicted error plus this is under its stone's margin [m]:
    room for the map's own error."""
    error_scale: float = 1.0
    """The predicted error is scaled by this before the margin test (not the threshold's): < 1
    for a policy that lands more precisely than the one whose map it uses."""
    min_margin: float = 0.0
    """Least margin [m] a step's target needs whatever its predicted error: near an edge even
    the policy's ordinary misses step off (docs/planning.md, "Where the planned steps end")."""
    slack_weight: float = 0.0
    """Weight of each step's slack (its stone's margin less its predicted error), subtracted from
    the summed predicted error that ranks plans of equal length: > 0 prefers landings nearer the
    stones' centres."""
    change_weight: float = 0.0
    """Cost per metre of each step's change from the command before it (as ``max_change`` measures
    it), added to the cost that ranks plans of equal length: > 0 prefers plans that keep the
    stride steady; the policy lands large changes least precisely (docs/planning.md, "The map's
    scale and a least margin")."""
    progress_weight: float = 0.0
    """Cost per metre of each step's distance to the goal, added to the cost that ranks plans of
    equal length: > 0 prefers plans that get closer early. Execution walks only a plan's first
    step and plans again, so without it a plan whose first steps dawdle (their errors are small)
    may win every time and the robot never leaves."""
    max_change: float | None = 0.3
    """Largest change [m] from one command to the next, as heading-frame offsets; the first is
    measured against the command the state walks (its observation's). Larger jumps leave the
    settled gaits the error map was trained on, where its predictions are too optimistic. None:
    any."""
    min_width: float | None = 0.1
    """Least lateral distance [m] from the other foot's landing to a step's, each foot on its own
    side of the heading (alternate plans): the legs never cross. None: no limit."""
    max_width: float | None = None
    """Largest lateral distance [m] from the other foot's landing to a step's (alternate plans):
    wide stances are where the policy's landings scatter most (docs/planning.md). None: no limit."""
    aim_off: bool = False
    """Aim each step off by the miss model's predicted miss: a step lands at its target plus
    that miss, and its margin test takes the predicted error scaled by the miss model's ratio
    (what aiming off leaves of it). The model needs a miss model."""
    partial_plans: bool = False
    """Without a plan to the goal, the planner walks the first step of the deepest plan it found
    (the one nearest the goal; every step safe) rather than the greedy choice, which it takes
    only when not even one step is safe."""
    fallback_within_limits: bool = True
    """When no command is safe, the greedy choice (the planner's when it finds no plan) takes the
    best by ``fallback_rule`` among the reachable commands, those within the threshold,
    ``max_change``, the lengths and the widths, when there are any. False: among all
    cells, the jumps past ``max_change`` included, where the map is too optimistic and the policy
    misses most (docs/planning.md, "The fallback within the limits"); evaluations before this
    setting existed ran that way."""
    fallback_rule: str = "slack"
    """How that choice ranks the commands when none is safe: ``slack``, by margin less the
    margin the step needs (``required_margin``); ``margin``, by margin alone, the target
    furthest inside a stone."""
    margin_resolution: float | None = 0.01
    """Margins are looked up on a raster of this spacing [m] (footholds.MarginMap), conservative
    by 0.7 of it; None: computed exactly against every stone, several times slower."""

    def validate(self) -> None:
        if self.other_foot not in OTHER_FOOT_RULES:
            raise ValueError(f"other_foot must be one of {OTHER_FOOT_RULES}, got {self.other_foot!r}")
        if self.fallback_rule not in FALLBACK_RULES:
            raise ValueError(f"fallback_rule must be one of {FALLBACK_RULES}, got {self.fallback_rule!r}")
        if self.max_steps < 1 or self.threshold <= 0 or self.goal_radius < 0 or self.resolution <= 0:
            raise ValueError("max_steps must be >= 1, threshold and resolution positive, goal_radius >= 0")
        if self.beam is not None and self.beam < 1:
            raise ValueError(f"beam must be >= 1 or None, got {self.beam}")
        weights = (self.safety, self.slack_weight, self.change_weight, self.progress_weight, self.min_margin)
        if min(weights) < 0:
            raise ValueError("safety, slack_weight, change_weight, progress_weight and min_margin must be non-negative")
        if self.error_scale <= 0:
            raise ValueError(f"error_scale must be positive, got {self.error_scale}")
        if self.min_length < 0 or (self.max_length is not None and self.min_length >= self.max_length):
            raise ValueError(f"min_length must be >= 0 and under max_length, got {self.min_length} ({self.max_length})")
        if self.max_change is not None and self.max_change <= 0:
            raise ValueError(f"max_change must be positive or None, got {self.max_change}")
        if self.min_width is not None and self.min_width < 0:
            raise ValueError(f"min_width must be non-negative or None, got {self.min_width}")
        if self.max_width is not None and not self.max_width > (self.min_width or 0.0):
            raise ValueError(f"max_width must exceed min_width, got {self.max_width} (min_width {self.min_width})")
        if self.margin_resolution is not None and self.margin_resolution <= 0:
            raise ValueError(f"margin_resolution must be positive or None, got {self.margin_resolution}")


@dataclass
class PlanResult:
    commands: list[tuple[float, float]]
    """Polar commands (L, theta), first to walk first."""
    cells: list[int]
    """The commands' flat grid cells."""
    targets: np.ndarray
    """(steps, 2) each step's planned touchdown target, world frame [m]."""
    errors: np.ndarray
    """(steps,) each step's predicted error [m]."""
    expanded: int = 0
    """Search nodes expanded."""
    other_targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """(steps, 2) the other foot's implied targets under ``same_command`` (else empty)."""
    feet: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    """(steps,) which foot each step moves: 0 the stance foot, 1 the other (alternate only)."""


def first_step_cells(state: TouchdownState, footholds: Footholds, model: StepModel, cfg: PlannerCfg):
    """The first step from ``state``: (cells,) predicted errors, (cells, 2) world targets, the
    cells the model calls reachable (error under the threshold, length within the limit) and
    those of them whose error is also under the margin of each stone the rule lands a foot on."""
    g = model.grid
    offsets = rotate(g.cell_xy(), state.heading)
    stance = np.asarray(state.stance_xy, dtype=np.float64).reshape(1, 2)
    err, land, room = (a[0] for a in _landings(model, np.asarray(state.obs)[None], stance, offsets, state.heading, cfg))
    reach = (err < cfg.threshold) & close_to_walked(np.asarray(state.obs)[None], g, cfg.max_change)[0]
    reach &= within_length(g.cell_commands()[:, 0], cfg, _walked_length(state))
    other = state.other_landing()
    if cfg.other_foot == "alternate" and other is not None:
        other = np.asarray(other, dtype=np.float64)
        side = _side(np.asarray(state.stance_xy) - other, state.heading)
        reach &= within_width(side * _lateral(land - other, state.heading), cfg)
    safe = reach & (room + cfg.safety < footholds.margin(land))
    if cfg.other_foot == "same_command" and other is not None:
        safe &= required_margin(err, cfg) + cfg.safety < footholds.margin(np.asarray(state.other_xy) + offsets)
    return err, land, reach, safe


def required_margin(err: np.ndarray, cfg: PlannerCfg) -> np.ndarray:
    """The margin [m] a step of predicted error ``err`` must beat (less ``safety``): the scaled
    error, at least ``min_margin``."""
    return np.maximum(err * cfg.error_scale, cfg.min_margin)


def _landings(model: StepModel, states: np.ndarray, origins: np.ndarray, offsets: np.ndarray, heading: float, cfg: PlannerCfg):
    """For states (B, 42) whose moving foot stands at ``origins`` (B, 2): (B, cells) predicted
    errors, (B, cells, 2) world landings and the margin each margin test must beat
    (``required_margin``). The landing is the cell's target, or with ``aim_off`` the target plus
    the predicted miss, whose error is then scaled by the miss model's ratio."""
    err = model.errors(states)
    land = origins[:, None] + offsets[None]
    if not cfg.aim_off:
        return err, land, required_margin(err, cfg)
    miss, ratio = model.misses(states)
    return err, land + rotate(miss, heading), required_margin(err * ratio[None], cfg)


def _lateral(d: np.ndarray, heading: float) -> np.ndarray:
    """Components of offsets (..., 2) along the heading frame's left axis."""
    return d[..., 1] * np.cos(heading) - d[..., 0] * np.sin(heading)


def within_length(length: np.ndarray, cfg: PlannerCfg, walked: float = np.inf) -> np.ndarray:
    """Whether command lengths [m] lie within ``max_length`` and the lesser of ``min_length`` and
    ``walked``, the length of the command the state walks."""
    ok = np.asarray(length) >= min(cfg.min_length, walked)
    if cfg.max_length is not None:
        ok &= np.asarray(length) <= cfg.max_length
    return ok


def _walked_length(state: TouchdownState) -> float:
    return float(np.asarray(state.obs)[WALKED_COMMAND][0])


def within_width(width: np.ndarray, cfg: PlannerCfg) -> np.ndarray:
    """Whether lateral distances from the other foot, positive on the moving foot's own side, lie
    within the configured ``min_width`` and ``max_width``."""
    ok = np.ones(np.shape(width), dtype=bool)
    if cfg.min_width is not None:
        ok &= width >= cfg.min_width
    if cfg.max_width is not None:
        ok &= width <= cfg.max_width
    return ok


def _side(d: np.ndarray, heading: float) -> float:
    """+1 when offset ``d`` (the stance foot from the other) points left of the heading, else -1."""
    return 1.0 if _lateral(np.asarray(d, dtype=np.float64), heading) >= 0 else -1.0


def walked_changes(states: np.ndarray, grid) -> np.ndarray:
    """(B, cells) how far [m] each cell's offset lies from the command each state walks (its
    observation's), both as heading-frame offsets."""
    walked = polar_to_cartesian(np.asarray(states)[:, WALKED_COMMAND])
    return np.linalg.norm(grid.cell_xy()[None] - walked[:, None], axis=-1)


def close_to_walked(states: np.ndarray, grid, max_change: float | None) -> np.ndarray:
    """(B, cells) whether each cell's offset is within ``max_change`` [m] of the command each state
    walks (``walked_changes``); all True when None."""
    if max_change is None:
        return np.ones((len(states), grid.num_cells), dtype=bool)
    return walked_changes(states, grid) <= max_change


def search(
    state: TouchdownState, goal, footholds: Footholds, model: StepModel, cfg: PlannerCfg | None = None
) -> PlanResult:
    """The fewest-touchdown plan from ``state`` to ``goal``; raises ``NoPath`` when none is found."""
    cfg = cfg or PlannerCfg()
    cfg.validate()
    g = model.grid
    goal = np.asarray(goal, dtype=np.float64)
    stance = np.asarray(state.stance_xy, dtype=np.float64)
    if np.linalg.norm(stance - goal) <= cfg.goal_radius:
        return PlanResult([], [], np.zeros((0, 2)), np.zeros(0))
    rule = cfg.other_foot if state.other_landing() is not None else "ignore"
    offsets = rotate(g.cell_xy(), state.heading)
    commands = g.cell_commands()
    allowed = within_length(commands[:, 0], cfg, _walked_length(state))
    margins = footholds if cfg.margin_resolution is None else footholds.rasterized(cfg.margin_resolution)
    # A node holds the state at the touchdown of the foot that moves next, that foot's position
    # and the other foot's (where it stands, or under alternate where it will land first).
    states = np.asarray(state.obs, dtype=np.float32).reshape(1, -1)
    second = {"ignore": stance, "same_command": state.other_xy, "alternate": state.other_landing()}[rule]
    second = np.asarray(second, dtype=np.float64)
    feet = np.concatenate([stance, second]).reshape(1, 4)
    cost = np.zeros(1)
    # Under alternate the moving foot changes side every layer: +1 left of the other foot.
    side = _side(stance - second, state.heading)
    trail: list[tuple[np.ndarray, ...]] = []
    expanded = 0
    for depth in range(1, cfg.max_steps + 1):
        err, land, room = _landings(model, states, feet[:, :2], offsets, state.heading, cfg)
        expanded += len(states)
        change = walked_changes(states, g) if cfg.max_change is not None or cfg.change_weight > 0 else None
        ok = allowed[None] & (err < cfg.threshold)
        if cfg.max_change is not None:
            ok &= change <= cfg.max_change
        margin = np.full(ok.shape, -np.inf)
        margin[ok] = margins.margin(land[ok])
        ok &= room + cfg.safety < margin
        if rule == "same_command":
            other = feet[:, None, 2:] + offsets[None]
            ok[ok] = required_margin(err[ok], cfg) + cfg.safety < margins.margin(other[ok])
        if rule == "alternate":
            ok &= within_width(side * _lateral(land - feet[:, None, 2:], state.heading), cfg)
            side = -side
        parent, cell = np.nonzero(ok)
        if len(parent) == 0:
            break
        e = err[parent, cell]
        moved = land[parent, cell]
        child_cost = cost[parent] + e
        if cfg.slack_weight > 0:
            child_cost -= cfg.slack_weight * (margin[parent, cell] - room[parent, cell])
        if cfg.change_weight > 0:
            child_cost += cfg.change_weight * change[parent, cell]
        if rule == "alternate":
            child_feet = np.concatenate([feet[parent, 2:], moved], -1)
        elif rule == "same_command":
            child_feet = np.concatenate([moved, other[parent, cell]], -1)
        else:
            child_feet = np.concatenate([moved, moved], -1)
        dist = np.linalg.norm(moved - goal, axis=-1)
        child_cost += cfg.progress_weight * dist
        hit = np.flatnonzero(dist <= cfg.goal_radius)
        if len(hit):
            best = hit[np.argmin(child_cost[hit])]
            trail.append((parent, cell, e, moved, child_feet))
            return _unwind(trail, best, g, rule, expanded)
        # Plans with both feet in the same cells are merged, the cheapest kept; the rest go
        # nearest the goal first (both feet's distances summed).
        key = np.floor(child_feet / cfg.resolution).astype(np.int64)
        order = np.lexsort((child_cost, *key.T[::-1]))
        same = np.all(key[order][1:] == key[order][:-1], axis=1)
        keep = order[np.concatenate([[True], ~same])]
        progress = dist + np.linalg.norm(child_feet[:, :2] - goal, axis=-1)
        keep = keep[np.lexsort((child_cost[keep], progress[keep]))]
        if cfg.beam is not None:
            keep = keep[: cfg.beam]
        trail.append((parent[keep], cell[keep], e[keep], moved[keep], child_feet[keep]))
        if depth < cfg.max_steps:
            step = model.other_foot_states if rule == "alternate" else model.next_states
            states = step(states[parent[keep]], cell[keep])
        feet, cost = child_feet[keep], child_cost[keep]
    where = ", ".join(f"{v:.3g}" for v in goal)
    # Each layer's kept plans are sorted nearest the goal first.
    partial = _unwind(trail, 0, g, rule, expanded) if trail else None
    raise NoPath(f"no plan of at most {cfg.max_steps} touchdowns reaches ({where}) over {len(footholds)} footholds", partial)


def _unwind(trail, index, grid, rule, expanded) -> PlanResult:
    cells, errors, targets, others = [], [], [], []
    for parent, cell, e, moved, child_feet in reversed(trail):
        cells.append(int(cell[index]))
        errors.append(float(e[index]))
        targets.append(moved[index])
        others.append(child_feet[index, 2:])
        index = parent[index]
    cells.reverse()
    errors.reverse()
    targets.reverse()
    others.reverse()
    n = len(cells)
    other = np.array(others) if rule == "same_command" else np.zeros((0, 2))
    feet = (np.arange(n) % 2).astype(np.int8) if rule == "alternate" else np.zeros(n, dtype=np.int8)
    cmd = grid.cell_commands()[cells]
    return PlanResult(
        [(float(L), float(t)) for L, t in cmd], cells, np.array(targets), np.array(errors), expanded, other, feet
    )


def plan(
    state: TouchdownState, goal, footholds: Footholds, model: StepModel, cfg: PlannerCfg | None = None
) -> list[tuple[float, float]]:
    """Polar commands (L, theta) of the fewest-step plan to ``goal``; raises ``NoPath``."""
    return search(state, goal, footholds, model, cfg).commands
