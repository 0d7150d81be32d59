"""The step model a search chains: per touchdown state, each grid command's predicted step error,
and the state at the next touchdown of the same foot.

``LearnedStepModel`` pairs the TD2TD error map with a next-state predictor: the learned TD2TD
state model, or ``WalkerStates``, which looks the next state up among recorded walkers. Anything
with the same two methods and a ``grid`` works (the tests use a hand-built linear one).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from cassie_warp.kernels.observations import POLICY_OBS_LAYOUT
from cassie_warp.td2td.grid import GridSpec, polar_to_cartesian
from cassie_warp.td2td.model import TD2TDModel
from cassie_warp.td2td.state_model import StateModel


class StepModel(Protocol):
    grid: GridSpec

    def errors(self, states: np.ndarray) -> np.ndarray:
        """(B, 42) touchdown states -> (B, nx * ny) predicted step error [m] of each flat cell."""

    def next_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """(B, 42) states and (B,) flat cells -> (B, 42) states at the next touchdown."""


class LearnedStepModel:
    """The TD2TD error map and, for more than one step, the TD2TD state model."""

    def __init__(self, error_model: TD2TDModel, state_model: StateModel | WalkerStates | None = None):
        if state_model is not None and state_model.grid != error_model.grid:
            raise ValueError("the error map and the state model use different command grids")
        self.error_model, self.state_model, self.grid = error_model, state_model, error_model.grid

    @classmethod
    def load(
        cls, error_model: str, state_model: str | None = None, device: str = "cpu", walker_states: str | None = None
    ) -> LearnedStepModel:
        """``walker_states`` (TD2TD data) replaces the state model when given."""
        errors = TD2TDModel.load(error_model, device=device)
        if walker_states is not None:
            from cassie_warp.td2td.dataset import load_data

            return cls(errors, WalkerStates(load_data(walker_states)["obs"], errors.grid))
        return cls(errors, None if state_model is None else StateModel.load(state_model, device=device))

    def errors(self, states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32).reshape(-1, self.error_model.net.in_dim)
        return self.error_model.predict(states).reshape(len(states), -1)

    def next_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        if self.state_model is None:
            raise ValueError("looking more than one step ahead needs a state model (--state-model)")
        return self.state_model.predict(states, cells)


def _obs_slice(name: str) -> slice:
    start = 0
    for entry, size in POLICY_OBS_LAYOUT:
        if entry == name:
            return slice(start, start + size)
        start += size
    raise KeyError(name)


# The clock is (sin, cos) of the left leg's phase; the command (L, theta) is the one being walked.
_CLOCK_COS = _obs_slice("clock").start + 1
_COMMAND = _obs_slice("command")


class WalkerStates:
    """Next-touchdown states looked up among recorded touchdown states: for each step, the state
    of the recorded walker that touched down with the same foot and walks the command nearest the
    step's (in Cartesian offset). A chain of recorded states stays among the error map's inputs
    however long it is, where a state model learned from few transitions drifts out of them
    (docs/planning.md, "Results"). The lookup ignores the state it starts from: under a held
    command the policy's gait settles in a few steps."""

    def __init__(self, walker_obs: np.ndarray, grid: GridSpec, batch_size: int = 4096):
        obs = np.asarray(walker_obs, dtype=np.float32)
        if obs.ndim != 2 or len(obs) == 0:
            raise ValueError(f"walker states must be a non-empty (W, 42) array, got shape {obs.shape}")
        self.obs, self.grid, self.batch_size = obs, grid, batch_size
        self._xy = polar_to_cartesian(obs[:, _COMMAND])
        # The left leg's phase wraps at a left touchdown (cos near 1) and is half way at a right one.
        self._left = obs[:, _CLOCK_COS] > 0
        if self._left.all() or not self._left.any():
            raise ValueError("walker states must hold touchdowns of both feet")

    def predict(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32).reshape(-1, self.obs.shape[1])
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        if len(states) != len(cells):
            raise ValueError(f"{len(states)} states but {len(cells)} cells")
        target = self.grid.cell_xy()[cells]
        left = states[:, _CLOCK_COS] > 0
        pick = np.empty(len(states), dtype=np.int64)
        for i in range(0, len(states), self.batch_size):
            sl = slice(i, i + self.batch_size)
            d = np.linalg.norm(target[sl, None] - self._xy[None], axis=-1)
            d[left[sl, None] != self._left[None]] = np.inf
            pick[sl] = d.argmin(1)
        return self.obs[pick].copy()
