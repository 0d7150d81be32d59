"""Joint PD at the physics rate: step responses on the test stand, torque limits, the fractional
torque delay line against a NumPy reference."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import warp as wp

from cassie_warp import robot
from cassie_warp.config import EnvCfg
from cassie_warp.mjcf import build
from cassie_warp.sim import CassieSim, SimCfg, kernels

SUBSTEPS = 50
STEP = np.array([0.2, 0.2, 0.2, 0.2, 0.2, -0.2, 0.2, 0.2, 0.2, 0.2])
"""Setpoint steps [rad]: away from the nearest limit (the right hip roll mirrors the left)."""


def mj_pd(d: mujoco.MjData, target: np.ndarray) -> None:
    tau = robot.PD_KP * (target - d.qpos[robot.MOTOR_QPOS]) - robot.PD_KD * d.qvel[robot.MOTOR_QVEL]
    d.ctrl[:] = np.clip(tau / robot.GEAR, -robot.MOTOR_TORQUE_LIMIT, robot.MOTOR_TORQUE_LIMIT)


@pytest.fixture(scope="module")
def step_responses():
    """World i steps motor i's setpoint from the settled standing pose; Newton and C MuJoCo, 0.4 s."""
    m = mujoco.MjModel.from_xml_string(build.test_stand_xml())
    d = mujoco.MjData(m)
    d.qpos[:] = robot.STANDING_QPOS
    d.qpos[:7] = m.qpos0[:7]
    # Let the hanging legs settle under the neutral setpoints (residual speed ~3e-3 rad/s), so
    # that the response is to the step alone.
    for _ in range(2000):
        mj_pd(d, robot.NEUTRAL_MOTOR_POS)
        mujoco.mj_step(m, d)
    settled_q, settled_v = d.qpos.astype(np.float32), d.qvel.astype(np.float32)
    targets = robot.NEUTRAL_MOTOR_POS + np.diag(STEP)
    policy_steps = 16

    sim = CassieSim(SimCfg(test_stand=True), num_worlds=robot.NU)
    sim.set_state(settled_q, settled_v)
    sim.pd_target.assign(targets.astype(np.float32))
    newton = []
    for _ in range(policy_steps):
        sim.step()
        newton.append(sim.qpos.numpy().astype(np.float64))

    ref = np.zeros((policy_steps, robot.NU, robot.NQ))
    for i in range(robot.NU):
        d.qpos[:], d.qvel[:] = settled_q, settled_v
        for k in range(policy_steps):
            for _ in range(SUBSTEPS):
                mj_pd(d, targets[i])
                mujoco.mj_step(m, d)
            ref[k, i] = d.qpos
    t = np.arange(1, policy_steps + 1) * sim.cfg.policy_dt
    return t, settled_q.astype(np.float64), targets, np.array(newton), ref


@pytest.mark.parametrize("engine", ["newton", "mujoco"])
def test_step_response_on_stand(step_responses, engine):
    t, settled, targets, newton, ref = step_responses
    qpos = newton if engine == "newton" else ref
    motors = qpos[:, np.arange(robot.NU), robot.MOTOR_QPOS]  # (time, motor) in world == motor
    # Gravity on the hanging legs holds each joint a little off its setpoint (up to 0.04 rad at
    # the knee); track the commanded change from the settled pose.
    error = motors - settled[robot.MOTOR_QPOS] - STEP
    # Measured: every motor within 0.034 rad of the step by 0.25 s and 0.012 rad by 0.4 s.
    assert np.abs(error[t >= 0.25 - 1e-9]).max() < 0.05
    assert np.abs(error[-1]).max() < 0.02
    assert np.abs(motors[-1] - np.diag(targets)).max() < 0.06
    # A step on one motor moves the others little: measured 0.031 rad between hip pitch and
    # knee (inertial coupling during the transient), < 0.005 rad elsewhere.
    others = qpos[:, :, robot.MOTOR_QPOS] - settled[robot.MOTOR_QPOS]
    others[:, np.arange(robot.NU), np.arange(robot.NU)] = 0.0
    assert np.abs(others).max() < 0.05
    # The stand holds the pelvis.
    np.testing.assert_allclose(qpos[:, :, :3], np.broadcast_to(settled[:3], qpos[:, :, :3].shape), atol=1e-3)


