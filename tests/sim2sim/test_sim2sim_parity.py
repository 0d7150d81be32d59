"""The C MuJoCo pipeline against the Newton environment: same kernels, same observations, same resets.

Both environments run the training physics here (800 Hz, so that Newton on the CPU is quick); the
MuJoCo side follows the environment's SimCfg unless its options say otherwise.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from cassie_warp import robot
from cassie_warp.config import footstep_env_cfg
from cassie_warp.env import CassieFootstepEnv
from cassie_warp.sim.config import SimCfg
from cassie_warp.config import clean_start
from cassie_warp.sim2sim.model_diff import model_differences
from cassie_warp.sim.mujoco import MujocoCassieSim, MujocoOptions, build_mj_model

N = 3


@pytest.fixture(scope="module")
def envs():
    cfg = footstep_env_cfg(play=True, num_envs=N)
    return CassieFootstepEnv(cfg, device="cpu"), CassieFootstepEnv(cfg, backend="mujoco")


def _obs(env) -> tuple[np.ndarray, np.ndarray]:
    return env.obs_policy.numpy().copy(), env.obs_critic.numpy().copy()


def test_randomized_resets_agree(envs):
    """The reset kernel draws the same yaw, joint noise and commands for both (same seed, worlds)."""
    newton, mj = envs
    newton.reset()
    mj.reset()
    for a, b in zip(_obs(newton), _obs(mj)):
        assert np.allclose(a, b, atol=1e-5)
    assert np.allclose(newton.sim.qpos.numpy(), mj.sim.qpos.numpy(), atol=1e-6)
    assert np.abs(newton.buf.heading.numpy()).max() > 0.1  # a random yaw, not the default
    assert np.allclose(newton.sim.foot_pos.numpy(), mj.sim.foot_pos.numpy(), atol=1e-5)
    assert np.allclose(newton.buf.target.numpy(), mj.buf.target.numpy(), atol=1e-5)


def test_randomized_dynamics_agree():
    """Training resets (random masses, damping, friction, delays) draw the same in both simulators."""
    cfg = footstep_env_cfg(play=False, num_envs=N)
    newton, mj = CassieFootstepEnv(cfg, device="cpu"), CassieFootstepEnv(cfg, backend="mujoco")
    assert np.allclose(mj.sim.batch.expand("body_mass"), newton.sim.solver.mjw_model.body_mass.numpy(), rtol=1e-6)
    delay = newton.sim.torque_delay.numpy()
    assert np.array_equal(mj.sim.torque_delay.numpy(), delay)
    # At 1.25 ms the drawn delays fall between physics steps, so the comparison covers the blend.
    assert np.all(np.abs(delay - np.round(delay)) > 1e-3)
    for _ in range(3):
        newton.step(torch.zeros(N, 10))
        mj.step(torch.zeros(N, 10))
    assert np.abs(newton.sim.qpos.numpy() - mj.sim.qpos.numpy()).max() < 2e-4


def _arbitrary_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    qpos = np.tile(robot.STANDING_QPOS, (N, 1))
    qpos[:, :3] += rng.uniform(-0.2, 0.2, (N, 3))
    q = rng.normal(size=(N, 4)) * [1.0, 0.1, 0.1, 1.0]
    qpos[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    qpos[:, robot.MEASURED_QPOS] += rng.uniform(-0.1, 0.1, (N, 14))
    return qpos, rng.uniform(-1.0, 1.0, (N, robot.NV))


def test_same_state_same_observation(envs):
    """Equal qpos/qvel, clock and commands give equal 42-d observations and foot positions."""
    newton, mj = envs
    qpos, qvel = _arbitrary_state(np.random.default_rng(1))
    clock = {
        "phase": np.array([0.1, 0.45, 0.8]),
        "swing_ratio": np.array([0.45, 0.5, 0.6]),
        "heading": np.array([0.0, 2.0, -2.5]),
        "turn_rate": np.array([0.0, 0.1, -0.2]),
        "last_cmd": np.array([[0.3, 0.0], [0.6, 0.5], [0.1, -2.0]]),
    }
    for env in envs:
        env.sim.set_state(qpos, qvel)
        for name, value in clock.items():
            getattr(env.buf, name).assign(value.astype(np.float32))
        env._compute_observations()
    (pn, cn), (pm, cm) = _obs(newton), _obs(mj)
    assert np.abs(pn - pm).max() < 1e-6
    assert np.allclose(pn[:, 35], np.sin(2 * np.pi * clock["phase"]), atol=1e-6)
    assert np.allclose(pn[:, 40:42], clock["last_cmd"], atol=1e-6)
    # The foot positions (and so the critic's foot terms) are robot.FOOT_CENTER on the foot bodies in both.
    assert np.abs(newton.sim.foot_pos.numpy() - mj.sim.foot_pos.numpy()).max() < 1e-5
    assert np.abs(cn - cm).max() < 1e-5


def test_short_walk_tracks_newton():
    """Same physics settings, zero actions: the two stay within float32 noise of each other."""
    cfg = clean_start(footstep_env_cfg(play=True, num_envs=2))
    newton, mj = CassieFootstepEnv(cfg, device="cpu"), CassieFootstepEnv(cfg, backend="mujoco")
    for env in (newton, mj):
        env.set_constant_commands(np.array([[0.3, 0.0], [0.0, 0.0]]))
        env.reset()
    assert np.allclose(newton.sim.qpos.numpy()[:, 3:7], [1, 0, 0, 0])
    for _ in range(6):
        on, rn, _, _ = newton.step(torch.zeros(2, 10))
        om, rm, _, _ = mj.step(torch.zeros(2, 10))
    assert np.abs(newton.sim.qpos.numpy() - mj.sim.qpos.numpy()).max() < 2e-4
    assert np.abs(on["policy"].numpy() - om["policy"].numpy()).max() < 5e-3
    fn, fm = newton.sim.foot_force.numpy(), mj.sim.foot_force.numpy()
    assert fn.min() > 100 and np.allclose(fn, fm, rtol=2e-3)
    assert np.allclose(newton.sim.foot_speed.numpy(), mj.sim.foot_speed.numpy(), atol=2e-3)
    assert np.allclose(rn.numpy(), rm.numpy(), atol=1e-3)


def test_sim_matches_a_plain_mujoco_loop():
    """MujocoCassieSim's PD kernel, state mirrors and foot sensors against mj_step by hand."""
    cfg = SimCfg()
    sim = MujocoCassieSim(cfg, 1, MujocoOptions(torque_delay=0))
    m = build_mj_model(cfg, MujocoOptions())
    d = mujoco.MjData(m)
    d.qpos[:] = robot.STANDING_QPOS.astype(np.float32)
    foot_geoms = []
    for body in robot.FOOT_BODIES:
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        foot_geoms.append(next(g for g in np.flatnonzero(m.geom_bodyid == b) if m.geom_contype[g]))
    force, wrench = np.zeros(2), np.zeros(6)
    for _ in range(sim.substeps):
        tau = (
            robot.PD_KP * (robot.NEUTRAL_MOTOR_POS - d.qpos[robot.MOTOR_QPOS]) - robot.PD_KD * d.qvel[robot.MOTOR_QVEL]
        )
        d.ctrl[:] = np.clip(tau / robot.GEAR, -robot.MOTOR_TORQUE_LIMIT, robot.MOTOR_TORQUE_LIMIT)
        mujoco.mj_step(m, d)
        for i in range(d.ncon):
            for f, g in enumerate(foot_geoms):
                if g in d.contact[i].geom:
                    mujoco.mj_contactForce(m, d, i, wrench)
                    force[f] += wrench[0]
    sim.step()
    assert np.abs(sim.qpos.numpy()[0] - d.qpos).max() < 1e-4
    assert force.min() > 1000 and np.allclose(sim.foot_force.numpy()[0], force, rtol=1e-3)
    mujoco.mj_kinematics(m, d)
    sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{s}_foot_center") for s in robot.SIDES]
    assert np.allclose(sim.foot_pos.numpy()[0], d.site_xpos[sites], atol=1e-4)
    assert np.allclose(sim.torque_delay.numpy(), 0)


