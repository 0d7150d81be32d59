"""The footstep planner on small fields with a toy model: the known shortest path, and no path."""

from collections import deque
from dataclasses import replace

import numpy as np
import pytest
from planning_toy import LinearToyModel, toy_state

from cassie_warp.planning.footholds import Footholds
from cassie_warp.planning.planner import NoPath, PlannerCfg, TouchdownState, plan, search
from cassie_warp.td2td.grid import GridSpec

# State-independent toy: the easy step is the cell at (0.325, 0.025) m; errors are L-inf distances
# from it, so commands within 0.1 m of it per axis have errors 0, 0.05 or 0.1 m (< 0.125).
EASY = (0.325, 0.025)
CFG = PlannerCfg(threshold=0.125, beam=None, goal_radius=0.01, max_steps=8, max_length=None, max_change=None)
STANCE = np.array([-0.025, -0.025])


def line(start, steps, half=0.06):
    """Stones at ``start`` + k easy steps, k = 1..steps."""
    return [square(*(np.asarray(start) + k * np.asarray(EASY)), half) for k in range(1, steps + 1)]


def square(x, y, half):
    return [x, y, half, half]


def toy():
    return LinearToyModel(GridSpec(), fixed=True)


def test_planner_finds_the_one_shortest_path():
    # Stones one easy step (0.33 m) apart, half size 0.06 m: from each stone only the next one's
    # centre is a target whose error (0 m) is below its margin (0.06 m; a cell off centre the error
    # is 0.05 m and the margin 0.01 m), and skipping a stone (0.65 m) is out of reach (0.425 m).
    stones = [square(*STANCE, 0.06)] + line(STANCE, 4)
    goal = STANCE + 4 * np.asarray(EASY)
    state = TouchdownState(toy_state(EASY), STANCE)
    result = search(state, goal, Footholds(stones), toy(), CFG)
    np.testing.assert_allclose(result.targets, [s[:2] for s in stones[1:]], atol=1e-9)
    np.testing.assert_allclose(result.errors, 0.0, atol=1e-6)
    np.testing.assert_allclose(result.commands, [(np.hypot(*EASY), np.arctan2(EASY[1], EASY[0]))] * 4, atol=1e-9)
    assert plan(state, goal, Footholds(stones), toy(), CFG) == result.commands


def test_planner_reports_no_path_across_a_missing_stone():
    stones = [square(*STANCE, 0.06)] + line(STANCE, 4)
    del stones[2]
    with pytest.raises(NoPath):
        plan(TouchdownState(toy_state(EASY), STANCE), stones[-1][:2], Footholds(stones), toy(), CFG)


def test_a_search_without_a_plan_keeps_its_deepest_safe_plan():
    from types import SimpleNamespace

    from cassie_warp.planning.execute import NO_SAFE_STEP, PARTIAL_PLAN, PlannerController

    class Fallback:
        last_choice, last_error = NO_SAFE_STEP, 0.2

        def __call__(self, *args):
            return 9.0, 9.0

    # The third stone is missing: two safe steps onto stones 1 and 2, then nothing reaches on.
    stones = [square(*STANCE, 0.06)] + line(STANCE, 4)
    del stones[3]
    state = TouchdownState(toy_state(EASY), STANCE)
    with pytest.raises(NoPath) as e:
        search(state, stones[-1][:2], Footholds(stones), toy(), CFG)
    np.testing.assert_allclose(e.value.partial.targets, [s[:2] for s in stones[1:3]], atol=1e-9)
    # Without a safe first step there is nothing to keep.
    with pytest.raises(NoPath) as e:
        search(state, stones[-1][:2], Footholds([stones[0], stones[-1]]), toy(), CFG)
    assert e.value.partial is None
    # The controller walks the partial plan's first step only when asked to; else greedy's.
    field = SimpleNamespace(goal=stones[-1][:2], footholds=lambda: Footholds(stones))
    first = (np.hypot(*EASY), np.arctan2(EASY[1], EASY[0]))
    for partial, expected, choice in ((True, first, PARTIAL_PLAN), (False, (9.0, 9.0), NO_SAFE_STEP)):
        ctl = PlannerController(toy(), replace(CFG, partial_plans=partial))
        ctl.greedy = Fallback()
        np.testing.assert_allclose(ctl(0, state, field), expected, atol=1e-9)
        assert ctl.no_path == {0: 1} and ctl.last_choice == choice
        # The prediction of the command walked: the partial plan's first step (0 at the easy step), or the fallback's.
        assert ctl.last_error == pytest.approx(0.0 if partial else 0.2, abs=1e-6)


