"""k-step reachability: the touchdown targets a foot can reach in k steps of its own, with every
step's predicted error under the threshold, by chaining a step model.

Positions are heading-frame offsets from the stance foot's touchdown, the heading held fixed (the
planner's commands do not turn). A k-step target is a sum of k cell centres, so it lies on a
lattice of the grid's cell size: index (I, J) is the sum of the steps' cell indices, the point
``k * first_centre + (I, J) * cell_size``. Search nodes that reach the same lattice point with
the same last command are merged (keeping the one with the smallest worst step error): exact
when the state is a function of the last command, and a cap (``max_nodes``) bounds the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cassie_warp.planning.models import StepModel
from cassie_warp.td2td.grid import GridSpec
from cassie_warp.td2td.model import REACHABLE_ERROR


@dataclass
class ReachSet:
    """The lattice points reachable in ``steps`` steps."""

    grid: GridSpec
    steps: int
    mask: np.ndarray
    """(steps * (nx - 1) + 1, steps * (ny - 1) + 1) bool over the lattice."""

    def xy(self) -> np.ndarray:
        """(number reachable, 2) heading-frame offsets of the reachable points [m]."""
        i, j = np.nonzero(self.mask)
        return lattice_xy(self.grid, self.steps, i, j)

    @property
    def area(self) -> float:
        return float(self.mask.sum()) * self.grid.cell_area


def lattice_xy(grid: GridSpec, steps: int, i, j) -> np.ndarray:
    dx, dy = grid.cell_size
    x0, y0 = grid.x_centers()[0], grid.y_centers()[0]
    return np.stack([steps * x0 + dx * np.asarray(i), steps * y0 + dy * np.asarray(j)], -1)


def lattice_index(grid: GridSpec, steps: int, xy) -> tuple[np.ndarray, np.ndarray]:
    """Nearest lattice index (I, J) of heading-frame offsets (..., 2) after ``steps`` steps."""
    dx, dy = grid.cell_size
    xy = np.asarray(xy, dtype=np.float64)
    i = np.rint((xy[..., 0] - steps * grid.x_centers()[0]) / dx).astype(np.int64)
    j = np.rint((xy[..., 1] - steps * grid.y_centers()[0]) / dy).astype(np.int64)
    return i, j


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two boolean masks; 1 when both are empty."""
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def reachable_sets(
    model: StepModel, state, steps: int, threshold: float = REACHABLE_ERROR, max_nodes: int = 20000
) -> list[ReachSet]:
    """The 1- to ``steps``-step reachable sets from one touchdown state (42,)."""
    g = model.grid
    ci, cj = g.cell_ij(np.arange(g.num_cells))
    states = np.asarray(state, dtype=np.float32).reshape(1, -1)
    pos = np.zeros((1, 2), dtype=np.int64)  # lattice index of each node
    worst = np.zeros(1)  # each node's worst step error so far
    out = []
    for k in range(1, steps + 1):
        err = model.errors(states)
        parent, cell = np.nonzero(err < threshold)
        child_pos = pos[parent] + np.stack([ci[cell], cj[cell]], -1)
        child_worst = np.maximum(worst[parent], err[parent, cell])
        mask = np.zeros((k * (g.nx - 1) + 1, k * (g.ny - 1) + 1), dtype=bool)
        mask[child_pos[:, 0], child_pos[:, 1]] = True
        out.append(ReachSet(g, k, mask))
        if k == steps or len(parent) == 0:
            break
        # Merge nodes at one lattice point with one last command, best first; then cap.
        key = (child_pos[:, 0] * (mask.shape[1]) + child_pos[:, 1]) * g.num_cells + cell
        order = np.lexsort((child_worst, key))
        first = np.ones(len(order), dtype=bool)
        first[1:] = key[order][1:] != key[order][:-1]
        keep = order[first]
        keep = keep[np.argsort(child_worst[keep], kind="stable")[:max_nodes]]
        states = model.next_states(states[parent[keep]], cell[keep])
        pos, worst = child_pos[keep], child_worst[keep]
    while len(out) < steps:
        k = len(out) + 1
        out.append(ReachSet(g, k, np.zeros((k * (g.nx - 1) + 1, k * (g.ny - 1) + 1), dtype=bool)))
    return out
