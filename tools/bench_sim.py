"""Physics throughput of Cassie under joint PD: Newton (MuJoCo Warp) on the GPU against C MuJoCo on every CPU core.

Newton: ``CassieSim.step()`` (one policy step = ``substeps`` physics steps, PD every physics step,
captured in one CUDA graph) over N worlds. Throughput counts physics world-steps:
worlds x substeps x policy steps per second of wall-clock time, after a warm-up (compilation,
graph capture) and as the median of repeats; every repeat starts from the standing pose with a
little seeded joint-velocity noise, so that the worlds do not move in lockstep.

C MuJoCo: ``mujoco.rollout`` with one MjData per thread and ``nthread`` = all cores, from the
same initial states with the same solver options. Rollout takes open-loop controls, so it replays
the motor commands that the PD law produced in one closed-loop C MuJoCo run from the standing
pose: the same motion and contacts, without the PD arithmetic (10 multiply-adds per physics
step, against ~25 µs for one ``mj_step`` of this model, so leaving it out flatters C MuJoCo by
well under 1%).

    python tools/bench_sim.py --out bench.json                      # CUDA, 1024..16384 worlds
    python tools/bench_sim.py --physics-dt 0.00125 --iterations 4 --ls-iterations 4   # the training physics
    python tools/bench_sim.py --device cpu --worlds 2 --policy-steps 2 --repeats 1   # smoke run
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import mujoco.rollout
import numpy as np
import warp as wp

from cassie_warp import cli, jsonio, robot
from cassie_warp.sim import CassieSim, SimCfg
from cassie_warp.sim.mujoco import MJ_CONES, MJ_INTEGRATORS, MJ_SOLVERS


@dataclass
class Args:
    device: str = "cuda:0"
    """Warp device for Newton (cuda:0 or cpu)."""
    worlds: list[int] | None = None
    """Newton world counts (default 1024 4096 8192 16384; on cpu 4)."""
    policy_steps: int = 20
    """Timed policy steps per repeat (0.5 s at 40 Hz)."""
    warmup: int = 2
    """Untimed policy steps (compilation, graph capture)."""
    repeats: int = 5
    """Timed repeats; the median counts."""
    physics_dt: float = SimCfg.physics_dt
    """Physics timestep [s]."""
    integrator: Literal[tuple(MJ_INTEGRATORS)] = SimCfg.integrator  # type: ignore[valid-type]
    """Integrator."""
    iterations: int = SimCfg.iterations
    """Constraint solver iterations."""
    ls_iterations: int = SimCfg.ls_iterations
    """Line-search iterations."""
    init_noise: float = 0.05
    """Std of the initial joint velocities [rad/s]."""
    seed: int = 0
    """Seed of the initial joint velocities."""
    mujoco_worlds: int | None = None
    """C MuJoCo batch (default 8 per thread, at least 32)."""
    mujoco_threads: int | None = None
    """C MuJoCo threads (default: every core)."""
    mujoco: bool = True
    """Time C MuJoCo."""
    newton: bool = True
    """Time Newton."""
    out: Path | None = None
    """Write the results as JSON here."""
    verbose: bool = False
    """Also print Warp's module loads and warnings."""