def test_the_controller_counts_searches_without_a_plan_per_world():
    from types import SimpleNamespace

    from cassie_warp.planning.execute import PlannerController

    full = line(STANCE, 4)
    gapped = [s for i, s in enumerate(full) if i != 1]
    start = square(*STANCE, 0.06)
    goal = full[-1][:2]
    fields = {w: SimpleNamespace(goal=goal, footholds=lambda s=stones: Footholds([start] + s)) for w, stones in ((0, full), (3, gapped), (5, gapped))}
    ctl = PlannerController(toy(), CFG)
    state = TouchdownState(toy_state(EASY), STANCE)
    for w in (0, 3, 3, 5, 0):
        command = ctl(w, state, fields[w])
        assert np.all(np.isfinite(command))
    assert ctl.no_path == {3: 2, 5: 1}
    assert len(ctl.plans[0]) == 2 and 3 not in ctl.plans


def test_the_other_foot_needs_stones_too():
    # The left foot's own row is complete, but the right foot's row misses its second stone.
    lf, rf = np.array([-0.025, 0.175]), np.array([-0.025, -0.175])
    left, right = [square(*lf, 0.06)] + line(lf, 3), [square(*rf, 0.06)] + line(rf, 3)
    missing = right.pop(2)
    state = TouchdownState(toy_state(EASY), lf, other_xy=rf)
    goal = lf + 3 * np.asarray(EASY)
    for rule in ("same_command", "alternate"):
        cfg = replace(CFG, other_foot=rule)
        with pytest.raises(NoPath):
            plan(state, goal, Footholds(left + right), toy(), cfg)
    cfg = replace(CFG, other_foot="same_command")
    result = search(state, goal, Footholds(left + right + [missing]), toy(), cfg)
    assert len(result.commands) == 3
    np.testing.assert_allclose(result.other_targets[-1], rf + 3 * np.asarray(EASY), atol=1e-9)
    # Ignoring the other foot, its row does not matter.
    assert len(search(state, goal, Footholds(left + right), toy(), replace(CFG, other_foot="ignore")).commands) == 3


def test_alternate_plans_give_each_foot_its_own_steps_from_its_pending_target():
    # The right foot swings towards a stone ahead (its target); from where it stands now, the
    # stance foot's command would put it in the pit. Alternating, each foot steps from its own
    # stone; repeating the stance foot's command, no plan exists.
    lf, rf = np.array([-0.025, 0.175]), np.array([-0.025, -0.175])
    r_target = rf + np.asarray(EASY) + [0.0, -0.1]
    left = [square(*lf, 0.06)] + line(lf, 3)
    right = [square(*r_target, 0.06)] + line(r_target, 3)
    fh = Footholds(left + right)
    state = TouchdownState(toy_state(EASY), lf, other_xy=rf, other_target=r_target)
    goal = lf + 3 * np.asarray(EASY)
    result = search(state, goal, fh, toy(), replace(CFG, other_foot="alternate"))
    # Touchdowns: left 1, right 1, left 2, right 2, left 3 (the goal).
    np.testing.assert_array_equal(result.feet, [0, 1, 0, 1, 0])
    e = np.asarray(EASY)
    np.testing.assert_allclose(result.targets, [lf + e, r_target + e, lf + 2 * e, r_target + 2 * e, lf + 3 * e], atol=1e-9)
    assert len(result.commands) == 5 and len(result.other_targets) == 0
    with pytest.raises(NoPath):
        search(state, goal, fh, toy(), replace(CFG, other_foot="same_command"))


