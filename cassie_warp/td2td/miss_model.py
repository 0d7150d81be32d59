"""Where a step lands, not only how far off: a per-cell linear model of the touchdown's miss.

The error map predicts the size of a step's miss. Much of the miss is systematic for a given
state: on the paper-scale collection of `base.pt`, a ridge regression per command cell on the
42-d touchdown state explains about half of the squared miss of the reachable cells. A planner
that knows the predicted landing (target + miss) can aim at a stone's centre with it and keep
only the residual as room.

    model = MissModel.load("assets/td2td/miss_model.npz")
    offsets = model.predict(states)  # (B, cells, 2) heading-frame miss [m]

Per cell c: miss = [z, 1] @ W[c], z the state normalised by the training statistics. On the
validation states, ``spread[c]`` is the mean length of the residual and ``ratio[c]`` that over the
mean length of the miss itself (the quantity the error map predicts): a planner that aims off
expects a step's error to shrink by that ratio. A cell with too few landings to fit keeps zero
weights and ratio 1, so aiming off leaves it as it was.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cassie_warp.td2td.dataset import TD2TDData, split_states
from cassie_warp.td2td.grid import GridSpec

FORMAT = "cassie_warp.td2td.miss_model/1"


@dataclass
class MissModel:
    grid: GridSpec
    mean: np.ndarray
    """(D,) state mean of the training split."""
    std: np.ndarray
    """(D,) state spread of the training split (floored)."""
    weights: np.ndarray
    """(cells, D + 1, 2) per-cell regression weights, the last row the intercept."""
    spread: np.ndarray
    """(cells,) mean residual length on the validation split [m]; NaN where not fitted."""
    ratio: np.ndarray
    """(cells,) mean residual length over mean miss length on the validation split; 1 where not
    fitted."""
    info: dict = field(default_factory=dict)

    def predict(self, states: np.ndarray) -> np.ndarray:
        """(B, D) touchdown states -> (B, cells, 2) predicted miss of each cell's target, in the
        heading frame of the error map [m]."""
        z = (np.asarray(states, dtype=np.float64).reshape(-1, len(self.mean)) - self.mean) / self.std
        z = np.concatenate([z, np.ones((len(z), 1))], 1)
        return np.einsum("bk,ckd->bcd", z, self.weights)

    def save(self, path: str | os.PathLike) -> None:
        import json

        from cassie_warp.rl import atomic_savez

        atomic_savez(
            path, format=np.array(FORMAT), grid=np.array(json.dumps(self.grid.to_dict())), mean=self.mean,
            std=self.std, weights=self.weights.astype(np.float32), spread=self.spread, ratio=self.ratio,
            info=np.array(json.dumps(self.info)),
        )  # fmt: skip

    @classmethod
    def load(cls, path: str | os.PathLike) -> MissModel:
        import json

        from cassie_warp.rl import load_tagged_npz

        z = load_tagged_npz(path, FORMAT, "TD2TD miss model", "tasks/plan.py train-miss makes it")
        return cls(
            GridSpec.from_dict(json.loads(str(z["grid"]))), z["mean"], z["std"],
            z["weights"].astype(np.float64), z["spread"], z["ratio"], json.loads(str(z["info"])),
        )  # fmt: skip


def _misses(data: TD2TDData, rows=slice(None)) -> np.ndarray:
    """(S, cells, 2) each branch's landing less its cell's target (NaN where it fell)."""
    g = data.grid
    reached = data["reached"][rows].astype(np.float64)
    return (reached - g.cell_xy().reshape(g.nx, g.ny, 2)).reshape(len(reached), -1, 2)


def fit_miss_model(
    data: TD2TDData,
    ridge: float = 10.0,
    min_landings: int = 50,
    split: tuple[float, float, float] = (0.8, 0.1, 0.1),
    split_seed: int = 0,
) -> MissModel:
    """Ridge regression per cell on the training split's landings (falls excluded); the split is
    the error map's (same fractions and seed), so all the models hold out the same states."""
    if ridge < 0 or min_landings < 1:
        raise ValueError(f"ridge must be >= 0 and min_landings >= 1, got {ridge}, {min_landings}")
    parts = split_states(data["state_id"], split, split_seed)
    obs = data["obs"].astype(np.float64)
    miss = _misses(data)
    landed = np.isfinite(miss).all(-1)
    tr, va = parts["train"], parts["val"]
    mean, std = obs[tr].mean(0), np.maximum(obs[tr].std(0), 1e-6)
    z = np.concatenate([(obs - mean) / std, np.ones((len(obs), 1))], 1)
    cells, dim = miss.shape[1], z.shape[1]
    weights = np.zeros((cells, dim, 2))
    spread, ratio = np.full(cells, np.nan), np.ones(cells)
    for c in range(cells):
        rows = tr[landed[tr, c]]
        if len(rows) < min_landings:
            continue
        a = z[rows]
        weights[c] = np.linalg.solve(a.T @ a + ridge * np.eye(dim), a.T @ miss[rows, c])
        check = va[landed[va, c]] if landed[va, c].sum() >= 10 else rows
        r = miss[check, c] - z[check] @ weights[c]
        spread[c] = float(np.mean(np.linalg.norm(r, axis=-1)))
        ratio[c] = spread[c] / max(float(np.mean(np.linalg.norm(miss[check, c], axis=-1))), 1e-9)
    info = {"ridge": ridge, "min_landings": min_landings, "split": list(split), "split_seed": split_seed,
            "states": {k: len(v) for k, v in parts.items()}}  # fmt: skip
    return MissModel(data.grid, mean, std, weights, spread, ratio, info)


