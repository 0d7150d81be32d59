"""Physics stability under the motions of a learning policy: unstable resets per physics timestep.

The timestep study (tools/timestep_study.py) checks accuracy on scripted motions; a policy early in
training falls and flails, which is where a coarse timestep diverges. This runs the training
environment (randomization and noise on) with "flailing" actions, uniform in the action clip and
held for a few policy steps, or with a policy plus Gaussian action noise, and counts the worlds the
environment had to reset as unstable (non-finite or implausible state), and the falls, for each
timestep. ``--torque-delay`` replaces the randomized delay range (equal bounds hold it fixed).

    python tools/stability_study.py --backend mujoco --worlds 256 --steps 300 --physics-dt 0.0025 0.00125 0.001
    python tools/stability_study.py --policy assets/policies/wip/base_gpu/model.pt --action-noise 0
    python tools/stability_study.py --policy model.pt --physics-dt 0.0025 --torque-delay 0.003 0.003
    python tools/stability_study.py --backend newton --device cuda:0 --worlds 4096 --steps 300
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import tyro

from cassie_warp import cli


@dataclass
class Args:
    backend: Literal["newton", "mujoco"] = "mujoco"
    """Simulator: newton (MuJoCo Warp on --device) or mujoco (C MuJoCo)."""
    device: str | None = None
    """Newton's device (mujoco runs on the CPU)."""
    worlds: int = 256
    """Number of worlds."""
    steps: int = 300
    """Policy steps."""
    physics_dt: list[float] = field(default_factory=lambda: [0.0025, 0.00125, 0.001])
    """Physics timesteps [s] to compare."""
    policy: Path | None = None
    """Checkpoint or export that acts (default: flailing actions)."""
    action_noise: float = 0.5
    """Std of the noise added to the policy's actions."""
    hold: int = 4
    """Policy steps each random action is held."""
    torque_delay: Annotated[tuple[float, float] | None, tyro.conf.arg(metavar="LO HI")] = None
    """Range of the randomized torque delay [s] (default: the training configuration's)."""
    seed: int = 0
    """Seed of the environment and of the actions."""
    out: Path | None = None
    """JSON file for the rows."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def run(args: Args, physics_dt: float) -> dict:
    import torch
    import warp as wp

    from cassie_warp.config import footstep_env_cfg
    from cassie_warp.env import CassieFootstepEnv
    from cassie_warp.policy import load_policy

    cfg = footstep_env_cfg(num_envs=args.worlds)
    cfg.seed = args.seed
    cfg.sim.physics_dt = physics_dt
    if args.torque_delay is not None:
        cfg.randomization.torque_delay = tuple(args.torque_delay)
    env = CassieFootstepEnv(cfg, device=args.device, backend=args.backend)
    policy = None
    if args.policy is not None:
        policy = load_policy(args.policy, device=env.device)
        policy.reset(args.worlds)
    gen = torch.Generator(device=env.device).manual_seed(args.seed)
    clip = cfg.action_clip
    obs = env.get_observations()
    actions = torch.zeros(args.worlds, env.num_actions, device=env.device)
    qpos, qvel = wp.to_torch(env.sim.qpos), wp.to_torch(env.sim.qvel)
    max_qpos = torch.zeros((), device=env.device)
    max_qvel = torch.zeros((), device=env.device)
    t0 = time.perf_counter()
    for step in range(args.steps):
        if policy is not None:
            noise = torch.randn(actions.shape, generator=gen, device=env.device) * args.action_noise
            actions = policy.act(obs["policy"]) + noise
        elif step % args.hold == 0:
            actions = (torch.rand(actions.shape, generator=gen, device=env.device) * 2 - 1) * clip
        obs, _, dones, _ = env.step(actions)
        if policy is not None:
            policy.reset_done(dones)
        # After the step's resets: what the kept worlds hold.
        max_qpos = torch.maximum(max_qpos, torch.nan_to_num(qpos[:, 7:], nan=0.0).abs().max())
        max_qvel = torch.maximum(max_qvel, torch.nan_to_num(qvel, nan=0.0).abs().max())
    seconds = time.perf_counter() - t0
    stats = env.read_stats()
    # What the last resets drew, to show the delay model in use: the range, or one held value.
    drawn = env.sim.torque_delay.numpy() * physics_dt
    return {
        "physics_dt": physics_dt,
        "substeps": env.sim.substeps,
        "worlds": args.worlds,
        "policy_steps": args.steps,
        "torque_delay_s": list(cfg.randomization.torque_delay),
        "drawn_delay_ms": [round(float(x) * 1e3, 4) for x in (drawn.min(), drawn.mean(), drawn.max())],
        "unstable_resets": stats["unstable_resets"],
        "unstable_per_1k_world_steps": 1000.0 * stats["unstable_resets"] / (args.worlds * args.steps),
        "episodes": stats["episodes"],
        "falls": stats["falls"],
        "fall_rate": stats["falls"] / max(stats["episodes"], 1),
        "max_abs_joint_qpos_kept": float(max_qpos),
        "max_abs_qvel_kept": float(max_qvel),
        "seconds": seconds,
    }


def main(args: Args) -> list[dict]:
    if args.worlds < 1 or args.steps < 1 or args.hold < 1 or min(args.physics_dt, default=0) <= 0:
        cli.fail("--worlds, --steps, --hold and every --physics-dt must be positive")
    if args.torque_delay is not None and not 0 <= args.torque_delay[0] <= args.torque_delay[1]:
        cli.fail("--torque-delay needs 0 <= LO <= HI")
    if args.policy is not None and not args.policy.is_file():
        cli.fail(f"--policy: file not found: {args.policy}")
    if args.device is not None:
        cli.check_device(args.device)
    rows = []
    for dt in args.physics_dt:
        row = run(args, dt)
        rows.append(row)
        print(
            f"dt {dt * 1e3:.3g} ms ({row['substeps']} substeps): unstable {row['unstable_resets']} "
            f"({row['unstable_per_1k_world_steps']:.3f} per 1k world-steps), falls {row['falls']} of "
            f"{row['episodes']} episodes, "
            f"max |joint qpos| {row['max_abs_joint_qpos_kept']:.3g}, max |qvel| {row['max_abs_qvel_kept']:.3g}, "
            f"{row['seconds']:.1f} s",
            flush=True,
        )
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        from cassie_warp import jsonio

        args.out.write_text(jsonio.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}, indent=2))
    return rows


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args, description=__doc__)))
