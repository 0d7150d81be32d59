"""The planning evaluation: stepping-stone crossings per controller, density and gap width, and the
chained model's 2/3-step reachable sets against simulation.

Writes ``metrics.json``, ``table.md`` (the table docs/planning.md shows), ``success_vs_gap.png``,
``field_example.png`` (a moderate field with the planner's first plan and its touchdowns) and
``touchdowns.npz``: per controller, density and gap (key ``<controller>_d<density>_g<gap>``) every
touchdown as rows (world, foot, x, y, target x, target y), under ``<key>_outcome`` each world's
outcome (``execute.OUTCOMES``), under ``<key>_choice`` how each row's target was chosen
(``execute.CHOICES``) and under ``<key>_predicted`` the map's predicted error of its command (NaN
where none), for analyses the metrics do not make.
``metrics.json`` and ``table.md`` are rewritten after every crossing run (``"complete": false``
until the end), so a run stopped part-way keeps the conditions it finished.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from cassie_warp.planning.aim_correction import AimCorrection, AimedController
from cassie_warp.planning.execute import (
    LOG_SUFFIXES,
    OUTCOMES,
    CrossingCfg,
    CrossingResult,
    GreedyController,
    PlannerController,
    StraightController,
)
from cassie_warp.planning.planner import PlannerCfg
from cassie_warp.planning.stones import StoneFieldCfg, field_layout

CONTROLLERS = ("planner", "straight", "greedy")


@dataclass
class PlanEvalCfg:
    policy: Path
    """The walking policy (training checkpoint or exported/policy.pt)."""
    error_model: Path = Path("assets/td2td/td2td_model.pt")
    """The TD2TD error map (default: the committed one, written by `tasks/td2td.py package`)."""
    state_model: Path | None = None
    """The learned TD2TD state model (`tasks/plan.py train-state`), in place of walker states: give
    it with --walker-states None. It predicts the same foot's next touchdown only, so it needs
    --planner.other-foot same_command or ignore."""
    walker_states: Path | None = Path("assets/td2td/walker_states.npz")
    """Recorded touchdown states (a walker-states file, a TD2TD collection folder or a shard) that
    give each step's next state: the recorded walker of the foot that moves next whose command is
    nearest the step's (planning.models.WalkerStates). Default: the committed file, written by
    `tasks/td2td.py package`. None: the state model, or with neither one-step plans."""
    miss_model: Path | None = None
    """The TD2TD miss model (`tasks/plan.py train-miss`) that --planner.aim-off needs."""
    aim_correction: Path | None = None
    """Landing bias fitted on earlier crossings (`tasks/plan.py fit-aim`): the planner's and
    greedy's commands are aimed off by it (planning.aim_correction). None: commands as chosen."""
    out: Path = Path("runs/planning/eval")
    """Where metrics.json, table.md and the figures go."""
    densities: tuple[float, ...] = (0.6, 0.8, 1.0)
    """Probabilities that a grid stone is present."""
    gaps: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2)
    """Gap widths between neighbouring stones [m]."""
    fields: int = 32
    """Fields per (density, gap); the default 3 x 4 x 32 = 384 fields per controller."""
    moderate: tuple[float, float] = (0.8, 0.1)
    """(density, gap) of the moderate fields (the figure's field; the ">= 90 %" target)."""
    controllers: tuple[str, ...] = CONTROLLERS
    """Which of planner, straight and greedy to run (each on the same fields)."""
    straight_length: float | None = None
    """Step length of the straight baseline [m] (None: the field's stone pitch)."""
    stones: StoneFieldCfg = field(default_factory=StoneFieldCfg)
    """The field (its gap and density are overridden per condition)."""
    crossing: CrossingCfg = field(default_factory=CrossingCfg)
    """The walk: step budget, warm-up, contacts, device."""
    planner: PlannerCfg = field(default_factory=lambda: PlannerCfg(beam=64))
    """Search settings."""
    reach_states: int = 8
    """Walker states of the reachability IoU (0: skip it)."""
    reach_sequences: int = 256
    """Command sequences simulated per state."""
    reach_switch_touchdown: int = 5
    """The walkers' touchdown at which the IoU's sequences start (the collection's)."""
    seed: int = 0
    """Seed of the fields (see condition_seed) and of the IoU run."""
    torch_threads: int = 1
    """Host threads of the searches' model evaluations (0: torch's default). Their batches are
    small, so more threads gain nothing, and several evaluations run side by side (one per gap)
    would oversubscribe the host's cores."""
    quiet: bool = False
    """No progress lines (by default one on stderr every few seconds and after each crossing run)."""


