"""Score a TD2TD model: grid MSE, per-cell error, reachable-set IoU, landing calibration, maps and
the speed box plot.

A command is reachable when its step error is below 0.15 m. For each evaluated state the
predicted reachable set (predicted error < 0.15 m) is compared with the measured one by
intersection over union; a branch that fell counts as unreachable and cells never collected are
left out of both sets. The box plot bins the measured reachable-set size by the pelvis's
horizontal speed at the switching touchdown (the paper: faster means a smaller set). The landing
calibration (``td2td.calibration``, data with landings only) bins the branches by predicted error
and measures how far their landings fall from their targets.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cassie_warp.rl import atomic_write_bytes, atomic_write_json
from cassie_warp.td2td.calibration import box_distance, calibration_table, table_markdown
from cassie_warp.td2td.dataset import TD2TDData, load_data, split_states
from cassie_warp.td2td.grid import GridSpec, polar_to_cartesian
from cassie_warp.td2td.model import REACHABLE_ERROR, TD2TDModel
from cassie_warp.td2td.train import labels


@dataclass
class EvalCfg:
    model: Path = Path("runs/td2td/model/td2td_model.pt")
    """The trained model."""
    data: Path = Path("runs/td2td/data")
    """Collection folder or one shard file (e.g. assets/td2td/sample_shard.npz)."""
    out: Path = Path("runs/td2td/eval")
    """Where metrics.json and the figures go."""
    split: str = "test"
    """Which states to score: test, val, train (the model's own split) or all."""
    threshold: float = REACHABLE_ERROR
    """Reachable: step error below this [m]."""
    iou_thresholds: tuple[float, ...] = (0.1, 0.15, 0.2)
    """Thresholds [m] at which the reachable sets' IoU is also reported (``iou_by_threshold``)."""
    speed_bins: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5)
    """Edges of the pelvis-speed bins [m/s]; the last bin is open-ended."""
    device: str = "cpu"
    """Where the model runs."""


def select(data: TD2TDData, model: TD2TDModel, split: str) -> np.ndarray:
    if split == "all":
        return np.arange(len(data))
    if split not in ("train", "val", "test"):
        raise SystemExit(f"--split must be train, val, test or all, got {split!r}")
    s = model.info.get("split", {"fractions": (0.8, 0.1, 0.1), "seed": 0})
    return split_states(data["state_id"], tuple(s["fractions"]), int(s["seed"]))[split]