def initial_states(num_worlds: int, noise: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    qpos = np.tile(robot.STANDING_QPOS, (num_worlds, 1))
    qvel = np.zeros((num_worlds, robot.NV))
    qvel[:, 6:] = rng.normal(0.0, noise, (num_worlds, robot.NV - 6))
    return qpos, qvel


def bench_newton(cfg: SimCfg, num_worlds: int, device: str, args: Args) -> dict:
    qpos, qvel = initial_states(num_worlds, args.init_noise, args.seed)
    t0 = time.perf_counter()
    sim = CassieSim(cfg, num_worlds=num_worlds, device=device)
    build_s = time.perf_counter() - t0
    sim.set_state(qpos, qvel)
    t0 = time.perf_counter()
    for _ in range(args.warmup):
        sim.step()
    wp.synchronize_device(sim.device)
    warmup_s = time.perf_counter() - t0
    times = []
    for _ in range(args.repeats):
        sim.set_state(qpos, qvel)
        wp.synchronize_device(sim.device)
        t0 = time.perf_counter()
        for _ in range(args.policy_steps):
            sim.step()
        wp.synchronize_device(sim.device)
        times.append(time.perf_counter() - t0)
    steps = num_worlds * sim.substeps * args.policy_steps
    median = statistics.median(times)
    return dict(
        engine="newton",
        device=str(sim.device),
        worlds=num_worlds,
        physics_steps=steps,
        times_s=times,
        median_s=median,
        steps_per_s=steps / median,
        build_s=build_s,
        warmup_s=warmup_s,
        cuda_graph=sim.graph_captured,
        finite=bool(np.isfinite(sim.qpos.numpy()).all()),
    )


def mujoco_model(cfg: SimCfg) -> mujoco.MjModel:
    m = mujoco.MjModel.from_xml_path(str(cfg.model_xml))
    m.opt.timestep = cfg.physics_dt
    m.opt.integrator = MJ_INTEGRATORS[cfg.integrator]
    m.opt.solver = MJ_SOLVERS[cfg.solver]
    m.opt.cone = MJ_CONES[cfg.cone]
    m.opt.iterations = cfg.iterations
    m.opt.ls_iterations = cfg.ls_iterations
    m.opt.tolerance = cfg.tolerance
    m.opt.ls_tolerance = cfg.ls_tolerance
    m.opt.impratio = cfg.impratio
    return m


def closed_loop_controls(m: mujoco.MjModel, nstep: int) -> np.ndarray:
    """The motor commands of the neutral-setpoint PD law along one run from the standing pose."""
    d = mujoco.MjData(m)
    d.qpos[:] = robot.STANDING_QPOS
    ctrl = np.zeros((nstep, m.nu))
    for k in range(nstep):
        error = robot.NEUTRAL_MOTOR_POS - d.qpos[robot.MOTOR_QPOS]
        tau = robot.PD_KP * error - robot.PD_KD * d.qvel[robot.MOTOR_QVEL]
        ctrl[k] = np.clip(tau / robot.GEAR, -robot.MOTOR_TORQUE_LIMIT, robot.MOTOR_TORQUE_LIMIT)
        d.ctrl[:] = ctrl[k]
        mujoco.mj_step(m, d)
    return ctrl


def bench_mujoco(cfg: SimCfg, args: Args) -> dict:
    m = mujoco_model(cfg)
    nthread = args.mujoco_threads or os.cpu_count() or 1
    nbatch = args.mujoco_worlds or max(32, 8 * nthread)
    nstep = cfg.substeps * args.policy_steps
    ctrl = closed_loop_controls(m, nstep)[None]
    qpos, qvel = initial_states(nbatch, args.init_noise, args.seed)
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty((nbatch, mujoco.mj_stateSize(m, spec)))
    for i in range(nbatch):
        d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_getState(m, d, state0[i], spec)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    # Preallocated outputs keep allocation out of the timing.
    state = np.empty((nbatch, nstep, state0.shape[1]))
    sensordata = np.empty((nbatch, nstep, m.nsensordata))
    times = []
    with mujoco.rollout.Rollout(nthread=nthread) as pool:
        pool.rollout(m, datas, state0, ctrl, state=state, sensordata=sensordata)  # warm-up
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            pool.rollout(m, datas, state0, ctrl, state=state, sensordata=sensordata)
            times.append(time.perf_counter() - t0)
    steps = nbatch * nstep
    median = statistics.median(times)
    return dict(
        engine="mujoco",
        device=f"cpu x{nthread} threads",
        worlds=nbatch,
        threads=nthread,
        physics_steps=steps,
        times_s=times,
        median_s=median,
        steps_per_s=steps / median,
        control="open loop: the closed-loop neutral-setpoint PD commands of one run, replayed in every world",
        finite=bool(np.isfinite(state[:, -1]).all()),
    )


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def environment(device: str) -> dict:
    cpu_model = platform.processor() or None
    try:
        with open("/proc/cpuinfo") as f:
            cpu_model = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu_model)
    except OSError:
        pass
    dev = wp.get_device(device)
    return dict(
        gpu=dev.name if dev.is_cuda else None,
        gpu_memory_gib=round(dev.total_memory / 2**30, 1) if dev.is_cuda else None,
        cpu=cpu_model,
        cpu_count=os.cpu_count(),
        python=platform.python_version(),
        platform=platform.platform(),
        versions={p: _version(p) for p in ("warp-lang", "newton", "mujoco", "mujoco-warp", "numpy")},
    )