def condition_seed(seed: int, density: float, gap: float) -> int:
    """The field seed of one (density, gap): it depends on the values, not on their place in the
    lists, so an evaluation split over several runs (one gap each) walks the same fields."""
    return int(seed) + 1000 * round(1000 * gap) + round(100 * density)


def condition_fields(stones: StoneFieldCfg, seed: int, density: float, gap: float, n: int) -> list:
    """The ``n`` fields an evaluation of ``seed`` walks at one (density, gap)."""
    cfg = replace(stones, density=density, gap=gap)
    return [field_layout(cfg, condition_seed(seed, density, gap), w) for w in range(n)]


def controller(name: str, model, cfg: PlanEvalCfg, stones: StoneFieldCfg, aim=None):
    """The named controller; with ``aim`` (an AimCorrection) the map's controllers aim off by it."""
    if name == "straight":
        return StraightController(cfg.straight_length or stones.pitch)
    if name == "planner":
        ctl = PlannerController(model, cfg.planner)
    elif name == "greedy":
        ctl = GreedyController(model, cfg.planner)
    else:
        raise SystemExit(f"unknown controller {name!r}; choose from {CONTROLLERS}")
    return ctl if aim is None else AimedController(ctl, aim)


def evaluate(cfg: PlanEvalCfg) -> dict:
    from cassie_warp import jsonio
    from cassie_warp.planning.execute import StatusLine, cross, make_stone_env, outcome_text
    from cassie_warp.planning.models import LearnedStepModel
    from cassie_warp.planning.plots import field_figure, success_figure
    from cassie_warp.policy import load_policy
    from cassie_warp.rl import atomic_savez

    import torch

    if cfg.torch_threads > 0:
        torch.set_num_threads(cfg.torch_threads)
    t0 = time.time()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    model = LearnedStepModel.load(
        str(cfg.error_model),
        None if cfg.state_model is None else str(cfg.state_model),
        walker_states=None if cfg.walker_states is None else str(cfg.walker_states),
        miss_model=None if cfg.miss_model is None else str(cfg.miss_model),
    )
    if model.state_model is None:
        cfg.planner.max_steps = 1
    aim = None if cfg.aim_correction is None else AimCorrection.load(cfg.aim_correction)
    rows, example, logs = [], None, {}

    def write(reach=None, complete=False) -> dict:
        metrics = {
            "rows": rows,
            "moderate": moderate_success(rows, cfg.moderate),
            "reachability_iou": reach,
            "complete": complete,
            "seconds": round(time.time() - t0, 1),
            "config": json.loads(json.dumps(asdict(cfg), default=str)),
        }
        jsonio.write(out / "metrics.json", metrics)
        (out / "table.md").write_text(table(rows, cfg.controllers, reach))
        return metrics

    for gi, gap in enumerate(cfg.gaps):
        stones = replace(cfg.stones, gap=gap)
        n = len(cfg.densities) * cfg.fields
        fields = [f for d in cfg.densities for f in condition_fields(stones, cfg.seed, d, gap, cfg.fields)]
        env, max_steps = make_stone_env(stones, n, cfg.crossing, out / "models", seed=cfg.seed)
        policy = load_policy(cfg.policy, device=env.device)
        for name in cfg.controllers:
            ctl = controller(name, model, cfg, stones, aim)
            status = StatusLine(f"planning: gap {gap:g} m ({gi + 1} of {len(cfg.gaps)}), {name}", cfg.quiet)
            result = cross(env, policy, fields, ctl, cfg.crossing, max_steps, status)
            status(f"done: {outcome_text(result.outcome)}")
            progress = result.progress(fields)
            for di, d in enumerate(cfg.densities):
                worlds = np.arange(di * cfg.fields, (di + 1) * cfg.fields)
                o = result.outcome[worlds]
                row = {"controller": name, "density": d, "gap": gap, "fields": len(worlds)}
                row["success"] = float(np.mean(o == 1))
                row["progress"] = float(np.mean(progress[worlds]))
                row.update({v: float(np.mean(o == k)) for k, v in OUTCOMES.items() if k != 1})
                row["landings"] = result.landings(fields, first_aimed(cfg.crossing.warmup_touchdowns), worlds)
                key = f"{name}_d{d:g}_g{gap:g}"
                logs[key] = touchdown_rows(result, worlds)
                logs[f"{key}_outcome"] = o.astype(np.int8)
                logs[f"{key}_choice"] = np.concatenate([result.choices[w] for w in worlds]).astype(np.int8)
                logs[f"{key}_predicted"] = np.concatenate([result.predicted[w] for w in worlds]).astype(np.float32)
                if name == "planner":
                    row["no_path_touchdowns"] = sum(ctl.no_path.get(int(w), 0) for w in worlds)
                rows.append(row)
                if name == "planner" and (d, gap) == tuple(cfg.moderate) and example is None:
                    w = int(worlds[0])
                    example = (fields[w], result.touchdowns[w], ctl.plans.get(w, []))
            write()
            atomic_savez(out / "touchdowns.npz", **logs)
    if example is None and "planner" in cfg.controllers:
        print("the moderate condition is not among the densities and gaps: no field figure")
    figs = {"success_vs_gap.png": success_figure(rows, cfg.densities, cfg.controllers)}
    if example is not None:
        figs["field_example.png"] = field_figure(*example, title="moderate field: first plan and executed touchdowns")
    for name, fig in figs.items():
        fig.savefig(out / name, dpi=130)
    reach = None
    if cfg.reach_states > 0 and model.state_model is not None:
        from cassie_warp.planning.sim_reach import SimReachCfg, reach_iou

        reach_cfg = SimReachCfg(
            policy=cfg.policy,
            states=cfg.reach_states,
            sequences=cfg.reach_sequences,
            threshold=cfg.planner.threshold,
            seed=cfg.seed,
            switch_touchdown=cfg.reach_switch_touchdown,
            cycle_steps=cfg.crossing.cycle_steps,
            device=cfg.crossing.device,
        )
        reach = reach_iou(model, reach_cfg, StatusLine("planning: reachability IoU", cfg.quiet))
    return write(reach, complete=True)