def test_bad_planner_settings_are_refused():
    state = TouchdownState(toy_state(EASY), STANCE)
    bad_settings = (
        dict(other_foot="both"),
        dict(max_steps=0),
        dict(beam=0),
        dict(threshold=0.0),
        dict(error_scale=0.0),
        dict(min_margin=-0.01),
        dict(change_weight=-1.0),
    )
    for bad in bad_settings:
        with pytest.raises(ValueError):
            search(state, [1.0, 0.0], Footholds([square(*STANCE, 0.06)]), toy(), replace(CFG, **bad))


def bfs_steps(stones: Footholds, model, start, goal, cfg) -> int | None:
    """Fewest steps by breadth-first search over the lattice targets (an independent oracle)."""
    off = model.grid.cell_xy()
    err = model.errors(toy_state(EASY)[None])[0]
    ok_cells = err < cfg.threshold
    seen = {tuple(np.round(start, 6))}
    queue = deque([(np.asarray(start), 0)])
    while queue:
        p, d = queue.popleft()
        if d == cfg.max_steps:
            continue
        land = p + off
        ok = ok_cells & (err < stones.margin(land))
        for q in land[ok]:
            if np.linalg.norm(q - goal) <= cfg.goal_radius:
                return d + 1
            k = tuple(np.round(q, 6))
            if k not in seen:
                seen.add(k)
                queue.append((q, d + 1))
    return None


@pytest.mark.parametrize("seed", range(8))
def test_planner_matches_breadth_first_search_on_random_fields(seed):
    rng = np.random.default_rng(seed)
    # Stones on a 0.15 m lattice, a third missing, between the start and a goal stone 1.2 m ahead.
    xs, ys = np.arange(0.15, 1.1, 0.15), np.arange(-0.3, 0.31, 0.15)
    stones = [square(x, y, 0.06) for x in xs for y in ys if rng.random() > 0.35]
    goal = np.array([1.2, 0.0])
    fh = Footholds([square(*STANCE, 0.06), square(*goal, 0.06)] + stones)
    state = TouchdownState(toy_state(EASY), STANCE)
    # A goal radius that targets on either parity of the 0.05 m lattice can meet.
    cfg = PlannerCfg(
        threshold=0.125, beam=None, goal_radius=0.04, max_steps=8, max_length=None, max_change=None, margin_resolution=None
    )
    expected = bfs_steps(fh, toy(), STANCE, goal, cfg)
    if expected is None:
        with pytest.raises(NoPath):
            plan(state, goal, fh, toy(), cfg)
    else:
        result = search(state, goal, fh, toy(), cfg)
        assert len(result.commands) == expected
        assert np.all(fh.margin(result.targets) > result.errors)


def test_margins_looked_up_on_a_raster_are_conservative_and_close():
    from cassie_warp.planning.stones import StoneFieldCfg, field_layout

    fh = field_layout(StoneFieldCfg(density=0.7), seed=3, world=0).footholds()
    raster = fh.rasterized(0.01)
    assert fh.rasterized(0.01) is raster
    rng = np.random.default_rng(0)
    xy = rng.uniform([-1.0, -1.2], [4.5, 1.2], size=(20000, 2))
    exact, looked_up = fh.margin(xy), raster.margin(xy)
    on_raster = np.all((xy > raster.origin) & (xy < raster.origin + 0.01 * (np.array(raster.values.shape) - 1)), -1)
    assert np.all(looked_up <= exact + 1e-12)
    assert np.all(exact[on_raster] - looked_up[on_raster] <= 0.01 * np.sqrt(2) + 1e-12)
    # Far off the raster every point is in the pit.
    assert np.all(looked_up[~on_raster] < 0) and np.all(exact[~on_raster] < 0)


