"""Off-stone touchdowns of a crossing evaluation with every landing's miss scaled down.

Reads an evaluation folder of ``tasks/plan.py evaluate`` (its ``metrics.json`` and
``touchdowns.npz``), rebuilds each world's field and reports, per controller and condition, the
share of aimed touchdowns that would land off the stones at target + s * miss and the crossing
that rate gives over the crossed walks' touchdowns (cassie_warp.planning.miss_scaling): how much
more precise the landings must be, with the same aims, for a share of crossings.

    python tools/miss_scaling.py --run docs/planning/stepping/sector/6646_landings_seed0
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402


@dataclass
class Args:
    run: Path
    """Evaluation folder holding metrics.json and touchdowns.npz."""
    scales: tuple[float, ...] = (1.0, 0.75, 0.5, 0.35, 0.25)
    """Factors applied to every landing's miss of its target (1: as walked)."""
    out: Path | None = None
    """JSON written (default: miss_scaling.json in --run)."""
    verbose: bool = False
    """Also print the libraries' messages."""


def main(args: Args) -> dict:
    from cassie_warp.planning.evaluate import read_crossings, touchdown_rows
    from cassie_warp.planning.execute import SUCCESS
    from cassie_warp.planning.miss_scaling import scaled_misses

    if any(not s >= 0 for s in args.scales):
        cli.fail(f"--scales must be non-negative, got {args.scales}")
    with cli.checked():
        crossings = read_crossings(args.run)
    report = {"run": str(args.run), "skip": crossings[0].skip if crossings else None, "conditions": {}}
    for c in crossings:
        outcome = c.result.outcome
        rows = scaled_misses(touchdown_rows(c.result, range(len(outcome))), outcome, c.fields, args.scales, c.skip)
        report["conditions"][f"{c.controller}_d{c.density:g}_g{c.gap:g}"] = rows
        print(f"{c.controller}, density {c.density:g}, gap {c.gap:g} m: {int(np.sum(outcome == SUCCESS))} of {len(outcome)} crossed")
        print("| miss scale | mean miss | off a stone | crossing estimate |\n|---|---|---|---|")
        for r in rows:
            est = "-" if r["crossing_estimate"] is None else f"{100 * r['crossing_estimate']:.0f} %"
            miss = "-" if r["miss_m"] is None else f"{r['miss_m']:.3f} m"
            print(f"| {r['scale']:g} | {miss} | {r['off_stone']} of {r['touchdowns']} ({100 * r['off_stone_rate']:.1f} %) | {est} |")
    from cassie_warp.rl import atomic_write_json

    out = args.out or args.run / "miss_scaling.json"
    atomic_write_json(out, report)
    print(f"wrote {out}")
    return report


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
