"""Watch a policy walk: an MP4 of one or a few worlds with the footstep targets and touchdowns drawn
in the scene, or MuJoCo's interactive viewer where there is a display.

    python tasks/play.py                        # newest checkpoint under runs/, else the committed snapshot
    python tasks/play.py --policy runs/base --commands random --random-range 1 --worlds 3 --seconds 20 --out walk.mp4
    python tasks/play.py --commands sequence    # the paper's varying sequence of step lengths
    python tasks/play.py --steps-file steps.csv # rows of L [m], theta [deg]; the feet alternate, left first
    python tasks/play.py --viewer               # interactive, on a machine with a display

A white disc is a target waiting for its touchdown. When the foot lands, the disc takes the colour
of the step error (green up to 0.1 m, yellow at 0.2 m, red from 0.3 m), and a sphere of that
colour, joined to the disc by a line, marks where the foot centre landed. The last line sums
the run up: touchdowns, mean step error (every touchdown, from the first step on), falls.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

STARTED = time.perf_counter()  # the summary's wall time includes loading the libraries

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402

SNAPSHOT = Path("assets/policies/base.pt")
DEFAULT_SECONDS = 10.0
MAX_WORLDS = 16


@dataclass
class PlayArgs:
    """Write an MP4 of a policy walking to footstep commands, with the targets and touchdowns drawn
    in (or show it in MuJoCo's viewer)."""

    policy: Path | None = None
    """Policy: a training checkpoint (model_*.pt), an export (policy.pt, policy.onnx) or a run folder
    (its newest checkpoint). Default: the newest model_*.pt under runs/, else the committed
    policy assets/policies/base.pt."""
    commands: Literal["constant", "sequence", "random", "file"] | None = None
    """What to walk: constant (--length, --angle), sequence (the paper's varying step lengths,
    straight ahead), random (random increments, --random-range) or file (--steps-file).
    Default: file when --steps-file is given, else constant."""
    length: float = 0.5
    """constant: step length L [m], from a foot's touchdown to its next (reached in a ramp of 3 steps per foot)."""
    angle: float = 0.0
    """constant: step direction theta [deg], positive to the left of the heading."""
    random_range: int = 0
    """random: the paper's increment range: 0 (±0.3 m, ±0°), 1 (±0.3 m, ±20°), 2 (±0.7 m, ±0°), 3 (±0.7 m, ±20°)."""
    steps_file: Path | None = None
    """file: the steps, the feet alternating from the left: JSON [[L, theta], ...] or CSV rows
    "L,theta" (a header row is allowed); L in metres, theta in degrees."""
    worlds: int = 1
    """Worlds simulated and shown side by side (each with its own initial joint noise and random draws)."""
    seconds: float | None = None
    """Length of the run [s] (default: 10, or until two gait cycles after a listed sequence)."""
    out: Path = Path("results/play.mp4")
    """The MP4 to write."""
    width: int = 640
    """Frame width [px] (even)."""
    height: int = 480
    """Frame height [px] (even)."""
    fps: int = 20
    """Frames per second, a divisor of the 40 Hz policy rate; the video plays in real time."""
    high_quality: bool = False
    """Anti-aliased edges, shadows and the floor's reflection (about four times slower to render on a
    CPU's software OpenGL)."""
    viewer: bool = False
    """Open MuJoCo's interactive viewer instead of writing an MP4 (needs a display)."""
    spacing: float = 2.0
    """Distance between neighbouring worlds in the picture [m]."""
    trail: int = 8
    """Touchdowns drawn per world (the latest ones)."""
    backend: Literal["newton", "mujoco"] | None = None
    """Simulator: newton (Newton's MuJoCo Warp, on --device) or mujoco (C MuJoCo on the CPU).
    Default: newton on a GPU, mujoco without one."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 with --backend newton where a GPU is present, else cpu)."""
    seed: int = 0
    """Seed of the environment (initial joint noise, random increments)."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def default_policy() -> tuple[Path, str]:
    found = [p for p in (REPO / "runs").glob("*/model_*.pt") if p.stem.removeprefix("model_").isdigit()]
    if found:
        return max(found, key=lambda p: p.stat().st_mtime), "the newest checkpoint under runs/"
    return REPO / SNAPSHOT, "the committed base policy; no checkpoint under runs/"


def _check_numbers(args: PlayArgs, policy_rate: int) -> None:
    if not 1 <= args.worlds <= MAX_WORLDS:
        cli.fail(f"--worlds must be in [1, {MAX_WORLDS}], got {args.worlds}")
    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        cli.fail(f"--seconds must be positive, got {args.seconds}")
    if args.fps < 1 or policy_rate % args.fps:
        divisors = ", ".join(str(d) for d in range(policy_rate, 0, -1) if policy_rate % d == 0)
        cli.fail(f"--fps must divide the policy rate of {policy_rate} Hz ({divisors}), got {args.fps}")
    for name in ("width", "height"):
        value = getattr(args, name)
        if value < 16 or value > 4096 or value % 2:
            cli.fail(f"--{name} must be an even number of pixels in [16, 4096], got {value}")
    if not (math.isfinite(args.spacing) and args.spacing >= 0):
        cli.fail(f"--spacing must be non-negative, got {args.spacing}")
    if args.trail < 0:
        cli.fail(f"--trail must be non-negative, got {args.trail}")


def make_plan(args: PlayArgs):
    from cassie_warp.play import commands

    pattern = args.commands or ("file" if args.steps_file is not None else "constant")
    if args.steps_file is not None and pattern != "file":
        cli.fail(f"--steps-file is for --commands file, not {pattern}")
    with cli.checked():
        if pattern == "constant":
            return commands.constant(args.length, args.angle)
        if pattern == "sequence":
            return commands.sequence()
        if pattern == "random":
            return commands.random_increments(args.random_range)
    if args.steps_file is None:
        cli.fail("--commands file needs --steps-file PATH (.json or .csv)")
    with cli.loading(args.steps_file, "steps file"), cli.checked():
        return commands.from_file(args.steps_file)


def pick_backend(args: PlayArgs) -> tuple[str, str]:
    import torch

    cuda = torch.cuda.is_available()
    on_gpu = (args.device or "").startswith("cuda") or (args.device is None and cuda)
    backend = args.backend or ("newton" if on_gpu else "mujoco")
    if backend == "mujoco" and (args.device or "cpu") != "cpu":
        cli.fail(f"--backend mujoco runs on the CPU: drop --device {args.device}, or use --backend newton")
    device = args.device or ("cuda:0" if backend == "newton" and cuda else "cpu")
    cli.check_device(device)
    return backend, device


def walk(env, policy, steps: int, stride: int, scene, output, log) -> int:
    """Run up to ``steps`` policy steps, showing every ``stride``-th (and the start); return the
    steps run (fewer when the viewer's window is closed)."""
    import torch

    policy_dt = env.cfg.sim.policy_dt
    policy.reset(env.num_envs)
    obs = env.get_observations()["policy"]
    qpos = env.sim.qpos.numpy()
    scene.follow(qpos, 0.0)
    if not output.show(qpos, log):
        return 0
    with torch.no_grad():
        for step in range(1, steps + 1):
            actions = policy.act(obs)
            out, _, dones, extras = env.step(actions.to(env.device))
            obs = out["policy"]
            policy.reset_done(dones)
            log.update(env, (dones * (1.0 - extras["time_outs"])).cpu().numpy() > 0)
            if step % stride == 0:
                qpos = env.sim.qpos.numpy()
                scene.follow(qpos, stride * policy_dt)
                if not output.show(qpos, log):
                    return step
    return steps


def main(args: PlayArgs, started: float | None = None) -> dict:
    """Walk, show, and print the summary; ``started`` is when the run began (default: now)."""
    from cassie_warp.render import has_display, why_no_mp4

    t0 = time.perf_counter() if started is None else started
    # Importing mujoco reads MUJOCO_GL once, and the configuration imports mujoco: the output
    # comes first.
    if args.viewer:
        if not has_display():
            cli.fail("--viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); leave it out to write an MP4")
    else:
        if args.out.suffix.lower() != ".mp4" or args.out.is_dir():
            cli.fail(f"--out must be an .mp4 file, got {args.out}")
        problem = why_no_mp4()
        if problem is not None:
            cli.fail(problem)

    from cassie_warp.config import ClockCfg, CommandCfg, footstep_env_cfg

    policy_dt = footstep_env_cfg().sim.policy_dt
    _check_numbers(args, round(1.0 / policy_dt))
    plan = make_plan(args)
    if not args.viewer:
        with cli.checked("--out"):
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    steps = round(DEFAULT_SECONDS / policy_dt)
    if plan.touchdowns is not None:
        # A touchdown every half cycle, at the slowest clock a policy may choose.
        steps = math.ceil((plan.touchdowns + 1) * ClockCfg().cycle_steps / 2 / CommandCfg().gamma[0])
    if args.seconds is not None:
        if plan.touchdowns is not None and args.seconds < steps * policy_dt:
            print(
                f"note: the listed steps take about {steps * policy_dt:.1f} s; --seconds {args.seconds:g} ends them early"
            )
        steps = max(1, round(args.seconds / policy_dt))
    backend, device = pick_backend(args)
    if args.policy is None:
        policy_path, why = default_policy()
    else:
        policy_path, why = cli.policy_file(args.policy), None
    policy = cli.load_policy(policy_path, device)

    import torch

    from cassie_warp import robot
    from cassie_warp.evaluation.runner import EvalSettings, make_env_cfg
    from cassie_warp.play.footsteps import FootstepLog
    from cassie_warp.play.output import Video, Viewer
    from cassie_warp.play.scene import WorldScene, render_model
    from cassie_warp.render import RenderUnavailable
    from cassie_warp.env import CassieFootstepEnv
    from cassie_warp.sim import MujocoOptions

    settings = EvalSettings(device=device, backend=backend, seed=args.seed)
    settings.clock_actions = int(getattr(policy, "num_actions", robot.NU)) - robot.NU
    cfg = make_env_cfg(settings, args.worlds, steps, **plan.commands)
    # Every world starts facing +x, the way the camera looks at them.
    cfg.randomization.init_yaw = (0.0, 0.0)
    with cli.checked():
        cfg.validate()
    simulator = "C MuJoCo" if backend == "mujoco" else "Newton"
    shown = os.path.relpath(policy_path) if Path(policy_path).resolve().is_relative_to(Path.cwd()) else policy_path
    print(f"policy {shown}{f' ({why})' if why else ''} on {simulator} ({device}): {plan.label}", flush=True)
    if backend == "mujoco":
        # The policy of a few worlds is too small a job to share out: more torch threads only
        # contend with MuJoCo's (a policy step four times slower on two cores).
        torch.set_num_threads(1)
    options = MujocoOptions(threads=min(args.worlds, os.cpu_count() or 1))
    env = CassieFootstepEnv(cfg, device=device, backend=backend, options=options)
    plan.apply(env)
    scene = WorldScene(render_model(env.cfg.sim), args.worlds, args.spacing)
    stride = round(1.0 / policy_dt) // args.fps
    try:
        if args.viewer:
            stride, output = 1, Viewer(scene, policy_dt)
        else:
            output = Video(args.out, scene, args.width, args.height, args.fps, args.high_quality)
    except (RenderUnavailable, ValueError, OSError) as exc:
        cli.fail(str(exc))

    log = FootstepLog(env, args.trail)
    try:
        ran = walk(env, policy, steps, stride, scene, output, log)
    finally:
        frames = output.close()
    wall = time.perf_counter() - t0
    where = (
        "viewer" if args.viewer else f"wrote {args.out} ({frames} frames, {args.width}x{args.height}, {args.fps} fps)"
    )
    print(
        f"{args.worlds} world(s), {ran * policy_dt:.1f} s: {log.summary()}; {where} in {wall:.1f} s",
        flush=True,
    )
    return {"touchdowns": log.touchdowns, "errors": log.errors, "falls": log.falls, "frames": frames, "steps": ran}


if __name__ == "__main__":
    try:
        cli.run(lambda: main(cli.parse(PlayArgs), started=STARTED))
    finally:
        # The interpreter's last garbage collection walks every object that torch, Warp and Newton
        # made, about five seconds on two cores, to free memory that the process is giving back.
        gc.freeze()
