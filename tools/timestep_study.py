"""How coarse may Cassie's physics be? Timestep, integrator and solver iterations against the 2 kHz reference.

Every setting replays the same scripted motions under the same joint PD law (setpoints change at
the 40 Hz policy rate, PD runs every physics step) and is compared, at the policy steps, with
Euler at 0.5 ms and 100 solver iterations (the reference simulator's settings):

  fall         pelvis free, neutral setpoints, from the standing pose (the robot sinks and tips)
  march        pelvis free, alternating sinusoidal hip-pitch/knee setpoints (1.5 Hz), from standing
  march_stand  the same motion on the test stand (pelvis welded in the air)

The sweep runs in C MuJoCo with the solver options that Newton's SolverMuJoCo passes to MuJoCo
Warp (same MJCF, timestep, integrator, iterations, line-search iterations, tolerances); a few
settings are then confirmed with Newton itself on the CPU. Two extra rows give the scale of what
is physically meaningful: the reference with a 1e-6 m/s nudge of its initial velocity (how
predictable the motion is at all) and with every mass and inertia 10% larger (a small part of the
randomization used in training).

    python tools/timestep_study.py [--quick] [--no-newton] [--out results.json]
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from cassie_warp import cli, jsonio, robot
from cassie_warp.mjcf.build import MODEL_XML, test_stand_xml

POLICY_DT = 0.025
POS_TOL = 0.02  # m, pelvis position
JOINT_TOL = 0.05  # rad, motors, shins and tarsi
LOOP_TOL = 1.0  # mm, loop-closure violation beyond the reference's (the closures are soft: mm under load)
SPRING_QPOS = [robot.JOINT_QPOS[f"{s}_{j}"] for s in robot.SIDES for j in ("shin", "heel_spring")]
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


@dataclass(frozen=True)
class Setting:
    integrator: str = "euler"
    dt: float = 0.0005
    iterations: int = 100
    ls_iterations: int = 50

    @property
    def label(self) -> str:
        return f"{self.integrator} {self.dt * 1e3:.4g} ms it {self.iterations}/{self.ls_iterations}"

    @property
    def substeps(self) -> int:
        return int(round(POLICY_DT / self.dt))


REFERENCE = Setting()
ITERATIONS = ((1, 1), (2, 2), (4, 4), (10, 4), (100, 50))  # (solver, line search), cheapest first
DTS = (0.0005, 0.001, 0.00125, 0.0025, 0.003125, POLICY_DT / 6, 0.005)  # whole fractions of POLICY_DT


def march_targets(t: float, freq: float = 1.5, hip: float = 0.3, knee: float = 0.4) -> np.ndarray:
    target = robot.NEUTRAL_MOTOR_POS.copy()
    for leg, phase in ((0, 0.0), (1, np.pi)):
        s = np.sin(2.0 * np.pi * freq * t + phase)
        target[5 * leg + 2] += hip * s
        target[5 * leg + 3] -= knee * max(s, 0.0)  # flex the knee while the hip swings forward
    return target


CASES = {
    "fall": dict(stand=False, duration=0.5, targets=lambda t: robot.NEUTRAL_MOTOR_POS),
    "march": dict(stand=False, duration=1.0, targets=march_targets),
    "march_stand": dict(stand=True, duration=1.0, targets=march_targets),
}


@dataclass
class Args:
    quick: bool = False
    """Few settings, short motions (a smoke run)."""
    newton: bool = True
    """Confirm the cheapest acceptable settings in Newton."""
    newton_candidates: int = 3
    """Acceptable settings to confirm in Newton."""
    newton_cases: list[Literal[tuple(CASES)]] = field(default_factory=lambda: ["fall"])  # type: ignore[valid-type]
    """Motions to confirm."""
    newton_duration: float = 0.25
    """Length of the Newton runs [s]."""
    newton_worlds: int = 2
    """Worlds of the Newton runs (world 0 is recorded)."""
    out: Path | None = None
    """Write the results as JSON here."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def load_model(stand: bool, setting: Setting, mass_scale: float = 1.0) -> mujoco.MjModel:
    m = mujoco.MjModel.from_xml_string(test_stand_xml()) if stand else mujoco.MjModel.from_xml_path(str(MODEL_XML))
    m.opt.timestep = setting.dt
    m.opt.integrator = INTEGRATORS[setting.integrator]
    m.opt.iterations = setting.iterations
    m.opt.ls_iterations = setting.ls_iterations
    m.body_mass[:] *= mass_scale
    m.body_inertia[:] *= mass_scale
    return m


