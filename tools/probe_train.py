"""Training throughput of several ways to feed and update the learner, side by side in one process.

Every variant trains the same environment (the same worlds, kernels and GPU) for a few PPO
iterations from the same checkpoint; the rows give the median collection and update time of the
timed iterations and the policy steps per second, so that ratios come from one run.

    python tools/probe_train.py --worlds 4096 8192 --out docs/gpu/train_probe.jsonl
    python tools/probe_train.py --device cpu --backend mujoco --worlds 8 --iterations 2 --warmup 1   # smoke test
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402


@dataclass(frozen=True)
class Variant:
    """How the learner is fed and updated; the algorithm is rsl-rl's PPO in every variant."""

    sync_free_collection: bool = True
    num_mini_batches: int = 4
    num_learning_epochs: int = 5


VARIANTS = {
    "rsl_rl": Variant(sync_free_collection=False),
    "sync_free": Variant(),
    "sync_free_mb2": Variant(num_mini_batches=2),
    "sync_free_mb1": Variant(num_mini_batches=1),
    "sync_free_mb8": Variant(num_mini_batches=8),
}


@dataclass
class Args:
    worlds: list[int] = field(default_factory=lambda: [4096])
    """World counts; each builds one environment that all variants share."""
    variants: list[Literal[tuple(VARIANTS)]] = field(default_factory=lambda: ["rsl_rl", "sync_free", "sync_free_mb2"])  # type: ignore[valid-type]
    """Variants to time (see VARIANTS in this file)."""
    iterations: int = 4
    """Timed PPO iterations per variant."""
    warmup: int = 2
    """Untimed iterations first (graph capture, cuDNN set-up, allocator growth)."""
    resume: Path | None = REPO / "assets" / "policies" / "wip" / "base_gpu" / "model.pt"
    """Checkpoint each variant starts from, so that the rollouts walk like a trained policy (none: random)."""
    physics_dt: float | None = None
    """Physics timestep [s] (default: the training configuration's)."""
    backend: Literal["newton", "mujoco"] = "newton"
    device: str = "cuda:0"
    out: Path | None = None
    """JSON-lines file of the rows."""
    verbose: bool = False


def _median(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows)


def main(args: Args) -> list[dict]:
    if args.iterations < 1 or args.warmup < 0:
        cli.fail("--iterations must be >= 1 and --warmup >= 0")
    if args.resume is not None and not args.resume.is_file():
        args.resume = None
    import torch

    from cassie_warp.config import footstep_env_cfg
    from cassie_warp import jsonio
    from cassie_warp.rl import CassieRunner, PPOCfg
    from cassie_warp.env import CassieFootstepEnv

    gpu = torch.cuda.get_device_name(args.device) if args.device.startswith("cuda") else None
    rows = []
    for worlds in args.worlds:
        cfg = footstep_env_cfg(num_envs=worlds)
        if args.physics_dt is not None:
            cfg.sim.physics_dt = args.physics_dt
        with cli.checked():
            cfg.validate()
        t0 = time.time()
        env = CassieFootstepEnv(cfg, device=args.device, backend=args.backend)
        build_s = time.time() - t0
        for name in args.variants:
            ppo = replace(PPOCfg(), **vars(VARIANTS[name]))
            with tempfile.TemporaryDirectory() as log_dir, cli.library_prints(args.verbose):
                runner = CassieRunner(env, ppo, log_dir=log_dir, device=args.device, verbose=args.verbose)
                if args.resume is not None:
                    runner.load_checkpoint(str(args.resume))
                if args.device.startswith("cuda"):
                    torch.cuda.reset_peak_memory_stats(args.device)
                runner.learn(args.warmup + args.iterations)
                timed = runner.logger.history[args.warmup :]
            collect, learn = _median(timed, "collect_s"), _median(timed, "learn_s")
            row = {
                "gpu": gpu,
                "device": args.device,
                "backend": args.backend,
                "worlds": worlds,
                "physics_dt": cfg.sim.physics_dt,
                "variant": name,
                **vars(VARIANTS[name]),
                "iterations_timed": len(timed),
                "collect_s": collect,
                "learn_s": learn,
                "policy_steps_per_s": ppo.num_steps_per_env * worlds / (collect + learn),
                "collection_steps_per_s": ppo.num_steps_per_env * worlds / collect,
                "unstable_resets": sum(r["unstable_resets"] for r in runner.logger.history),
                "world_policy_steps": len(runner.logger.history) * ppo.num_steps_per_env * worlds,
                "fall_rate_median": _median([r for r in timed if r["fall_rate"] == r["fall_rate"]] or timed, "fall_rate"),
                "peak_memory_gb": torch.cuda.max_memory_allocated(args.device) / 1e9 if gpu else None,
                "env_build_s": build_s,
            }
            rows.append(row)
            print(
                f"{worlds:6d} worlds  {name:15s} collect {collect:6.3f} s  update {learn:6.3f} s  "
                f"{row['policy_steps_per_s']:9.0f} policy steps/s",
                flush=True,
            )
            if args.out is not None:
                args.out.parent.mkdir(parents=True, exist_ok=True)
                with open(args.out, "a") as f:
                    f.write(jsonio.dumps(row) + "\n")
        del env
    return rows


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
