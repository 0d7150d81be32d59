"""The step model a search chains: per touchdown state, each grid command's predicted step error,
the state at the next touchdown of the same foot and, for plans that give each foot its own
command, the state at the other foot's next touchdown.

``LearnedStepModel`` pairs the TD2TD error map with a next-state predictor: the learned TD2TD
state model (same foot only), or ``WalkerStates``, which looks the next state up among recorded
walkers. Anything with the same methods and a ``grid`` works (the tests use a hand-built linear
one).
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from cassie_warp.kernels.observations import POLICY_OBS_LAYOUT
from cassie_warp.td2td.grid import GridSpec, polar_to_cartesian
from cassie_warp.td2td.miss_model import MissModel
from cassie_warp.td2td.model import TD2TDModel
from cassie_warp.td2td.state_model import StateModel


class StepModel(Protocol):
    grid: GridSpec

    def errors(self, states: np.ndarray) -> np.ndarray:
        """(B, 42) touchdown states -> (B, nx * ny) predicted step error [m] of each flat cell."""

    def next_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """(B, 42) states and (B,) flat cells -> (B, 42) states at the next touchdown."""

    def other_foot_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """(B, 42) states and (B,) flat cells -> (B, 42) states at the other foot's next touchdown,
        the stance foot having been given the cell's command."""


