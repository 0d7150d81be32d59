"""Footstep planning over stepping stones with the TD2TD models (see docs/planning.md).

``plan(state, goal, footholds, model)`` searches the command grid for the fewest steps to a goal
with every step's predicted error under the margin of the stone it lands on;
``reachability.reachable_sets`` chains the models into k-step reachable sets; ``stones`` and
``terrain`` lay out seeded stepping-stone fields in Newton and C MuJoCo; ``execute`` walks them
with a re-planning controller or a baseline; ``evaluate`` scores it all. CLI: ``tasks/plan.py``.
"""

from cassie_warp.planning.footholds import Footholds
from cassie_warp.planning.models import LearnedStepModel, StepModel
from cassie_warp.planning.planner import NoPath, PlannerCfg, PlanResult, TouchdownState, plan, search

__all__ = [
    "Footholds",
    "LearnedStepModel",
    "NoPath",
    "PlanResult",
    "PlannerCfg",
    "StepModel",
    "TouchdownState",
    "plan",
    "search",
]
