"""Every backend in ``sim.BACKENDS`` keeps the ``Simulator`` promises, checked through the interface
alone: a new backend added to the registry gets these checks without writing any."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from cassie_warp import robot
from cassie_warp.config import TRAINING_PHYSICS
from cassie_warp.sim import BACKENDS, SimCfg

N = 3
SHAPES = {
    "qpos": (N, robot.NQ),
    "qvel": (N, robot.NV),
    "pd_target": (N, robot.NU),
    "kp": (N, robot.NU),
    "kd": (N, robot.NU),
    "torque_delay": (N,),
    "joint_torque": (N, robot.NU),
    "foot_force": (N, 2),
    "foot_speed": (N, 2),
    "foot_pos": (N, 2),
    "foot_vel": (N, 2),
    "reset_qpos": (N, robot.NQ),
    "reset_qvel": (N, robot.NV),
    "world_mask": (N,),
}


@pytest.fixture(scope="module", params=sorted(BACKENDS))
def sim(request):
    cfg = SimCfg(**TRAINING_PHYSICS)
    return BACKENDS[request.param].build(cfg, N, wp.get_device("cpu"), None)


def _np(a: wp.array) -> np.ndarray:
    return a.numpy().copy()


def test_buffers_have_the_documented_shapes(sim):
    for name, shape in SHAPES.items():
        assert getattr(sim, name).shape == shape, name
    assert sim.delay_line.shape == (N, sim.cfg.torque_delay_max + 1, robot.NU)
    assert sim.substeps == round(sim.cfg.policy_dt / sim.cfg.physics_dt) and sim.physics_dt == sim.cfg.physics_dt
    for name in ("body_mass", "body_inertia", "body_ipos", "dof_damping", "geom_friction"):
        assert getattr(sim.solver.mjw_model, name).shape[0] == N, name
    assert sim.mujoco_body_id(robot.PELVIS_BODY) > 0


def test_a_reset_starts_the_masked_worlds_only(sim):
    sim.world_mask.fill_(True)
    sim.set_state(np.tile(sim.standing_qpos, (N, 1)))
    sim.apply_reset()
    for _ in range(3):
        sim.simulate()
    before = _np(sim.qpos), _np(sim.qvel), _np(sim.delay_line)
    assert np.abs(before[2]).sum() > 0 and np.abs(_np(sim.foot_force)).sum() > 0
    start = np.tile(sim.standing_qpos, (N, 1)).astype(np.float32)
    start[:, 2] += 0.05
    sim.reset_qpos.assign(start)
    sim.reset_qvel.zero_()
    mask = np.array([False, True, False])
    sim.world_mask.assign(mask)
    sim.apply_reset()
    qpos, qvel, line = _np(sim.qpos), _np(sim.qvel), _np(sim.delay_line)
    np.testing.assert_allclose(qpos[1], start[1], atol=1e-6)
    assert np.all(qvel[1] == 0) and np.all(line[1] == 0)
    assert np.all(_np(sim.foot_force)[1] == 0) and np.all(_np(sim.foot_speed)[1] == 0)
    for world in (0, 2):
        np.testing.assert_array_equal(qpos[world], before[0][world])
        np.testing.assert_array_equal(qvel[world], before[1][world])
        np.testing.assert_array_equal(line[world], before[2][world])


def test_simulate_moves_the_state_and_sums_the_foot_sensors(sim):
    sim.set_state(np.tile(sim.standing_qpos, (N, 1)))
    sim.simulate()
    q0 = _np(sim.qpos)
    sim.pd_target.assign(np.tile(robot.NEUTRAL_MOTOR_POS + 0.2, (N, 1)).astype(np.float32))
    sim.simulate()
    assert np.abs(_np(sim.qpos) - q0).max() > 1e-3
    # Standing on the floor: both feet carry weight summed over the substeps, and sit near it.
    force = _np(sim.foot_force) / sim.substeps
    assert np.all(force > 10.0) and np.all(force.sum(axis=1) < 3 * 9.81 * 33.3)
    heights = _np(sim.foot_pos)[..., 2]
    assert np.all(np.abs(heights) < 0.1), heights
    sim.pd_target.assign(np.tile(robot.NEUTRAL_MOTOR_POS, (N, 1)).astype(np.float32))


def test_a_push_adds_exactly_its_velocity(sim):
    sim.set_state(np.tile(sim.standing_qpos, (N, 1)))
    v0 = _np(sim.qvel)
    dq = np.zeros((N, robot.NV), np.float32)
    dq[:, 0] = [0.5, -0.25, 0.0]
    sim.perturb_velocity(dq)
    np.testing.assert_allclose(_np(sim.qvel), v0 + dq, atol=1e-6)
    np.testing.assert_array_equal(_np(sim.qpos)[:, :7], np.tile(sim.standing_qpos[:7], (N, 1)).astype(np.float32))
