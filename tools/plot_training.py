"""Learning curves of one or more training runs from their metrics.jsonl: mean reward, episode
length, touchdown step error and the share of episodes that did not end in a fall, against
samples and against training wall-clock.

    python tools/plot_training.py runs/base runs/heuristic --out docs/images/training.png
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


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


def main(argv=None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+", help="run folders (or metrics.jsonl files)")
    parser.add_argument("--labels", nargs="*", default=None)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    labels = args.labels or [r.name if r.is_dir() else r.parent.name for r in args.runs]
    if len(labels) != len(args.runs):
        parser.error("give one label per run")
    try:
        data = [read_metrics(r) for r in args.runs]
    except FileNotFoundError as exc:
        parser.exit(2, f"plot_training: {exc}\n")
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
    main()
