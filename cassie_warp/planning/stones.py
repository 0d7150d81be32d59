"""Stepping-stone fields: a seeded layout per world, shared by Newton, C MuJoCo and the planner.

A field is a start platform around the origin (the robot starts on it facing +x), a grid of square
stones ahead of it and a goal platform beyond, all with tops at z = 0, over a pit. Each world keeps
each grid stone with probability ``density``, drawn from ``(seed, world)`` only, so a world's
layout never depends on how many worlds run beside it. Every world's model holds every stone;
a missing one is sunk below the pit floor (Newton moves it per world, C MuJoCo builds it there).
Gaps between neighbouring stones are ``gap`` wide; missing stones make wider ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cassie_warp.mjcf.build import STONE_HALF_HEIGHT
from cassie_warp.planning.footholds import Footholds


@dataclass
class StoneFieldCfg:
    stone_size: float = 0.3
    """Edge of a square stone [m]."""
    gap: float = 0.1
    """Gap between neighbouring stones of the grid [m]."""
    rows: int = 6
    """Stones along x (the crossing direction)."""
    cols: int = 5
    """Stones along y, centred on y = 0."""
    density: float = 0.7
    """Probability that a grid stone is present in a world."""
    start_x: float = 0.35
    """Front edge of the start platform [m]; the grid starts one gap beyond it."""
    platform_length: float = 1.0
    """Length along x of the start and goal platforms [m]."""
    platform_width: float = 1.4
    """Width along y of the start and goal platforms [m]."""
    pit_depth: float = 0.5
    """Depth of the pit floor under the field [m]."""

    def validate(self) -> None:
        if self.stone_size <= 0 or self.gap < 0 or self.rows < 0 or self.cols < 1:
            raise ValueError("stone_size must be positive, gap non-negative, rows >= 0 and cols >= 1")
        if not 0.0 <= self.density <= 1.0:
            raise ValueError(f"density must be in [0, 1], got {self.density}")
        if self.platform_length <= 0 or self.platform_width <= 0 or self.pit_depth <= 0:
            raise ValueError("platform sizes and pit depth must be positive")

    @property
    def pitch(self) -> float:
        return self.stone_size + self.gap

    @property
    def goal_x(self) -> float:
        """Near edge of the goal platform [m]."""
        return self.start_x + self.rows * self.pitch + self.gap

    def boxes(self) -> np.ndarray:
        """(2 + rows * cols, 4) every box of the model, in geom order: start, goal, then the grid
        row-major along x (centre x, centre y, half x, half y)."""
        hl, hw = 0.5 * self.platform_length, 0.5 * self.platform_width
        start = [self.start_x - hl, 0.0, hl, hw]
        goal = [self.goal_x + hl, 0.0, hl, hw]
        s = 0.5 * self.stone_size
        xs = self.start_x + self.gap + s + self.pitch * np.arange(self.rows)
        ys = self.pitch * (np.arange(self.cols) - 0.5 * (self.cols - 1))
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        grid = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, s), np.full(gx.size, s)], -1)
        return np.concatenate([np.array([start, goal]), grid.reshape(-1, 4)])

    @property
    def hole_top(self) -> float:
        """Top [m] of a missing stone: the whole box below the pit floor."""
        return -self.pit_depth - 2.0 * STONE_HALF_HEIGHT - 0.05


@dataclass(frozen=True)
class StoneField:
    """One world's field: every box of the model and which of them are there."""

    cfg: StoneFieldCfg
    present: np.ndarray
    """(2 + rows * cols,) bool, in ``cfg.boxes()`` order; the platforms are always present."""

    @property
    def boxes(self) -> np.ndarray:
        return self.cfg.boxes()

    def footholds(self) -> Footholds:
        """The present boxes; the same object on every call, so that its margin raster
        (``Footholds.rasterized``) is built once per field."""
        cached = self.__dict__.get("_footholds")
        if cached is None:
            cached = Footholds(self.boxes[self.present])
            object.__setattr__(self, "_footholds", cached)
        return cached

    def heights(self) -> np.ndarray:
        """Top of every box [m]: 0 where present, below the pit floor where missing."""
        return np.where(self.present, 0.0, self.cfg.hole_top)

    @property
    def goal(self) -> np.ndarray:
        """Centre of the goal platform's first half (a target that any landing on it nears)."""
        return np.array([self.cfg.goal_x + 0.25 * self.cfg.platform_length, 0.0])

    @property
    def goal_box(self) -> np.ndarray:
        return self.boxes[1]

    def on_goal(self, xy) -> np.ndarray:
        return Footholds(self.goal_box[None]).contains(xy)


def field_layout(cfg: StoneFieldCfg, seed: int, world: int) -> StoneField:
    """World ``world``'s field: each grid stone present with probability ``cfg.density``."""
    cfg.validate()
    rng = np.random.default_rng([int(seed), int(world)])
    grid = rng.random(cfg.rows * cfg.cols) < cfg.density
    return StoneField(cfg, np.concatenate([[True, True], grid]))


def field_layouts(cfg: StoneFieldCfg, seed: int, worlds: int) -> list[StoneField]:
    return [field_layout(cfg, seed, w) for w in range(worlds)]
