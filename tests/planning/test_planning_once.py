"""``plan.py once`` draws the field and the first step's reachable cells, with a plan or without one."""

import numpy as np
from planning_toy import LinearToyModel, toy_state

from cassie_warp.planning import once
from cassie_warp.planning.planner import PlannerCfg, TouchdownState
from cassie_warp.planning.stones import StoneFieldCfg, field_layout
from cassie_warp.td2td.grid import GridSpec

# The toy's easy step is the cell at (0.325, 0.025) m; with errors the L-inf distance from it and
# a threshold of 0.125 m, the 5 x 5 cells around it are reachable.
EASY = (0.325, 0.025)
CFG = PlannerCfg(threshold=0.125, beam=None, max_steps=4, max_change=None)


def lines(fig) -> dict:
    return {line.get_label(): line.get_xydata() for line in fig.axes[0].get_lines()}


def test_no_plan_still_draws_the_field_and_the_reachable_cells():
    # No stones at all: every first step from the start platform's front lands in the pit.
    fld = field_layout(StoneFieldCfg(density=0.0), seed=0, world=0)
    stance = np.array([0.2, 0.1])
    state = TouchdownState(toy_state(EASY), stance, 0.0)
    result, fig = once.plan_and_draw(state, fld, LinearToyModel(GridSpec(), fixed=True), CFG)
    assert result["path"] is False and "no plan of at most 4 touchdowns" in result["reason"]
    assert result["reachable_cells"] == 25 and result["reachable_on_stones"] == 0
    drawn = lines(fig)
    off = drawn["reachable first step, off the stones' margins"]
    assert len(off) == 25 and len(drawn["reachable first step, safe"]) == 0
    # Each drawn cell is a landing of a reachable step: within 0.1 m per axis of the easy step.
    assert np.abs(off - (stance + EASY)).max() <= 0.1 + 1e-9
    np.testing.assert_allclose(drawn["stance foot"], [stance])
    assert len(fig.axes[0].patches) == len(fld.boxes)  # every stone box, the missing ones dashed
    assert fig.axes[0].get_title().startswith("no plan: ")


def test_plan_once_saves_the_figure_without_a_plan(tmp_path, monkeypatch):
    import cassie_warp.planning.models as models
    import cassie_warp.td2td.dataset as dataset

    monkeypatch.setattr(dataset, "load_data", lambda path: {"obs": toy_state(EASY)[None], "foot": np.zeros(1, np.int8)})
    monkeypatch.setattr(models.LearnedStepModel, "load", lambda *a, **k: LinearToyModel(GridSpec(), fixed=True))
    cfg = once.PlanOnceCfg(stones=StoneFieldCfg(density=0.0), planner=CFG, out=tmp_path / "plots" / "plan.png")
    result = once.plan_once(cfg)
    assert result["path"] is False and result["reachable_cells"] == 25
    assert result["figure"] == str(cfg.out)
    assert cfg.out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_plan_is_drawn_with_its_reachable_cells():
    # A full field: the planner finds a way, and the first step has safe landings on the stones.
    fld = field_layout(StoneFieldCfg(density=1.0, gap=0.02), seed=0, world=0)
    state = TouchdownState(toy_state(EASY), np.array([0.2, 0.1]), 0.0)
    result, fig = once.plan_and_draw(state, fld, LinearToyModel(GridSpec(), fixed=True), PlannerCfg(threshold=0.125, max_change=None))
    assert result["path"] is True and result["reachable_on_stones"] > 0
    drawn = lines(fig)
    assert len(drawn["reachable first step, safe"]) == result["reachable_on_stones"]
    np.testing.assert_allclose(drawn["first plan (stance foot)"], result["targets"])