def test_stand_newton_matches_mujoco(step_responses):
    _, _, _, newton, ref = step_responses
    # Measured: 3e-5 over 0.4 s.
    np.testing.assert_allclose(newton, ref, atol=1e-4)


def _single_step_sim(num_worlds: int, **kwargs) -> CassieSim:
    cfg = SimCfg(test_stand=True, policy_dt=SimCfg.physics_dt, **kwargs)
    sim = CassieSim(cfg, num_worlds=num_worlds)
    assert sim.substeps == 1
    return sim


def test_torque_saturates_at_limit():
    sim = _single_step_sim(2)
    offset = np.array([[3.0], [-3.0]])  # rad; PD asks for 150-300 N·m
    sim.pd_target.assign((robot.NEUTRAL_MOTOR_POS + offset).astype(np.float32))
    sim.step()
    torque = sim.joint_torque.numpy()
    np.testing.assert_allclose(torque, np.sign(offset) * robot.JOINT_TORQUE_LIMIT, rtol=1e-6)
    # It is what MuJoCo applied to the joints.
    applied = sim.solver.mjw_data.qfrc_actuator.numpy()[:, robot.MOTOR_QVEL]
    np.testing.assert_allclose(applied, torque, rtol=1e-5)
    # Below the limit the PD torque passes through unclipped.
    sim.set_state(sim.reset_qpos.numpy()[0])
    small = np.array([[0.1], [-0.1]])
    sim.pd_target.assign((sim.qpos.numpy()[:, robot.MOTOR_QPOS] + small).astype(np.float32))
    sim.step()
    np.testing.assert_allclose(sim.joint_torque.numpy(), small * robot.PD_KP, rtol=1e-4)


def delayed(history: np.ndarray, delays, depth: int) -> np.ndarray:
    """NumPy reference of the delay line: ``history`` (steps, worlds, ...) holds each step's command;
    a delay d = k + f steps (at most ``depth - 1``) applies (1 - f) * line[k] + f * line[k + 1],
    with nothing (zero) issued before the first step."""
    padded = np.concatenate([np.zeros((depth,) + history.shape[1:]), history.astype(np.float64)])
    out = np.zeros(history.shape)
    for w, d in enumerate(np.minimum(delays, depth - 1)):
        k, f = int(d), d - int(d)
        for n in range(len(history)):
            out[n, w] = (1 - f) * padded[n + depth - k, w] + f * padded[n + depth - k - 1, w]
    return out


def kernel_delay_line(delays, depth: int, steps: int):
    """pd_control alone, with kp = 1, kd = 0, unit gears and no binding limit, so that each step's
    command is its target: returns the commands (steps, worlds, motors) and what was applied."""
    n, nu = len(delays), robot.NU
    commands = np.random.default_rng(3).uniform(-1.0, 1.0, (steps, n, nu)).astype(np.float32)
    target = wp.zeros((n, nu), dtype=float)
    line, ctrl, torque = wp.zeros((n, depth, nu), dtype=float), wp.zeros(n * nu, dtype=float), wp.zeros((n, nu))
    inputs = [
        wp.array(robot.MOTOR_QPOS, dtype=int), wp.array(robot.MOTOR_QVEL, dtype=int), wp.ones(nu, dtype=float),
        wp.full(nu, 10.0, dtype=float), wp.ones(nu, dtype=float), 0, wp.zeros((n, robot.NQ), dtype=float),
        wp.zeros((n, robot.NV), dtype=float), target, wp.ones((n, nu), dtype=float), wp.zeros((n, nu), dtype=float),
        wp.array(np.asarray(delays, dtype=np.float32), dtype=float),
    ]  # fmt: skip
    applied = []
    for c in commands:
        target.assign(c)
        wp.launch(kernels.pd_control, dim=(n, nu), inputs=inputs, outputs=[line, ctrl, torque], device="cpu")
        applied.append(ctrl.numpy().reshape(n, nu).copy())
    return commands, np.array(applied)