def test_raster_and_exact_margins_plan_alike_on_the_toy():
    stones = [square(*STANCE, 0.06)] + line(STANCE, 4)
    goal = STANCE + 4 * np.asarray(EASY)
    state = TouchdownState(toy_state(EASY), STANCE)
    exact = search(state, goal, Footholds(stones), toy(), replace(CFG, margin_resolution=None))
    raster = search(state, goal, Footholds(stones), toy(), replace(CFG, margin_resolution=0.005))
    assert exact.cells == raster.cells


def test_commands_far_from_the_walked_one_are_not_taken():
    from cassie_warp.planning.planner import first_step_cells

    # The toy walks nothing (observed command 0): its easy step is 0.33 m from it.
    stones = [square(*STANCE, 0.06)] + line(STANCE, 2)
    goal = STANCE + 2 * np.asarray(EASY)
    state = TouchdownState(toy_state(EASY), STANCE)
    with pytest.raises(NoPath):
        search(state, goal, Footholds(stones), toy(), replace(CFG, max_change=0.3))
    assert len(search(state, goal, Footholds(stones), toy(), replace(CFG, max_change=0.35)).commands) == 2
    _, land, reach, _ = first_step_cells(state, Footholds(stones), toy(), replace(CFG, max_change=0.25))
    assert reach.any() and np.all(np.linalg.norm(land[reach] - STANCE, axis=1) <= 0.25 + 1e-9)


def test_the_fallback_without_a_safe_command_can_keep_to_the_limits():
    from types import SimpleNamespace

    from cassie_warp.planning.execute import GreedyController

    # One stone 0.6 m ahead, none of whose cells the toy lands within its margin: no command is
    # safe. By margin less error the best cells lie at the toy's easy step, 0.33 m from the walked
    # command (0), past max_change 0.2 m; kept to the limits, the choice stays within 0.2 m.
    field = SimpleNamespace(footholds=lambda: Footholds([square(STANCE[0] + 0.6, STANCE[1], 0.1)]), goal=STANCE + (1.0, 0.0))
    state = TouchdownState(toy_state(EASY), STANCE)
    cfg = replace(CFG, threshold=1.0, max_change=0.2)
    assert cfg.fallback_within_limits
    L, _ = GreedyController(toy(), cfg)(0, state, field)
    assert 0.1 < L <= 0.2 + 1e-9
    L, _ = GreedyController(toy(), replace(cfg, fallback_within_limits=False))(0, state, field)
    assert L > 0.3
    # With no command within the limits at all, the choice is the unrestricted one.
    tiny = replace(cfg, max_change=0.001)
    assert GreedyController(toy(), tiny)(0, state, field) == GreedyController(toy(), replace(tiny, fallback_within_limits=False))(0, state, field)
    # Ranked by margin alone, the unrestricted choice lands on the stone, its large error notwithstanding.
    anywhere = replace(cfg, fallback_within_limits=False, fallback_rule="margin")
    L, theta = GreedyController(toy(), anywhere)(0, state, field)
    target = STANCE + L * np.array([np.cos(theta), np.sin(theta)])
    assert field.footholds().margin(target[None])[0] > 0.05
    with pytest.raises(ValueError):
        search(state, field.goal, field.footholds(), toy(), replace(cfg, fallback_rule="nearest"))


@pytest.mark.parametrize("setting", ["safety", "min_margin"])
def test_a_safety_allowance_or_a_least_margin_refuses_targets_near_an_edge(setting):
    # Centre landings have error 0 and margin 0.06 m: allowed under 0.05 m of safety or of least
    # margin (whatever the error), not 0.07 m.
    stones = [square(*STANCE, 0.06)] + line(STANCE, 2)
    goal = STANCE + 2 * np.asarray(EASY)
    state = TouchdownState(toy_state(EASY), STANCE)
    exact = replace(CFG, margin_resolution=None)
    assert len(search(state, goal, Footholds(stones), toy(), replace(exact, **{setting: 0.05})).commands) == 2
    with pytest.raises(NoPath):
        search(state, goal, Footholds(stones), toy(), replace(exact, **{setting: 0.07}))


