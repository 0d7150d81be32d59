"""Sim-to-sim gate: a trained policy in C MuJoCo (the reference simulator's settings) against Newton.

Both simulators run the environment's own actions -> PD -> clock/command -> observation pipeline
(the same Warp kernels; MuJoCo's on Warp's CPU device), the same seeds and the same suite:
constant commands, random increments at a fixed gamma, the varying L/R sequence, 30 s of stepping
in place, and pushes. It prints and writes (JSON + Markdown) the side-by-side table and a verdict.

Exit status: 0 PASS, the full gate ran and every check passed (no falls in nominal tests, a
step-error gap of at most 0.03 m by default); 1 FAIL, a check failed; 3 INCOMPLETE, every check
passed but the gate did not run in full (shorter tests, fewer of them, or --no-newton); 2 bad input.

    python tools/sim2sim.py --policy runs/x/exported/policy.pt --newton-device cuda:0 --out runs/sim2sim/x
    python tools/sim2sim.py --policy p.pt --solver pgs --torque-delay 0.003 --torque-speed-limit  # stress
    python tools/sim2sim.py --policy p.pt --sweep friction=0.4,0.7,1.0,1.3                       # gap growth
    python tools/sim2sim.py --policy p.pt --no-newton --tests sequence --video seq.mp4            # look at it
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Annotated, Literal

import tyro

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli, robot  # noqa: E402
from cassie_warp.sim2sim.render import pick_gl_backend  # noqa: E402  (imports no mujoco)

if __name__ == "__main__" and any(a == "--video" or a.startswith("--video=") for a in sys.argv[1:]):
    # MuJoCo binds its OpenGL backend when first imported, which the imports below do.
    pick_gl_backend()

from cassie_warp.sim2sim.suite import TEST_KINDS, SuiteCfg, shortfall  # noqa: E402

SWEEPABLE = {
    "solver": ("solver", str),
    "iterations": ("iterations", int),
    "timestep": ("timestep", float),
    "integrator": ("integrator", str),
    "friction": ("friction_scale", float),
    "added_mass": ("added_mass", float),
    "torque_delay": ("torque_delay", float),
    "torque_speed_limit": ("torque_speed_limit", lambda s: s.lower() in ("1", "true", "on", "yes")),
}
INCOMPLETE = 3
"""Exit status of a run whose checks all passed but that was shorter than the full gate."""


@dataclass
class Args:
    policy: Path
    """Policy: a training checkpoint (model_*.pt), TorchScript policy.pt, ONNX, or a run folder (its
    newest checkpoint)."""
    out: Path = REPO / "runs" / "sim2sim" / "report"
    """Writes OUT.json and OUT.md."""
    seed: int = 0
    """Seed of both simulators' environments."""
    tests: tuple[str, ...] = TEST_KINDS
    """Tests to run, a subset of constant, random, sequence, in_place, push (comma- or space-separated)."""
    duration: float | None = None
    """Override every test's duration [s] (a shortened run: the verdict says INCOMPLETE, not PASS)."""
    constant: tuple[str, ...] = tuple(f"{a:g}:{b:g}" for a, b in SuiteCfg.constant_commands)
    """Constant commands L:theta_deg (comma- or space-separated)."""
    random_worlds: int = SuiteCfg.random_worlds
    """Worlds of the random-increment test."""
    random_increment: str = "{:g}:{:g}".format(*SuiteCfg.random_increment)
    """Half-widths dL:dtheta_deg of the random increments."""
    push_speed: float = SuiteCfg.push_speed
    """Pelvis velocity change of a push [m/s]."""
    push_time: float = SuiteCfg.push_time
    """When the push comes [s]."""
    warmup: int = SuiteCfg.warmup_touchdowns
    """Touchdowns per foot not scored (the start's transient)."""
    random_start: bool = False
    """The environment's randomized reset, not the clean standing start."""
    newton_device: str | None = None
    """Warp device of the Newton run (default: cuda:0 if present, else cpu)."""
    newton_physics: Literal["reference", "training"] = "reference"
    """reference: 2 kHz, 100 iterations; training: the training physics (faster, CPU tests)."""
    newton: bool = True
    """Run Newton too; --no-newton: MuJoCo only, the verdict checks its falls alone (an incomplete gate)."""
    solver: Literal["newton", "pgs", "cg"] = "newton"
    """MuJoCo's constraint solver."""
    iterations: int | None = None
    """MuJoCo solver iterations (default 100; pgs 50)."""
    timestep: float = 0.0005
    """MuJoCo physics timestep [s]."""
    integrator: Literal["euler", "implicitfast", "implicit", "rk4"] = "euler"
    """MuJoCo's integrator."""
    friction: float = 1.0
    """Factor on all sliding friction (MuJoCo)."""
    added_mass: float = 0.0
    """Payload on the pelvis [kg] (MuJoCo)."""
    torque_delay: float | None = None
    """MuJoCo's torque delay [s] (default: the environment's nominal delay, the same as Newton's)."""
    torque_speed_limit: bool = False
    """Motor torque-speed limit in MuJoCo (robot.MOTOR_NO_LOAD_SPEED)."""
    threads: int = 0
    """Threads stepping MuJoCo (0: all CPUs)."""
    sweep: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """PARAM=v1,v2,...: a MuJoCo run per value (repeatable); PARAM in solver, iterations, timestep,
    integrator, friction, added_mass, torque_delay, torque_speed_limit."""
    max_fall_rate: float = 0.0
    """Largest fall rate of a nominal test, each simulator."""
    max_gap: float = 0.03
    """Largest |MuJoCo - Newton| mean step error of a nominal test [m]."""
    max_push_fall_gap: float = 0.0
    """Largest MuJoCo fall rate minus Newton's in the push test."""
    view: bool = False
    """Live mujoco.viewer window of the MuJoCo run (skipped without a display)."""
    video: Path | None = None
    """MP4 of one world of the MuJoCo run, offscreen."""
    video_test: str | None = None
    """Test whose world is shown (default: the first)."""
    video_world: int = 0
    """World index within that test."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def _items(values: tuple[str, ...]) -> list[str]:
    return [item for value in values for item in value.split(",") if item]


def _commands(values: tuple[str, ...], option: str) -> tuple[tuple[float, float], ...]:
    try:
        return tuple((float(a), float(b)) for a, b in (item.split(":") for item in _items(values)))
    except ValueError:
        raise ValueError(f"{option} expects L:theta_deg items, got {' '.join(values)!r}") from None


def _sweeps(values: tuple[str, ...]) -> list[tuple[str, list]]:
    sweeps = []
    for text in values:
        name, _, items = text.partition("=")
        if name not in SWEEPABLE or not items:
            raise ValueError(f"--sweep expects PARAM=v1,v2,... with PARAM one of {', '.join(SWEEPABLE)}, got {text!r}")
        points = []
        for v in (v for v in items.split(",") if v):
            try:
                points.append(SWEEPABLE[name][1](v))
            except ValueError:
                raise ValueError(f"--sweep {text!r}: {v!r} is no value of {name}") from None
        sweeps.append((name, points))
    return sweeps


def suite_cfg(args: Args) -> SuiteCfg:
    tests = tuple(_items(args.tests))
    unknown = sorted(set(tests) - set(TEST_KINDS))
    if unknown or not tests:
        raise ValueError(f"--tests expects a subset of {','.join(TEST_KINDS)}, got {' '.join(args.tests)!r}")
    increment = _commands((args.random_increment,), "--random-increment")
    if len(increment) != 1:
        raise ValueError(f"--random-increment expects one dL:dtheta_deg, got {args.random_increment!r}")
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be positive, got {args.duration}")
    return SuiteCfg(
        tests=tests,
        constant_commands=_commands(args.constant, "--constant"),
        random_worlds=args.random_worlds,
        random_increment=increment[0],
        push_speed=args.push_speed,
        push_time=args.push_time,
        duration=args.duration,
        warmup_touchdowns=args.warmup,
        clean_start=not args.random_start,
    )


def _applied_delay(env) -> list[float]:
    """The torque delays [s] the environment's worlds run with (the delay line's, in seconds)."""
    return sorted({round(float(d) * env.cfg.sim.physics_dt, 6) for d in env.sim.torque_delay.numpy()})


class _SafeHook:
    """Run a viewer/recorder hook; a rendering failure disables it instead of ending the run."""

    def __init__(self, hook):
        self.hook, self.error = hook, None

    def __call__(self, env, step, layout):
        from cassie_warp.sim2sim.render import RenderUnavailable

        if self.hook is None:
            return
        try:
            self.hook(env, step, layout)
        except RenderUnavailable as exc:
            self.error = str(exc)
            print(f"sim2sim: {exc}; continuing without it", file=sys.stderr)
            self.hook = None


def main(argv: list[str] | None = None, make_policy=None) -> int:
    """Run the suite; return 0 when the full gate passes, 1 when a check fails, 3 when every check
    of a shortened run passed (INCOMPLETE), 2 when it refuses its input (one line on stderr).
    ``make_policy(env)`` replaces loading ``--policy`` (tests pass policy objects this way)."""
    try:
        return cli.run(lambda: run(cli.parse(Args, args=argv, description=__doc__), make_policy))
    except SystemExit as exc:
        # The exit status comes back as the return value, for callers other than the shell.
        return exc.code


def run(args: Args, make_policy=None) -> int:
    cli.configure_output(args.verbose)
    if args.video is not None and pick_gl_backend() is None:
        print("sim2sim: no OpenGL backend renders here (tried egl, osmesa); --video is skipped", file=sys.stderr)
        args.video = None

    import torch

    from cassie_warp.config import footstep_env_cfg
    from cassie_warp.policy import file_sha256, load_policy
    from cassie_warp.sim2sim import render, report
    from cassie_warp.env import CassieFootstepEnv
    from cassie_warp.sim2sim.model_diff import model_differences
    from cassie_warp.sim.mujoco import MujocoOptions, build_mj_model
    from cassie_warp.sim2sim.suite import run_suite

    with cli.checked():
        suite = suite_cfg(args)
        sweeps = _sweeps(args.sweep)
    policy_path = cli.policy_file(args.policy)
    if make_policy is None:
        # A file that is no usable policy is refused now, before any simulator is built.
        clock_actions = int(getattr(cli.load_policy(policy_path), "num_actions", robot.NU)) - robot.NU
        make_policy = lambda env: load_policy(policy_path, device=env.device)
    else:
        clock_actions = 0
    device = args.newton_device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    if args.newton:
        cli.check_device(device)
    options = MujocoOptions(
        solver=args.solver, iterations=args.iterations, timestep=args.timestep, integrator=args.integrator,
        friction_scale=args.friction, added_mass=args.added_mass, torque_delay=args.torque_delay,
        torque_speed_limit=args.torque_speed_limit, threads=args.threads,
    )  # fmt: skip
    thresholds = report.Thresholds(args.max_fall_rate, args.max_gap, args.max_push_fall_gap)
    mujoco_cfg = footstep_env_cfg(play=True, num_envs=1, fast_physics=False)
    newton_cfg = footstep_env_cfg(play=True, num_envs=1, fast_physics=args.newton_physics == "training")
    for cfg in (mujoco_cfg, newton_cfg):
        cfg.seed = args.seed
        # A policy that chooses its step frequency walks in the learned-gamma task.
        if clock_actions:
            cfg.commands.gamma_mode = "learned"
            cfg.commands.learn_swing_ratio = clock_actions == 2
    variants = [options]
    for name, values in sweeps:
        variants += [replace(options, **{SWEEPABLE[name][0]: v}) for v in values]
    # Bad values fail here, before any simulator is built.
    with cli.checked():
        newton_cfg.validate()
        for opts in variants:
            opts.validate()
            opts.sim_cfg(mujoco_cfg.sim).validate()
    with cli.checked("--out"):
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)

    timing, delays = {}, {}
    newton, differences = None, None
    if args.newton:
        t0 = time.perf_counter()
        print(f"sim2sim: Newton on {device} ({args.newton_physics} physics) ...", flush=True)
        built = []

        def make_newton(cfg):
            built.append(CassieFootstepEnv(cfg, device=device, backend="newton"))
            return built[-1]

        newton = run_suite(make_newton, make_policy, newton_cfg, suite)
        timing["newton_s"] = round(time.perf_counter() - t0, 1)
        delays["newton"] = _applied_delay(built[-1])
        mj_model = build_mj_model(options.sim_cfg(mujoco_cfg.sim), options)
        differences = model_differences(built[0].sim.solver, mj_model)
        del built

    hooks, looked = {}, {}
    for name, wanted, make in (
        ("view", args.view, lambda: render.LiveViewer(args.video_test, args.video_world)),
        ("video", args.video is not None, lambda: render.VideoRecorder(args.video, args.video_test, args.video_world)),
    ):
        if not wanted:
            continue
        try:
            hooks[name] = _SafeHook(make())
        except render.RenderUnavailable as exc:
            print(f"sim2sim: {exc}; continuing without it", file=sys.stderr)
            looked[name] = {"error": str(exc)}
    on_step = (lambda env, step, layout: [h(env, step, layout) for h in hooks.values()]) if hooks else None

    def run_mujoco(opts, hook=None, built=None):
        def make(cfg):
            env = CassieFootstepEnv(cfg, backend="mujoco", options=replace(opts))
            if built is not None:
                built.append(env)
            return env

        return run_suite(make, make_policy, mujoco_cfg, suite, hook)

    t0 = time.perf_counter()
    print(f"sim2sim: C MuJoCo ({options.solver}, {options.timestep * 1e3:g} ms, {options.integrator}) ...", flush=True)
    built = []
    mujoco_results = run_mujoco(options, on_step, built)
    timing["mujoco_s"] = round(time.perf_counter() - t0, 1)
    delays["mujoco"] = _applied_delay(built[-1])
    del built
    looked.update({name: h.hook.close() if h.hook is not None else {"error": h.error} for name, h in hooks.items()})

    rows, checks = report.compare(newton, mujoco_results, thresholds)
    sweep = []
    t0 = time.perf_counter()
    for name, values in sweeps:
        field = SWEEPABLE[name][0]
        for value in values:
            print(f"sim2sim: sweep {name} = {value} ...", flush=True)
            sweep.append(report.sweep_row(name, value, run_mujoco(replace(options, **{field: value})), newton))
    if sweeps:
        timing["sweep_s"] = round(time.perf_counter() - t0, 1)

    ns = newton_cfg.sim
    newton_text = "not run"
    if newton is not None:
        newton_text = (
            f"SolverMuJoCo on {device}, {args.newton_physics} physics ({ns.physics_dt * 1e3:g} ms, {ns.integrator}, "
            f"{ns.solver} {ns.iterations}/{ns.ls_iterations} iterations, torque delay "
            f"{report.delay_text(delays['newton'])}, torque-speed limit {ns.torque_speed_limit})"
        )
    resolved = options.resolved(options.sim_cfg(mujoco_cfg.sim))
    resolved["torque_delay"] = delays["mujoco"][0] if len(delays["mujoco"]) == 1 else delays["mujoco"]
    mujoco_text = ", ".join(f"{k} {v}" for k, v in resolved.items() if k != "torque_delay")
    mujoco_text += f", torque delay {report.delay_text(delays['mujoco'])}"
    missing = [] if args.newton else ["no Newton run"]
    short = shortfall(suite, mujoco_cfg.clock.cycle_steps * mujoco_cfg.sim.policy_dt)
    missing = ([short] if short else []) + missing
    checks_passed = all(c["passed"] for c in checks)
    result = {
        "policy": {"path": str(policy_path), "sha256": file_sha256(policy_path) if policy_path.is_file() else "-"},
        "settings": {
            "newton": newton_text,
            "mujoco": mujoco_text,
            "mujoco_options": resolved,
            # What the worlds' delay lines ran with, read back from both simulators after the run.
            "torque_delay_s": delays,
            "suite": ", ".join(f"{k}={v}" for k, v in asdict(suite).items()),
            "thresholds": ", ".join(f"{k} {v}" for k, v in asdict(thresholds).items()),
            "seed": args.seed,
        },
        "newton": newton,
        "mujoco": mujoco_results,
        "comparison": rows,
        "checks": checks,
        "checks_passed": checks_passed,
        "complete": not missing,
        "incomplete_because": missing,
        "passed": checks_passed and not missing,
        "verdict": report.verdict_text(checks, missing),
        "sweep": sweep,
        "model_differences": differences,
        "render": looked,
        "timing": timing,
    }
    out = Path(args.out)
    report.write_report(result, out.with_suffix(".json"), out.with_suffix(".md"))
    print(report.markdown_report(result))
    print(f"sim2sim: wrote {out.with_suffix('.json')} and {out.with_suffix('.md')}")
    if not checks_passed:
        return 1
    return INCOMPLETE if missing else 0


if __name__ == "__main__":
    sys.exit(main())