def initial_qpos(m: mujoco.MjModel, stand: bool) -> np.ndarray:
    qpos = robot.STANDING_QPOS.copy()
    if stand:
        qpos[:7] = m.qpos0[:7]  # where the stand's weld holds the pelvis
    return qpos


def connect_rows(m: mujoco.MjModel) -> np.ndarray:
    return np.flatnonzero(m.eq_type == mujoco.mjtEq.mjEQ_CONNECT)


def run_mujoco(setting: Setting, case: str, duration: float, qvel_nudge: float = 0.0, mass_scale: float = 1.0) -> dict:
    """qpos at every policy step, plus per-physics-step extremes (springs, loop closure, solver)."""
    spec = CASES[case]
    m = load_model(spec["stand"], setting, mass_scale)
    d = mujoco.MjData(m)
    d.qpos[:] = initial_qpos(m, spec["stand"])
    d.qvel[0] += qvel_nudge
    connects = connect_rows(m)
    policy_steps = int(round(duration / POLICY_DT))
    qpos = np.full((policy_steps, m.nq), np.nan)
    spring = loop = 0.0
    niter = []
    finite = True
    start = time.perf_counter()
    for k in range(policy_steps):
        target = spec["targets"](k * POLICY_DT)
        for _ in range(setting.substeps):
            tau = robot.PD_KP * (target - d.qpos[robot.MOTOR_QPOS]) - robot.PD_KD * d.qvel[robot.MOTOR_QVEL]
            d.ctrl[:] = np.clip(tau / robot.GEAR, -robot.MOTOR_TORQUE_LIMIT, robot.MOTOR_TORQUE_LIMIT)
            mujoco.mj_step(m, d)
            rows = (d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & np.isin(d.efc_id, connects)
            loop = max(loop, np.linalg.norm(d.efc_pos[rows].reshape(-1, 3), axis=1).max())
            spring = max(spring, np.abs(d.qpos[SPRING_QPOS]).max())
            niter.append(d.solver_niter[0])
        if not np.isfinite(d.qpos).all() or np.abs(d.qvel).max() > 1e4:
            finite = False
            break
        qpos[k] = d.qpos
    wall = time.perf_counter() - start
    return dict(
        qpos=qpos,
        finite=finite,
        spring_max=float(spring),
        loop_max_mm=float(loop * 1e3),
        niter_mean=float(np.mean(niter)),
        niter_max=int(np.max(niter)),
        wall_us_per_step=wall / max(len(niter), 1) * 1e6,  # includes the Python PD loop
    )


def quat_angle(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    dot = np.abs(np.sum(q * r, axis=-1)) / (np.linalg.norm(q, axis=-1) * np.linalg.norm(r, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def deviation(qpos: np.ndarray, ref: np.ndarray) -> dict:
    n = min(len(qpos), len(ref))
    q, r = qpos[:n], ref[:n]
    if not np.isfinite(q).all():
        return dict(pelvis_mm=float("inf"), pelvis_rot_deg=float("inf"), joint_rad=float("inf"))
    return dict(
        pelvis_mm=float(np.linalg.norm(q[:, :3] - r[:, :3], axis=1).max() * 1e3),
        pelvis_rot_deg=float(np.degrees(quat_angle(q[:, 3:7], r[:, 3:7]).max())),
        joint_rad=float(np.abs(q[:, robot.MEASURED_QPOS] - r[:, robot.MEASURED_QPOS]).max()),
    )


def sweep(settings: list[Setting], durations: dict[str, float]) -> list[dict]:
    refs = {case: run_mujoco(REFERENCE, case, durations[case]) for case in CASES}
    rows, trajectories = [], []
    variants = [(s, dict(), s.label) for s in settings]
    variants += [(REFERENCE, dict(qvel_nudge=1e-6), "reference, initial velocity +1e-6 m/s")]
    variants += [(REFERENCE, dict(mass_scale=1.1), "reference, masses and inertias x1.1")]
    for setting, kwargs, label in variants:
        row = dict(label=label, setting=asdict(setting), scale_bar=bool(kwargs), same_as=None, cases={})
        runs = {}
        for case in CASES:
            if setting == REFERENCE and not kwargs:
                run = refs[case]
            else:
                run = run_mujoco(setting, case, durations[case], **kwargs)
            runs[case] = run["qpos"]
            ref = refs[case]
            result = {k: v for k, v in run.items() if k != "qpos"} | deviation(run["qpos"], ref["qpos"])
            # The springs are stiff enough that a numerical instability shows as a blow-up, not
            # as a few percent more deflection than the reference's.
            result["springs_ok"] = bool(run["finite"] and run["spring_max"] < 1.5 * ref["spring_max"] + 0.02)
            result["ok"] = bool(
                result["springs_ok"]
                and result["pelvis_mm"] <= POS_TOL * 1e3
                and result["joint_rad"] <= JOINT_TOL
                and result["loop_max_mm"] <= ref["loop_max_mm"] + LOOP_TOL
            )
            row["cases"][case] = result
        row["ok"] = all(c["ok"] for c in row["cases"].values())
        if not kwargs:
            # Settings that reproduce a cheaper one bit for bit (the solver converged before
            # the iteration limit, or the integrators coincide) are listed with it.
            for other, other_runs in trajectories:
                if other["setting"]["dt"] == setting.dt and all(
                    np.array_equal(runs[c], other_runs[c], equal_nan=True) for c in CASES
                ):
                    row["same_as"] = other["label"]
                    break
            trajectories.append((row, runs))
        rows.append(row)
        same = f"  = {row['same_as']}" if row["same_as"] else ""
        print(f"  {label:42s} {'ok' if row['ok'] else '--'}{same}", flush=True)
    return rows


def pick_candidates(rows: list[dict], n: int) -> list[Setting]:
    """The ``n`` cheapest distinct acceptable settings: largest timestep first, then fewest iterations."""
    ok = [Setting(**r["setting"]) for r in rows if r["ok"] and not r["scale_bar"] and not r["same_as"]]
    ok = [s for s in ok if s != REFERENCE]
    return sorted(ok, key=lambda s: (-s.dt, s.iterations))[:n]


def run_newton(setting: Setting, case: str, duration: float, worlds: int) -> dict:
    """One motion in Newton's SolverMuJoCo (MuJoCo Warp) on the CPU; world 0 is recorded."""
    import warp as wp

    from cassie_warp.sim import CassieSim, SimCfg

    wp.config.log_level = wp.LOG_WARNING
    spec = CASES[case]
    cfg = SimCfg(
        physics_dt=setting.dt,
        integrator=setting.integrator,
        iterations=setting.iterations,
        ls_iterations=setting.ls_iterations,
        test_stand=spec["stand"],
    )
    sim = CassieSim(cfg, num_worlds=worlds, device="cpu")
    sim.set_state(initial_qpos(sim.solver.mj_model, spec["stand"]))
    d = sim.solver.mjw_data
    connects = connect_rows(sim.solver.mj_model)
    qpos, loop = [], 0.0
    start = time.perf_counter()
    for k in range(int(round(duration / POLICY_DT))):
        sim.pd_target.assign(np.tile(spec["targets"](k * POLICY_DT), (worlds, 1)).astype(np.float32))
        sim.step()
        qpos.append(sim.qpos.numpy()[0].astype(np.float64))
        n = int(d.nefc.numpy()[0])
        eq = d.efc.type.numpy()[0, :n] == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        rows = eq & np.isin(d.efc.id.numpy()[0, :n], connects)
        loop = max(loop, float(np.linalg.norm(d.efc.pos.numpy()[0, :n][rows].reshape(-1, 3), axis=1).max()))
    wall = time.perf_counter() - start
    qpos = np.array(qpos)
    return dict(qpos=qpos, finite=bool(np.isfinite(qpos).all()), loop_max_mm=loop * 1e3,
                ms_per_step=wall / (len(qpos) * sim.substeps) * 1e3)  # fmt: skip


def confirm_in_newton(settings: list[Setting], cases: list[str], duration: float, worlds: int) -> list[dict]:
    out = []
    for case in cases:
        ref = run_mujoco(REFERENCE, case, duration)
        for s in settings:
            newton = run_newton(s, case, duration, worlds)
            same = ref if s == REFERENCE else run_mujoco(s, case, duration)
            row = dict(label=s.label, case=case, setting=asdict(s), finite=newton["finite"])
            row["loop_max_mm"] = newton["loop_max_mm"]
            row["vs_reference"] = deviation(newton["qpos"], ref["qpos"])
            row["vs_mujoco_same_setting"] = deviation(newton["qpos"], same["qpos"])
            row["cpu_ms_per_step"] = newton["ms_per_step"]
            out.append(row)
            print(f"  newton {case} {s.label:42s} {row['vs_reference']}", flush=True)
    return out


def sweep_table(rows: list[dict]) -> str:
    head = (
        "| setting | steps per policy step | fall: pelvis mm / joints rad | march: pelvis mm / joints rad "
        "| stand: joints rad | springs max rad | loop max mm | solver iters mean / max | ok |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    aliases: dict[str, list[str]] = {}
    for row in rows:
        if row["same_as"]:
            aliases.setdefault(row["same_as"], []).append(row["label"])
    for row in rows:
        if row["same_as"]:
            continue
        c = row["cases"]

        def pj(case):
            return f"{c[case]['pelvis_mm']:.2g} / {c[case]['joint_rad']:.2g}"

        springs = max(v["spring_max"] for v in c.values())
        loop = max(v["loop_max_mm"] for v in c.values())
        niter = f"{np.mean([v['niter_mean'] for v in c.values()]):.2f} / {max(v['niter_max'] for v in c.values())}"
        finite = all(v["finite"] for v in c.values())
        ok = "yes" if row["ok"] else ("no (diverged)" if not finite else "no")
        integrator = row["label"].split()[0]
        same = [a.split(" it ")[1] for a in aliases.get(row["label"], []) if a.split()[0] == integrator]
        label = row["label"] + (f" (= {', '.join(same)})" if same else "")
        steps = Setting(**row["setting"]).substeps
        lines.append(
            f"| {label} | {steps} | {pj('fall')} | {pj('march')} | {c['march_stand']['joint_rad']:.2g} "
            f"| {springs:.3g} | {loop:.3g} | {niter} | {ok} |"
        )
    lines.append("")
    lines.append("Each row stands for the settings that give bit-identical trajectories (listed in brackets).")
    swept = [r for r in rows if not r["scale_bar"]]
    implicit = [r for r in swept if r["setting"]["integrator"] == "implicitfast"]
    if implicit and all(r["same_as"] and r["same_as"].startswith("euler") for r in implicit):
        lines.append(
            "implicitfast reproduced euler bit for bit at every timestep and iteration count, so only euler is listed."
        )
    return "\n".join(lines)


def newton_table(rows: list[dict]) -> str:
    lines = [
        "| motion | setting (Newton, CPU) | vs 2 kHz reference: pelvis mm / joints rad | vs C MuJoCo, same setting "
        "| loop max mm | finite |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        a, b = r["vs_reference"], r["vs_mujoco_same_setting"]
        lines.append(
            f"| {r['case']} | {r['label']} | {a['pelvis_mm']:.2g} / {a['joint_rad']:.2g} "
            f"| {b['pelvis_mm']:.2g} / {b['joint_rad']:.2g} "
            f"| {r['loop_max_mm']:.3g} | {r['finite']} |"
        )
    return "\n".join(lines)


def main(args: Args) -> dict:
    if not args.newton_cases:
        cli.fail("--newton-cases needs at least one motion")
    if args.quick:
        grid = [(dt, it, ls) for dt in (0.0005, 0.0025) for it, ls in ((4, 4), (100, 50))]
        settings = [Setting(i, dt, it, ls) for i in INTEGRATORS for dt, it, ls in grid]
        durations = {case: 0.5 * spec["duration"] for case, spec in CASES.items()}
        newton_candidates, newton_duration = min(args.newton_candidates, 1), min(args.newton_duration, 0.1)
    else:
        settings = [Setting(i, dt, it, ls) for i in INTEGRATORS for dt in DTS for it, ls in ITERATIONS]
        durations = {case: spec["duration"] for case, spec in CASES.items()}
        newton_candidates, newton_duration = args.newton_candidates, args.newton_duration
    print(f"C MuJoCo {mujoco.__version__}: {len(settings)} settings x {len(CASES)} motions", flush=True)
    rows = sweep(settings, durations)
    results = dict(
        mujoco_version=mujoco.__version__,
        policy_dt=POLICY_DT,
        tolerances=dict(pelvis_m=POS_TOL, joint_rad=JOINT_TOL, loop_mm=LOOP_TOL),
        durations=durations,
        sweep=rows,
    )
    print("\n" + sweep_table(rows))
    if args.newton:
        candidates = [REFERENCE] + pick_candidates(rows, newton_candidates)
        if len(candidates) > 1:
            # Newton's own default integrator, on the cheapest candidate.
            candidates.append(replace(candidates[1], integrator="implicitfast"))
        print(f"\nNewton (CPU, {args.newton_worlds} worlds), {newton_duration} s", flush=True)
        results["newton"] = confirm_in_newton(candidates, args.newton_cases, newton_duration, args.newton_worlds)
        results["newton_duration"] = newton_duration
        print("\n" + newton_table(results["newton"]))
    if args.out:
        # A diverged case's deviations are infinite: null in the file, beside its "finite": false.
        args.out.write_text(jsonio.dumps(results, indent=1))
        print(f"\nwrote {args.out}")
    return results


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args, description=__doc__.split("\n\n")[0])))
