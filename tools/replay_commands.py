"""Replay a crossing evaluation's commands on a flat field and compare the misses.

Reads the evaluation folders' touchdown logs (``tasks/plan.py evaluate --out``), recovers the
commands one controller issued (``planning.replay.logged_commands``) and walks them again, world
for world and touchdown for touchdown, on a field with every stone and no gaps. The misses of
the same touchdowns, as logged and as replayed, tell whether the landings scatter because of
the commands or because of the ground:

    python tools/replay_commands.py --runs docs/planning/stepping/sector/h200/step10_7446_seed0 \\
        --policy assets/policies/wip/stepping/model.pt --device cpu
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
    runs: tuple[Path, ...]
    """Evaluation folders holding metrics.json and touchdowns.npz; every condition of the
    controller is replayed, one world per logged walk."""
    policy: Path
    """The policy that walked them (a checkpoint, TorchScript or ONNX export)."""
    controller: str = "planner"
    """Whose commands to replay."""
    rows: int = 9
    """Rows of the flat field's stones (0.3 m each, no gaps): room for the walks' length."""
    cols: int = 9
    """Its columns: room for their sideways steps."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when present)."""
    out: Path | None = None
    """JSON written with both sides' miss statistics (default: none)."""
    verbose: bool = False
    """Also print the libraries' messages."""


TAIL_MISSES = (0.1, 0.2)
"""Misses [m] whose share is reported: the walks on a field end mostly on misses this large."""


def miss_stats(misses) -> dict | None:
    m = np.asarray(misses, dtype=np.float64)
    if not len(m):
        return None
    stats = {"mean": float(m.mean()), "q90": float(np.quantile(m, 0.9)), "q99": float(np.quantile(m, 0.99))}
    stats |= {f"over_{t:g}m": float(np.mean(m > t)) for t in TAIL_MISSES}
    return stats | {"touchdowns": len(m)}


def main(args: Args) -> dict:
    from cassie_warp.planning.evaluate import first_aimed, read_crossings
    from cassie_warp.planning.execute import OUTCOMES, CrossingCfg, cross, make_stone_env
    from cassie_warp.planning.replay import ReplayController, logged_commands
    from cassie_warp.planning.stones import StoneFieldCfg, field_layout
    from cassie_warp.rl import atomic_write_json

    if not args.runs:
        cli.fail("--runs needs at least one evaluation folder")
    if args.rows < 1 or args.cols < 1:
        cli.fail("--rows and --cols must be at least 1")
    import torch

    device = args.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    cli.check_device(device)
    with cli.checked():
        logged = [c for run in args.runs for c in read_crossings(run) if c.controller == args.controller]
    if not logged:
        cli.fail(f"no {args.controller} walks in {', '.join(map(str, args.runs))}")
    policy = cli.load_policy(args.policy, device=device)
    warmups = {c.skip - first_aimed(0) for c in logged}
    if len(warmups) > 1:
        cli.fail(f"the folders' warm-ups differ: {sorted(warmups)} touchdowns")
    warmup = warmups.pop()
    commands, walked = [], []
    for c in logged:
        commands += logged_commands(c.result, warmup)
        walked += c.result.touchdowns
    n = len(commands)
    stones = StoneFieldCfg(gap=0.0, density=1.0, rows=args.rows, cols=args.cols)
    fields = [field_layout(stones, 0, w) for w in range(n)]
    cfg = CrossingCfg(warmup_touchdowns=warmup, device=device)
    env, steps = make_stone_env(stones, n, cfg, Path("runs/replay_models"), seed=0)
    result = cross(env, policy, fields, ReplayController(commands), cfg, steps)
    skip = first_aimed(warmup)
    logged_miss, replayed_miss = [], []
    for w in range(n):
        a = np.asarray(walked[w], dtype=np.float64).reshape(-1, 5)[skip:]
        b = np.asarray(result.touchdowns[w], dtype=np.float64).reshape(-1, 5)[skip:]
        k = min(len(a), len(b), len(commands[w]))
        logged_miss += list(np.linalg.norm(a[:k, 1:3] - a[:k, 3:5], axis=1))
        replayed_miss += list(np.linalg.norm(b[:k, 1:3] - b[:k, 3:5], axis=1))
    report = {
        "runs": [str(r) for r in args.runs],
        "controller": args.controller,
        "worlds": n,
        "logged": miss_stats(logged_miss),
        "replayed": miss_stats(replayed_miss),
        "replay_outcomes": {v: int(np.sum(result.outcome == k)) for k, v in OUTCOMES.items()},
    }
    for side in ("logged", "replayed"):
        s = report[side]
        if s is not None:
            tails = ", ".join(f"{100 * s[f'over_{t:g}m']:.1f} % over {t:g} m" for t in TAIL_MISSES)
            print(f"{side}: mean miss {s['mean']:.3f} m, q90 {s['q90']:.3f} m, {tails}, over {s['touchdowns']} touchdowns")
    print("replays: " + ", ".join(f"{v} {k}" for k, v in report["replay_outcomes"].items()))
    if args.out is not None:
        atomic_write_json(args.out, report)
        print(f"wrote {args.out}")
    return report


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
