"""Policy steps per second of the whole environment, and the share of time spent outside physics.

For each world count: time the captured environment step (actions -> substeps -> clock, commands,
rewards, resets, observations) and, on the same machine in the same run, the captured physics
substeps alone; the difference is the environment's own cost.

With ``--learner-steps`` it also times one PPO iteration per row (a rollout of that many policy
steps per world, then the update) and reports the learner's share of it: what a CPU user needs to
choose the world count and threads (docs/cpu_training.md).

    python tools/bench_env.py --worlds 4096 8192 --out bench_env.json
    python tools/bench_env.py --device cpu --worlds 2 --steps 2      # smoke test
    python tools/bench_env.py --backend mujoco --worlds 64 256 --threads 1 2 --learner-steps 32 \
        --physics-dt 0.0025 --iterations 4 --ls-iterations 4
"""

from __future__ import annotations

import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cassie_warp import cli, jsonio  # noqa: E402


@dataclass
class Args:
    worlds: list[int] = field(default_factory=lambda: [4096, 8192])
    """World counts to measure."""
    steps: int = 50
    """Timed policy steps per measurement (after warm-up)."""
    warmup: int = 5
    """Untimed policy steps first (graph capture, kernel loading)."""
    backend: Literal["newton", "mujoco"] = "newton"
    """Simulator: newton (MuJoCo Warp on --device) or mujoco (C MuJoCo on a CPU thread pool)."""
    device: str | None = None
    """Warp device (default: cuda:0 for newton, cpu for mujoco)."""
    threads: list[int] = field(default_factory=lambda: [0])
    """mujoco: sizes of C MuJoCo's thread pool to measure (0: every core); torch gets half as many,
    as in tasks/train.py."""
    learner_steps: int = 0
    """Also time a PPO iteration of this many policy steps per world, collection against update
    (0: skip)."""
    physics_dt: float = 0.0005
    """Physics timestep [s]."""
    iterations: int = 100
    """Constraint solver iterations."""
    ls_iterations: int = 50
    """Line-search iterations."""
    out: Path | None = None
    """Write the results as JSON here."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def _time(fn, steps: int, sync) -> float:
    sync()
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    sync()
    return time.perf_counter() - t0


def env_cfg(args: Args, n: int):
    from cassie_warp.config import footstep_env_cfg

    cfg = footstep_env_cfg(num_envs=n)
    cfg.sim.physics_dt, cfg.sim.iterations, cfg.sim.ls_iterations = args.physics_dt, args.iterations, args.ls_iterations
    return cfg


def measure_learner(env, steps: int) -> dict:
    """One PPO iteration after a warm-up one: rollout (collection) and update times."""
    from cassie_warp.rl import CassieRunner, PPOCfg

    with cli.library_prints(False):
        runner = CassieRunner(env, PPOCfg(num_steps_per_env=steps), log_dir=None, device=env.device)
    runner.logger.disable_logs = True
    times = []
    log = runner.logger.log

    def timed_log(collect_time, learn_time, **kw):
        times.append((collect_time, learn_time))
        log(collect_time=collect_time, learn_time=learn_time, **kw)

    runner.logger.log = timed_log
    runner.learn(2, init_at_random_ep_len=True)
    collect, update = times[-1]
    return {
        "learner_steps": steps,
        "collection_s": collect,
        "update_s": update,
        "learner_share": update / (collect + update),
        "training_samples_per_s": env.num_envs * steps / (collect + update),
    }


def measure(args: Args, n: int, threads: int) -> dict:
    import torch
    import warp as wp

    from cassie_warp.env import CassieFootstepEnv
    from cassie_warp.sim import MujocoOptions, torch_threads_beside

    env = CassieFootstepEnv(env_cfg(args, n), device=args.device, backend=args.backend, options=MujocoOptions(threads=threads))
    if args.backend == "mujoco":
        torch.set_num_threads(torch_threads_beside(env.sim.batch.nthread))
    actions = torch.zeros(n, env.num_actions, device=env.device)
    sync = wp.synchronize

    def env_step():
        env.step(actions)

    _time(env_step, args.warmup, sync)
    t_env = _time(env_step, args.steps, sync)
    _time(env.sim.step, args.warmup, sync)
    t_sim = _time(env.sim.step, args.steps, sync)
    substeps = env.sim.substeps
    row = {
        "worlds": n,
        "threads": env.sim.batch.nthread if args.backend == "mujoco" else None,
        "substeps": substeps,
        "policy_steps_per_s": n * args.steps / t_env,
        "physics_steps_per_s": n * args.steps * substeps / t_env,
        "env_step_ms": 1e3 * t_env / args.steps,
        "physics_only_ms": 1e3 * t_sim / args.steps,
        "outside_physics_share": max(0.0, 1.0 - t_sim / t_env),
    }
    if args.learner_steps:
        row.update(measure_learner(env, args.learner_steps))
    return row


def main(args: Args) -> dict:
    import torch
    import warp as wp

    # Bad values fail here, before any simulator is built.
    if args.steps < 1 or args.warmup < 0 or not args.worlds:
        raise SystemExit("--steps must be at least 1, --warmup non-negative, and --worlds give a count")
    if args.device is None:
        args.device = "cpu" if args.backend == "mujoco" else "cuda:0"
    if args.backend == "mujoco" and args.device != "cpu":
        raise SystemExit(f"--backend mujoco runs on the CPU: drop --device {args.device}")
    if args.backend != "mujoco" and args.threads != [0]:
        raise SystemExit("--threads sizes C MuJoCo's thread pool: it needs --backend mujoco")
    if min(args.threads) < 0 or args.learner_steps < 0:
        raise SystemExit("--threads and --learner-steps must be non-negative")
    cli.check_device(args.device)
    with cli.checked():
        for n in args.worlds:
            env_cfg(args, n).validate()
    rows = [measure(args, n, t) for n in args.worlds for t in args.threads]
    gpu = torch.cuda.get_device_name(0) if args.device.startswith("cuda") and torch.cuda.is_available() else None
    result = {
        "backend": args.backend,
        "device": args.device,
        "gpu": gpu,
        "cpu_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "cpu": platform.processor() or platform.machine(),
        "settings": {"physics_dt": args.physics_dt, "iterations": args.iterations, "ls_iterations": args.ls_iterations},
        "versions": {"warp": wp.__version__, "torch": torch.__version__},
        "rows": rows,
    }
    print(
        f"{args.backend} on {args.device} ({gpu or str(result['cpu_cores']) + ' CPU cores'}), "
        f"physics dt {args.physics_dt}, iterations {args.iterations}/{args.ls_iterations}"
    )
    learner = " training samples/s | learner share |" if args.learner_steps else ""
    header = "| worlds | threads | policy steps/s | physics steps/s | env step [ms] | physics only [ms] "
    header += "| outside physics |"
    print(header + learner)
    print("|---|---|---|---|---|---|---|" + ("---|---|" if learner else ""))
    for r in rows:
        line = (
            f"| {r['worlds']} | {r['threads'] or '-'} | {r['policy_steps_per_s']:,.0f} | "
            f"{r['physics_steps_per_s']:,.0f} | "
            f"{r['env_step_ms']:.2f} | {r['physics_only_ms']:.2f} | {100 * r['outside_physics_share']:.1f} % |"
        )
        if learner:
            line += f" {r['training_samples_per_s']:,.0f} | {100 * r['learner_share']:.0f} % |"
        print(line)
    if args.out is not None:
        Path(args.out).write_text(jsonio.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