def test_a_scaled_error_lets_steps_through_that_the_map_calls_too_wide():
    from cassie_warp.planning.planner import first_step_cells

    # The stone's centre is the cell 0.1 m past the easy step (error 0.1 m) with margin 0.06 m.
    centre = STANCE + np.asarray(EASY) + (0.1, 0.0)
    fh = Footholds([square(*centre, 0.06)])
    state = TouchdownState(toy_state(EASY), STANCE)
    exact = replace(CFG, margin_resolution=None)
    _, land, _, safe = first_step_cells(state, fh, toy(), exact)
    _, _, _, scaled = first_step_cells(state, fh, toy(), replace(exact, error_scale=0.5))
    at_centre = int(np.argmin(np.linalg.norm(land - centre, axis=1)))
    assert not safe[at_centre] and scaled[at_centre]
    assert np.all(scaled[safe]) and scaled.sum() > safe.sum()


def test_alternate_steps_keep_each_foot_on_its_own_side():
    from cassie_warp.planning.planner import first_step_cells

    lf, rf = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    fh = Footholds([[1.0, 0.0, 2.0, 2.0]])
    cfg = replace(CFG, threshold=1.0, other_foot="alternate", min_width=0.1)
    # The left foot steps no closer than 0.1 m to the right foot's side, the right foot likewise.
    _, land, reach, _ = first_step_cells(TouchdownState(toy_state(EASY), lf, other_xy=rf), fh, toy(), cfg)
    assert reach.any() and np.all(land[reach, 1] >= 0.0 - 1e-9)
    _, land, reach, _ = first_step_cells(TouchdownState(toy_state(EASY), rf, other_xy=lf), fh, toy(), cfg)
    assert reach.any() and np.all(land[reach, 1] <= 0.0 + 1e-9)
    _, land, reach, _ = first_step_cells(
        TouchdownState(toy_state(EASY), lf, other_xy=rf), fh, toy(), replace(cfg, min_width=None)
    )
    assert np.any(land[reach, 1] < -0.05)
    # Along a plan the sides alternate with the feet.
    state = TouchdownState(toy_state(EASY), lf, other_xy=rf)
    result = search(state, [1.4, 0.0], fh, LinearToyModel(GridSpec()), replace(cfg, threshold=0.125, goal_radius=0.2))
    prev = {0: lf, 1: rf}
    for target, foot in zip(result.targets, result.feet):
        other = prev[1 - foot]
        assert (1 if foot == 0 else -1) * (target[1] - other[1]) >= 0.1 - 1e-9
        prev[foot] = target


def test_a_width_limit_keeps_stances_narrow_along_the_plan():
    from cassie_warp.planning.planner import first_step_cells

    lf, rf = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    fh = Footholds([[1.0, 0.0, 2.0, 2.0]])
    cfg = replace(CFG, threshold=1.0, other_foot="alternate", min_width=0.1, max_width=0.3)
    wide = replace(cfg, max_width=None)
    state = TouchdownState(toy_state(EASY), lf, other_xy=rf)
    _, land, reach, _ = first_step_cells(state, fh, toy(), cfg)
    assert reach.any() and np.all(land[reach, 1] - rf[1] <= 0.3 + 1e-9)
    _, land_wide, reach_wide, _ = first_step_cells(state, fh, toy(), wide)
    assert np.any(land_wide[reach_wide, 1] - rf[1] > 0.35)
    result = search(state, [1.4, 0.0], fh, LinearToyModel(GridSpec()), replace(cfg, threshold=0.125, goal_radius=0.2))
    prev = {0: lf, 1: rf}
    for target, foot in zip(result.targets, result.feet):
        width = (1 if foot == 0 else -1) * (target[1] - prev[1 - foot][1])
        assert 0.1 - 1e-9 <= width <= 0.3 + 1e-9
        prev[foot] = target
    with pytest.raises(ValueError, match="max_width"):
        replace(cfg, max_width=0.05).validate()


