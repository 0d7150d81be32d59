"""Checkpoints compared on the same stepping-stone fields, seed by seed.

Groups crossing-evaluation folders (``tasks/plan.py evaluate --out``) by name, less a trailing
``_seed<n>`` (``bank100_8046_seed12`` belongs to ``bank100_8046``; with folders from several
parents, ``h100/bank100_8046``), and keeps the seeds that every group walked. Per group: the
fields crossed; the share of aimed touchdowns that ended a walk off a stone; the mean miss and the
shares of misses over each ``--tail`` threshold; the walks that ended off a stone, binned by their
last miss; and how often a miss over the first threshold is followed by another (misses come in
runs). Then every group against the baseline, seed by seed on the same fields: the mean
difference in fields crossed and in mean miss, each with its standard error, and on how many seeds
it was better. The walks of one seed are chaotic, so a checkpoint run twice differs too: read a
difference against its standard error, not alone.

    python tools/compare_crossings.py --runs docs/planning/stepping/sector/h100/bank100_7796_seed* \\
        docs/planning/stepping/sector/h100/bank100_8046_seed*
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402

SEED_SUFFIX = re.compile(r"_seed\d+$")


@dataclass
class Args:
    runs: tuple[Path, ...]
    """Evaluation folders holding metrics.json and touchdowns.npz, named ``<group>_seed<n>``."""
    controller: str = "planner"
    """Whose walks to compare."""
    baseline: str | None = None
    """Group the others are compared with (default: the first group by name)."""
    tail: tuple[float, ...] = (0.1, 0.2)
    """Miss thresholds [m], increasing: the shares of aimed touchdowns beyond each, and the bins of the
    walks' last misses."""
    out: Path | None = None
    """JSON written with every group's totals, per-seed values and paired differences (default: none)."""
    verbose: bool = False
    """Also print the libraries' messages."""


def seed_walks(crossing) -> dict:
    """One seed's walks of one condition: fields crossed, aimed misses and the last miss of every walk
    that ended off a stone after an aimed touchdown (the walks ``CrossingResult.landings`` counts)."""
    from cassie_warp.planning.execute import OFF_STONE, SUCCESS

    result, skip = crossing.result, crossing.skip
    misses, last, pairs = [], [], []
    for w, rows in enumerate(result.touchdowns):
        aimed = np.asarray(rows, dtype=np.float64).reshape(-1, 5)[skip:]
        miss = np.hypot(aimed[:, 1] - aimed[:, 3], aimed[:, 2] - aimed[:, 4])
        misses.append(miss)
        pairs.append(np.stack([miss[:-1], miss[1:]], axis=1) if len(miss) > 1 else np.zeros((0, 2)))
        if result.outcome[w] == OFF_STONE and len(miss):
            last.append(miss[-1])
    return {
        "fields": len(result.outcome),
        "crossed": int(np.sum(result.outcome == SUCCESS)),
        "off_stone": len(last),
        "misses": np.concatenate(misses) if misses else np.zeros(0),
        "last_misses": np.asarray(last),
        "pairs": np.concatenate(pairs) if pairs else np.zeros((0, 2)),
    }


def collect(runs, controller: str) -> dict:
    """(group, density, gap) -> {seed: seed_walks}; a group may hold a seed once. The seed is the
    evaluation's own (its metrics.json), not the folder's name."""
    from cassie_warp.planning.evaluate import read_crossings

    groups: dict = {}
    # Folders of one name from several parents (one checkpoint on two GPUs) stay apart.
    by_parent = len({Path(r).resolve().parent for r in runs}) > 1
    for run in runs:
        run = Path(run)
        crossings = [c for c in read_crossings(run) if c.controller == controller]
        if not crossings:
            raise ValueError(f"{run} holds no walks of the {controller} controller")
        seed = int(json.loads((run / "metrics.json").read_text())["config"]["seed"])
        where = run.resolve()
        group = SEED_SUFFIX.sub("", where.name)
        if by_parent:
            group = f"{where.parent.name}/{group}"
        for c in crossings:
            per_seed = groups.setdefault((group, c.density, c.gap), {})
            if seed in per_seed:
                raise ValueError(f"{run}: group {group} already has seed {seed} at density {c.density:g}, gap {c.gap:g}")
            per_seed[seed] = seed_walks(c)
    return groups


def totals(per_seed: dict, seeds, tail) -> dict:
    walks = [per_seed[s] for s in seeds]
    misses = np.concatenate([w["misses"] for w in walks])
    last = np.concatenate([w["last_misses"] for w in walks])
    pairs = np.concatenate([w["pairs"] for w in walks])
    big = pairs[:, 0] > tail[0]
    edges = [0.0, *tail, np.inf]
    return {
        "fields": sum(w["fields"] for w in walks),
        "crossed": sum(w["crossed"] for w in walks),
        "aimed_touchdowns": int(len(misses)),
        "off_stone_walks": sum(w["off_stone"] for w in walks),
        "ended_share": sum(w["off_stone"] for w in walks) / max(len(misses), 1),
        "miss_mean_m": float(misses.mean()) if len(misses) else None,
        "over_m": {f"{t:g}": float(np.mean(misses > t)) if len(misses) else None for t in tail},
        "last_miss_bins": [
            {"miss_m": [lo, None if np.isinf(hi) else hi], "walks": int(np.sum((last >= lo) & (last < hi)))}
            for lo, hi in zip(edges[:-1], edges[1:])
        ],
        # Misses come in runs: how often the next aimed touchdown misses by over tail[0] after one
        # that did and after one that did not.
        "next_over_after": {
            "over": {"pairs": int(big.sum()), "share": float(np.mean(pairs[big, 1] > tail[0])) if big.any() else None},
            "not_over": {
                "pairs": int((~big).sum()),
                "share": float(np.mean(pairs[~big, 1] > tail[0])) if (~big).any() else None,
            },
        },
        "crossed_per_seed": [w["crossed"] for w in walks],
    }


