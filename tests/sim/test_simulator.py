"""CassieSim against C MuJoCo on the same MJCF, and its per-world bookkeeping (resets, torque limits, delay).

C MuJoCo runs the same PD law as ``cassie_warp.sim.kernels.pd_control`` with no delay, evaluated at
every physics step. Newton keeps its state in float32, so parity is to ~1e-5, not bitwise.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cassie_warp import robot
from cassie_warp.mjcf.build import MODEL_XML
from cassie_warp.sim import CassieSim, SimCfg

SUBSTEPS = 50  # SimCfg defaults: 2 kHz physics, 40 Hz policy


def mj_pd(d: mujoco.MjData, target: np.ndarray) -> None:
    tau = robot.PD_KP * (target - d.qpos[robot.MOTOR_QPOS]) - robot.PD_KD * d.qvel[robot.MOTOR_QVEL]
    d.ctrl[:] = np.clip(tau / robot.GEAR, -robot.MOTOR_TORQUE_LIMIT, robot.MOTOR_TORQUE_LIMIT)


def foot_geoms(m: mujoco.MjModel) -> list[int]:
    out = []
    for name in robot.FOOT_BODIES:
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        (g,) = [g for g in np.flatnonzero(m.geom_bodyid == body) if m.geom_contype[g] or m.geom_conaffinity[g]]
        out.append(g)
    return out


def mj_foot_normal_forces(m: mujoco.MjModel, d: mujoco.MjData, feet: list[int]) -> np.ndarray:
    force = np.zeros(2)
    wrench = np.zeros(6)
    for i in range(d.ncon):
        geoms = d.contact[i].geom
        for f, g in enumerate(feet):
            if g in geoms:
                mujoco.mj_contactForce(m, d, i, wrench)
                force[f] += wrench[0]
    return force


def newton_state(sim: CassieSim) -> tuple[np.ndarray, np.ndarray]:
    return sim.qpos.numpy().astype(np.float64), sim.qvel.numpy().astype(np.float64)


# ---------------------------------------------------------------------------- the first part of a fall
FALL_STEPS = 10  # policy steps, 0.25 s


@pytest.fixture(scope="module")
def fall():
    """Two Newton worlds and C MuJoCo, both from the standing pose under neutral PD setpoints."""
    sim = CassieSim(SimCfg(), num_worlds=2)
    sim.set_state(robot.STANDING_QPOS)
    newton = {"qpos": [], "qvel": [], "foot_force": [], "joint_torque": []}
    for _ in range(FALL_STEPS):
        sim.step()
        q, v = newton_state(sim)
        newton["qpos"].append(q)
        newton["qvel"].append(v)
        newton["foot_force"].append(sim.foot_force.numpy().astype(np.float64))
        newton["joint_torque"].append(sim.joint_torque.numpy().astype(np.float64))

    m = mujoco.MjModel.from_xml_path(str(MODEL_XML))
    d = mujoco.MjData(m)
    d.qpos[:] = robot.STANDING_QPOS.astype(np.float32)
    feet = foot_geoms(m)
    ref = {"qpos": [], "foot_force": [], "joint_torque": []}
    for _ in range(FALL_STEPS):
        force = np.zeros(2)
        for _ in range(SUBSTEPS):
            mj_pd(d, robot.NEUTRAL_MOTOR_POS)
            mujoco.mj_step(m, d)
            force += mj_foot_normal_forces(m, d, feet)
        ref["qpos"].append(d.qpos.copy())
        ref["foot_force"].append(force)
        ref["joint_torque"].append(d.ctrl * robot.GEAR)
    return {k: np.array(v) for k, v in newton.items()}, {k: np.array(v) for k, v in ref.items()}


def test_fall_matches_mujoco(fall):
    newton, ref = fall
    for w in range(2):
        q, r = newton["qpos"][:, w], ref["qpos"]
        # Measured: ~2e-5 everywhere over 0.25 s (float32 state, same solver settings).
        np.testing.assert_allclose(q[:, :3], r[:, :3], atol=1e-4, err_msg="pelvis position [m]")
        np.testing.assert_allclose(q[:, 3:7], r[:, 3:7], atol=1e-4, err_msg="pelvis quaternion")
        np.testing.assert_allclose(q[:, 7:], r[:, 7:], atol=1e-4, err_msg="joints [rad]")
        np.testing.assert_allclose(newton["joint_torque"][:, w], ref["joint_torque"], atol=0.05, err_msg="torque [N m]")
    # It is a fall, not a stand: the comparison covers real motion.
    assert ref["qpos"][-1, 2] < robot.STANDING_PELVIS_HEIGHT - 0.1


def test_foot_forces_match_mujoco(fall):
    newton, ref = fall
    weight = 33.312 * 9.81
    k = 3  # the policy step ending at t = 0.1 s
    mean_newton = newton["foot_force"][k] / SUBSTEPS
    mean_ref = ref["foot_force"][k] / SUBSTEPS
    for w in range(2):
        np.testing.assert_allclose(mean_newton[w], mean_ref, rtol=0.01, atol=1.0)
    # The robot is sinking into a crouch, so the feet carry less than its weight but most of it.
    assert 0.5 * weight < mean_ref.sum() < 1.2 * weight
    # The two feet share the load (the pose and the PD law are symmetric).
    assert mean_ref[0] == pytest.approx(mean_ref[1], rel=0.05)


# ---------------------------------------------------------------------------- independence and resets
def test_worlds_are_independent(fall):
    newton, _ = fall
    sim = CassieSim(SimCfg(), num_worlds=3)
    qvel = np.zeros((3, robot.NV))
    qvel[1, 0] = 0.5  # pelvis pushed forward
    qvel[1, robot.MOTOR_QVEL] = 1.0
    sim.set_state(robot.STANDING_QPOS, qvel)
    steps = 4
    qpos = []
    for _ in range(steps):
        sim.step()
        qpos.append(sim.qpos.numpy().astype(np.float64))
    qpos = np.array(qpos)
    assert np.abs(qpos[:, 1] - qpos[:, 0]).max() > 1e-2
    for w in (0, 2):
        # The unperturbed worlds follow the two-world run exactly, whatever their neighbours do.
        np.testing.assert_allclose(qpos[:, w], newton["qpos"][:steps, 0], atol=1e-6)


def _reset_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    qpos = robot.STANDING_QPOS.copy()
    yaw = 0.5
    qpos[:7] = [0.3, -0.2, 1.1, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    qpos[robot.MOTOR_QPOS] += rng.uniform(-0.05, 0.05, robot.NU)
    qvel = rng.uniform(-0.2, 0.2, robot.NV)
    return qpos.astype(np.float32), qvel.astype(np.float32)


def _foot_centres(qpos: np.ndarray) -> np.ndarray:
    m = mujoco.MjModel.from_xml_path(str(MODEL_XML))
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    return np.array([d.site(f"{side}_foot_center").xpos for side in robot.SIDES])


def test_reset_subset(fall):
    newton, _ = fall
    sim = CassieSim(SimCfg(), num_worlds=3)
    sim.set_state(robot.STANDING_QPOS)
    for _ in range(2):
        sim.step()
    before_qpos, before_qvel = sim.qpos.numpy().copy(), sim.qvel.numpy().copy()
    before_feet = sim.foot_pos.numpy().copy()

    qpos, qvel = _reset_state(np.random.default_rng(0))
    reset_qpos, reset_qvel = sim.reset_qpos.numpy(), sim.reset_qvel.numpy()
    reset_qpos[1], reset_qvel[1] = qpos, qvel
    sim.reset_qpos.assign(reset_qpos)
    sim.reset_qvel.assign(reset_qvel)
    sim.world_mask.assign(np.array([False, True, False]))
    sim.apply_reset()

    after_qpos, after_qvel = sim.qpos.numpy(), sim.qvel.numpy()
    np.testing.assert_array_equal(after_qpos[1], qpos)
    np.testing.assert_array_equal(after_qvel[1], qvel)
    for w in (0, 2):
        np.testing.assert_array_equal(after_qpos[w], before_qpos[w])
        np.testing.assert_array_equal(after_qvel[w], before_qvel[w])
    feet = sim.foot_pos.numpy()
    np.testing.assert_allclose(feet[1], _foot_centres(qpos), atol=1e-5)
    np.testing.assert_array_equal(feet[[0, 2]], before_feet[[0, 2]])

    # The untouched worlds carry on as if nothing happened.
    sim.step()
    q = sim.qpos.numpy().astype(np.float64)
    for w in (0, 2):
        np.testing.assert_allclose(q[w], newton["qpos"][2, 0], atol=1e-6)
    assert np.isfinite(q[1]).all()

    # The host-side helper resets the same way.
    sim.set_state(qpos, qvel, worlds=[2])
    np.testing.assert_array_equal(sim.qpos.numpy()[2], qpos)
    np.testing.assert_array_equal(sim.qvel.numpy()[2], qvel)
    np.testing.assert_array_equal(sim.qpos.numpy()[0], q[0].astype(np.float32))


def test_stand_starts_at_its_weld_pose():
    sim = CassieSim(SimCfg(test_stand=True), num_worlds=1)
    start = sim.qpos.numpy()[0].copy()
    sim.step()
    pelvis = sim.qpos.numpy()[0, :7]
    np.testing.assert_allclose(start[robot.MOTOR_QPOS], robot.NEUTRAL_MOTOR_POS, atol=1e-4)
    np.testing.assert_allclose(pelvis, start[:7], atol=1e-3)
