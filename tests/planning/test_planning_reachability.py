"""Chaining a step model: with known linear dynamics the k-step reachable set is analytic."""

import numpy as np
import pytest
from planning_toy import LinearToyModel, toy_state

from cassie_warp.planning.reachability import lattice_index, lattice_xy, reachable_sets
from cassie_warp.td2td.grid import GridSpec

# An easy step at cell (14, 15), x = 0.125 m, y = 0.025 m: a lattice point, so the sets are exact.
EASY = (0.125, 0.025)
# 2.5 cells: a step may move at most m = 2 cells from the last one in each axis (error = L-inf
# distance of 0.10 m < 0.125 m, and 0.15 m is over).
THRESHOLD = 0.125
M = 2


@pytest.mark.parametrize("steps", [1, 2, 3])
def test_chained_square_sets_match_the_analytic_minkowski_sum(steps):
    g = GridSpec()
    sets = reachable_sets(LinearToyModel(g), toy_state(EASY), steps, threshold=THRESHOLD)
    assert [s.steps for s in sets] == list(range(1, steps + 1))
    for k, s in enumerate(sets, start=1):
        # Step i is u_i = u_{i-1} + d_i (u_0 the easy step, |d_i| <= m cells per axis), so the
        # target sum_i u_i = k u_0 + sum_j (k - j + 1) d_j: per axis every integer offset within
        # m k (k + 1) / 2 cells of k u_0 (the weights 1..k make the sums contiguous).
        half = M * k * (k + 1) // 2
        ci, cj = lattice_index(g, k, np.multiply(k, EASY))
        expected = np.zeros_like(s.mask)
        expected[ci - half : ci + half + 1, cj - half : cj + half + 1] = True
        np.testing.assert_array_equal(s.mask, expected)
        assert np.isclose(s.area, (2 * half + 1) ** 2 * g.cell_area)


def test_chained_disc_sets_grow_by_the_minkowski_radius():
    # Euclidean errors: one step reaches a disc of radius r around the easy step, and k steps a
    # disc of radius r k (k + 1) / 2 around k times it (a sum of discs), up to the lattice.
    g = GridSpec()
    r = 0.12
    sets = reachable_sets(LinearToyModel(g, ord=2), toy_state(EASY), 3, threshold=r)
    for k, s in enumerate(sets, start=1):
        d = np.linalg.norm(s.xy() - np.multiply(k, EASY), axis=1)
        radius = r * k * (k + 1) / 2
        assert d.max() < radius
        i, j = np.meshgrid(np.arange(s.mask.shape[0]), np.arange(s.mask.shape[1]), indexing="ij")
        dist = np.linalg.norm(lattice_xy(g, k, i, j) - np.multiply(k, EASY), axis=-1)
        # Every lattice point well inside the disc is reached (rounding to cells costs < 1 cell a step).
        assert s.mask[dist < radius - k * g.cell_size[0]].all()


def test_no_reachable_command_gives_empty_sets():
    sets = reachable_sets(LinearToyModel(), toy_state(EASY), 3, threshold=0.0)
    assert len(sets) == 3 and not any(s.mask.any() for s in sets)