def touchdown_rows(result, worlds) -> np.ndarray:
    """(T, 6) float32 rows (world, foot, x, y, target x, target y) of ``worlds``' touchdowns, world
    indices counted within ``worlds``."""
    parts = [
        np.column_stack([np.full(len(t), i), np.asarray(t, dtype=np.float64).reshape(-1, 5)])
        for i, t in enumerate(result.touchdowns[w] for w in worlds)
    ]
    return np.concatenate(parts).astype(np.float32) if parts else np.zeros((0, 6), np.float32)


def first_aimed(warmup_touchdowns: int) -> int:
    """Index of each world's first touchdown whose target a controller set: its first command is
    issued at the touchdown after the warm-up and aims at that foot's next one, two later."""
    return warmup_touchdowns + 2


@dataclass
class LoggedCrossing:
    """One controller's walks of one density and gap, read back from an evaluation folder."""

    controller: str
    density: float
    gap: float
    result: CrossingResult
    fields: list
    """The walked fields, rebuilt from the evaluation's configuration and seed."""
    skip: int
    """Touchdowns of each world before its first aimed one (``first_aimed``)."""


def read_crossings(run: Path) -> list[LoggedCrossing]:
    """Every controller and condition in ``run``'s ``touchdowns.npz`` (``tasks/plan.py evaluate
    --out``), in key order, with the fields rebuilt from its ``metrics.json``."""
    run = Path(run)
    metrics_path, log_path = run / "metrics.json", run / "touchdowns.npz"
    for p in (metrics_path, log_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p} not found (a tasks/plan.py evaluate folder with a touchdown log)")
    config = json.loads(metrics_path.read_text())["config"]
    stones = StoneFieldCfg(**config["stones"])
    skip = first_aimed(int(config["crossing"]["warmup_touchdowns"]))
    out = []
    with np.load(log_path) as log:
        for key in sorted(k for k in log.files if not k.endswith(LOG_SUFFIXES)):
            name, d, g = key.rsplit("_", 2)
            density, gap = float(d[1:]), float(g[1:])
            outcome = log[f"{key}_outcome"].astype(np.int64)
            rows = np.asarray(log[key], dtype=np.float64).reshape(-1, 6)
            world = rows[:, 0].astype(int)
            if len(rows) and (world.min() < 0 or world.max() >= len(outcome)):
                raise ValueError(f"{log_path}: {key} names a world outside its {len(outcome)} outcomes")
            touchdowns = [rows[world == w, 1:].tolist() for w in range(len(outcome))]
            per_row = {}
            for extra in ("choice", "predicted"):
                if f"{key}_{extra}" in log.files:
                    values = log[f"{key}_{extra}"]
                    if len(values) != len(rows):
                        raise ValueError(f"{log_path}: {key}_{extra} has {len(values)} rows for {len(rows)} touchdowns")
                    per_row[extra] = [values[world == w].tolist() for w in range(len(outcome))]
            fields = condition_fields(stones, config["seed"], density, gap, len(outcome))
            result = CrossingResult(outcome, touchdowns, per_row.get("choice"), per_row.get("predicted"))
            out.append(LoggedCrossing(name, density, gap, result, fields, skip))
    return out


