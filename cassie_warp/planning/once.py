"""One plan from a recorded touchdown state over a seeded field, printed and drawn (a quick look at
the planner with real models, no simulator needed)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cassie_warp.planning.planner import NoPath, PlannerCfg, TouchdownState, search
from cassie_warp.planning.stones import StoneFieldCfg, field_layout


@dataclass
class PlanOnceCfg:
    data: Path = Path("assets/td2td/sample_shard.npz")
    """TD2TD data holding touchdown states (a shard or a collection folder)."""
    index: int = 0
    """Which state of the data to plan from."""
    error_model: Path = Path("assets/td2td/td2td_model.pt")
    """The TD2TD error map."""
    state_model: Path | None = Path("assets/td2td/state_model.pt")
    """The TD2TD state model (None: one-step plans only)."""
    stones: StoneFieldCfg = field(default_factory=StoneFieldCfg)
    """The field."""
    seed: int = 0
    """Seed of the field (world 0)."""
    planner: PlannerCfg = field(default_factory=PlannerCfg)
    """Search settings."""
    out: Path | None = Path("runs/planning/plan.png")
    """Figure of the plan (None: none)."""


def plan_once(cfg: PlanOnceCfg) -> dict:
    from cassie_warp.planning.models import LearnedStepModel
    from cassie_warp.td2td.dataset import load_data

    data = load_data(cfg.data)
    model = LearnedStepModel.load(str(cfg.error_model), None if cfg.state_model is None else str(cfg.state_model))
    fld = field_layout(cfg.stones, cfg.seed, 0)
    # The recorded state stands at the start platform's front, its feet a hip width apart.
    stance = np.array([cfg.stones.start_x - 0.15, 0.1])
    state = TouchdownState(data["obs"][cfg.index], stance, 0.0, stance - [0.0, 0.2])
    try:
        result = search(state, fld.goal, fld.footholds(), model, cfg.planner)
    except NoPath as e:
        return {"path": False, "reason": str(e)}
    if cfg.out is not None:
        from cassie_warp.planning.plots import field_figure

        Path(cfg.out).parent.mkdir(parents=True, exist_ok=True)
        td = [(0, *p, *p) for p in result.targets]
        field_figure(fld, td, [result.targets], title="plan (no simulation)").savefig(cfg.out, dpi=130)
    return {
        "path": True,
        "commands": result.commands,
        "targets": result.targets.tolist(),
        "errors": result.errors.tolist(),
        "expanded": result.expanded,
    }
