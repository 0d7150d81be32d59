"""Each world's footstep targets and touchdowns during a play run, read from the environment's
buffers after every policy step, and the run's totals."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class Touchdown:
    foot: int  # 0 left, 1 right
    target: np.ndarray  # (2,) ground-plane target the touchdown answered [m]
    position: np.ndarray  # (2,) ground-plane foot centre at the touchdown [m]
    error: float  # [m]


class FootstepLog:
    """Pending targets (N, 2 feet, 2), each world's latest ``trail`` touchdowns, and every
    touchdown's step error. A fall restarts its world: its trail is cleared and the touchdown
    read in the falling step, measured on a robot on the ground, is not counted."""

    def __init__(self, env, trail: int = 8):
        self.pending = env.buf.target.numpy().copy()
        self.trail = [deque(maxlen=max(trail, 0)) for _ in range(env.num_envs)]
        self.errors: list[float] = []
        self.falls = 0

    def update(self, env, fell: np.ndarray) -> None:
        """Read the step just taken; ``fell`` (N,) marks the worlds that fell in it."""
        fell = np.asarray(fell, dtype=bool)
        touched = (env.buf.touchdown.numpy() != 0) & ~fell[:, None]
        if touched.any():
            error, position = env.buf.step_error.numpy(), env.buf.touchdown_pos.numpy()
            for w, f in zip(*np.nonzero(touched)):
                # The kernel replaced the target at the touchdown: the one answered is the pending one.
                td = Touchdown(int(f), self.pending[w, f].copy(), position[w, f].copy(), float(error[w, f]))
                self.trail[w].append(td)
                self.errors.append(td.error)
        for w in np.flatnonzero(fell):
            self.trail[w].clear()
            self.falls += 1
        self.pending = env.buf.target.numpy().copy()

    @property
    def touchdowns(self) -> int:
        return len(self.errors)

    def summary(self) -> str:
        mean = f"{np.mean(self.errors):.3f} m" if self.errors else "n/a"
        n, falls = self.touchdowns, self.falls
        return f"{n} touchdown{'s' * (n != 1)}, mean step error {mean}, {falls} fall{'s' * (falls != 1)}"
