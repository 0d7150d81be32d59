"""What every simulator behind the footstep environment promises, written once.

The environment's Warp kernels read and write these buffers directly, so a backend is a set of
arrays with fixed names, shapes and meanings plus a few methods; ``tests/sim/test_backends_parity``
runs the same checks against every backend in ``cassie_warp.sim.BACKENDS``.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np
import warp as wp

from cassie_warp import robot
from cassie_warp.mjcf.build import add_terrain_tiles, add_test_stand, spec_to_xml
from cassie_warp.sim.config import SimCfg


class Simulator(Protocol):
    """N Cassies under joint PD at the physics rate: PD setpoints in, MuJoCo-layout state out.

    Buffers (Warp arrays on ``device``; N = ``num_worlds``):
      qpos (N, 35), qvel (N, 32)   MuJoCo's state after the last physics step (``robot.py`` layout;
                            free joint: world linear velocity, body angular velocity)
      pd_target (N, 10)     motor PD setpoints [rad], MuJoCo joint angles
      kp, kd (N, 10)        per-world joint PD gains
      torque_delay (N,)     per-world torque delay [physics steps, fractional: seconds / physics_dt],
                            at most cfg.torque_delay_max
      delay_line (N, torque_delay_max + 1, 10)   motor commands of the last physics steps, newest first
      joint_torque (N, 10)  joint-side motor torque applied in the last physics step [N·m]
      foot_force (N, 2)     sum over the last policy step's physics steps of each foot's normal
                            contact force [N] (divide by ``substeps`` for the mean)
      foot_speed (N, 2)     likewise, the sum of each foot centre's speed [m/s]
      foot_pos, foot_vel (N, 2) vec3   foot centre position [m] and velocity [m/s], world frame
      reset_qpos (N, 35), reset_qvel (N, 32)   states written by ``apply_reset`` to masked worlds
      world_mask (N,) bool  which worlds ``apply_reset`` resets
      solver.mjw_model      per-world model fields the reset kernel randomizes (``body_mass``,
                            ``body_inertia``, ``body_ipos``, ``dof_damping``, ``geom_friction``,
                            each (N, ...)) and ``geom_bodyid``
    """

    cfg: SimCfg
    num_worlds: int
    device: wp.context.Device
    substeps: int
    """Physics steps per policy step."""
    standing_qpos: np.ndarray
    """(35,) the pose a reset starts from (on a test stand, the stand's pelvis pose)."""
    qpos: wp.array
    qvel: wp.array
    pd_target: wp.array
    kp: wp.array
    kd: wp.array
    torque_delay: wp.array
    delay_line: wp.array
    joint_torque: wp.array
    foot_force: wp.array
    foot_speed: wp.array
    foot_pos: wp.array
    foot_vel: wp.array
    reset_qpos: wp.array
    reset_qvel: wp.array
    world_mask: wp.array

    @property
    def physics_dt(self) -> float: ...

    def mujoco_body_id(self, name: str) -> int:
        """Index of one of the robot's bodies in the MuJoCo model being simulated."""

    def simulate(self) -> None:
        """One policy period of physics (``substeps`` physics steps, PD every step) with the
        current ``pd_target``; the foot sums restart at its beginning."""

    def step(self) -> None:
        """``simulate``, replayed as one CUDA graph where the backend captures one."""

    def apply_reset(self) -> None:
        """Worlds in ``world_mask`` restart at ``reset_qpos``/``reset_qvel`` with an empty delay
        line, cleared foot sums and the randomized model fields of ``solver.mjw_model``."""

    def perturb_velocity(self, dqvel: np.ndarray) -> None:
        """Add ``dqvel`` (N, 32) to every world's qvel (a push); nothing else changes."""

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray | None = None, worlds=None) -> None:
        """Reset ``worlds`` (default: all) to the given MuJoCo states (host-side convenience)."""


def model_source(cfg: SimCfg) -> tuple[str, int]:
    """The MJCF to simulate (the model file, on a test stand or with terrain tiles if asked), and
    the number of terrain tiles."""
    if not cfg.test_stand and cfg.terrain_tiles == 0:
        return str(cfg.model_xml), 0
    spec = mujoco.MjSpec.from_file(str(cfg.model_xml))
    if cfg.test_stand:
        add_test_stand(spec)
    tiles = add_terrain_tiles(spec, cfg.terrain_tiles, cfg.terrain_tile_size, cfg.terrain_keep_clear)
    return spec_to_xml(spec), tiles


def allocate_interface(sim, num_worlds: int, torque_delay_max: int) -> None:
    """The buffers of ``Simulator`` that every backend allocates alike."""
    n, nu = num_worlds, robot.NU
    sim.pd_target = wp.array(np.tile(robot.NEUTRAL_MOTOR_POS, (n, 1)), dtype=float)
    sim.kp = wp.array(np.tile(robot.PD_KP, (n, 1)), dtype=float)
    sim.kd = wp.array(np.tile(robot.PD_KD, (n, 1)), dtype=float)
    sim.torque_delay = wp.zeros(n, dtype=float)
    sim.delay_line = wp.zeros((n, torque_delay_max + 1, nu), dtype=float)
    sim.joint_torque = wp.zeros((n, nu), dtype=float)
    sim.foot_force = wp.zeros((n, 2), dtype=float)
    sim.foot_speed = wp.zeros((n, 2), dtype=float)
    sim.foot_pos = wp.zeros((n, 2), dtype=wp.vec3)
    sim.foot_vel = wp.zeros((n, 2), dtype=wp.vec3)
    sim.reset_qpos = wp.zeros((n, robot.NQ), dtype=float)
    sim.reset_qvel = wp.zeros((n, robot.NV), dtype=float)