def iou(pred: np.ndarray, true: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Per-state IoU of two boolean maps (S, nx, ny) over valid cells; 1 where both are empty."""
    p, t = pred & valid, true & valid
    inter = (p & t).sum((1, 2))
    union = (p | t).sum((1, 2))
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def reachable_sets(pred: np.ndarray, y: np.ndarray, mask: np.ndarray, threshold: float):
    """Predicted and measured reachable sets (error below ``threshold``), their per-state IoU and
    the IoU pooled over all states' cells."""
    true_reach = (y < threshold) & mask
    pred_reach = (pred < threshold) & mask
    pooled = float((pred_reach & true_reach).sum() / max((pred_reach | true_reach).sum(), 1))
    return pred_reach, true_reach, iou(pred_reach, true_reach, mask), pooled


def score(
    model: TD2TDModel, data: TD2TDData, threshold: float = REACHABLE_ERROR, iou_thresholds: tuple[float, ...] = ()
) -> dict:
    """Metrics and maps of ``model`` on every state of ``data``."""
    lab = model.info.get("label", {"fall_error": 1.0, "error_clip": 1.0})
    y, mask = labels(data, lab["fall_error"], lab["error_clip"])
    pred = model.predict(data["obs"])
    se = (pred - y) ** 2 * mask
    cells = mask.sum(0)
    per_cell = np.where(cells > 0, se.sum(0) / np.maximum(cells, 1), np.nan)
    pred_reach, true_reach, ious, pooled = reachable_sets(pred, y, mask, threshold)
    by_threshold = {}
    for t in iou_thresholds:
        _, _, ious_t, pooled_t = reachable_sets(pred, y, mask, t)
        by_threshold[f"{t:g}"] = {
            "iou_mean": float(ious_t.mean()) if len(ious_t) else float("nan"),
            "iou_pooled": pooled_t,
        }
    area = model.grid.cell_area
    calibration = None
    if "reached" in data.arrays:
        box = np.where(mask, box_distance(data["reached"], data["fell"], model.grid), np.nan)
        calibration = calibration_table(pred, box, y, threshold)
    return {
        "pred": pred,
        "label": np.where(mask, y, np.nan),
        "per_cell_mse": per_cell,
        "true_reach": true_reach,
        "pred_reach": pred_reach,
        "iou": ious,
        "metrics": {
            "states": len(data),
            "samples": int(mask.sum()),
            "fell_fraction": float(data["fell"].sum() / max(mask.sum(), 1)),
            "mse": float(se.sum() / max(mask.sum(), 1)),
            "rmse": float(np.sqrt(se.sum() / max(mask.sum(), 1))),
            "mae": float((np.abs(pred - y) * mask).sum() / max(mask.sum(), 1)),
            "iou_mean": float(ious.mean()) if len(ious) else float("nan"),
            "iou_median": float(np.median(ious)) if len(ious) else float("nan"),
            "iou_pooled": pooled,
            "reachable_area_true_m2": float(true_reach.sum((1, 2)).mean() * area) if len(y) else float("nan"),
            "reachable_area_pred_m2": float(pred_reach.sum((1, 2)).mean() * area) if len(y) else float("nan"),
            "threshold_m": threshold,
            "iou_by_threshold": by_threshold,
            "landing_calibration": calibration,
        },
    }


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_map(ax, grid: GridSpec, values: np.ndarray, title: str, threshold: float, vmax: float, command=None):
    # y (left) runs right-to-left so the map reads as seen from above, facing forward.
    im = ax.imshow(values, origin="lower", extent=grid.extent(), vmin=0.0, vmax=vmax, cmap="viridis", aspect="equal")
    ax.contour(
        grid.y_centers(),
        grid.x_centers(),
        np.nan_to_num(values, nan=vmax),
        levels=[threshold],
        colors="w",
        linewidths=1.2,
    )
    ax.plot(0.0, 0.0, marker="x", color="r", ms=6)
    if command is not None:
        xy = polar_to_cartesian(command)
        ax.plot(xy[1], xy[0], marker="o", mfc="none", color="orange", ms=6)
    ax.set_xlim(grid.y_range[1], grid.y_range[0])
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("y (left) [m]")
    return im


def plot_maps(grid: GridSpec, data: TD2TDData, res: dict, rows: np.ndarray, path: Path, threshold: float) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, len(rows), figsize=(3.4 * len(rows) + 1.0, 7.2), squeeze=False, layout="constrained")
    vmax = float(np.nanmax(res["label"][rows])) if len(rows) else 1.0
    speed = data.speed
    for c, r in enumerate(rows):
        cmd = data["walker_command"][r] if "walker_command" in data.arrays else None
        side = "left" if int(data["foot"][r]) == 0 else "right"
        head = f"v = {speed[r]:.2f} m/s, {side} stance"
        im = _draw_map(axes[0, c], grid, res["label"][r], f"measured\n{head}", threshold, vmax, cmd)
        _draw_map(axes[1, c], grid, res["pred"][r], f"predicted (IoU {res['iou'][r]:.2f})", threshold, vmax, cmd)
    for ax in axes[:, 0]:
        ax.set_ylabel("x (forward) [m]")
    fig.colorbar(im, ax=axes, shrink=0.6, label="step error [m]")
    fig.suptitle(
        f"Step error of the next same-foot step; white: {threshold} m contour, x: stance foot, o: previous command",
        fontsize=10,
    )
    fig.savefig(path, dpi=120)
    plt.close(fig)


def speed_bins(speed: np.ndarray, edges) -> tuple[np.ndarray, list[str]]:
    edges = np.asarray(edges, dtype=float)
    idx = np.clip(np.searchsorted(edges, speed, side="right") - 1, 0, len(edges) - 1)
    names = [f"{a:.2f}-{b:.2f}" for a, b in itertools.pairwise(edges)] + [f">{edges[-1]:.2f}"]
    return idx, names