class LearnedStepModel:
    """The TD2TD error map and, for more than one step, the TD2TD state model; optionally the
    miss model, for plans that aim each step off by its predicted miss.

    Error maps are remembered per state (up to ``memo_size`` of them): chained walker states
    repeat from search to search, so each one's map is computed once."""

    def __init__(
        self,
        error_model: TD2TDModel,
        state_model: StateModel | WalkerStates | None = None,
        memo_size: int = 16384,
        miss_model: MissModel | None = None,
    ):
        for name, other in (("state model", state_model), ("miss model", miss_model)):
            if other is not None and other.grid != error_model.grid:
                raise ValueError(f"the error map and the {name} use different command grids")
        self.error_model, self.state_model, self.grid = error_model, state_model, error_model.grid
        self.miss_model = miss_model
        self.memo_size = memo_size
        self._memo: dict[bytes, np.ndarray] = {}

    @classmethod
    def load(
        cls,
        error_model: str,
        state_model: str | None = None,
        device: str = "cpu",
        walker_states: str | None = None,
        miss_model: str | None = None,
    ) -> LearnedStepModel:
        """The error map with one next-state predictor: ``walker_states`` (a walker-states file or
        TD2TD data) or ``state_model``, not both; with neither, one-step plans only."""
        if walker_states is not None and state_model is not None:
            raise ValueError("give walker states or a state model, not both (--walker-states None for the state model)")
        errors = TD2TDModel.load(error_model, device=device)
        misses = None if miss_model is None else MissModel.load(miss_model)
        if walker_states is not None:
            return cls(errors, WalkerStates.load(walker_states, errors.grid), miss_model=misses)
        nxt = None if state_model is None else StateModel.load(state_model, device=device)
        return cls(errors, nxt, miss_model=misses)

    def errors(self, states: np.ndarray) -> np.ndarray:
        states = np.ascontiguousarray(states, dtype=np.float32).reshape(-1, self.error_model.net.in_dim)
        keys = [row.tobytes() for row in states]
        todo = list({k: i for i, k in enumerate(keys) if k not in self._memo}.values())
        if todo:
            maps = self.error_model.predict(states[todo]).reshape(len(todo), -1)
            if len(self._memo) + len(todo) > self.memo_size:
                self._memo.clear()
            for i, m in zip(todo, maps):
                self._memo[keys[i]] = m
        return np.stack([self._memo[k] for k in keys])

    def misses(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, cells, 2) predicted miss of each cell's target (heading frame) and (cells,) the
        factor by which aiming it off shrinks a step's error."""
        if self.miss_model is None:
            raise ValueError("aiming steps off needs the miss model (--miss-model; tasks/plan.py train-miss)")
        return self.miss_model.predict(states), self.miss_model.ratio

    def next_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        if self.state_model is None:
            raise ValueError("looking more than one step ahead needs a state model (--state-model)")
        return self.state_model.predict(states, cells)

    def other_foot_states(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        if not isinstance(self.state_model, WalkerStates):
            raise ValueError(
                "planning each foot's own steps needs the other foot's next state, which only recorded "
                "walker states give (--walker-states); the learned state model predicts the same foot's "
                "(--planner.other-foot same_command)"
            )
        return self.state_model.predict(states, cells, same_foot=False)


def _obs_slice(name: str) -> slice:
    start = 0
    for entry, size in POLICY_OBS_LAYOUT:
        if entry == name:
            return slice(start, start + size)
        start += size
    raise KeyError(name)


# The clock is (sin, cos) of the left leg's phase; the command (L, theta) is the one being walked.
_CLOCK_COS = _obs_slice("clock").start + 1
WALKED_COMMAND = _obs_slice("command")
"""Where a touchdown state's observation holds the command (L, theta) it walks."""


class WalkerStates:
    """Next-touchdown states looked up among recorded touchdown states: for each step, the state
    of the recorded walker that touched down with the same foot and walks the command nearest the
    step's (in Cartesian offset). A chain of recorded states stays among the error map's inputs
    however long it is, where a state model learned from few transitions drifts out of them
    (docs/planning.md, "Results"). The lookup ignores the state it starts from: under a held
    command the policy's gait settles in a few steps."""

    @classmethod
    def load(cls, source: str | Path, grid: GridSpec) -> WalkerStates:
        """From a TD2TD collection folder, one of its shards, or a walker-states file
        (``save_walker_states``): all hold the touchdown observations as ``obs``."""
        source = Path(source)
        if source.is_dir():
            from cassie_warp.td2td.dataset import load_data

            return cls(load_data(source)["obs"], grid)
        if not source.is_file():
            raise FileNotFoundError(f"no walker states at {source}")
        with np.load(source, allow_pickle=False) as z:
            if "obs" not in z.files:
                raise ValueError(f"{source} holds no touchdown observations ('obs')")
            return cls(z["obs"], grid)

    def __init__(self, walker_obs: np.ndarray, grid: GridSpec, batch_size: int = 64):
        obs = np.asarray(walker_obs, dtype=np.float32)
        if obs.ndim != 2 or len(obs) == 0:
            raise ValueError(f"walker states must be a non-empty (W, 42) array, got shape {obs.shape}")
        self.obs, self.grid = obs, grid
        xy = polar_to_cartesian(obs[:, WALKED_COMMAND])
        # The left leg's phase wraps at a left touchdown (cos near 1) and is half way at a right one.
        left = obs[:, _CLOCK_COS] > 0
        if left.all() or not left.any():
            raise ValueError("walker states must hold touchdowns of both feet")
        # The pick depends only on the cell and the foot: (2, cells) walker rows, right then left.
        target = grid.cell_xy()
        self._pick = np.empty((2, grid.num_cells), dtype=np.int64)
        for is_left in (0, 1):
            rows = np.flatnonzero(left == bool(is_left))
            for i in range(0, len(target), batch_size):
                d = np.linalg.norm(target[i : i + batch_size, None] - xy[None, rows], axis=-1)
                self._pick[is_left, i : i + batch_size] = rows[d.argmin(1)]

    def predict(self, states: np.ndarray, cells: np.ndarray, same_foot: bool = True) -> np.ndarray:
        """The next touchdown's state of the same foot, or with ``same_foot=False`` of the other
        foot: the recorded walker of that foot whose command is nearest each cell's."""
        states = np.asarray(states, dtype=np.float32).reshape(-1, self.obs.shape[1])
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        if len(states) != len(cells):
            raise ValueError(f"{len(states)} states but {len(cells)} cells")
        left = (states[:, _CLOCK_COS] > 0) == same_foot
        return self.obs[self._pick[left.astype(np.int64), cells]]


WALKER_KEYS = ("obs", "foot", "state_id", "walker_command", "pelvis_vel")
"""What a walker-states file keeps of each reset state of a collection."""


def save_walker_states(data, path: str | Path) -> int:
    """Write the touchdown states of a TD2TD collection (``dataset.load_data``), without their
    branch labels, for ``WalkerStates``: a few hundred bytes per state where a shard holds
    tens of kilobytes. Returns the number of states written."""
    from cassie_warp import jsonio
    from cassie_warp.rl import atomic_savez

    arrays = {k: data[k] for k in WALKER_KEYS if k in data.arrays}
    meta = {"grid": data.grid.to_dict(), "collection": data.meta.get("collection"), "states": len(data)}
    atomic_savez(path, meta=np.array(jsonio.dumps(meta)), **arrays)
    return len(data)
