"""Export a clip of N Cassies (a policy, or zero actions, under scripted footstep commands) as a USD stage.

    python tools/export_usd.py --out clip.usda                                  # zero actions, stepping in place
    python tools/export_usd.py --policy assets/policies/policy.pt --worlds 3 --seconds 6 \\
        --commands 0.0 0.0  0.2 0.0  0.4 0.0 --out clip.usd --preview docs/images/usd_clip.png
    python tools/export_usd.py --sequence 0 0  0.3 0  0.3 0.5 --out sequence.usda   # each foot's successive commands
    python tools/export_usd.py --static --out cassie.usda                      # the model alone, standing

A command is (L, theta): the offset [m, rad] from a foot's touchdown to its next target, relative to
the heading. ``.usda`` writes text, ``.usd``/``.usdc`` binary (much smaller for long clips).
See docs/usd_export.md for what the stage holds.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for p in (REPO, REPO / "tools"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from cassie_warp import cli  # noqa: E402


@dataclass
class Args:
    out: Path = Path("cassie_clip.usda")
    """Stage to write: .usda (text) or .usd/.usdc (binary)."""
    policy: Path | None = None
    """Policy file (training checkpoint, exported policy.pt or policy.onnx); none: zero actions."""
    worlds: int = 2
    """Worlds to simulate, laid out side by side."""
    seconds: float = 3.0
    """Length of the clip [s]."""
    fps: float = 40.0
    """Time codes per second. At a divisor of the 40 Hz policy rate one frame is kept every
    40/fps policy steps; otherwise every step is kept, at fractional time codes."""
    commands: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Constant command (L [m], theta [rad]): one pair for every world, or one pair per world."""
    sequence: list[float] | None = None
    """Scripted commands (L, theta pairs) that each foot takes at its successive touchdowns, the
    last one repeating (sequence mode; overrides --commands)."""
    spacing: tuple[float, float, float] = (0.0, 2.5, 0.0)
    """Offset between neighbouring worlds in the stage [m]."""
    align_headings: bool = True
    """Turn each world about its origin so that its initial heading points along +x (worlds start
    at random headings); --no-align-headings keeps the simulator's frame."""
    static: bool = False
    """Write the model alone in its standing pose (no rollout, no time samples)."""
    reference_physics: bool = False
    """Simulate at the 2 kHz reference settings instead of the training physics (slower)."""
    device: str = "cpu"
    """Warp device (cpu or cuda:0)."""
    seed: int = 0
    """Seed of the environment (initial headings and joint noise)."""
    preview: Path | None = None
    """Also render a matplotlib preview of the stage to this PNG."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def _pairs(values: list[float], name: str):
    import numpy as np

    if len(values) % 2:
        raise SystemExit(f"--{name} takes (L, theta) pairs, got {len(values)} numbers")
    return np.asarray(values, dtype=np.float32).reshape(-1, 2)


def main(args: Args, on_step=None) -> Path:
    """Write the stage and return its path; ``on_step(step, env)`` runs after every policy step."""
    import numpy as np

    from cassie_warp import usd_export
    from cassie_warp.config import footstep_env_cfg

    # Bad values and files fail here, before any simulator is built.
    if args.worlds < 1 or args.fps <= 0 or args.seconds <= 0:
        raise SystemExit("--worlds, --fps and --seconds must be positive")
    if Path(args.out).suffix not in (".usda", ".usd", ".usdc"):
        raise SystemExit(f"--out must end in .usda, .usd or .usdc, got {args.out}")
    with cli.checked("--out"):
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    cli.check_device(args.device)
    seq = _pairs(args.sequence, "sequence") if args.sequence else None
    cmd = _pairs(args.commands, "commands")
    if seq is None and len(cmd) not in (1, args.worlds):
        raise SystemExit(f"--commands: give one (L, theta) pair or {args.worlds}, got {len(cmd)}")
    if args.policy is not None:
        args.policy = cli.policy_file(args.policy)
    policy = None if args.static or args.policy is None else cli.load_policy(args.policy, args.device)
    t0 = time.time()
    meta = {"policy": str(args.policy) if args.policy else "zero actions", "seed": args.seed}
    if args.static:
        from cassie_warp.sim import CassieSim

        meta["policy"] = "none (static model, standing pose)"
        cfg = footstep_env_cfg(play=True, num_envs=args.worlds, fast_physics=not args.reference_physics)
        sim = CassieSim(cfg.sim, args.worlds, args.device)
        rollout = usd_export.static_rollout(sim.body_q.numpy(), cfg.sim.policy_dt)
        path = usd_export.write_stage(args.out, sim.model, rollout, args.fps, args.spacing, metadata=meta)
        print(f"wrote {path} (static, {args.worlds} world(s)) in {time.time() - t0:.1f} s")
        return path

    from cassie_warp.env import CassieFootstepEnv

    policy_dt = footstep_env_cfg().sim.policy_dt
    steps = max(int(round(args.seconds / policy_dt)), 1)
    mode = "sequence" if args.sequence else "constant"
    cfg = usd_export.clip_env_cfg(args.worlds, steps, mode, fast_physics=not args.reference_physics)
    cfg.seed = args.seed
    env = CassieFootstepEnv(cfg, device=args.device)
    if seq is not None:
        # The first command makes the initial targets at the reset; the table holds the commands
        # issued at each foot's touchdowns.
        env.set_constant_commands(np.broadcast_to(seq[0], (args.worlds, 2)))
        table = seq[1:] if len(seq) > 1 else seq
        env.set_sequence_commands(np.broadcast_to(table, (args.worlds, 2, *table.shape)))
        meta["sequence"] = [[round(float(v), 6) for v in pair] for pair in seq]
    else:
        env.set_constant_commands(np.broadcast_to(cmd, (args.worlds, 2)))
        meta["commands"] = [[round(float(v), 6) for v in pair] for pair in cmd]
    env.reset()
    stride = usd_export.frame_stride(policy_dt, args.fps)
    rollout = usd_export.record_rollout(env, steps, policy, stride, on_step)
    meta.update(seconds=steps * policy_dt, physics_dt=cfg.sim.physics_dt)
    path = usd_export.write_stage(
        args.out, env.sim.model, rollout, args.fps, args.spacing, args.align_headings, metadata=meta
    )
    done = [fs for fs in rollout.footsteps if fs.step_error is not None]
    mean = np.mean([fs.step_error for fs in done]) if done else float("nan")
    print(
        f"wrote {path}: {args.worlds} world(s), {steps} policy steps, {rollout.num_frames} frames, "
        f"{len(done)} touchdowns (mean step error {mean:.3f} m) in {time.time() - t0:.1f} s"
    )
    if args.preview is not None:
        from render_usd_preview import render_preview

        print(f"wrote {render_preview(path, args.preview)}")
    return path


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