class ConcaveModel:
    """Errors growing as the square root of the step, so that of two plans with the same total a
    short and a long step cost less than two equal steps; after a step over 0.5 m every error is
    0.01 m larger (state entry 2), so the short step first is the cheaper order."""

    grid = GridSpec()

    def errors(self, states):
        s = np.asarray(states, dtype=np.float64).reshape(-1, 42)
        return 0.1 * np.sqrt(np.linalg.norm(self.grid.cell_xy(), axis=1))[None] + s[:, 2:3]

    def next_states(self, states, cells):
        s = np.array(states, dtype=np.float32).reshape(-1, 42)
        s[:, 2] = 0.01 * (np.linalg.norm(self.grid.cell_xy()[np.asarray(cells)], axis=1) > 0.5)
        return s

    other_foot_states = next_states


def test_progress_weight_prefers_plans_that_get_closer_early():
    # The goal is two steps away; a short and a long step cost the least, in either order.
    field = Footholds([[0.6, 0.0, 1.0, 1.0]])
    state = TouchdownState(toy_state(EASY), np.zeros(2))
    cfg = replace(CFG, threshold=0.125, goal_radius=0.06, max_steps=2, margin_resolution=None)
    by_error = search(state, [1.2, 0.0], field, ConcaveModel(), cfg)
    assert len(by_error.commands) == 2 and by_error.targets[0, 0] < 0.4
    early = search(state, [1.2, 0.0], field, ConcaveModel(), replace(cfg, progress_weight=0.05))
    assert len(early.commands) == 2 and early.targets[0, 0] > 0.8


def test_slack_weight_prefers_landings_near_a_stones_centre():
    # One step to a goal platform 0.5 m ahead: any landing within 0.2 m of its centre ends the plan.
    # By error alone the shortest step wins; weighing slack, one nearer the platform's centre.
    goal = np.array([0.5, 0.0])
    field = Footholds([[0.0, 0.0, 0.1, 0.1], [0.55, 0.0, 0.15, 0.3]])
    state = TouchdownState(toy_state(EASY), np.zeros(2))
    cfg = replace(CFG, threshold=0.125, goal_radius=0.2, max_steps=1, margin_resolution=None)
    by_error = search(state, goal, field, ConcaveModel(), cfg)
    by_slack = search(state, goal, field, ConcaveModel(), replace(cfg, slack_weight=1.0))
    assert field.margin(by_slack.targets)[0] > field.margin(by_error.targets)[0] + 0.05


def test_change_weight_prefers_steps_near_the_walked_command():
    # One step onto a goal platform: by error alone the toy's easy step (0.33 m) wins; weighing
    # the change from the command the state walks (0.5 m straight ahead), a step near that one.
    from cassie_warp.planning.models import WALKED_COMMAND

    goal = np.array([0.45, 0.0])
    field = Footholds([[0.0, 0.0, 0.1, 0.1], [0.5, 0.0, 0.3, 0.3]])
    obs = toy_state(EASY)
    obs[WALKED_COMMAND] = (0.5, 0.0)
    state = TouchdownState(obs, np.zeros(2))
    cfg = replace(CFG, threshold=0.3, goal_radius=0.2, max_steps=1, margin_resolution=None)
    by_error = search(state, goal, field, toy(), cfg).targets[0]
    by_change = search(state, goal, field, toy(), replace(cfg, change_weight=10.0)).targets[0]
    walked = np.array([0.5, 0.0])
    assert np.linalg.norm(by_error - EASY) < 0.03
    assert np.linalg.norm(by_change - walked) < 0.04 < np.linalg.norm(by_error - walked)