def table(results: list[dict]) -> str:
    mujoco_rate = next((r["steps_per_s"] for r in results if r["engine"] == "mujoco"), None)
    lines = [
        "| engine | device | worlds | physics steps/s | µs per world-step | vs C MuJoCo |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        ratio = f"{r['steps_per_s'] / mujoco_rate:.3g}x" if mujoco_rate else "-"
        lines.append(
            f"| {r['engine']} | {r['device']} | {r['worlds']} | {r['steps_per_s']:,.0f} "
            f"| {1e6 / r['steps_per_s']:.3g} | {ratio} |"
        )
    return "\n".join(lines)


def main(args: Args) -> dict:
    cfg = SimCfg(
        physics_dt=args.physics_dt,
        integrator=args.integrator,
        iterations=args.iterations,
        ls_iterations=args.ls_iterations,
    )
    # Bad values fail here, before any simulator is built.
    with cli.checked():
        cfg.validate()
    # A zero --mujoco-worlds or --mujoco-threads means the default.
    counts = {"--policy-steps": args.policy_steps, "--repeats": args.repeats, "--worlds": min(args.worlds or [1])}
    counts.update({"--mujoco-worlds": args.mujoco_worlds or 1, "--mujoco-threads": args.mujoco_threads or 1})
    for name, value in counts.items():
        if value < 1:
            cli.fail(f"{name} must be at least 1, got {value}")
    if args.worlds == []:
        cli.fail("--worlds needs at least one count")
    if args.warmup < 0:
        cli.fail(f"--warmup must be non-negative, got {args.warmup}")
    if args.out:
        with cli.checked("--out"):
            args.out.parent.mkdir(parents=True, exist_ok=True)
    cli.check_device(args.device)
    device = str(wp.get_device(args.device))
    worlds = args.worlds or ([1024, 4096, 8192, 16384] if wp.get_device(device).is_cuda else [4])
    settings = dict(
        physics_dt=cfg.physics_dt,
        policy_dt=cfg.policy_dt,
        substeps=cfg.substeps,
        integrator=cfg.integrator,
        solver=cfg.solver,
        cone=cfg.cone,
        iterations=cfg.iterations,
        ls_iterations=cfg.ls_iterations,
        tolerance=cfg.tolerance,
        njmax=cfg.njmax,
        nconmax=cfg.nconmax,
        policy_steps=args.policy_steps,
        warmup_policy_steps=args.warmup,
        repeats=args.repeats,
        init_noise=args.init_noise,
        seed=args.seed,
    )
    env = environment(device)
    print(f"settings: {settings}\nenvironment: {env}", flush=True)
    results = []
    if args.newton:
        for n in worlds:
            r = bench_newton(cfg, n, device, args)
            print(f"  newton {r['device']} {n} worlds: {r['steps_per_s']:,.0f} steps/s", flush=True)
            results.append(r)
    if args.mujoco:
        r = bench_mujoco(cfg, args)
        print(f"  mujoco {r['device']} {r['worlds']} worlds: {r['steps_per_s']:,.0f} steps/s", flush=True)
        print(f"    control: {r['control']}", flush=True)
        results.append(r)
    print("\n" + table(results))
    out = dict(settings=settings, environment=env, results=results)
    if args.out:
        args.out.write_text(jsonio.dumps(out, indent=1))
        print(f"\nwrote {args.out}")
    return out


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args, description=__doc__.split("\n\n")[0])))
