"""Allowed footholds: axis-aligned rectangles on the ground plane, and how far inside one a point is.

A planned touchdown target is safe when the robot's predicted step error is smaller than the
target's *margin*: the distance from the target to the nearest edge of the stone it lies on. A
touchdown error below the margin keeps the foot on that stone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Footholds:
    boxes: np.ndarray
    """(M, 4) rectangles (centre x, centre y, half length x, half width y), world frame [m]."""

    def __post_init__(self):
        b = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4)
        if np.any(b[:, 2:] <= 0):
            raise ValueError("foothold half sizes must be positive")
        object.__setattr__(self, "boxes", b)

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
            inside = -d.max(-1)
            outside = -np.linalg.norm(np.maximum(d, 0.0), axis=-1)
            out[i : i + chunk] = np.where(inside > 0, inside, outside).max(-1)
        return out.reshape(xy.shape[:-1])

    def contains(self, xy) -> np.ndarray:
        """Whether each point (..., 2) lies on a foothold (edges included)."""
        return self.margin(xy) >= 0.0
