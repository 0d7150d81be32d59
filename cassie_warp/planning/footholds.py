"""Allowed footholds: axis-aligned rectangles on the ground plane, and how far inside one a point is.

A planned touchdown target is safe when the robot's predicted step error is smaller than the
target's *margin*: the distance from the target to the nearest edge of the stone it lies on. A
touchdown error below the margin keeps the foot on that stone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Footholds:
    boxes: np.ndarray
    """(M, 4) rectangles (centre x, centre y, half length x, half width y), world frame [m]."""
    _rasters: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        b = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4)
        if np.any(b[:, 2:] <= 0):
            raise ValueError("foothold half sizes must be positive")
        object.__setattr__(self, "boxes", b)

    def rasterized(self, resolution: float) -> MarginMap:
        """The margins on a raster of ``resolution`` [m], built once per resolution."""
        if resolution not in self._rasters:
            self._rasters[resolution] = MarginMap.of(self, resolution)
        return self._rasters[resolution]

    def __len__(self) -> int:
        return len(self.boxes)

    def margin(self, xy, chunk: int = 65536) -> np.ndarray:
        """Signed margin [m] of points (..., 2): inside a rectangle, the distance to its nearest edge
        (the largest over rectangles); outside all, minus the distance to the nearest one."""
        xy = np.asarray(xy, dtype=np.float64)
        flat = xy.reshape(-1, 2)
        out = np.full(len(flat), -np.inf)
        if len(self.boxes) == 0:
            return out.reshape(xy.shape[:-1])
        c, h = self.boxes[None, :, :2], self.boxes[None, :, 2:]
        # Chunks bound the (points x rectangles) temporaries of a search that scores every grid cell.
        for i in range(0, len(flat), chunk):
            d = np.abs(flat[i : i + chunk, None, :] - c) - h
            dx, dy = d[..., 0], d[..., 1]
            inside = -np.maximum(dx, dy)
            outside = -np.hypot(np.maximum(dx, 0.0), np.maximum(dy, 0.0))
            out[i : i + chunk] = np.where(inside > 0, inside, outside).max(-1)
        return out.reshape(xy.shape[:-1])

    def contains(self, xy) -> np.ndarray:
        """Whether each point (..., 2) lies on a foothold (edges included)."""
        return self.margin(xy) >= 0.0


@dataclass(frozen=True)
class MarginMap:
    """Footholds' margins sampled on a raster and looked up at the nearest sample, less half the
    sample spacing's diagonal. The margin changes by at most the distance moved, so a looked-up
    margin is never larger than the exact one and at most a diagonal smaller: safe for the
    planner's "error below margin" test, at the cost of that much conservatism. Points off the
    raster, which extends ``pad`` beyond every box, are in the pit: their margin is -inf."""

    origin: np.ndarray
    """(2,) world position of sample (0, 0) [m]."""
    resolution: float
    """Sample spacing [m]."""
    values: np.ndarray
    """(nx, ny) conservative margins at the samples [m]."""
    pad: float

    @classmethod
    def of(cls, footholds: Footholds, resolution: float, pad: float = 0.1) -> MarginMap:
        if resolution <= 0:
            raise ValueError(f"raster resolution must be positive, got {resolution}")
        b = footholds.boxes
        if len(b) == 0:
            lo, hi = np.zeros(2), np.zeros(2)
        else:
            lo, hi = (b[:, :2] - b[:, 2:]).min(0) - pad, (b[:, :2] + b[:, 2:]).max(0) + pad
        n = np.ceil((hi - lo) / resolution).astype(int) + 1
        xs, ys = lo[0] + resolution * np.arange(n[0]), lo[1] + resolution * np.arange(n[1])
        # Footholds.margin box by box, separably along x and y on the raster's axes.
        exact = np.full((n[0], n[1]), -np.inf)
        for cx, cy, hx, hy in b:
            ax, ay = hx - np.abs(xs - cx), hy - np.abs(ys - cy)
            inside = np.minimum(ax[:, None], ay[None, :])
            outside = -np.hypot(np.maximum(-ax, 0.0)[:, None], np.maximum(-ay, 0.0)[None, :])
            np.maximum(exact, np.where(inside > 0, inside, outside), out=exact)
        return cls(lo, float(resolution), exact - resolution / np.sqrt(2.0), pad)

    def margin(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        ij = np.rint((xy - self.origin) / self.resolution).astype(np.int64)
        nx, ny = self.values.shape
        inside = (ij[..., 0] >= 0) & (ij[..., 0] < nx) & (ij[..., 1] >= 0) & (ij[..., 1] < ny)
        out = np.full(xy.shape[:-1], -np.inf)
        out[inside] = self.values[ij[..., 0][inside], ij[..., 1][inside]]
        return out
