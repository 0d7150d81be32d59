"""Sim-to-sim gate: a trained policy in C MuJoCo (the reference simulator's settings) against Newton.

Both simulators run the environment's own actions -> PD -> clock/command -> observation pipeline
(the same Warp kernels; MuJoCo's on Warp's CPU device), the same seeds and the same suite:
constant commands, random increments at a fixed gamma, the varying L/R sequence, 30 s of stepping
in place, and pushes. It prints and writes (JSON + Markdown) the side-by-side table and a verdict,
and exits 1 when a check fails (no falls in nominal tests, |step-error gap| <= 0.03 m by default).

    python tools/sim2sim.py --policy runs/x/exported/policy.pt --newton-device cuda:0 --out runs/sim2sim/x
    python tools/sim2sim.py --policy p.pt --solver pgs --torque-delay 0.003 --torque-speed-limit  # stress
    python tools/sim2sim.py --policy p.pt --sweep friction=0.4,0.7,1.0,1.3                       # gap growth
    python tools/sim2sim.py --policy p.pt --no-newton --tests sequence --video seq.mp4            # look at it
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli, robot
from cassie_warp.sim2sim.render import pick_gl_backend  # imports no mujoco

if __name__ == "__main__" and any(a == "--video" or a.startswith("--video=") for a in sys.argv[1:]):
    # MuJoCo binds its OpenGL backend when first imported, which the imports below do.
    pick_gl_backend()

from cassie_warp.sim2sim.suite import TEST_KINDS, SuiteCfg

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


def _nominal_delay(cfg) -> float:
    """The torque delay [s] of a world of ``cfg`` without randomization (the suite's play mode)."""
    lo, hi = cfg.randomization.torque_delay
    return 0.5 * (lo + hi)


def _commands(text: str) -> tuple[tuple[float, float], ...]:
    try:
        return tuple((float(a), float(b)) for a, b in (item.split(":") for item in text.split(",") if item))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected L:theta_deg,... got {text!r}") from None


def _tests(text: str) -> tuple[str, ...]:
    tests = tuple(t for t in text.split(",") if t)
    unknown = sorted(set(tests) - set(TEST_KINDS))
    if unknown or not tests:
        raise argparse.ArgumentTypeError(f"expected a subset of {','.join(TEST_KINDS)}, got {text!r}")
    return tests


def _sweep(text: str) -> tuple[str, list]:
    name, _, values = text.partition("=")
    if name not in SWEEPABLE or not values:
        raise argparse.ArgumentTypeError(f"expected PARAM=v1,v2,... with PARAM one of {sorted(SWEEPABLE)}")
    convert = SWEEPABLE[name][1]
    return name, [convert(v) for v in values.split(",") if v]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--policy", type=Path, required=True, help="checkpoint (model_*.pt), TorchScript policy.pt or ONNX")
    p.add_argument("--out", type=Path, default=REPO / "runs" / "sim2sim" / "report", help="writes OUT.json and OUT.md")
    p.add_argument("--seed", type=int, default=0)
    g = p.add_argument_group("suite")
    g.add_argument(
        "--tests", type=_tests, default=TEST_KINDS, help=f"subset of {','.join(TEST_KINDS)}"
    )
    g.add_argument("--duration", type=float, help="override every test's duration [s]")
    g.add_argument(
        "--constant", type=_commands, default=SuiteCfg.constant_commands, help="constant commands L:theta_deg,..."
    )
    g.add_argument("--random-worlds", type=int, default=SuiteCfg.random_worlds)
    g.add_argument("--random-increment", type=_commands, default=(SuiteCfg.random_increment,), help="dL:dtheta_deg")
    g.add_argument("--push-speed", type=float, default=SuiteCfg.push_speed, help="pelvis velocity change [m/s]")
    g.add_argument("--push-time", type=float, default=SuiteCfg.push_time)
    g.add_argument("--warmup", type=int, default=SuiteCfg.warmup_touchdowns, help="touchdowns per foot not scored")
    g.add_argument(
        "--random-start", action="store_true", help="the environment's randomized reset, not the clean standing start"
    )
    g = p.add_argument_group("newton")
    g.add_argument("--newton-device", default=None, help="Warp device of the Newton run (default cuda:0 if present)")
    g.add_argument(
        "--newton-physics",
        choices=("reference", "training"),
        default="reference",
        help="reference: 2 kHz, 100 iterations; training: the training physics (faster, CPU tests)",
    )
    g.add_argument("--no-newton", action="store_true", help="MuJoCo only: the verdict checks its falls alone")
    g = p.add_argument_group("mujoco stress options")
    g.add_argument("--solver", choices=("newton", "pgs", "cg"), default="newton")
    g.add_argument("--iterations", type=int, help="solver iterations (default 100; pgs 50)")
    g.add_argument("--timestep", type=float, default=0.0005, help="physics timestep [s]")
    g.add_argument("--integrator", choices=("euler", "implicitfast", "implicit", "rk4"), default="euler")
    g.add_argument("--friction", type=float, default=1.0, help="factor on all sliding friction")
    g.add_argument("--added-mass", type=float, default=0.0, help="payload on the pelvis [kg]")
    g.add_argument("--torque-delay", type=float, help="torque delay [s] (default: the environment's, 3 ms)")
    g.add_argument(
        "--torque-speed-limit", action="store_true", help="motor torque-speed limit (robot.MOTOR_NO_LOAD_SPEED)"
    )
    g.add_argument("--threads", type=int, default=0, help="threads stepping MuJoCo (0: all CPUs)")
    g.add_argument(
        "--sweep",
        type=_sweep,
        action="append",
        default=[],
        help=f"PARAM=v1,v2,...: a MuJoCo run per value (repeatable); PARAM in {','.join(SWEEPABLE)}",
    )
    g = p.add_argument_group("verdict")
    g.add_argument("--max-fall-rate", type=float, default=0.0, help="nominal tests, each simulator")
    g.add_argument("--max-gap", type=float, default=0.03, help="|MuJoCo - Newton| mean step error per nominal test [m]")
    g.add_argument("--max-push-fall-gap", type=float, default=0.0, help="MuJoCo fall rate minus Newton's, push test")
    g = p.add_argument_group("looking at it (MuJoCo run)")
    g.add_argument("--view", action="store_true", help="live mujoco.viewer window (skipped without a display)")
    g.add_argument("--video", type=Path, help="MP4 of one world, offscreen")
    g.add_argument("--video-test", help="test whose world is shown (default: the first)")
    g.add_argument("--video-world", type=int, default=0, help="world index within that test")
    p.add_argument(
        "--verbose", action="store_true", help="also print the libraries' messages (Warp's module loads, warnings)"
    )
    return p


def suite_cfg(args) -> SuiteCfg:
    return SuiteCfg(
        tests=tuple(args.tests),
        constant_commands=args.constant,
        random_worlds=args.random_worlds,
        random_increment=args.random_increment[0],
        push_speed=args.push_speed,
        push_time=args.push_time,
        duration=args.duration,
        warmup_touchdowns=args.warmup,
        clean_start=not args.random_start,
    )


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
    """Run the suite; return 0 when the verdict passes, 1 otherwise, 2 when it refuses its input
    (with one line on stderr). ``make_policy(env)`` replaces loading ``--policy`` (tests pass
    policy objects this way)."""
    try:
        return cli.run(lambda: run(parser().parse_args(argv), make_policy))
    except SystemExit as exc:
        # The exit status comes back as the return value, for callers other than the shell.
        return exc.code


def run(args, make_policy=None) -> int:
    cli.configure_output(args.verbose)
    if args.video is not None and pick_gl_backend() is None:
        print("sim2sim: no OpenGL backend renders here (tried egl, osmesa); --video is skipped", file=sys.stderr)
        args.video = None

    import torch

    from cassie_warp.config import footstep_env_cfg
    from cassie_warp.policy import file_sha256, load_policy
    from cassie_warp.sim2sim import render, report
    from cassie_warp.sim2sim.envs import make_env
    from cassie_warp.sim2sim.model_diff import model_differences
    from cassie_warp.sim2sim.mujoco_sim import MujocoOptions, build_mj_model
    from cassie_warp.sim2sim.suite import run_suite

    suite = suite_cfg(args)
    if make_policy is None:
        # A file that is no usable policy is refused now, before any simulator is built.
        clock_actions = int(getattr(cli.load_policy(args.policy), "num_actions", robot.NU)) - robot.NU
        make_policy = lambda env: load_policy(args.policy, device=env.device)
    else:
        clock_actions = 0
    device = args.newton_device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    if not args.no_newton:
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
    for name, values in args.sweep:
        variants += [replace(options, **{SWEEPABLE[name][0]: v}) for v in values]
    # Bad values fail here, before any simulator is built.
    with cli.checked():
        newton_cfg.validate()
        for opts in variants:
            opts.validate()
            opts.sim_cfg(mujoco_cfg.sim).validate()
    with cli.checked("--out"):
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)

    timing = {}
    newton, differences = None, None
    if not args.no_newton:
        t0 = time.perf_counter()
        print(f"sim2sim: Newton on {device} ({args.newton_physics} physics) ...", flush=True)
        built = []

        def make_newton(cfg):
            built.append(make_env("newton", cfg, device))
            return built[-1]

        newton = run_suite(make_newton, make_policy, newton_cfg, suite)
        timing["newton_s"] = round(time.perf_counter() - t0, 1)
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

    def run_mujoco(opts, hook=None):
        return run_suite(
            lambda cfg: make_env("mujoco", cfg, options=replace(opts)), make_policy, mujoco_cfg, suite, hook
        )

    t0 = time.perf_counter()
    print(f"sim2sim: C MuJoCo ({options.solver}, {options.timestep * 1e3:g} ms, {options.integrator}) ...", flush=True)
    mujoco_results = run_mujoco(options, on_step)
    timing["mujoco_s"] = round(time.perf_counter() - t0, 1)
    looked.update({name: h.hook.close() if h.hook is not None else {"error": h.error} for name, h in hooks.items()})

    rows, checks = report.compare(newton, mujoco_results, thresholds)
    sweep = []
    t0 = time.perf_counter()
    for name, values in args.sweep:
        field = SWEEPABLE[name][0]
        for value in values:
            print(f"sim2sim: sweep {name} = {value} ...", flush=True)
            sweep.append(report.sweep_row(name, value, run_mujoco(replace(options, **{field: value})), newton))
    if args.sweep:
        timing["sweep_s"] = round(time.perf_counter() - t0, 1)

    ns = newton_cfg.sim
    newton_text = "not run"
    if newton is not None:
        newton_text = (
            f"SolverMuJoCo on {device}, {args.newton_physics} physics ({ns.physics_dt * 1e3:g} ms, {ns.integrator}, "
            f"{ns.solver} {ns.iterations}/{ns.ls_iterations} iterations, torque delay "
            f"{_nominal_delay(newton_cfg) * 1e3:g} ms, torque-speed limit {ns.torque_speed_limit})"
        )
    mujoco_sim_cfg = options.sim_cfg(mujoco_cfg.sim)
    resolved = options.resolved(mujoco_sim_cfg)
    if resolved["torque_delay"] is None:
        resolved["torque_delay"] = _nominal_delay(mujoco_cfg)
    result = {
        "policy": {"path": str(args.policy), "sha256": file_sha256(args.policy) if args.policy.is_file() else "-"},
        "settings": {
            "newton": newton_text,
            "mujoco": ", ".join(f"{k} {v}" for k, v in resolved.items()),
            "mujoco_options": resolved,
            "suite": ", ".join(f"{k}={v}" for k, v in asdict(suite).items()),
            "thresholds": ", ".join(f"{k} {v}" for k, v in asdict(thresholds).items()),
            "seed": args.seed,
        },
        "newton": newton,
        "mujoco": mujoco_results,
        "comparison": rows,
        "checks": checks,
        "passed": all(c["passed"] for c in checks),
        "verdict": report.verdict_text(checks),
        "sweep": sweep,
        "model_differences": differences,
        "render": looked,
        "timing": timing,
    }
    out = Path(args.out)
    report.write_report(result, out.with_suffix(".json"), out.with_suffix(".md"))
    print(report.markdown_report(result))
    print(f"sim2sim: wrote {out.with_suffix('.json')} and {out.with_suffix('.md')}")
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
