"""``report.md``: every experiment's numbers as Markdown tables (ready to paste into
docs/RESULTS.md), its plot, and where its raw data is, built from the JSON files in a folder."""

from __future__ import annotations

import json
from pathlib import Path

from cassie_warp.evaluation.protocol import HIT_THRESHOLD, PAPER_RANDOM, RANDOM_RANGES, TOUCHDOWN_MEASUREMENT

ORDER = ("sweep", "random", "constant", "sequence", "maneuvers", "push", "terrain")


def pm(stats_or_pair, digits: int = 2) -> str:
    """'mean ± std' of a summary_stats dict or a (mean, std) pair; '–' when missing."""
    if stats_or_pair is None:
        return "–"
    if isinstance(stats_or_pair, dict):
        m, s = stats_or_pair.get("mean"), stats_or_pair.get("std")
    else:
        m, s = stats_or_pair
    if m is None:
        return "–"
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def pct(x) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def _files(name: str, data: dict) -> list[str]:
    lines = []
    if data.get("plot"):
        lines += [f"![{name}]({data['plot']})", ""]
    m = data["meta"]
    lines += [f"Raw data: [`{name}.json`]({name}.json) ({m['wall_s']:.0f} s on {m.get('gpu') or m['device']}).", ""]
    return lines


def sweep_section(d: dict) -> list[str]:
    s, c = d["summary"], d["config"]
    lines = ["## Constant commands (step-error map)", ""]
    lines += _table(
        [
            "grid",
            "cells",
            "share of cells < 0.1 m",
            "share < 0.1 m of cells that kept walking",
            "mean of cell means [m]",
            "cells that fell",
        ],
        [
            [
                f"X {c['x_min']}–{c['x_max']} m, Y ±{c['y_max']} m, {c['spacing']} m",
                s["cells"],
                pct(s["share_below_0.1m"]),
                pct(s["share_below_0.1m_of_complete"]),
                "–" if s["mean_of_cell_means"] is None else f"{s['mean_of_cell_means']:.3f}",
                s["cells_fell"],
            ]
        ],
    )
    lines += ["", d["skipped"], "Paper: the majority of cells below 0.1 m.", ""]
    return lines + _files("sweep", d)


def _with_survival(cell: dict | None) -> str:
    if not cell or cell.get("survival") is None:
        return pm(cell)
    return f"{pm(cell)} (surv. {pct(cell['survival'])}, hits {pct(cell['hit_rate_of_planned'])})"


def _mode_name(mode: str) -> str:
    return "Learned γ" if mode == "learned" else mode.capitalize()


def _learned_vs_heuristic(table: dict, labels: list[str]) -> list:
    """The learned row's mean error relative to the heuristic row's (negative: lower), per column."""
    row = ["Learned γ vs Heuristic (ours)"]
    for label in labels:
        a, b = table["learned"].get(label), table["heuristic"].get(label)
        if not a or not b or a["mean"] is None or not b["mean"]:
            row.append("–")
        else:
            change = 100 * (a["mean"] / b["mean"] - 1)
            row.append(f"{change:+.0f} % error, survival {pct(a['survival'])} vs {pct(b['survival'])}")
    return row


