"""How far landings fall from their targets, given the error map's prediction.

The error map predicts a step's mean error; a planner that puts a foot on a stone needs the odds
that the landing stays within the stone's margin. For bins of predicted error this measures, on
held-out states, the measured landing's *box distance* from its target (the larger of its two
axis offsets, heading frame): a landing inside a square of half-width h around the target has box
distance at most h, which is what lands a foot on an axis-aligned stone whose nearest edge is h
away. Falls count as infinitely far. Quantiles of the box distance per bin tell which margin a step
of that predicted error needs to land with a given probability.
"""

from __future__ import annotations

import numpy as np

from cassie_warp.td2td.grid import GridSpec

DEFAULT_EDGES = (0.0, 0.025, 0.05, 0.075, 0.1, 0.125, 0.15, 0.2, 0.3)
"""Predicted-error bin edges [m]; predictions past the last edge are not binned."""
DEFAULT_QUANTILES = (0.5, 0.9, 0.95, 0.99)
DEFAULT_HALF_WIDTHS = (0.05, 0.1, 0.15)
"""Square half-widths [m] whose landing odds each bin reports (0.15 m: a 0.3 m stone's centre)."""


def box_distance(reached: np.ndarray, fell: np.ndarray, grid: GridSpec) -> np.ndarray:
    """(S, nx, ny) the larger axis offset of each branch's landing from its cell's target [m];
    inf where the branch fell, NaN where it was not collected (NaN ``reached``)."""
    target = grid.cell_xy().reshape(grid.nx, grid.ny, 2)
    d = np.abs(np.asarray(reached, dtype=np.float64) - target).max(-1)
    return np.where(fell, np.inf, d)


def calibration_table(
    pred: np.ndarray,
    box: np.ndarray,
    error: np.ndarray,
    threshold: float,
    edges=DEFAULT_EDGES,
    quantiles=DEFAULT_QUANTILES,
    half_widths=DEFAULT_HALF_WIDTHS,
) -> list[dict]:
    """One row per bin of predicted error ``pred`` holding any branch with a finite or infinite
    ``box`` distance: its share of those branches, mean measured error (falls as the error the map
    was trained on, in ``error``), the fraction under ``threshold``, the fraction landing within
    each half-width and the box distance's quantiles (None where falls reach into a quantile)."""
    pred, box, error = (np.asarray(a, dtype=np.float64).ravel() for a in (pred, box, error))
    if not (pred.shape == box.shape == error.shape):
        raise ValueError(f"pred, box and error differ in size: {pred.size}, {box.size}, {error.size}")
    if len(edges) < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError(f"bin edges must increase, got {tuple(edges)}")
    valid = ~np.isnan(box)
    total = int(valid.sum())
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        s = valid & (pred >= lo) & (pred < hi)
        n = int(s.sum())
        if n == 0:
            continue
        b = box[s]
        q = np.quantile(b, quantiles, method="higher")
        rows.append(
            {
                "predicted_m": [float(lo), float(hi)],
                "branches": n,
                "share": n / total,
                "mean_error_m": float(error[s].mean()),
                "under_threshold": float((error[s] < threshold).mean()),
                "within": {f"{h:g}": float((b <= h).mean()) for h in half_widths},
                "box_quantiles_m": {f"{p:g}": (float(v) if np.isfinite(v) else None) for p, v in zip(quantiles, q)},
            }
        )
    return rows


def table_markdown(rows: list[dict]) -> str:
    """The table as markdown: one line per bin."""
    if not rows:
        return ""
    hs = list(rows[0]["within"])
    qs = list(rows[0]["box_quantiles_m"])
    head = ["predicted error [m]", "share", "mean error [m]"] + [f"within ±{h} m" for h in hs]
    head += [f"q{float(q) * 100:g} [m]" for q in qs]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lo, hi = r["predicted_m"]
        cells = [f"{lo:.3g}–{hi:.3g}", f"{100 * r['share']:.1f} %", f"{r['mean_error_m']:.3f}"]
        cells += [f"{100 * r['within'][h]:.1f} %" for h in hs]
        cells += ["fall" if r["box_quantiles_m"][q] is None else f"{r['box_quantiles_m'][q]:.3f}" for q in qs]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
