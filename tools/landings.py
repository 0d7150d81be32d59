"""Where the aimed touchdowns of crossing evaluations landed, pooled over evaluation folders.

Reads each folder's ``metrics.json`` and ``touchdowns.npz`` (``tasks/plan.py evaluate --out``),
rebuilds the walked fields and computes ``CrossingResult.landings`` over all the folders' walks
of each controller, density and gap: the misses, the targets' margins, and the shares of
touchdowns that ended a walk and that missed by over 0.1 m, binned by stance width, stride, its
change, the target's margin and the previous landing's margin, and where the logs hold them
by how the controller chose each command (plan, greedy choice with or without a safe command),
with the map's predicted errors set beside the misses.
Folders written before a bin existed get it too.

    python tools/landings.py --runs docs/planning/stepping/sector/h200/step10_7446_seed0 \
        docs/planning/stepping/sector/h200/step10_7446_seed1
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402

BINNINGS = {
    "by_target_margin": ("target_margin_m", "target margin"),
    "by_previous_margin": ("previous_margin_m", "previous landing's margin"),
    "by_width": ("width_m", "stance width"),
    "by_length": ("length_m", "stride"),
    "by_change": ("change_m", "stride change"),
}


@dataclass
class Args:
    runs: tuple[Path, ...]
    """Evaluation folders holding metrics.json and touchdowns.npz; their walks of the same
    controller, density and gap are pooled."""
    out: Path | None = None
    """JSON written with every condition's landings (default: none)."""
    verbose: bool = False
    """Also print the libraries' messages."""


def pooled(runs) -> dict:
    """(controller, density, gap) -> (CrossingResult, fields, skip) over every folder in ``runs``."""
    from cassie_warp.planning.evaluate import read_crossings
    from cassie_warp.planning.execute import CrossingResult

    groups: dict = {}
    for run in runs:
        for c in read_crossings(run):
            groups.setdefault((c.controller, c.density, c.gap), []).append(c)
    out = {}
    for key, parts in groups.items():
        skips = {c.skip for c in parts}
        if len(skips) > 1:
            name, density, gap = key
            raise ValueError(
                f"{name} at density {density:g}, gap {gap:g}: the folders' warm-ups differ "
                f"({sorted(skips)} skipped touchdowns)"
            )
        # Choices and predictions only where every folder logged them (older logs have none).
        choices = [c.result.choices for c in parts]
        predicted = [c.result.predicted for c in parts]
        result = CrossingResult(
            np.concatenate([c.result.outcome for c in parts]),
            [t for c in parts for t in c.result.touchdowns],
            None if any(c is None for c in choices) else [k for c in choices for k in c],
            None if any(p is None for p in predicted) else [k for p in predicted for k in p],
        )
        out[key] = (result, [f for c in parts for f in c.fields], skips.pop())
    return out


def bin_label(edges) -> str:
    lo, hi = edges
    if lo is None:
        return f"< {hi:g} m"
    return f"≥ {lo:g} m" if hi is None else f"{lo:g}–{hi:g} m"


def main(args: Args) -> dict:
    from cassie_warp.planning.execute import LARGE_MISS_M, SUCCESS
    from cassie_warp.rl import atomic_write_json

    if not args.runs:
        cli.fail("--runs needs at least one evaluation folder")
    with cli.checked():
        groups = pooled(args.runs)
    report = {"runs": [str(r) for r in args.runs], "conditions": {}}
    for (name, density, gap), (result, fields, skip) in sorted(groups.items()):
        landings = result.landings(fields, skip)
        report["conditions"][f"{name}_d{density:g}_g{gap:g}"] = landings
        crossed = int(np.sum(result.outcome == SUCCESS))
        print(f"\n{name}, density {density:g}, gap {gap:g} m: {crossed} of {len(result.outcome)} crossed")
        if landings["miss_m"] is None:
            print("no aimed touchdowns")
            continue
        print(
            f"{landings['touchdowns']} aimed touchdowns, {landings['off_stone_walks']} ended a walk off a stone; "
            f"miss {landings['miss_m']['mean']:.3f} m (q90 {landings['miss_m']['q90']:.3f} m), "
            f"target margin {landings['target_margin_m']['mean']:.3f} m"
        )
        for binning, (key, title) in BINNINGS.items():
            print(f"\n| {title} | touchdowns | ended a walk | mean miss | over {LARGE_MISS_M:g} m |\n|---|---|---|---|---|")
            for b in landings[binning]:
                if not b["touchdowns"]:
                    continue
                share = 100.0 * b["ended_walk"] / b["touchdowns"]
                ended = f"{b['ended_walk']} ({share:.1f} %)"
                large = 100.0 * b["over_large_miss"]
                print(f"| {bin_label(b[key])} | {b['touchdowns']} | {ended} | {b['miss_m']:.3f} m | {large:.1f} % |")
        fit = landings.get("predicted_error")
        if fit is not None:
            corr = "–" if fit["correlation"] is None else f"{fit['correlation']:.2f}"
            print(
                f"\nthe map's predicted error over {fit['touchdowns']} touchdowns: {fit['predicted_m']:.3f} m against "
                f"a miss of {fit['miss_m']:.3f} m (miss / predicted {fit['miss_over_predicted']:.2f}, correlation {corr})"
            )
        if "by_choice" in landings:
            print(
                f"\n| choice | touchdowns | ended a walk | mean miss | over {LARGE_MISS_M:g} m | target margin |"
                "\n|---|---|---|---|---|---|"
            )
            for b in landings["by_choice"]:
                share = 100.0 * b["ended_walk"] / b["touchdowns"]
                print(
                    f"| {b['choice']} | {b['touchdowns']} | {b['ended_walk']} ({share:.1f} %) | {b['miss_m']:.3f} m | "
                    f"{100.0 * b['over_large_miss']:.1f} % | {b['target_margin_m']:.3f} m |"
                )
    if args.out is not None:
        atomic_write_json(args.out, report)
        print(f"\nwrote {args.out}")
    return report


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
