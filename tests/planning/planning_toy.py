"""A hand-built step model with known linear dynamics, for tests that need exact answers."""

from __future__ import annotations

import numpy as np

from cassie_warp.td2td.grid import GridSpec


class LinearToyModel:
    """State s (42,): s[0:2] is the step the robot walks most easily. A command u (a cell's offset)
    has error ``norm(u - s[0:2])`` (``ord``: inf for a square reachable set, 2 for a disc), and the
    next state is linear, s' = A s + B u with s'[0:2] = u: the step taken becomes the easy one."""

    def __init__(self, grid: GridSpec | None = None, ord=np.inf, fixed: bool = False):
        self.grid = grid or GridSpec()
        self.ord, self.fixed = ord, fixed
        self.A = np.eye(42)
        self.B = np.zeros((42, 2))
        if not fixed:
            self.A[:2, :2] = 0.0
            self.B[:2, :2] = np.eye(2)
        self.calls = 0

    def errors(self, states: np.ndarray) -> np.ndarray:
        self.calls += 1
        s = np.asarray(states, dtype=np.float64).reshape(-1, 42)
        d = self.grid.cell_xy()[None] - s[:, None, :2]
        return np.linalg.norm(d, ord=self.ord, axis=-1) if self.ord != np.inf else np.abs(d).max(-1)

    def next_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        s = np.asarray(states, dtype=np.float64).reshape(-1, 42)
        u = self.grid.cell_xy()[np.asarray(cells)]
        return (s @ self.A.T + u @ self.B.T).astype(np.float32)

    # Both feet share the toy's dynamics: the other foot's easy step is the stance foot's last one.
    other_foot_states = next_states


def toy_state(step_xy) -> np.ndarray:
    s = np.zeros(42, dtype=np.float32)
    s[:2] = step_xy
    return s
