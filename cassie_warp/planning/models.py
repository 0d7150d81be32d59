"""The step model a search chains: per touchdown state, each grid command's predicted step error,
and the state at the next touchdown of the same foot.

``LearnedStepModel`` pairs the TD2TD error map with the TD2TD state model. Anything with the
same two methods and a ``grid`` works (the tests use a hand-built linear one).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from cassie_warp.td2td.grid import GridSpec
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

    def __init__(self, error_model: TD2TDModel, state_model: StateModel | None = None):
        if state_model is not None and state_model.grid != error_model.grid:
            raise ValueError("the error map and the state model use different command grids")
        self.error_model, self.state_model, self.grid = error_model, state_model, error_model.grid

    @classmethod
    def load(cls, error_model: str, state_model: str | None = None, device: str = "cpu") -> LearnedStepModel:
        return cls(
            TD2TDModel.load(error_model, device=device),
            None if state_model is None else StateModel.load(state_model, device=device),
        )

    def errors(self, states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32).reshape(-1, self.error_model.net.in_dim)
        return self.error_model.predict(states).reshape(len(states), -1)

    def next_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        if self.state_model is None:
            raise ValueError("looking more than one step ahead needs a state model (--state-model)")
        return self.state_model.predict(states, cells)
