"""The 2-D grid of next-step commands that a TD2TD map spans, and its polar conversion.

A cell is a Cartesian offset (x forward, y left, metres, in the reference-heading frame) from the
stance foot's touchdown to that same foot's next touchdown. The policy takes it in polar form,
U = (L, theta) with L = |(x, y)| and theta = atan2(y, x) in (-pi, pi], theta > 0 to the left
(``cassie_warp.kernels.commands.command_point`` is the inverse).

Cell order is row-major with rows along x: cell (i, j) has x = x_centers[i], y = y_centers[j]
and flat index k = i * ny + j, so ``errors.reshape(nx, ny)[i, j]`` is the map at (x_i, y_j).
Cells are the centres of a regular partition of ``x_range`` x ``y_range``.

The default range, x in [-0.6, 0.9] m and y in [-0.75, 0.75] m (0.05 m cells at 30 x 30), covers
the commands the policy was trained on (L <= 0.8 m, every direction) in front and to the sides,
a shorter reach backwards (Cassie rarely steps back far), and a margin beyond L = 0.8 m in the
corners, where the map should show the edge of the reachable set.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    nx: int = 30
    """Cells along x (forward), the map's rows."""
    ny: int = 30
    """Cells along y (left), the map's columns."""
    x_range: tuple[float, float] = (-0.6, 0.9)
    """Forward offsets covered [m] (cell edges)."""
    y_range: tuple[float, float] = (-0.75, 0.75)
    """Leftward offsets covered [m] (cell edges)."""

    def __post_init__(self):
        if self.nx < 1 or self.ny < 1:
            raise ValueError(f"grid needs at least one cell per axis, got {self.nx} x {self.ny}")
        for name in ("x_range", "y_range"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"grid {name} must be finite and increasing, got {(lo, hi)}")
        object.__setattr__(self, "x_range", tuple(float(v) for v in self.x_range))
        object.__setattr__(self, "y_range", tuple(float(v) for v in self.y_range))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.nx, self.ny)

    @property
    def num_cells(self) -> int:
        return self.nx * self.ny

    @property
    def cell_size(self) -> tuple[float, float]:
        return ((self.x_range[1] - self.x_range[0]) / self.nx, (self.y_range[1] - self.y_range[0]) / self.ny)

    @property
    def cell_area(self) -> float:
        dx, dy = self.cell_size
        return dx * dy

    def x_centers(self) -> np.ndarray:
        dx = self.cell_size[0]
        return self.x_range[0] + dx * (np.arange(self.nx) + 0.5)

    def y_centers(self) -> np.ndarray:
        dy = self.cell_size[1]
        return self.y_range[0] + dy * (np.arange(self.ny) + 0.5)

    def cell_index(self, i, j):
        """Flat index of cell (i, j): rows along x, row-major."""
        return np.asarray(i) * self.ny + np.asarray(j)

    def cell_ij(self, k) -> tuple[np.ndarray, np.ndarray]:
        """(i, j) of flat cell index k."""
        return np.divmod(np.asarray(k), self.ny)

    def cell_xy(self) -> np.ndarray:
        """(nx * ny, 2) Cartesian offsets of every cell, in flat-index order."""
        xs, ys = np.meshgrid(self.x_centers(), self.y_centers(), indexing="ij")
        return np.stack([xs.ravel(), ys.ravel()], axis=-1)

    def cell_commands(self) -> np.ndarray:
        """(nx * ny, 2) polar commands (L, theta) of every cell, in flat-index order."""
        return cartesian_to_polar(self.cell_xy())

    def xy_to_cell(self, xy) -> np.ndarray:
        """Flat index of the cell containing each offset (..., 2); -1 outside the grid."""
        xy = np.asarray(xy, dtype=np.float64)
        dx, dy = self.cell_size
        i = np.floor((xy[..., 0] - self.x_range[0]) / dx).astype(np.int64)
        j = np.floor((xy[..., 1] - self.y_range[0]) / dy).astype(np.int64)
        inside = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        return np.where(inside, i * self.ny + j, -1)

    def extent(self) -> tuple[float, float, float, float]:
        """imshow extent for a map drawn with y horizontal and x vertical (origin='lower')."""
        return (self.y_range[0], self.y_range[1], self.x_range[0], self.x_range[1])

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> GridSpec:
        return cls(nx=int(d["nx"]), ny=int(d["ny"]), x_range=tuple(d["x_range"]), y_range=tuple(d["y_range"]))


def cartesian_to_polar(xy) -> np.ndarray:
    """(..., 2) offsets (x, y) -> commands (L, theta), theta = atan2(y, x)."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.stack([np.hypot(xy[..., 0], xy[..., 1]), np.arctan2(xy[..., 1], xy[..., 0])], axis=-1)


def polar_to_cartesian(command) -> np.ndarray:
    """(..., 2) commands (L, theta) -> offsets (x, y) in the heading frame."""
    c = np.asarray(command, dtype=np.float64)
    return np.stack([c[..., 0] * np.cos(c[..., 1]), c[..., 0] * np.sin(c[..., 1])], axis=-1)


def rotate(xy, angle) -> np.ndarray:
    """Rotate (..., 2) vectors by ``angle`` [rad] (broadcast)."""
    xy = np.asarray(xy, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)
