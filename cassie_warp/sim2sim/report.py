"""Newton vs MuJoCo: the side-by-side table, the verdict against thresholds, the stress sweep."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Thresholds:
    max_fall_rate: float = 0.0
    """Largest fall rate allowed in a nominal test, in either simulator."""
    max_gap: float = 0.03
    """Largest |MuJoCo - Newton| difference of a nominal test's mean step error [m]."""
    max_push_fall_gap: float = 0.0
    """Largest excess of MuJoCo's fall rate over Newton's in the push test."""


def _summary(r: dict | None) -> dict | None:
    if r is None:
        return None
    keys = ("worlds", "falls", "fall_rate", "touchdowns", "step_error_mean", "step_error_std")
    return {k: r[k] for k in keys}


def compare(newton: dict | None, mujoco: dict, th: Thresholds) -> tuple[list[dict], list[dict]]:
    """Rows of the side-by-side table and the checks of the verdict."""
    rows, checks = [], []

    def check(name: str, value: float | None, limit: float) -> bool:
        ok = value is not None and math.isfinite(value) and value <= limit + 1e-12
        checks.append({"check": name, "value": value, "limit": limit, "passed": bool(ok)})
        return ok

    for name, mj in mujoco.items():
        nw = None if newton is None else newton.get(name)
        gap = None
        if nw is not None and nw["step_error_mean"] is not None and mj["step_error_mean"] is not None:
            gap = mj["step_error_mean"] - nw["step_error_mean"]
        ok = True
        if mj["nominal"]:
            for sim, r in (("newton", nw), ("mujoco", mj)):
                if r is not None:
                    ok &= check(f"{name}: {sim} fall rate", r["fall_rate"], th.max_fall_rate)
            if nw is not None:
                ok &= check(f"{name}: |step-error gap| [m]", None if gap is None else abs(gap), th.max_gap)
        elif nw is not None:
            ok &= check(f"{name}: mujoco - newton fall rate", mj["fall_rate"] - nw["fall_rate"], th.max_push_fall_gap)
        rows.append(
            {
                "test": name,
                "nominal": mj["nominal"],
                "newton": _summary(nw),
                "mujoco": _summary(mj),
                "gap": gap,
                "passed": ok,
            }
        )
    return rows, checks


def _err(r: dict | None) -> str:
    if r is None:
        return "-"
    if r["step_error_mean"] is None:
        return "n/a (0)"
    return f"{r['step_error_mean']:.3f} ± {r['step_error_std']:.3f} ({r['touchdowns']})"


def _falls(r: dict | None) -> str:
    return "-" if r is None else f"{r['falls']}/{r['worlds']}"


