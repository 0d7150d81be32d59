"""A bank of command walks from crossing evaluations, for training in the bank command mode.

Reads the evaluation folders' touchdown logs (``tasks/plan.py evaluate --out``), recovers each
walk's commands (``planning.replay.logged_walks``), one walk per world and condition of the chosen
controllers, and writes them as a ``command_bank.CommandBank``:

    python tools/command_bank.py --runs docs/planning/stepping/sector/h200/*_seed* \\
        --out assets/commands/planner_walks.npz
    python tools/command_bank.py --runs ... --out assets/commands/planner_changes.npz --window-change 0.3
    python tasks/train.py --env.commands.mode bank --env.commands.bank assets/commands/planner_walks.npz ...
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402


@dataclass
class Args:
    runs: tuple[Path, ...]
    """Evaluation folders holding metrics.json and touchdowns.npz; folders without a log are
    skipped with a note."""
    out: Path
    """The bank (.npz) to write."""
    controllers: tuple[str, ...] = ("planner",)
    """Whose walks to keep."""
    min_commands: int = 2
    """Walks with fewer commands are left out (a walk that ended at its first step teaches no sequence)."""
    window_change: float = 0.0
    """Where positive, the bank also holds, for every change of at least this many metres between
    a walk's successive commands, the rest of that walk from ``window_lead`` commands before it
    (``CommandBank.with_change_windows``), so that more episodes meet the planner's large stride
    changes."""
    window_lead: int = 3
    """Commands of a window before its change."""
    window_copies: int = 1
    """How many times each window is added."""
    verbose: bool = False
    """Also print the libraries' messages."""


def main(args: Args) -> dict:
    from cassie_warp.command_bank import CommandBank
    from cassie_warp.planning.evaluate import first_aimed, read_crossings
    from cassie_warp.planning.replay import logged_walks

    if not args.runs:
        cli.fail("--runs needs at least one evaluation folder")
    if args.min_commands < 1:
        cli.fail("--min-commands must be at least 1")
    if args.window_change < 0 or args.window_lead < 0 or args.window_copies < 1:
        cli.fail("--window-change and --window-lead must be non-negative, --window-copies at least 1")
    walks, used, counts = [], [], {}
    for run in args.runs:
        if not (Path(run) / "touchdowns.npz").is_file():
            print(f"skipped {run}: no touchdowns.npz")
            continue
        with cli.checked():
            crossings = read_crossings(run)
        kept = [c for c in crossings if c.controller in args.controllers]
        for c in kept:
            found = [w for w in logged_walks(c.result, c.skip - first_aimed(0)) if len(w[1]) >= args.min_commands]
            walks += found
            key = f"{c.controller}_d{c.density:g}_g{c.gap:g}"
            counts[key] = counts.get(key, 0) + len(found)
        if kept:
            used.append(str(run))
    if not walks:
        cli.fail(f"no {' or '.join(args.controllers)} walk of {args.min_commands}+ commands in the folders given")
    source = {"runs": used, "controllers": list(args.controllers), "min_commands": args.min_commands, "walks_by_condition": counts}
    bank = CommandBank.from_walks(walks, source)
    if args.window_change > 0:
        bank = bank.with_change_windows(args.window_change, args.window_lead, args.window_copies)
        print(f"added {bank.source['windows']['count']} windows at changes of {args.window_change:g} m or more")
    bank.save(args.out)
    summary = bank.summary()
    for key, value in summary.items():
        print(f"{key}: {value}")
    print(f"wrote {args.out}: {summary['walks']} walks, {summary['commands']} commands from {len(used)} folders")
    return summary


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