def moderate_success(rows, moderate) -> dict:
    """Each controller's success on the moderate (density, gap)."""
    return {r["controller"]: r["success"] for r in rows if (r["density"], r["gap"]) == tuple(moderate)}


def table(rows: list[dict], controllers, reach: dict | None) -> str:
    """Markdown: success per (density, gap) for each controller, the mean progress where the rows
    have it, then the reachability IoU."""
    lines = []
    conds = sorted({(r["density"], r["gap"]) for r in rows})

    def block(key, fmt):
        out = ["| density | gap [m] | " + " | ".join(controllers) + " |", "|---|---|" + "---|" * len(controllers)]
        for d, g in conds:
            cells = []
            for c in controllers:
                r = next((x for x in rows if (x["density"], x["gap"], x["controller"]) == (d, g, c)), None)
                cells.append("–" if r is None or key not in r else fmt(r[key]))
            out.append(f"| {d:g} | {g:g} | " + " | ".join(cells) + " |")
        return out

    if rows:
        lines = block("success", lambda v: f"{100 * v:.0f} %")
    if any("progress" in r for r in rows):
        lines += ["", "Mean progress (0: the start platform's edge, 1: the goal platform's):", ""]
        lines += block("progress", lambda v: f"{v:.2f}")
    if reach:
        lines += [""] if lines else []
        lines += ["| steps | sequence IoU | target-set IoU | reachable (sim) | reachable (model) |", "|---|---|---|---|---|"]
        for k, v in reach.items():
            lines.append(
                f"| {k.split('_')[0]} | {v['sequence_iou']:.2f} | {v['target_set_iou']:.2f} | "
                f"{100 * v['reachable_measured']:.0f} % | {100 * v['reachable_predicted']:.0f} % |"
            )
    return "\n".join(lines) + "\n"
