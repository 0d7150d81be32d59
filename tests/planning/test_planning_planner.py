"""The footstep planner on small fields with a toy model: the known shortest path, and no path."""

from collections import deque

import numpy as np
import pytest
from planning_toy import LinearToyModel, toy_state

from cassie_warp.planning.footholds import Footholds
from cassie_warp.planning.planner import NoPath, PlannerCfg, TouchdownState, plan, search
from cassie_warp.td2td.grid import GridSpec

# State-independent toy: the easy step is the cell at (0.325, 0.025) m; errors are L-inf distances
# from it, so commands within 0.1 m of it per axis have errors 0, 0.05 or 0.1 m (< 0.125).
EASY = (0.325, 0.025)
CFG = PlannerCfg(threshold=0.125, beam=None, goal_radius=0.01, max_steps=8, max_length=None)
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


def test_the_other_foot_needs_stones_too():
    # The left foot's own row is complete, but the right foot's row misses its second stone.
    lf, rf = np.array([-0.025, 0.175]), np.array([-0.025, -0.175])
    left, right = [square(*lf, 0.06)] + line(lf, 3), [square(*rf, 0.06)] + line(rf, 3)
    missing = right.pop(2)
    state = TouchdownState(toy_state(EASY), lf, other_xy=rf)
    goal = lf + 3 * np.asarray(EASY)
    with pytest.raises(NoPath):
        plan(state, goal, Footholds(left + right), toy(), CFG)
    result = search(state, goal, Footholds(left + right + [missing]), toy(), CFG)
    assert len(result.commands) == 3
    np.testing.assert_allclose(result.other_targets[-1], rf + 3 * np.asarray(EASY), atol=1e-9)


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
    cfg = PlannerCfg(threshold=0.125, beam=None, goal_radius=0.04, max_steps=8, max_length=None)
    expected = bfs_steps(fh, toy(), STANCE, goal, cfg)
    if expected is None:
        with pytest.raises(NoPath):
            plan(state, goal, fh, toy(), cfg)
    else:
        result = search(state, goal, fh, toy(), cfg)
        assert len(result.commands) == expected
        assert np.all(fh.margin(result.targets) > result.errors)