def random_section(d: dict) -> list[str]:
    table, c = d["summary"]["table"], d["config"]
    labels = [label for label, _, _ in RANDOM_RANGES]
    lines = ["## Random commands (U_next = U_prev + ΔU)", ""]
    rows = []
    for mode in c["gamma_modes"]:
        cells = table.get(mode, {})
        rows.append([f"{_mode_name(mode)} (ours)"] + [_with_survival(cells.get(label)) for label in labels])
        if mode in PAPER_RANDOM:
            rows.append([f"{mode.capitalize()} (paper)"] + [pm(p) for p in PAPER_RANDOM[mode]])
    goal_row = ["Goal: every row ≤ paper Heuristic"]
    for k, label in enumerate(labels):
        means = [
            table[m][label]["mean"]
            for m in c["gamma_modes"]
            if label in table.get(m, {}) and table[m][label]["mean"] is not None
        ]
        goal = PAPER_RANDOM["heuristic"][k][0]
        if not means:
            goal_row.append("–")
        else:
            worst = max(means)
            verdict = "met" if worst <= goal + 0.005 else f"not met, worst {worst:.2f} (+{worst - goal:.2f})"
            goal_row.append(f"≤ {goal:.2f}: {verdict}")
    if "learned" in table and "heuristic" in table:
        rows.append(_learned_vs_heuristic(table, labels))
    lines += _table(["γ \\ ΔU [m]"] + labels, rows + [goal_row])
    lines += [
        "",
        "Our cells: step error mean ± std [m] of the recorded touchdowns; survival (worlds that did not "
        f"fall); hits: touchdowns within {HIT_THRESHOLD} m out of all planned ones, a fallen world's missing "
        "touchdowns counting as misses. "
        f"Pooled over {c['worlds']} worlds × {c['footsteps']} footsteps per test "
        f"(|ΔU| < {c['min_increment']} m redrawn; every test starts from U = ({c['initial_length']} m, 0) and "
        f"draws its increments from the same seed). {d['skipped']}",
        "",
    ]
    falls = {}
    for t in d["tests"]:
        falls.setdefault(t["gamma_mode"], {})[t["range"]] = t["falls"]
    per_mode = [f"{m} " + " / ".join(str(falls[m].get(label, "–")) for label in labels) for m in falls]
    lines += [f"Worlds that fell (of {c['worlds']}, in the ranges' order): " + "; ".join(per_mode) + ".", ""]
    if "learned" in c["gamma_modes"]:
        lines += [
            "The policy chooses γ (docs/learned_gamma.md): the Learned γ row is its own choice; in the "
            "other rows the rule overrides it, same seeds and episodes.",
            "",
        ]
    if d.get("gamma_plot"):
        lines += [f"![chosen γ]({d['gamma_plot']})", ""]
    return lines + _files("random", d)


def constant_section(d: dict) -> list[str]:
    rows = d["summary"]["rows"]
    lines = ["## Constant step length (hardware-style)", ""]
    lines += _table(
        ["target [m]"] + [f"{r['target']}" for r in rows],
        [
            ["measured, simulation [m]"] + [pm(r["measured"]) for r in rows],
            ["measured, paper hardware [m]"] + [pm(r["paper_hardware"]) for r in rows],
            ["step error, simulation [m]"] + [pm(r["error"]) for r in rows],
            ["falls"] + [r["falls"] for r in rows],
        ],
    )
    c = d["config"]
    lines += [
        "",
        f"Same-side step length over {c['steps']} touchdowns × {c['repeats']} worlds per target. {d['skipped']}",
        "",
    ]
    return lines + _files("constant", d)


def sequence_section(d: dict) -> list[str]:
    s = d["summary"]
    lines = ["## Varying sequence", ""]
    lines += _table(
        ["step", "foot", "commanded [m]", "measured [m]", "step error [m]"],
        [[r["step"], r["foot"], r["commanded"], pm(r["measured"]), pm(r["error"])] for r in s["rows"]],
    )
    t = s["travel"]
    lines += [
        "",
        "Total travel of each foot over the sequence: "
        + "; ".join(f"{k} commanded {v['commanded']:.1f} m, measured {pm(v['measured'])} m" for k, v in t.items())
        + f". Stepping in place: error {pm(s['in_place_before'])} m before, {pm(s['in_place_after'])} m after. "
        f"Falls: {s['falls']}.",
        "",
    ]
    return lines + _files("sequence", d)


def maneuvers_section(d: dict) -> list[str]:
    s = d["summary"]
    lines = ["## One- and two-step maneuvers", ""]
    rows = []
    for r in s["rows"]:
        errors = ", ".join("–" if e is None else f"{e:.2f}" for e in r["errors"])
        rows.append(
            [f"{r['direction_deg']:.0f}°", r["steps"], errors, pm(r["in_place_after"]), "yes" if r["fell"] else "no"]
        )
    lines += _table(["direction", "steps", "step errors [m]", "in place after [m]", "fell"], rows)
    lines += [
        "",
        f"Commanded step {d['config']['length']} m (0° straight ahead, 90° to the left). "
        f"First step error over all trials: {pm(s['first_step_error'])} m; falls {s['falls']} of {s['trials']}.",
        "",
    ]
    return lines + _files("maneuvers", d)


