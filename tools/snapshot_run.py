"""Keep a training run's newest checkpoint in the repository, so that it can be continued anywhere.

Copies the newest ``model_<it>.pt`` of ``--run-dir`` (or ``--iteration``'s; optimizer and
normaliser included) to ``assets/policies/wip/<name>/model.pt``, replacing the one before, with
``progress.json``: the iteration, samples and training wall-clock so far, the GPU, the git commit,
the latest metrics and the command that continues the run.

    python tools/snapshot_run.py --run-dir runs/base --name base
    # later, on any machine:
    python tasks/train.py --resume assets/policies/wip/base/model.pt --run-dir runs/base ...
"""

from __future__ import annotations

import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402
from cassie_warp.rl import CheckpointError, atomic_write_bytes, atomic_write_json, newest_checkpoint, read_checkpoint  # noqa: E402


def snapshot(
    run_dir: Path, name: str, dest_root: Path = REPO / "assets" / "policies" / "wip", iteration: int | None = None
) -> Path:
    if iteration is None:
        checkpoint = newest_checkpoint(run_dir)
        if checkpoint is None:
            raise CheckpointError(f"no model_<iteration>.pt in {run_dir}")
    else:
        checkpoint = run_dir / f"model_{iteration}.pt"
        if not checkpoint.is_file():
            raise CheckpointError(f"no {checkpoint.name} in {run_dir}")
    data = read_checkpoint(checkpoint)
    infos = data["infos"]
    config_path = run_dir / "config.json"
    config = json.loads(config_path.read_text()) if config_path.is_file() else {}
    dest = dest_root / name
    shown = dest.relative_to(REPO) if dest.is_relative_to(REPO) else dest
    atomic_write_bytes(dest / "model.pt", lambda tmp: shutil.copyfile(checkpoint, tmp))
    settings = infos.get("run_settings") or {}
    env = settings.get("env") or config.get("env") or {}
    progress = {
        "name": name,
        "iteration": int(data["iter"]),
        "samples": infos.get("samples"),
        "num_envs": settings.get("num_envs", env.get("num_envs")),
        "physics_dt": (env.get("sim") or {}).get("physics_dt"),
        "torque_delay_s": (env.get("randomization") or {}).get("torque_delay"),
        "torque_delay_model": "uniform in seconds, a fractional delay line (sim.kernels.pd_control)",
        "wall_clock_s": infos.get("wall_clock_s"),
        "command_length_max": infos.get("command_length_max"),
        "latest_metrics": infos.get("latest_metrics"),
        "gpu": config.get("gpu"),
        "device": config.get("device"),
        "git_commit": config.get("git_commit"),
        "train_args": config.get("args"),
        "source_checkpoint": checkpoint.name,
        # The checkpoint whose networks started the run (train.py --init-from), if any.
        "seeded_from": infos.get("seeded_from"),
        # The checkpoint carries the run's settings: resuming it needs no other option.
        "continue_with": f"python tasks/train.py --resume {shown}/model.pt --run-dir runs/{name}",
    }
    atomic_write_json(dest / "progress.json", progress)
    return dest


@dataclass
class Args:
    run_dir: Path
    """The training run (its newest model_<iteration>.pt and config.json)."""
    name: str
    """Folder under --dest-root that receives model.pt and progress.json."""
    iteration: int | None = None
    """Keep this iteration's checkpoint (model_<iteration>.pt) instead of the newest: the one that
    scored best, say."""
    dest_root: Path = REPO / "assets" / "policies" / "wip"
    """Where the snapshots of runs are kept."""
    verbose: bool = False


def main(args: Args) -> Path:
    if not args.run_dir.is_dir():
        cli.fail(f"--run-dir not found: {args.run_dir}")
    with cli.checked():
        dest = snapshot(args.run_dir, args.name, args.dest_root, args.iteration)
    print(f"kept {dest / 'model.pt'}")
    return dest


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