def comparison_table(rows: list[dict]) -> str:
    lines = [
        "| test | nominal | Newton falls | MuJoCo falls | Newton step error [m] | MuJoCo step error [m] | gap [m] | |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        gap = "-" if r["gap"] is None else f"{r['gap']:+.3f}"
        lines.append(
            f"| {r['test']} | {'yes' if r['nominal'] else 'no'} | {_falls(r['newton'])} | {_falls(r['mujoco'])} | "
            f"{_err(r['newton'])} | {_err(r['mujoco'])} | {gap} | {'ok' if r['passed'] else 'FAIL'} |"
        )
    return "\n".join(lines)


def verdict_text(checks: list[dict], missing: list[str] = ()) -> str:
    """PASS only when every check passed and nothing of the full gate is ``missing``; a failed
    check is a FAIL however short the run."""
    failed = [c for c in checks if not c["passed"]]
    if failed:
        parts = []
        for c in failed:
            v = "n/a" if c["value"] is None else f"{c['value']:.3f}"
            parts.append(f"{c['check']} = {v} > {c['limit']:g}")
        return f"FAIL: {len(failed)} of {len(checks)} checks: " + "; ".join(parts)
    if missing:
        return f"INCOMPLETE ({'; '.join(missing)}): all {len(checks)} checks passed, but the full gate did not run"
    return f"PASS: all {len(checks)} checks"


def delay_text(delays: list[float]) -> str:
    """The torque delays [s] a simulator's worlds ran with, in milliseconds."""
    return " / ".join(f"{d * 1e3:g} ms" for d in delays) or "-"


def sweep_row(param: str, value, mujoco: dict, newton: dict | None) -> dict:
    """One value of a stress sweep: MuJoCo's falls and its step-error gap to the Newton baseline."""
    gaps = {}
    for name, mj in mujoco.items():
        nw = None if newton is None else newton.get(name)
        if nw is not None and nw["step_error_mean"] is not None and mj["step_error_mean"] is not None:
            gaps[name] = mj["step_error_mean"] - nw["step_error_mean"]
        else:
            gaps[name] = None
    nominal = [r for r in mujoco.values() if r["nominal"]]
    nominal_gaps = [abs(gaps[r["test"]]) for r in nominal if gaps[r["test"]] is not None]
    errors = [r["step_error_mean"] for r in nominal if r["step_error_mean"] is not None]
    return {
        "param": param,
        "value": value,
        "nominal_falls": sum(r["falls"] for r in nominal),
        "nominal_worlds": sum(r["worlds"] for r in nominal),
        "push_falls": sum(r["falls"] for r in mujoco.values() if not r["nominal"]),
        "push_worlds": sum(r["worlds"] for r in mujoco.values() if not r["nominal"]),
        "max_abs_gap": max(nominal_gaps) if nominal_gaps else None,
        "nominal_step_error": float(sum(errors) / len(errors)) if errors else None,
        "gaps": gaps,
        "mujoco": {k: _summary(v) for k, v in mujoco.items()},
    }


def sweep_table(rows: list[dict]) -> str:
    if not rows:
        return ""
    tests = list(rows[0]["gaps"])
    head = f"| {rows[0]['param']} | nominal falls | push falls | MuJoCo step error [m] | max abs gap [m] | "
    lines = [head + " | ".join(f"gap {t} [m]" for t in tests) + " |", "|" + "---|" * (5 + len(tests))]
    fmt = lambda v, spec: "-" if v is None else format(v, spec)
    for r in rows:
        cells = [fmt(r["gaps"][t], "+.3f") for t in tests]
        falls = f"{r['nominal_falls']}/{r['nominal_worlds']} | {r['push_falls']}/{r['push_worlds']}"
        errors = f"{fmt(r['nominal_step_error'], '.3f')} | {fmt(r['max_abs_gap'], '.3f')}"
        lines.append(f"| {r['value']} | {falls} | {errors} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown_report(report: dict) -> str:
    s = report["settings"]
    lines = [
        "# Sim-to-sim validation: Newton vs C MuJoCo",
        "",
        f"Policy: `{report['policy']['path']}` (sha256 {report['policy']['sha256'][:12]}).",
        f"Newton: {s['newton']}. MuJoCo: {s['mujoco']}.",
        f"Suite: {s['suite']}.",
        "",
        comparison_table(report["comparison"]),
        "",
        f"**Verdict: {report['verdict']}**",
        "",
        f"Thresholds: {s['thresholds']}.",
    ]
    if report.get("model_differences") is not None:
        from cassie_warp.sim2sim.model_diff import differences_table

        lines += ["", "## Newton's MuJoCo model vs ours", "", differences_table(report["model_differences"])]
    params = list(dict.fromkeys(r["param"] for r in report.get("sweep") or []))
    for param in params:
        rows = [r for r in report["sweep"] if r["param"] == param]
        lines += ["", f"## Stress sweep: {param}", "", sweep_table(rows)]
    lines += ["", f"Wall clock: {report['timing']}."]
    return "\n".join(lines) + "\n"


def write_report(report: dict, json_path: Path | None, md_path: Path | None) -> None:
    from cassie_warp import jsonio

    if json_path is not None:
        jsonio.write(json_path, report)
    if md_path is not None:
        md_path = Path(md_path)
        md_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = md_path.with_suffix(md_path.suffix + ".tmp")
        tmp.write_text(markdown_report(report))
        tmp.replace(md_path)