def push_section(d: dict) -> list[str]:
    s, c = d["summary"], d["config"]
    walks = c["walk_lengths"]
    header = ["Δv [m/s]", "impulse [N·s]"] + ["in place" if w == 0 else f"walking {w} m" for w in walks]
    rows = []
    for v in c["speeds"]:
        mine = {r["walk_length"]: r for r in s["rows"] if r["speed"] == v}
        rows.append(
            [v, f"{v * s['robot_mass_kg']:.0f}"] + [pct(mine[w]["survival"]) if w in mine else "–" for w in walks]
        )
    lines = ["## Push recovery (survival rate)", ""] + _table(header, rows)
    lines += [
        "",
        f"Horizontal pelvis velocity change in {c['directions']} directions × {c['phases']} gait phases, after "
        f"{c['lead_in']} cycles; survived = no fall within {c['observe_s']} s. Robot mass {s['robot_mass_kg']:.1f} kg.",
        "",
    ]
    return lines + _files("push", d)


def terrain_section(d: dict) -> list[str]:
    s, c = d["summary"], d["config"]
    lines = ["## Uneven ground", ""]
    lines += _table(
        ["largest tile height [m]", "worlds", "survival", "step error [m]", "touchdowns on raised tiles"],
        [
            [r["max_height"], r["worlds"], pct(r["survival"]), pm(r["error"]), pct(r["on_raised_tiles"])]
            for r in s["rows"]
        ],
    )
    lines += [
        "",
        f"{c['tile_size']} m tiles, heights uniform in [0, largest]; commanded {c['walk_length']} m steps "
        f"straight ahead; {d['skipped']}",
        "",
    ]
    return lines + _files("terrain", d)


SECTIONS = {
    "sweep": sweep_section,
    "random": random_section,
    "constant": constant_section,
    "sequence": sequence_section,
    "maneuvers": maneuvers_section,
    "push": push_section,
    "terrain": terrain_section,
}


def write_report(out_dir: str | Path) -> Path:
    out_dir = Path(out_dir)
    results = {n: json.loads((out_dir / f"{n}.json").read_text()) for n in ORDER if (out_dir / f"{n}.json").is_file()}
    if not results:
        raise FileNotFoundError(f"no experiment results in {out_dir}")
    m = next(iter(results.values()))["meta"]
    lines = [f"# Evaluation: {m['policy']['name']}", ""]
    ps, clock = m["physics_settings"], m["clock"]
    lines += [
        f"- Policy: `{m['policy']['path']}`, sha256 `{m['policy']['sha256']}`",
        f"- Device: {m['device']}" + (f" ({m['gpu']})" if m.get("gpu") else f" ({m['cpu']})"),
        f"- Physics: {m['physics']}: dt {ps['physics_dt']} s, {ps['substeps']} substeps per policy step, "
        f"{ps['integrator']}, {ps['iterations']} solver / {ps['ls_iterations']} line-search iterations",
        f"- Observation noise: {'on' if m['observation_noise'] else 'off'}; dynamics randomization: "
        f"{'on' if m['dynamics_randomization'] else 'off'}; seed {m['settings']['seed']}; "
        f"commit {m.get('git_commit') or 'unknown'}",
        f"- Gait: a cycle of {clock['cycle_steps']:g} policy steps at γ = 1 "
        f"({clock['cycle_steps'] * ps['policy_dt']:.2f} s), swing ratio 0.45, γ = 1 except "
        "where the random-command test varies γ; commands are heading-relative, headings random per world",
        "",
        TOUCHDOWN_MEASUREMENT,
        "",
    ]
    if m["settings"].get("clock_actions"):
        lines += ["> A learned-gamma policy: it chooses γ in every experiment; `random` also runs the rules.", ""]
    if m["settings"].get("test_stand"):
        lines += ["> The pelvis was welded on a test stand: these numbers check the pipeline, not the policy.", ""]
    for name, data in results.items():
        if data["meta"]["policy"]["sha256"] != m["policy"]["sha256"]:
            lines += [
                f"> `{name}.json` was made with another policy file (sha256 {data['meta']['policy']['sha256']}).",
                "",
            ]
        lines += SECTIONS[name](data)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