def test_integer_delays_pick_one_command():
    """Whole-step delays apply exactly the command that many steps old (the line's last entry
    beyond its depth), bit for bit as a plain delay line would."""
    delays, depth = np.array([0.0, 1.0, 3.0, 5.0, 9.0]), 6
    commands, applied = kernel_delay_line(delays, depth, steps=12)
    padded = np.concatenate([np.zeros((depth,) + commands.shape[1:], np.float32), commands])
    for w, d in enumerate(delays):
        k = min(int(d), depth - 1)
        np.testing.assert_array_equal(applied[:, w], padded[depth - k : depth - k + len(commands), w])
    np.testing.assert_array_equal(applied, delayed(commands, delays, depth))


def test_fractional_delays_blend_neighbours():
    delays, depth = np.array([0.5, 2.5, 0.25, 3.9, 4.75]), 5
    commands, applied = kernel_delay_line(delays, depth, steps=12)
    np.testing.assert_allclose(applied, delayed(commands, delays, depth), rtol=1e-6, atol=1e-6)
    # Half a step is the mean of the two neighbouring commands: here of steps n and n - 1.
    np.testing.assert_allclose(applied[1:, 0], 0.5 * (commands[1:, 0] + commands[:-1, 0]), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(applied[0, 0], 0.5 * commands[0, 0], rtol=1e-6)
    # Beyond the depth the last entry holds: 4.75 steps in a 5-deep line apply the command 4 steps old.
    np.testing.assert_array_equal(applied[4:, 4], commands[:-4, 4])


def test_delay_line_must_reach_the_longest_delay():
    cfg = EnvCfg()
    cfg.validate()  # 4 ms at 0.5 ms: exactly 8 steps, the default depth
    cfg.randomization.torque_delay = (0.002, 0.0041)
    with pytest.raises(ValueError, match="delay line of 9 physics steps"):
        cfg.validate()
    cfg = EnvCfg()
    cfg.sim.physics_dt, cfg.sim.torque_delay_max = 0.00125, 3
    # 3.2 steps blend the commands 3 and 4 steps old, so a line rounded to 3 steps is too short.
    with pytest.raises(ValueError, match="delay line of 4 physics steps"):
        cfg.validate()
    cfg.sim.torque_delay_max = 4
    cfg.validate()


def test_torque_delay():
    """The delay line in the simulator: what reaches MuJoCo's joints is the delayed PD torque."""
    delays = np.array([0.0, 1.0, 2.5, 4.0, 8.0])
    sim = _single_step_sim(len(delays), torque_delay_max=8)
    sim.torque_delay.assign(delays.astype(np.float32))
    sim.set_state(sim.reset_qpos.numpy()[0])  # clears the delay lines
    targets = np.tile(robot.NEUTRAL_MOTOR_POS + STEP, (len(delays), 1)).astype(np.float32)
    sim.pd_target.assign(targets)
    steps = 14
    commanded, applied = [], []
    for _ in range(steps):
        q, v = sim.qpos.numpy().astype(np.float64), sim.qvel.numpy().astype(np.float64)
        tau = robot.PD_KP * (targets - q[:, robot.MOTOR_QPOS]) - robot.PD_KD * v[:, robot.MOTOR_QVEL]
        commanded.append(np.clip(tau, -robot.JOINT_TORQUE_LIMIT, robot.JOINT_TORQUE_LIMIT))
        sim.step()
        applied.append(sim.joint_torque.numpy().astype(np.float64))
        qfrc = sim.solver.mjw_data.qfrc_actuator.numpy()[:, robot.MOTOR_QVEL]
        np.testing.assert_allclose(qfrc, applied[-1], atol=1e-3)
    commanded, applied = np.array(commanded), np.array(applied)
    assert np.abs(commanded).max() > 10.0
    for w, d in enumerate(delays):
        # Nothing reaches the joints before the first command is d steps old.
        np.testing.assert_array_equal(applied[: int(d), w], 0.0)
    np.testing.assert_allclose(applied, delayed(commanded, delays, sim.delay_line.shape[1]), atol=1e-3)
