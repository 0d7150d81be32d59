"""Policy steps per second of the whole environment, and the share of time spent outside physics.

For each world count: time the captured environment step (actions -> substeps -> clock, commands,
rewards, resets, observations) and, on the same machine in the same run, the captured physics
substeps alone; the difference is the environment's own cost.

    python tools/bench_env.py --worlds 4096 8192 --out bench_env.json
    python tools/bench_env.py --device cpu --worlds 2 --steps 2      # smoke test
"""

from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


@dataclass
class Args:
    worlds: list[int] = field(default_factory=lambda: [4096, 8192])
    """World counts to measure."""
    steps: int = 50
    """Timed policy steps per measurement (after warm-up)."""
    warmup: int = 5
    """Untimed policy steps first (graph capture, kernel loading)."""
    device: str = "cuda:0"
    """Warp device."""
    physics_dt: float = 0.0005
    """Physics timestep [s]."""
    iterations: int = 100
    """Constraint solver iterations."""
    ls_iterations: int = 50
    """Line-search iterations."""
    out: Path | None = None
    """Write the results as JSON here."""


def _time(fn, steps: int, sync) -> float:
    sync()
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    sync()
    return time.perf_counter() - t0


def measure(args: Args, n: int) -> dict:
    import torch
    import warp as wp

    from cassie_warp.config import footstep_env_cfg
    from cassie_warp.env import CassieFootstepEnv

    cfg = footstep_env_cfg(num_envs=n)
    cfg.sim.physics_dt, cfg.sim.iterations, cfg.sim.ls_iterations = args.physics_dt, args.iterations, args.ls_iterations
    env = CassieFootstepEnv(cfg, device=args.device)
    actions = torch.zeros(n, env.num_actions, device=env.device)
    sync = wp.synchronize

    def env_step():
        env.step(actions)

    _time(env_step, args.warmup, sync)
    t_env = _time(env_step, args.steps, sync)
    _time(env.sim.step, args.warmup, sync)
    t_sim = _time(env.sim.step, args.steps, sync)
    substeps = env.sim.substeps
    return {
        "worlds": n,
        "substeps": substeps,
        "policy_steps_per_s": n * args.steps / t_env,
        "physics_steps_per_s": n * args.steps * substeps / t_env,
        "env_step_ms": 1e3 * t_env / args.steps,
        "physics_only_ms": 1e3 * t_sim / args.steps,
        "outside_physics_share": max(0.0, 1.0 - t_sim / t_env),
    }


def main(args: Args) -> dict:
    import torch
    import warp as wp

    wp.config.quiet = True
    rows = [measure(args, n) for n in args.worlds]
    gpu = torch.cuda.get_device_name(0) if args.device.startswith("cuda") and torch.cuda.is_available() else None
    result = {
        "device": args.device,
        "gpu": gpu,
        "cpu": platform.processor() or platform.machine(),
        "settings": {"physics_dt": args.physics_dt, "iterations": args.iterations, "ls_iterations": args.ls_iterations},
        "versions": {"warp": wp.__version__, "torch": torch.__version__},
        "rows": rows,
    }
    print(f"device {args.device} ({gpu or 'CPU'}), physics dt {args.physics_dt}, iterations {args.iterations}/{args.ls_iterations}")
    print("| worlds | policy steps/s | physics steps/s | env step [ms] | physics only [ms] | outside physics |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['worlds']} | {r['policy_steps_per_s']:,.0f} | {r['physics_steps_per_s']:,.0f} | "
            f"{r['env_step_ms']:.2f} | {r['physics_only_ms']:.2f} | {100 * r['outside_physics_share']:.1f} % |"
        )
    if args.out is not None:
        Path(args.out).write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main(tyro.cli(Args))
