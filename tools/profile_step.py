"""Where the time of one policy step goes: MuJoCo Warp's pipeline stages, the environment's own
kernels, and the policy's inference, at one world count.

Stages are timed uncaptured with a device synchronisation around each (so the sum exceeds the
captured step by the launch gaps); the captured environment step and the captured physics alone
give the environment's overhead as the graph runs it.

    python tools/profile_step.py --worlds 8192 --out profile.json
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from cassie_warp import cli

PHYSICS_STAGES = (
    "kinematics", "com_pos", "crb", "factor_m", "collision", "make_constraint", "transmission",
    "fwd_velocity", "fwd_actuation", "fwd_acceleration", "solve", "euler",
)  # fmt: skip


@dataclass
class Args:
    worlds: int = 8192
    """Number of worlds."""
    device: str = "cuda:0"
    """Warp device."""
    repeats: int = 20
    """Timed calls of each stage."""
    out: Path | None = None
    """Write the timings as JSON here."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def timed(fn, repeats: int, sync) -> float:
    sync()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    sync()
    return (time.perf_counter() - t0) / repeats


def main(args: Args) -> dict:
    if args.worlds < 1 or args.repeats < 1:
        cli.fail("--worlds and --repeats must be positive")
    cli.check_device(args.device)

    import mujoco_warp as mjw
    import torch
    import warp as wp
    from rsl_rl.models import RNNModel
    from tensordict import TensorDict

    from cassie_warp.config import footstep_env_cfg
    from cassie_warp.env import CassieFootstepEnv
    from cassie_warp.rl import PPOCfg, _model_cfg

    env = CassieFootstepEnv(footstep_env_cfg(num_envs=args.worlds), device=args.device)
    device = env.wp_device
    sync = lambda: wp.synchronize_device(device)
    actions = torch.zeros(args.worlds, env.num_actions, device=env.device)
    for _ in range(3):
        env.step(actions)
    rows = {}
    rows["env_step_captured"] = timed(lambda: env.step(actions), args.repeats, sync)
    rows["physics_captured"] = timed(env.sim.step, args.repeats, sync)
    m, d = env.sim.solver.mjw_model, env.sim.solver.mjw_data
    substeps = env.sim.substeps
    with wp.ScopedDevice(device):
        for name in PHYSICS_STAGES:
            stage = getattr(mjw, name)
            rows[f"mjw.{name} x{substeps}"] = substeps * timed(lambda: stage(m, d), args.repeats, sync)
        rows[f"physics step uncaptured x{substeps}"] = timed(env.sim.simulate, args.repeats, sync)
        rows["env kernels + physics uncaptured"] = timed(env._step_body, args.repeats, sync)
    cfg = PPOCfg()
    obs = TensorDict({"policy": env.obs_policy.clone()}, batch_size=[args.worlds])
    model_cfg = {k: v for k, v in _model_cfg(cfg, True).items() if k != "class_name"}
    actor = RNNModel(obs, {"actor": ["policy"]}, "actor", env.num_actions, **model_cfg).to(env.device)
    torch_sync = torch.cuda.synchronize if env.device != "cpu" else (lambda: None)
    with torch.inference_mode():
        actor(obs)  # first call: cuDNN set-up, not inference
        rows["policy inference"] = timed(lambda: actor(obs), args.repeats, torch_sync)
    rows["env overhead share of captured step"] = 1.0 - rows["physics_captured"] / rows["env_step_captured"]
    gpu = torch.cuda.get_device_name(env.device) if env.device != "cpu" else "cpu"
    for k, v in rows.items():
        print(f"{k:45s} {v * 1e3:9.3f} ms" if "share" not in k else f"{k:45s} {v:9.3f}")
    result = {"gpu": gpu, "worlds": args.worlds, "substeps": substeps, "seconds": rows}
    if args.out is not None:
        from cassie_warp import jsonio

        args.out.write_text(jsonio.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args, description=__doc__)))