def plot_speed_box(sizes: dict[str, tuple[np.ndarray, np.ndarray]], edges, path: Path) -> dict:
    """Box plot of reachable-set area by speed bin for each labelled series (speeds, areas)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    summary, width = {}, 0.8 / max(len(sizes), 1)
    for k, (name, (speed, area)) in enumerate(sizes.items()):
        idx, names = speed_bins(speed, edges)
        groups = [area[idx == b] for b in range(len(names))]
        keep = [b for b, grp in enumerate(groups) if len(grp)]
        if keep:
            ax.boxplot(
                [groups[b] for b in keep],
                positions=np.array(keep) + (k - (len(sizes) - 1) / 2) * width,
                widths=width * 0.9,
                patch_artist=True,
                boxprops={"facecolor": f"C{k}", "alpha": 0.5},
                showfliers=False,
                label=name,
            )
        summary[name] = {
            names[b]: {"n": len(groups[b]), "median_m2": float(np.median(groups[b])) if len(groups[b]) else None}
            for b in range(len(names))
        }
    _, names = speed_bins(np.zeros(1), edges)
    ax.set_xticks(range(len(names)), names, rotation=30)
    ax.set_xlabel("pelvis speed at touchdown [m/s]")
    ax.set_ylabel("reachable-set area [m²]")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return summary


def plot_per_cell(grid: GridSpec, per_cell: np.ndarray, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.5, 4))
    im = _draw_map(
        ax, grid, np.sqrt(per_cell), "per-cell RMSE [m]", threshold=np.inf, vmax=float(np.nanmax(np.sqrt(per_cell)))
    )
    ax.set_ylabel("x (forward) [m]")
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def example_rows(speed: np.ndarray, k: int = 4) -> np.ndarray:
    """k states spread over the speed range (quantiles), distinct where possible."""
    if len(speed) == 0:
        return np.zeros(0, dtype=int)
    order = np.argsort(speed, kind="stable")
    picks = order[(np.linspace(0.1, 0.95, k) * (len(order) - 1)).round().astype(int)]
    _, first = np.unique(picks, return_index=True)
    return picks[np.sort(first)]


def evaluate(cfg: EvalCfg) -> dict:
    model = TD2TDModel.load(cfg.model, device=cfg.device)
    data = load_data(cfg.data)
    if data.grid != model.grid:
        raise SystemExit(f"data grid {data.grid} differs from the model's {model.grid}")
    rows = select(data, model, cfg.split)
    if len(rows) == 0:
        raise SystemExit(f"no {cfg.split} states in {cfg.data}; try --split all")
    part = data.subset(rows)
    res = score(model, part, cfg.threshold, cfg.iou_thresholds)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    area = model.grid.cell_area
    plot_maps(model.grid, part, res, example_rows(part.speed), out / "maps.png", cfg.threshold)
    plot_per_cell(model.grid, res["per_cell_mse"], out / "per_cell_error.png")
    # Measured sets over every state of the data; predicted over the scored ones.
    lab = model.info.get("label", {"fall_error": 1.0, "error_clip": 1.0})
    y_all, mask_all = labels(data, lab["fall_error"], lab["error_clip"])
    true_all = ((y_all < cfg.threshold) & mask_all).sum((1, 2)) * area
    box = plot_speed_box(
        {
            f"measured ({len(data)} states)": (data.speed, true_all),
            f"predicted ({cfg.split}, {len(part)} states)": (part.speed, res["pred_reach"].sum((1, 2)) * area),
        },
        cfg.speed_bins,
        out / "speed_box.png",
    )
    speed = data.speed
    corr = float(np.corrcoef(speed, true_all)[0, 1]) if len(data) > 2 and np.std(true_all) > 0 else float("nan")
    metrics = {
        **res["metrics"],
        "split": cfg.split,
        "model": str(cfg.model),
        "data": str(cfg.data),
        "grid": model.grid.to_dict(),
        "speed_vs_reachable_area_correlation": corr,
        "speed_bins": box,
    }
    atomic_write_json(out / "metrics.json", json.loads(json.dumps(metrics, default=float)))
    if res["metrics"]["landing_calibration"]:
        text = table_markdown(res["metrics"]["landing_calibration"])
        atomic_write_bytes(out / "calibration.md", lambda tmp: Path(tmp).write_text(text))
    np.savez_compressed(
        out / "per_cell.npz", per_cell_mse=res["per_cell_mse"], iou=res["iou"], state_id=part["state_id"]
    )
    return metrics
