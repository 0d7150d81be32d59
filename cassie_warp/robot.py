"""Cassie's control-level constants: joint and actuator order, indices, PD gains, limits, poses.

Everything here uses MuJoCo's conventions for the model in ``assets/cassie/cassie.xml``:
``qpos`` has 35 entries (free joint 7, then 14 per leg), ``qvel`` 32 (free joint 6, then 13 per
leg), quaternions are (w, x, y, z), hinge angles are absolute (a joint's ``ref`` is already in
``qpos``). Per-leg tables list [hip roll, hip yaw, hip pitch, knee, foot].
"""

from __future__ import annotations

import numpy as np

SIDES = ("left", "right")

# Joints of one leg in tree (and qpos) order; "achilles_rod" is a ball joint, the rest hinges.
LEG_JOINTS = (
    "hip_roll",
    "hip_yaw",
    "hip_pitch",
    "achilles_rod",
    "knee",
    "shin",
    "tarsus",
    "heel_spring",
    "foot_crank",
    "plantar_rod",
    "foot",
)
MOTOR_JOINTS = ("hip_roll", "hip_yaw", "hip_pitch", "knee", "foot")
# Passive joints with an encoder on the real robot.
MEASURED_PASSIVE_JOINTS = ("shin", "tarsus")

NQ = 35
NV = 32
NU = 10
NUM_MEASURED = 14  # 10 motors + 4 passive (shin, tarsus per leg)

ACTUATOR_NAMES = tuple(f"{side}_{j}" for side in SIDES for j in MOTOR_JOINTS)


def _leg_layout(qpos_start: int, qvel_start: int) -> tuple[dict[str, int], dict[str, int]]:
    qpos, qvel = {}, {}
    qp, qv = qpos_start, qvel_start
    for j in LEG_JOINTS:
        qpos[j], qvel[j] = qp, qv
        qp += 4 if j == "achilles_rod" else 1
        qv += 3 if j == "achilles_rod" else 1
    return qpos, qvel


_LEFT_QPOS, _LEFT_QVEL = _leg_layout(7, 6)
_RIGHT_QPOS, _RIGHT_QVEL = _leg_layout(21, 19)
JOINT_QPOS = {**{f"left_{k}": v for k, v in _LEFT_QPOS.items()}, **{f"right_{k}": v for k, v in _RIGHT_QPOS.items()}}
JOINT_QVEL = {**{f"left_{k}": v for k, v in _LEFT_QVEL.items()}, **{f"right_{k}": v for k, v in _RIGHT_QVEL.items()}}

MOTOR_QPOS = np.array([JOINT_QPOS[f"{s}_{j}"] for s in SIDES for j in MOTOR_JOINTS], dtype=np.int32)
MOTOR_QVEL = np.array([JOINT_QVEL[f"{s}_{j}"] for s in SIDES for j in MOTOR_JOINTS], dtype=np.int32)
PASSIVE_QPOS = np.array([JOINT_QPOS[f"{s}_{j}"] for s in SIDES for j in MEASURED_PASSIVE_JOINTS], dtype=np.int32)
PASSIVE_QVEL = np.array([JOINT_QVEL[f"{s}_{j}"] for s in SIDES for j in MEASURED_PASSIVE_JOINTS], dtype=np.int32)
# The 14 measurable joints in observation order: 10 motors, then left shin, left tarsus, right shin, right tarsus.
MEASURED_QPOS = np.concatenate([MOTOR_QPOS, PASSIVE_QPOS])
MEASURED_QVEL = np.concatenate([MOTOR_QVEL, PASSIVE_QVEL])

GEAR = np.array([25.0, 25.0, 16.0, 16.0, 50.0] * 2)
MOTOR_TORQUE_LIMIT = np.array([4.5, 4.5, 12.2, 12.2, 0.9] * 2)
"""Motor-side torque limit [N·m] (the actuators' ctrlrange)."""
JOINT_TORQUE_LIMIT = GEAR * MOTOR_TORQUE_LIMIT
"""Joint-side torque limit [N·m]: 112.5, 112.5, 195.2, 195.2, 45 per leg."""
MOTOR_NO_LOAD_RPM = np.array([2900.0, 2900.0, 1300.0, 1300.0, 5500.0] * 2)
MOTOR_NO_LOAD_SPEED = MOTOR_NO_LOAD_RPM * 2.0 * np.pi / 60.0
"""Motor-side no-load speed [rad/s]; the joint-side speed is this divided by the gear."""

PD_KP = np.array([100.0, 100.0, 88.0, 96.0, 50.0] * 2)
"""Joint-space position gains [N·m/rad], applied every physics step."""
PD_KD = np.array([10.0, 10.0, 8.0, 9.6, 5.0] * 2)
"""Joint-space velocity gains [N·m·s/rad]."""

NEUTRAL_MOTOR_POS = np.array([0.0045, 0.0, 0.4973, -1.1997, -1.5968, -0.0045, 0.0, 0.4973, -1.1997, -1.5968])
"""PD setpoint for a zero action [rad]; the right hip roll mirrors the left."""

SHIN_STIFFNESS = 1500.0
HEEL_SPRING_STIFFNESS = 1250.0


def _leg_standing_qpos(side: str) -> list[float]:
    s = 1.0 if side == "left" else -1.0
    # Motors, shin and tarsus at the neutral pose; the achilles rod, heel spring, foot crank and
    # plantar rod solve the two loop closures (residual < 1e-12 m). The ball joint mirrors by
    # negating the quaternion's x and y (a reflection of the hip-pitch frame's lateral z axis).
    return [
        s * 0.0045,  # hip roll
        0.0,  # hip yaw
        0.4973,  # hip pitch
        0.978728, -s * 0.016417, s * 0.017708, -0.203738,  # achilles rod (w, x, y, z)
        -1.1997,  # knee
        0.0,  # shin
        1.42671,  # tarsus
        -0.006896,  # heel spring
        -1.488822,  # foot crank
        1.470421,  # plantar rod
        -1.59681,  # foot
    ]  # fmt: skip


STANDING_PELVIS_HEIGHT = 1.0059
"""Pelvis height [m] at which the standing pose's foot capsules just touch the floor."""
STANDING_QPOS = np.array(
    [0.0, 0.0, STANDING_PELVIS_HEIGHT, 1.0, 0.0, 0.0, 0.0] + _leg_standing_qpos("left") + _leg_standing_qpos("right")
)
STANDING_QVEL = np.zeros(NV)

# Foot geometry, in the foot body's frame: the collision capsule runs from toe to heel.
FOOT_TOE = np.array([-0.052821, 0.092622, 0.0])
FOOT_HEEL = np.array([0.069746, -0.010224, 0.0])
FOOT_RADIUS = 0.02
FOOT_CENTER = 0.5 * (FOOT_TOE + FOOT_HEEL)
"""The point whose ground-plane position defines a foot's position (step targets, touchdowns)."""

PELVIS_BODY = "pelvis"
FOOT_BODIES = ("left_foot", "right_foot")

