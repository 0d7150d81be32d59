"""One plan from a recorded touchdown state over a seeded field, printed and drawn (a quick look at
the planner with real models, no simulator needed)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cassie_warp.planning.planner import NoPath, PlannerCfg, TouchdownState, first_step_cells, search
from cassie_warp.planning.stones import StoneFieldCfg, field_layout


@dataclass
class PlanOnceCfg:
    data: Path = Path("assets/td2td/sample_shard.npz")
    """TD2TD data holding touchdown states (a shard or a collection folder; default: the committed
    sample that `tasks/td2td.py package` wrote)."""
    index: int = 0
    """Which state of the data to plan from."""
    error_model: Path = Path("assets/td2td/td2td_model.pt")
    """The TD2TD error map (default: the committed one, written by `tasks/td2td.py package`)."""
    state_model: Path | None = None
    """A learned state model in place of walker states (with --walker-states None and
    --planner.other-foot same_command or ignore)."""
    walker_states: Path | None = Path("assets/td2td/walker_states.npz")
    """Recorded touchdown states the search chains (default: the committed ones; see
    `plan.py evaluate --help`). None: the state model, or with neither one-step plans."""
    miss_model: Path | None = None
    """The TD2TD miss model (`tasks/plan.py train-miss`) that --planner.aim-off needs."""
    stones: StoneFieldCfg = field(default_factory=StoneFieldCfg)
    """The field."""
    seed: int = 0
    """Seed of the field (world 0)."""
    planner: PlannerCfg = field(default_factory=PlannerCfg)
    """Search settings."""
    out: Path | None = Path("runs/planning/plan.png")
    """Figure of the field, the first step's reachable cells and the plan, drawn also when there is
    no plan (None: no figure)."""


def plan_once(cfg: PlanOnceCfg) -> dict:
    from cassie_warp.planning.models import LearnedStepModel
    from cassie_warp.td2td.dataset import load_data

    data = load_data(cfg.data)
    model = LearnedStepModel.load(
        str(cfg.error_model),
        None if cfg.state_model is None else str(cfg.state_model),
        walker_states=None if cfg.walker_states is None else str(cfg.walker_states),
        miss_model=None if cfg.miss_model is None else str(cfg.miss_model),
    )
    fld = field_layout(cfg.stones, cfg.seed, 0)
    # The recorded state stands at the start platform's front, its feet a hip width apart, the
    # stance foot on its own side (foot 0 is the left).
    side = 1.0 if data["foot"][cfg.index] == 0 else -1.0
    stance = np.array([cfg.stones.start_x - 0.15, 0.1 * side])
    state = TouchdownState(data["obs"][cfg.index], stance, 0.0, stance - [0.0, 0.2 * side])
    result, fig = plan_and_draw(state, fld, model, cfg.planner, draw=cfg.out is not None)
    if fig is not None:
        Path(cfg.out).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(cfg.out, dpi=130)
        result["figure"] = str(cfg.out)
    return result


def plan_and_draw(state: TouchdownState, fld, model, cfg: PlannerCfg, draw: bool = True):
    """The plan (or why there is none) and, with ``draw``, the figure: the field, the first step's
    reachable cells and the plan's targets. A search that finds nothing still shows where the
    first step could go, which is what tells a field too sparse from a model too pessimistic."""
    footholds = fld.footholds()
    _, land, reach, safe = first_step_cells(state, footholds, model, cfg)
    land, safe = land[reach], safe[reach]
    out = {"reachable_cells": int(len(land)), "reachable_on_stones": int(safe.sum())}
    try:
        result = search(state, fld.goal, footholds, model, cfg)
    except NoPath as e:
        result = None
        out = {"path": False, "reason": str(e), **out}
    else:
        out = {
            "path": True,
            "commands": result.commands,
            "targets": result.targets.tolist(),
            "errors": result.errors.tolist(),
            "expanded": result.expanded,
            **out,
        }
    if not draw:
        return out, None
    from cassie_warp.planning.plots import field_figure

    plans = [] if result is None else [result]
    title = "plan (no simulation)" if result is not None else f"no plan: {out['reason']}"
    fig = field_figure(fld, [], plans, title=title, reachable=(land, safe), stance=state.stance_xy)
    return out, fig
