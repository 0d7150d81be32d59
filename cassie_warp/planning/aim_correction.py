"""Aiming each commanded footstep off by the landing bias measured in crossings.

    aim = AimCorrection.fit(logs, skip=4)            # logs: touchdowns.npz rows (world, foot, x, y, tx, ty)
    controller = AimedController(PlannerController(model), aim)

The miss model (``td2td/miss_model.py``) learns where steps land from the TD2TD walkers' states;
in crossings its offsets do not carry over (docs/planning.md, "Aiming off"). This model is fitted
on the crossings' own touchdowns instead, as a function of what a controller chooses: the stride
(the target less the same foot's last touchdown) and the stance width (the target's lateral
distance from the other foot's pending target). Both feet share one model, the lateral axis
mirrored for the right foot, and the miss is

    miss = [1, sx, sy, sx², sy², sx·sy, w] @ coef        (sx, sy, w in the mirrored frame [m])

A controller picks where a foot should land; ``AimedController`` then commands the aim ``a`` that
solves ``a + miss(a) = target`` by fixed-point steps, moved at most ``max_shift`` from the
target. Fields run along +x with the robot's reference heading along +x, so the logs' world frame
is the heading frame the controller works in.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cassie_warp.planning.execute import LOG_SUFFIXES, step_offsets, target_widths
from cassie_warp.td2td.grid import polar_to_cartesian, rotate

FORMAT = "cassie_warp.planning.aim_correction/1"
FEATURES = ("1", "sx", "sy", "sx^2", "sy^2", "sx*sy", "w")


def features(stride: np.ndarray, width: np.ndarray) -> np.ndarray:
    """(T, 7) regression features from mirrored strides (T, 2) and stance widths (T,) [m]."""
    s = np.asarray(stride, dtype=np.float64).reshape(-1, 2)
    sx, sy = s[:, 0], s[:, 1]
    return np.column_stack([np.ones(len(s)), sx, sy, sx**2, sy**2, sx * sy, np.asarray(width, dtype=np.float64).reshape(-1)])


def mirror(xy: np.ndarray, foot) -> np.ndarray:
    """Flip the lateral component of (..., 2) vectors for the right foot (foot 1); its own inverse."""
    out = np.array(xy, dtype=np.float64)
    out[..., 1] *= np.where(np.asarray(foot) == 1, -1.0, 1.0)
    return out


def training_rows(touchdowns: np.ndarray, skip: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From touchdown rows (T, 6) (world, foot, x, y, target x, target y) in walk order: features
    (K, 7), mirrored misses (K, 2) and each row's world, for the touchdowns after each world's first
    ``skip`` whose stride and width are defined (both feet have touched down before)."""
    t = np.asarray(touchdowns, dtype=np.float64).reshape(-1, 6)
    feats, misses, worlds = [], [], []
    for w in np.unique(t[:, 0]):
        tds = t[t[:, 0] == w, 1:]
        stride, width = step_offsets(tds), target_widths(tds)
        keep = np.isfinite(stride).all(1) & np.isfinite(width) & (np.arange(len(tds)) >= skip)
        foot = tds[keep, 0]
        feats.append(features(mirror(stride[keep], foot), width[keep]))
        misses.append(mirror(tds[keep, 1:3] - tds[keep, 3:5], foot))
        worlds.append(np.full(int(keep.sum()), w))
    if not feats:
        return np.zeros((0, len(FEATURES))), np.zeros((0, 2)), np.zeros(0)
    return np.concatenate(feats), np.concatenate(misses), np.concatenate(worlds)


@dataclass
class AimCorrection:
    coef: np.ndarray
    """(7, 2) regression weights of the mirrored miss on ``FEATURES``."""
    info: dict = field(default_factory=dict)
    """How it was fitted: sources, touchdowns, ridge, mean miss before and after."""

    def miss(self, foot, stride: np.ndarray, width) -> np.ndarray:
        """(T, 2) predicted miss [m] (heading frame, not mirrored) of touchdowns of ``foot`` (T,)
        with strides (T, 2) and widths (T,) as ``training_rows`` defines them."""
        foot = np.broadcast_to(np.asarray(foot), np.shape(width)).reshape(-1)
        m = features(mirror(np.asarray(stride).reshape(-1, 2), foot), width) @ self.coef
        return mirror(m, foot)

    @classmethod
    def fit(cls, logs: dict[str, np.ndarray], skip: int, ridge: float = 1e-3) -> AimCorrection:
        """Ridge fit over every run's touchdowns (``logs``: name -> rows, e.g. a ``touchdowns.npz``'s
        controller keys); the intercept is not penalised. ``info`` holds each source's mean miss
        length before and after the fit (in-sample) and a leave-one-source-out figure."""
        parts = {name: training_rows(rows, skip)[:2] for name, rows in logs.items()}
        parts = {k: v for k, v in parts.items() if len(v[0])}
        if not parts:
            raise ValueError("no touchdown with a stride and a stance width to fit on")
        X = np.concatenate([p[0] for p in parts.values()])
        Y = np.concatenate([p[1] for p in parts.values()])
        coef = _ridge(X, Y, ridge)
        held = {}
        if len(parts) > 1:
            for name, (x, y) in parts.items():
                rest = [v for k, v in parts.items() if k != name]
                c = _ridge(np.concatenate([v[0] for v in rest]), np.concatenate([v[1] for v in rest]), ridge)
                held[name] = _before_after(x, y, c)
        info = {
            "sources": sorted(parts), "touchdowns": len(X), "skip": skip, "ridge": ridge,
            "features": list(FEATURES), "in_sample": _before_after(X, Y, coef), "held_out": held,
        }  # fmt: skip
        return cls(coef, info)

    def save(self, path: str | os.PathLike) -> None:
        from cassie_warp.rl import atomic_savez

        atomic_savez(path, format=np.array(FORMAT), coef=self.coef, info=np.array(json.dumps(self.info)))

    @classmethod
    def load(cls, path: str | os.PathLike) -> AimCorrection:
        from cassie_warp.rl import load_tagged_npz

        z = load_tagged_npz(path, FORMAT, "landing-bias aim correction", "tasks/plan.py fit-aim makes it")
        coef = z["coef"].astype(np.float64)
        if coef.shape != (len(FEATURES), 2):
            raise ValueError(f"{path}: coefficients of shape {coef.shape}, expected {(len(FEATURES), 2)}")
        return cls(coef, json.loads(str(z["info"])))


