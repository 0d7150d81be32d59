"""Footstep planning over allowed footholds with a chained step model.

    from cassie_warp.planning import plan, TouchdownState
    commands = plan(TouchdownState(obs, stance_xy, heading, other_xy), goal_xy, footholds, model)

A breadth-first beam search over the command grid: layer k holds plans of k steps of the stance
foot. A command is allowed when its predicted step error is under the reachability threshold and
under the margin of the foothold its target lands on, so that the touchdown stays on that stone.
The first layer with a plan whose target is within ``goal_radius`` of the goal gives the answer,
which therefore has the fewest steps the search saw (among them, the smallest summed error).
Without a beam limit and with a state-independent model this is exact.

Under the data's constant-command convention the other foot's touchdown in between takes the same
command (from its own last touchdown); when ``other_xy`` is known its landing must be on a
foothold with the same margin rule. Execution re-plans at every touchdown from the measured state
(``cassie_warp.planning.execute``), so only each plan's first command is ever walked.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cassie_warp.planning.footholds import Footholds
from cassie_warp.planning.models import StepModel
from cassie_warp.td2td.grid import rotate
from cassie_warp.td2td.model import REACHABLE_ERROR


class NoPath(RuntimeError):
    """No plan within the step budget reaches the goal over the footholds."""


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


@dataclass
class PlannerCfg:
    threshold: float = REACHABLE_ERROR
    """A step is allowed only with a predicted error below this [m] (and below its margin)."""
    max_steps: int = 12
    """Longest plan searched (steps of the stance foot)."""
    beam: int | None = 256
    """Plans kept per layer, nearest the goal first (None: all; exact but slow)."""
    resolution: float = 0.02
    """Plans whose feet land within the same cells of this size [m] are merged (the cheapest kept)."""
    goal_radius: float = 0.2
    """A plan ends when the stance foot's target is this close to the goal [m]."""
    max_length: float | None = 0.8
    """Commands longer than this [m] are never chosen (the policy's training range); None: any."""


@dataclass
class PlanResult:
    commands: list[tuple[float, float]]
    """Polar commands (L, theta), first to walk first."""
    cells: list[int]
    """The commands' flat grid cells."""
    targets: np.ndarray
    """(steps, 2) the stance foot's planned touchdown targets, world frame [m]."""
    errors: np.ndarray
    """(steps,) each step's predicted error [m]."""
    expanded: int = 0
    """Search nodes expanded."""
    other_targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """(steps, 2) the other foot's implied targets (empty when it was not modelled)."""


def search(
    state: TouchdownState, goal, footholds: Footholds, model: StepModel, cfg: PlannerCfg | None = None
) -> PlanResult:
    """The fewest-step plan from ``state`` to ``goal``; raises ``NoPath`` when none is found."""
    cfg = cfg or PlannerCfg()
    g = model.grid
    goal = np.asarray(goal, dtype=np.float64)
    stance = np.asarray(state.stance_xy, dtype=np.float64)
    if np.linalg.norm(stance - goal) <= cfg.goal_radius:
        return PlanResult([], [], np.zeros((0, 2)), np.zeros(0))
    offsets = rotate(g.cell_xy(), state.heading)
    commands = g.cell_commands()
    allowed = np.ones(g.num_cells, dtype=bool) if cfg.max_length is None else commands[:, 0] <= cfg.max_length
    two_feet = state.other_xy is not None
    # Node arrays of the current layer; ``trail`` keeps (parent, cell, error) per layer for the answer.
    states = np.asarray(state.obs, dtype=np.float32).reshape(1, -1)
    feet = np.concatenate([stance, state.other_xy if two_feet else stance]).reshape(1, 4)
    cost = np.zeros(1)
    trail: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    expanded = 0
    for depth in range(1, cfg.max_steps + 1):
        err = model.errors(states)
        expanded += len(states)
        land = feet[:, None, :2] + offsets[None]
        ok = allowed[None] & (err < cfg.threshold) & (err < footholds.margin(land))
        if two_feet:
            other = feet[:, None, 2:] + offsets[None]
            ok &= err < footholds.margin(other)
        parent, cell = np.nonzero(ok)
        if len(parent) == 0:
            break
        e = err[parent, cell]
        child_cost = cost[parent] + e
        child_feet = np.concatenate([land[parent, cell], (other if two_feet else land)[parent, cell]], -1)
        dist = np.linalg.norm(child_feet[:, :2] - goal, axis=-1)
        hit = np.flatnonzero(dist <= cfg.goal_radius)
        if len(hit):
            best = hit[np.argmin(child_cost[hit])]
            trail.append((parent, cell, e))
            return _unwind(trail, best, g, state, offsets, two_feet, expanded)
        # Plans with both feet in the same cells are merged, the cheapest kept; the rest go
        # nearest the goal first.
        key = np.floor(child_feet / cfg.resolution).astype(np.int64)
        order = np.lexsort((child_cost, *key.T[::-1]))
        same = np.all(key[order][1:] == key[order][:-1], axis=1)
        keep = order[np.concatenate([[True], ~same])]
        keep = keep[np.lexsort((child_cost[keep], dist[keep]))]
        if cfg.beam is not None:
            keep = keep[: cfg.beam]
        trail.append((parent[keep], cell[keep], e[keep]))
        if depth < cfg.max_steps:
            states = model.next_states(states[parent[keep]], cell[keep])
        feet, cost = child_feet[keep], child_cost[keep]
    where = ", ".join(f"{v:.3g}" for v in goal)
    raise NoPath(f"no plan of at most {cfg.max_steps} steps reaches ({where}) over {len(footholds)} footholds")


def _unwind(trail, index, grid, state, offsets, two_feet, expanded) -> PlanResult:
    cells, errors = [], []
    for parent, cell, e in reversed(trail):
        cells.append(int(cell[index]))
        errors.append(float(e[index]))
        index = parent[index]
    cells.reverse()
    errors.reverse()
    steps = offsets[cells]
    targets = np.asarray(state.stance_xy, dtype=np.float64) + np.cumsum(steps, axis=0)
    other = np.asarray(state.other_xy, dtype=np.float64) + np.cumsum(steps, axis=0) if two_feet else np.zeros((0, 2))
    cmd = grid.cell_commands()[cells]
    return PlanResult(
        [(float(L), float(t)) for L, t in cmd], cells, targets, np.array(errors), expanded, other
    )


def plan(
    state: TouchdownState, goal, footholds: Footholds, model: StepModel, cfg: PlannerCfg | None = None
) -> list[tuple[float, float]]:
    """Polar commands (L, theta) of the fewest-step plan to ``goal``; raises ``NoPath``."""
    return search(state, goal, footholds, model, cfg).commands
