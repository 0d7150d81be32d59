"""How often a crossing's touchdowns would land off the stones if the policy missed less.

    rows = scaled_misses(touchdowns, outcome, fields, scales=(1.0, 0.5, 0.25), skip=4)

Each touchdown that missed its target by the vector m is moved to target + s * m, with the
controller's targets held as walked, and tested against its world's stones. A scale of 1 gives
back the walks' own off-stone touchdowns. The walks are not run again: what a policy s times as
precise would reach with the same aims, not what its own walks would do. The crossing estimate
takes the off-stone rate as independent per touchdown over as many touchdowns as the crossed walks
took, so it says how precise the landings must become for a share of crossings, not a measurement.
"""

from __future__ import annotations

import numpy as np

from cassie_warp.planning.execute import SUCCESS
from cassie_warp.planning.stones import StoneField


def scaled_misses(touchdowns: np.ndarray, outcome: np.ndarray, fields: list[StoneField], scales, skip: int) -> list[dict]:
    """Per scale s: the touchdowns after each world's first ``skip`` (those the controller aimed),
    how many land off every stone at target + s * miss, that rate, their mean miss and the crossing
    estimate (1 - rate) ** n, n the mean aimed touchdowns of the crossed walks (None: none crossed).

    ``touchdowns``: (T, 6) rows (world, foot, x, y, target x, target y) in walk order, as
    ``touchdowns.npz`` holds them; ``outcome``: (N,) the worlds' outcomes; ``fields``: the N fields."""
    t = np.asarray(touchdowns, dtype=np.float64).reshape(-1, 6)
    outcome = np.asarray(outcome)
    if len(fields) != len(outcome):
        raise ValueError(f"{len(fields)} fields for {len(outcome)} worlds")
    world = t[:, 0].astype(int)
    if len(t) and (world.min() < 0 or world.max() >= len(outcome)):
        raise ValueError("touchdown rows name a world outside the outcome array")
    index = np.zeros(len(t), dtype=int)
    for w in np.unique(world):
        index[world == w] = np.arange(np.sum(world == w))
    aimed = index >= skip
    landing, target = t[:, 2:4], t[:, 4:6]
    miss = landing - target
    per_world = np.bincount(world[aimed], minlength=len(outcome))
    crossed = per_world[outcome == SUCCESS]
    n = float(crossed.mean()) if len(crossed) else None
    out = []
    for s in scales:
        if not s >= 0:
            raise ValueError(f"scales must be non-negative, got {s}")
        moved = target + s * miss
        off = np.zeros(len(t), dtype=bool)
        for w in np.unique(world):
            k = world == w
            off[k] = ~fields[w].footholds().contains(moved[k])
        count = int(off[aimed].sum())
        total = int(aimed.sum())
        rate = count / total if total else float("nan")
        out.append(
            {
                "scale": float(s),
                "touchdowns": total,
                "off_stone": count,
                "off_stone_rate": rate,
                "miss_m": float(np.mean(np.linalg.norm(s * miss[aimed], axis=1))) if total else None,
                "crossing_estimate": None if n is None or not total else float((1.0 - rate) ** n),
                "touchdowns_per_crossing": n,
            }
        )
    return out