def _ridge(X: np.ndarray, Y: np.ndarray, ridge: float) -> np.ndarray:
    penalty = ridge * len(X) * np.eye(X.shape[1])
    penalty[0, 0] = 0.0
    return np.linalg.solve(X.T @ X + penalty, X.T @ Y)


def _before_after(X: np.ndarray, Y: np.ndarray, coef: np.ndarray) -> dict:
    return {
        "touchdowns": len(X),
        "mean_miss": float(np.linalg.norm(Y, axis=1).mean()),
        "mean_miss_corrected": float(np.linalg.norm(Y - X @ coef, axis=1).mean()),
    }


@dataclass
class AimFitCfg:
    runs: tuple[Path, ...]
    """Evaluation folders (``tasks/plan.py evaluate --out``) whose ``touchdowns.npz`` to fit on."""
    out: Path = Path("runs/planning/aim_correction.npz")
    """Where the correction goes (and its record, the same name with .json)."""
    controllers: tuple[str, ...] = ("planner", "greedy")
    """Whose touchdowns to use (the controllers that aim with the map)."""
    skip: int = 4
    """Touchdowns left out at the start of each walk: the warm-up in place and the one after it,
    whose target the environment set (the evaluation's default warm-up of 2, plus 2)."""
    ridge: float = 1e-3
    """Ridge penalty per touchdown on the non-intercept weights."""


def fit_aim_correction(cfg: AimFitCfg) -> dict:
    """Fits on every run's touchdowns of the chosen controllers; writes the model and its record."""
    from cassie_warp import jsonio

    logs = {}
    for run in cfg.runs:
        path = Path(run) / "touchdowns.npz"
        if not path.is_file():
            raise FileNotFoundError(f"no touchdowns.npz in {run} (tasks/plan.py evaluate writes it)")
        with np.load(path) as z:
            for key in z.files:
                if not key.endswith(LOG_SUFFIXES) and key.split("_d")[0] in cfg.controllers:
                    logs[f"{run}:{key}"] = z[key]
    aim = AimCorrection.fit(logs, cfg.skip, cfg.ridge)
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    aim.save(out)
    jsonio.write(out.with_suffix(".json"), {**aim.info, "coef": aim.coef.tolist()})
    return aim.info


class AimedController:
    """Walks another controller's footsteps with each command aimed off by ``aim``'s predicted miss."""

    def __init__(self, inner, aim: AimCorrection, max_shift: float = 0.1, iterations: int = 4):
        self.inner, self.aim, self.max_shift, self.iterations = inner, aim, max_shift, iterations
        self.name = inner.name

    @property
    def plans(self) -> dict:
        return self.inner.plans

    @property
    def no_path(self) -> dict:
        return self.inner.no_path

    @property
    def last_choice(self) -> int:
        return self.inner.last_choice

    @property
    def last_error(self) -> float:
        return self.inner.last_error

    def __call__(self, world: int, state, field) -> tuple[float, float]:
        L, theta = self.inner(world, state, field)
        if state.foot is None or state.other_target is None:
            return L, theta
        stance = np.asarray(state.stance_xy, dtype=np.float64)
        other = rotate(np.asarray(state.other_target, dtype=np.float64) - stance, -state.heading)
        side = 1.0 if state.foot == 0 else -1.0
        want = polar_to_cartesian((L, theta))
        aim = want.copy()
        for _ in range(self.iterations):
            miss = self.aim.miss(state.foot, aim[None], np.array([side * (aim[1] - other[1])]))[0]
            shift = -miss
            n = np.linalg.norm(shift)
            if n > self.max_shift:
                shift *= self.max_shift / n
            aim = want + shift
        return float(np.hypot(*aim)), float(np.arctan2(aim[1], aim[0]))
