"""One planning evaluation from several runs of it (``plan.py evaluate`` split with ``--gaps``, or a
reachability-only run beside the crossings): rows joined, the table and success figure redrawn.

Runs are joined only when they evaluate the same thing: the same policy, models, planner, field
and crossing settings and seed; the crossing runs also the same number of fields. Their gaps and
densities may differ, and a (controller, density, gap) given by two runs is refused.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from cassie_warp.planning.evaluate import CONTROLLERS, moderate_success, table

# Settings a run's numbers depend on (its gaps, densities, controllers and output do not).
_SHARED = ("policy", "error_model", "state_model", "walker_states", "miss_model", "planner", "seed", "moderate")
_CROSSING = ("fields", "straight_length", "crossing")
_FIELD_FREE = ("gap", "density")  # of `stones`, which each condition sets


@dataclass
class PlanMergeCfg:
    runs: tuple[Path, ...]
    """Evaluation folders (each with its metrics.json) to join."""
    out: Path = Path("runs/planning/eval")
    """Where the joined metrics.json, table.md and success_vs_gap.png go (field_example.png is
    copied from the run that drew it)."""


def _settings(config: dict, crossing: bool) -> dict:
    keys = _SHARED + (_CROSSING if crossing else ())
    s = {k: config.get(k) for k in keys}
    s["crossing"] = {k: v for k, v in (config.get("crossing") or {}).items() if k != "device"} if crossing else None
    s["stones"] = {k: v for k, v in (config.get("stones") or {}).items() if k not in _FIELD_FREE}
    return s


def _differs(a: dict, b: dict) -> list[str]:
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def merge_evaluations(cfg: PlanMergeCfg) -> dict:
    from cassie_warp import jsonio
    from cassie_warp.planning.plots import success_figure

    if len(cfg.runs) < 1:
        raise SystemExit("merge needs at least one evaluation folder")
    runs = []
    for folder in cfg.runs:
        path = Path(folder) / "metrics.json"
        if not path.is_file():
            raise SystemExit(f"no metrics.json in {folder} (plan.py evaluate writes it)")
        runs.append((Path(folder), json.loads(path.read_text())))
    first = runs[0][1]["config"]
    crossing_ref = next((m["config"] for _, m in runs if m["rows"]), None)
    rows, reach, seen = [], None, {}
    for folder, m in runs:
        diff = _differs(_settings(first, False), _settings(m["config"], False))
        if m["rows"] and crossing_ref is not None:
            diff += _differs(_settings(crossing_ref, True), _settings(m["config"], True))
        if diff:
            raise SystemExit(f"{folder} is not the same evaluation as {runs[0][0]} (differs in {sorted(set(diff))})")
        for r in m["rows"]:
            key = (r["controller"], r["density"], r["gap"])
            if key in seen:
                raise SystemExit(f"{key} is in both {seen[key]} and {folder}")
            seen[key] = folder
            rows.append(r)
        if m.get("reachability_iou"):
            if reach is not None:
                raise SystemExit(f"two runs hold a reachability IoU ({folder} and an earlier one): give one")
            reach = m["reachability_iou"]
    rows.sort(key=lambda r: (r["gap"], r["density"], CONTROLLERS.index(r["controller"])))
    controllers = tuple(c for c in CONTROLLERS if any(r["controller"] == c for r in rows))
    densities = sorted({r["density"] for r in rows})
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = {
        "rows": rows,
        "moderate": moderate_success(rows, first["moderate"]),
        "reachability_iou": reach,
        "complete": all(m.get("complete", True) for _, m in runs),
        "seconds": round(sum(m["seconds"] for _, m in runs), 1),
        "config": first,
        "runs": [{"folder": str(f), "seconds": m["seconds"], "config": m["config"]} for f, m in runs],
    }
    jsonio.write(out / "metrics.json", metrics)
    (out / "table.md").write_text(table(rows, controllers, reach))
    if rows:
        success_figure(rows, densities, controllers).savefig(out / "success_vs_gap.png", dpi=130)
    example = next((f / "field_example.png" for f, _ in runs if (f / "field_example.png").is_file()), None)
    if example is not None and example.resolve() != (out / "field_example.png").resolve():
        shutil.copyfile(example, out / "field_example.png")
    return metrics