class ShortToy(LinearToyModel):
    """The fixed toy whose every step lands 0.05 m short of its target, and a miss model that
    knows it (aiming off halves each step's error)."""

    MISS = np.array([-0.05, 0.0])

    def misses(self, states):
        n, cells = len(np.asarray(states).reshape(-1, 42)), self.grid.num_cells
        return np.broadcast_to(self.MISS, (n, cells, 2)).copy(), np.full(cells, 0.5)


def test_aiming_off_plans_the_predicted_landings_onto_the_stones():
    # Stones of half size 0.04 m one easy step apart: walked at their centres, the short steps
    # would land 0.05 m short, off them. Aimed off, each command goes 0.05 m further (error 0.05 m,
    # halved to 0.025 m, under the centre's 0.04 m margin) and the planned landings are the centres.
    stones = [square(*STANCE, 0.04)] + line(STANCE, 3, half=0.04)
    goal = STANCE + 3 * np.asarray(EASY)
    state = TouchdownState(toy_state(EASY), STANCE)
    model = ShortToy(GridSpec(), fixed=True)
    walked = search(state, goal, Footholds(stones), model, CFG)
    np.testing.assert_allclose(walked.commands, [(np.hypot(*EASY), np.arctan2(EASY[1], EASY[0]))] * 3, atol=1e-9)
    aimed = search(state, goal, Footholds(stones), model, replace(CFG, aim_off=True))
    np.testing.assert_allclose(aimed.targets, [s[:2] for s in stones[1:]], atol=1e-9)
    far = np.asarray(EASY) - ShortToy.MISS
    np.testing.assert_allclose(aimed.commands, [(np.hypot(*far), np.arctan2(far[1], far[0]))] * 3, atol=1e-9)
    np.testing.assert_allclose(aimed.errors, 0.05, atol=1e-6)


def test_aimed_first_step_landings_turn_with_the_heading():
    from cassie_warp.planning.planner import first_step_cells
    from cassie_warp.td2td.grid import rotate

    heading = np.pi / 2
    model = ShortToy(GridSpec(), fixed=True)
    state = TouchdownState(toy_state(EASY), STANCE, heading=heading)
    fh = Footholds([square(0.0, 0.3, 0.1)])
    _, land, _, _ = first_step_cells(state, fh, model, CFG)
    _, aimed, _, _ = first_step_cells(state, fh, model, replace(CFG, aim_off=True))
    np.testing.assert_allclose(aimed - land, np.broadcast_to(rotate(ShortToy.MISS, heading), land.shape), atol=1e-12)


def test_min_length_keeps_short_commands_out_once_walking():
    from cassie_warp.planning.models import WALKED_COMMAND
    from cassie_warp.planning.planner import first_step_cells

    fh = Footholds([[1.0, 0.0, 2.0, 2.0]])
    cfg = replace(CFG, threshold=1.0, min_length=0.3)
    lengths = GridSpec().cell_commands()[:, 0]
    walking, standing = toy_state(EASY), toy_state(EASY)
    walking[WALKED_COMMAND] = (0.4, 0.0)
    standing[WALKED_COMMAND] = (0.1, 0.0)
    _, _, reach, _ = first_step_cells(TouchdownState(walking, STANCE), fh, toy(), cfg)
    assert reach.any() and lengths[reach].min() >= 0.3
    # From a shorter walked command the limit is that command's length, so a walk can start.
    _, _, reach, _ = first_step_cells(TouchdownState(standing, STANCE), fh, toy(), cfg)
    assert lengths[reach].min() < 0.3 and lengths[reach].min() >= 0.1
    _, _, reach, _ = first_step_cells(TouchdownState(walking, STANCE), fh, toy(), replace(cfg, min_length=0.0))
    assert lengths[reach].min() < 0.3
    result = search(TouchdownState(walking, STANCE), [1.4, 0.0], fh, toy(), replace(cfg, threshold=0.125, goal_radius=0.2))
    assert all(L >= 0.3 for L, _ in result.commands)
    with pytest.raises(ValueError, match="min_length"):
        replace(cfg, min_length=0.9, max_length=0.8).validate()
