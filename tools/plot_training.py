"""Learning curves of one or more training runs from their metrics.jsonl: mean reward, episode
length, touchdown step error and the share of episodes that did not end in a fall, against
samples and against training wall-clock.

    python tools/plot_training.py runs/base runs/heuristic --out docs/images/training.png
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from cassie_warp import cli


@dataclass
class Args:
    runs: Annotated[
        list[Path], tyro.conf.Positional, tyro.conf.arg(metavar="RUN [RUN ...]", help_behavior_hint="(required)")
    ]
    """Run folders (or metrics.jsonl files)."""
    out: Path
    """The PNG to write."""
    labels: list[str] | None = None
    """One legend label per run (default: the run folders' names)."""
    verbose: bool = False
    """Also print the libraries' messages (warnings)."""


def read_metrics(run: Path) -> list[dict]:
    path = run / "metrics.jsonl" if run.is_dir() else run
    if not path.is_file():
        raise FileNotFoundError(f"no metrics.jsonl at {path}")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    # A run resumed from an older checkpoint logs its iterations again: the newest row counts.
    latest = {r["iteration"]: r for r in rows}
    return [latest[k] for k in sorted(latest)]


def _num(value, then=lambda v: v) -> float:
    return math.nan if value is None else then(value)


def main(args: Args) -> Path:
    if not args.runs:
        cli.fail("give at least one run")
    labels = args.labels or [r.name if r.is_dir() else r.parent.name for r in args.runs]
    if len(labels) != len(args.runs):
        cli.fail("give one label per run")
    with cli.checked():
        data = [read_metrics(r) for r in args.runs]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("mean_reward", "mean episode reward"),
        ("mean_episode_length", "mean episode length [steps]"),
        ("step_error_m", "step error [m]"),
        ("survival", "episodes without a fall"),
    )
    fig, axes = plt.subplots(2, len(panels), figsize=(4 * len(panels), 6.5), squeeze=False)
    for rows, label in zip(data, labels):
        for col, (key, title) in enumerate(panels):
            # null: no evidence that iteration (no finished episode, no touchdown).
            ys = [_num(r["fall_rate"], lambda f: 1.0 - f) if key == "survival" else _num(r[key]) for r in rows]
            for row, xkey, xlabel in ((0, "samples", "samples"), (1, "wall_clock_s", "training wall-clock [min]")):
                xs = [r[xkey] / (60.0 if xkey == "wall_clock_s" else 1.0) for r in rows]
                ax = axes[row][col]
                ax.plot(xs, ys, label=label, lw=1.2)
                ax.set_xlabel(xlabel)
                ax.set_title(title, fontsize=9)
                ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return args.out


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args, description=__doc__)))