def score_miss_model(model: MissModel, data: TD2TDData, rows, half_width: float = 0.15, max_median_error: float = 0.15) -> dict:
    """On states ``rows``, over the cells whose median error there is under ``max_median_error``:
    how often a landing is within ``half_width`` of its target along both axes, as walked and
    once the predicted miss is aimed off, and the RMS miss length both ways."""
    rows = np.asarray(rows)
    err = data["error"][rows].reshape(len(rows), -1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # cells where every branch fell
        good = np.nanmedian(np.where(np.isfinite(err), err, np.nan), axis=0) < max_median_error
    miss = _misses(data, rows)
    rest = miss - model.predict(data["obs"][rows])
    m, r = miss[:, good], rest[:, good]
    ok = np.isfinite(m).all(-1)
    m, r = m[ok], r[ok]
    return {
        "cells": int(good.sum()),
        "landings": int(len(m)),
        "within_walked": float(np.mean((np.abs(m) < half_width).all(-1))),
        "within_aimed": float(np.mean((np.abs(r) < half_width).all(-1))),
        "rms_walked_m": float(np.sqrt(np.mean(np.sum(m**2, -1)))),
        "rms_aimed_m": float(np.sqrt(np.mean(np.sum(r**2, -1)))),
        "half_width_m": half_width,
    }


@dataclass
class MissTrainCfg:
    data: Path = Path("runs/td2td/data")
    """TD2TD collection (or one shard) to fit on."""
    out: Path = Path("runs/td2td/miss_model.npz")
    """The model file; its scores go beside it as a .json of the same name."""
    ridge: float = 10.0
    """Ridge penalty of each cell's regression (on normalised states)."""
    min_landings: int = 50
    """Cells with fewer training landings are not fitted (zero weights, ratio 1)."""


def train_miss_model(cfg: MissTrainCfg) -> dict:
    """Fit on the training split, score on the test split, write the model and its JSON."""
    from cassie_warp.rl import atomic_write_json
    from cassie_warp.td2td.dataset import load_data

    data = load_data(cfg.data)
    if "reached" not in data.arrays:
        raise SystemExit(f"{cfg.data} holds no landing offsets (shards written before `miss` was stored)")
    model = fit_miss_model(data, cfg.ridge, cfg.min_landings)
    test = split_states(data["state_id"], tuple(model.info["split"]), model.info["split_seed"])["test"]
    model.info["test"] = score_miss_model(model, data, test)
    model.info["data"] = str(cfg.data)
    model.save(cfg.out)
    atomic_write_json(Path(cfg.out).with_suffix(".json"), model.info)
    return {"model": str(cfg.out), **model.info["test"]}
