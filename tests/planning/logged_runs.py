"""Crossing-evaluation folders written by hand (metrics.json and touchdowns.npz), for the tools
that read them back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cassie_warp.planning.stones import StoneFieldCfg

# Full field: the first grid column's stones span x in [0.45, 0.75].
CENTRE = (0.6, 0.0)


def write_run(folder: Path, worlds, outcome, warmup=0, seed=0, choices=None, predicted=None):
    """An evaluation folder of one planner condition: ``worlds`` lists each world's (miss x, miss y)
    per touchdown, every target the stone at CENTRE; ``choices``, each touchdown's choice in the
    same order, and ``predicted``, each touchdown's predicted error, are logged when given."""
    folder.mkdir(parents=True)
    stones = vars(StoneFieldCfg(density=1.0, gap=0.1))
    config = {"stones": stones, "crossing": {"warmup_touchdowns": warmup}, "seed": seed}
    (folder / "metrics.json").write_text(json.dumps({"config": config}))
    rows = [
        (w, i % 2, CENTRE[0] + mx, CENTRE[1] + my, *CENTRE)
        for w, misses in enumerate(worlds)
        for i, (mx, my) in enumerate(misses)
    ]
    key = "planner_d1_g0.1"
    logs = {key: np.array(rows, np.float32), f"{key}_outcome": np.array(outcome, np.int8)}
    if choices is not None:
        logs[f"{key}_choice"] = np.array([c for world in choices for c in world], np.int8)
    if predicted is not None:
        logs[f"{key}_predicted"] = np.array([e for world in predicted for e in world], np.float32)
    np.savez(folder / "touchdowns.npz", **logs)