def test_stress_options_reach_the_model():
    cfg = SimCfg()
    base = build_mj_model(cfg, MujocoOptions())
    assert base.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and base.opt.iterations == 100
    assert base.opt.timestep == 0.0005 and base.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    opts = MujocoOptions(solver="pgs", timestep=0.001, integrator="implicitfast", friction_scale=0.5, added_mass=5.0)
    m = build_mj_model(opts.sim_cfg(cfg), opts)
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_PGS and m.opt.iterations == 50
    assert m.opt.timestep == 0.001 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.allclose(m.geom_friction[:, 0], 0.5 * base.geom_friction[:, 0])
    assert np.isclose(m.body_mass.sum(), base.body_mass.sum() + 5.0)
    assert opts.sim_cfg(cfg).substeps == 25
    # 4.25 ms at 0.5 ms: 8.5 physics steps, blending the commands 8 and 9 steps old.
    sim = MujocoCassieSim(cfg, 2, MujocoOptions(torque_delay=0.00425, torque_speed_limit=True))
    assert sim.torque_delay.numpy().tolist() == [8.5, 8.5] and sim.delay_line.shape[1] == 10
    with pytest.raises(ValueError, match="solver"):
        MujocoOptions(solver="dantzig").validate()


def test_newtons_model_differs_only_where_known(envs):
    """What SolverMuJoCo simulates against our C MuJoCo model under the same SimCfg. Known and
    harmless: MuJoCo Warp raises the solver tolerance to 1e-6 for float32; Newton disables
    multi-point CCD (we do too, and also auto-reset) and widens the contact detection envelope
    (geom_gap 0.1 with MuJoCo's gap semantics: no forces until contact)."""
    newton, mj = envs
    newton.step(torch.zeros(N, 10))  # SolverMuJoCo takes its timestep from the step call
    rows = {r["field"]: r for r in model_differences(newton.sim.solver, mj.sim.model)}
    assert set(rows) == {"opt.tolerance", "opt.disableflags", "geom_gap"}, rows
    assert rows["opt.tolerance"]["newton"] == pytest.approx(1e-6)