def paired(a: np.ndarray, b: np.ndarray) -> dict:
    """b − a over the seeds: mean, standard error, and the seeds where b is above or below a."""
    d = b - a
    se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else None
    return {"mean": float(d.mean()), "se": se, "above": int(np.sum(d > 0)), "below": int(np.sum(d < 0))}


def compare(groups: dict, baseline: str | None, tail) -> dict:
    conditions = sorted({(d, g) for _, d, g in groups})
    report = {}
    for density, gap in conditions:
        names = sorted(n for n, d, g in groups if (d, g) == (density, gap))
        base = baseline if baseline is not None else names[0]
        if base not in names:
            raise ValueError(f"--baseline {base} walked no fields at density {density:g}, gap {gap:g} (groups: {', '.join(names)})")
        seeds = sorted(set.intersection(*(set(groups[(n, density, gap)]) for n in names)))
        if not seeds:
            raise ValueError(f"density {density:g}, gap {gap:g}: no seed walked by every group ({', '.join(names)})")
        cond = {"seeds": seeds, "baseline": base, "groups": {}}
        for n in names:
            per_seed = groups[(n, density, gap)]
            entry = totals(per_seed, seeds, tail)
            if n != base:
                ref = groups[(base, density, gap)]
                crossed = [np.array([g[s]["crossed"] for s in seeds], float) for g in (ref, per_seed)]
                miss = [np.array([g[s]["misses"].mean() for s in seeds]) for g in (ref, per_seed)]
                entry["against_baseline"] = {"crossed": paired(*crossed), "miss_mean_m": paired(*miss)}
            cond["groups"][n] = entry
        report[f"d{density:g}_g{gap:g}"] = cond
    return report


def pm(p: dict, scale: float = 1.0, digits: int = 2) -> str:
    se = "n/a" if p["se"] is None else f"{scale * p['se']:.{digits}f}"
    return f"{scale * p['mean']:+.{digits}f} ± {se}"


def print_report(report: dict, tail) -> None:
    for key, cond in report.items():
        seeds = cond["seeds"]
        print(f"\n{key}: seeds {seeds[0]}–{seeds[-1]} ({len(seeds)}), baseline {cond['baseline']}\n")
        over = " | ".join(f"over {t:g} m" for t in tail)
        bins = " / ".join(f"{b['miss_m'][0]:g}–{b['miss_m'][1]:g}" if b["miss_m"][1] is not None else f"≥ {b['miss_m'][0]:g}"
                          for b in next(iter(cond["groups"].values()))["last_miss_bins"])
        print(f"| group | crossed | ended a walk | mean miss | {over} | walks ending by last miss [m] ({bins}) "
              f"| next miss over {tail[0]:g} m, after one over / not | crossed, per seed vs baseline "
              f"| mean miss [mm], per seed vs baseline |")
        print("|---" * (8 + len(tail)) + "|")
        for name, g in cond["groups"].items():
            shares = " | ".join(f"{100 * g['over_m'][f'{t:g}']:.2f} %" for t in tail)
            ends = " / ".join(str(b["walks"]) for b in g["last_miss_bins"])
            vs = g.get("against_baseline")
            c = "—" if vs is None else f"{pm(vs['crossed'])} ({vs['crossed']['above']} above, {vs['crossed']['below']} below)"
            m = "—" if vs is None else f"{pm(vs['miss_mean_m'], 1000, 1)} ({vs['miss_mean_m']['below']} smaller)"
            nxt = " / ".join(
                "n/a" if g["next_over_after"][k]["share"] is None else f"{100 * g['next_over_after'][k]['share']:.1f} %"
                for k in ("over", "not_over")
            )
            print(f"| {name} | {g['crossed']} of {g['fields']} ({100 * g['crossed'] / g['fields']:.1f} %) "
                  f"| {100 * g['ended_share']:.2f} % of {g['aimed_touchdowns']} | {g['miss_mean_m']:.4f} m | {shares} "
                  f"| {ends} | {nxt} | {c} | {m} |")


def main(args: Args) -> dict:
    from cassie_warp.rl import atomic_write_json

    if not args.runs:
        cli.fail("--runs needs at least one evaluation folder")
    if not args.tail or any(t <= 0 for t in args.tail) or list(args.tail) != sorted(set(args.tail)):
        cli.fail(f"--tail must be positive, increasing thresholds, got {list(args.tail)}")
    with cli.checked():
        groups = collect(args.runs, args.controller)
        report = compare(groups, args.baseline, args.tail)
    print_report(report, args.tail)
    if args.out is not None:
        atomic_write_json(args.out, {"runs": [str(r) for r in args.runs], "controller": args.controller, "conditions": report})
        print(f"\nwrote {args.out}")
    return report


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
