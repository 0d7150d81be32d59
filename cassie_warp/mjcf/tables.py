"""Physical parameters of Cassie, one row per body: the pelvis and the left leg.

The right leg is the left leg's mirror image (see ``build.py``). Lengths are in metres, masses in
kilograms, inertias in kg·m² as (ixx, iyy, izz, ixy, ixz, iyz) about the body's centre of mass,
angles in degrees. A body's frame is given by its position in the parent frame and by the first
two axes of its frame expressed in the parent frame (MuJoCo's ``xyaxes``).

``mirror`` names the axis of the body's own frame that points sideways: reflecting it maps the
left leg onto the right one. Frames above the hip pitch have a lateral y axis, frames from the
hip pitch down a lateral z axis (every joint below the hip yaw turns in the sagittal plane).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Joint:
    kind: str  # "hinge" (about the body's z axis) or "ball"
    range_deg: tuple[float, float] | None = None
    ref_deg: float = 0.0
    damping: float = 0.0
    armature: float = 0.0
    stiffness: float = 0.0


@dataclass(frozen=True)
class Capsule:
    radius: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]


@dataclass(frozen=True)
class Body:
    name: str
    parent: str
    pos: tuple[float, float, float]
    xyaxes: tuple[float, ...] | None
    ipos: tuple[float, float, float]
    mass: float
    inertia: tuple[float, float, float, float, float, float]
    mirror: str
    joint: Joint | None = None
    collision: tuple[Capsule, ...] = field(default_factory=tuple)


PELVIS = Body(
    name="pelvis",
    parent="world",
    pos=(0.0, 0.0, 1.0059),
    xyaxes=None,
    ipos=(0.05066, 0.000346, 0.02841),
    mass=10.33,
    inertia=(0.085821, 0.049222, 0.08626, 1.276e-05, -0.00016022, -0.000414),
    mirror="y",
)
PELVIS_COLLISION_SPHERE = (0.15, (0.02, 0.0, 0.02))  # radius, centre
IMU_POS = (0.03155, 0.0, -0.07996)

# fmt: off
LEFT_LEG = (
    Body("hip_roll", "pelvis", (0.021, 0.135, 0.0), (0, 0, -1, 0, 1, 0),
         (-0.01793, 0.0001, -0.04428), 1.82, (0.003431, 0.003793, 0.002135, -6.65e-07, -0.00084, 3.99e-06),
         mirror="y", joint=Joint("hinge", (-15.0, 22.5), damping=1.0, armature=0.038125)),
    Body("hip_yaw", "hip_roll", (0.0, 0.0, -0.07), (0, 0, 1, 0, 1, 0),
         (0.0, -1e-05, -0.034277), 1.171, (0.002443, 0.002803, 0.000842, -4e-08, 2.462e-07, -2.71e-08),
         mirror="y", joint=Joint("hinge", (-22.5, 22.5), damping=1.0, armature=0.038125)),
    Body("hip_pitch", "hip_yaw", (0.0, 0.0, -0.09), (0, 0, -1, 1, 0, 0),
         (0.05946, 5e-05, -0.03581), 5.52, (0.010898, 0.029714, 0.030257, -0.0002669, -5.721e-05, 9.17e-06),
         mirror="z", joint=Joint("hinge", (-50.0, 80.0), damping=1.0, armature=0.09344),
         collision=(Capsule(0.08, (0.0, 0.0, -0.04), (0.12, 0.0, -0.0355)),)),
    Body("achilles_rod", "hip_pitch", (0.0, 0.0, 0.045),
         (0.7922, -0.60599, -0.072096, 0.60349, 0.79547, -0.054922),
         (0.24719, 0.0, 0.0), 0.1567, (3.754e-06, 0.004487, 0.004488, -3.74e-08, -1.61e-08, 0.0),
         mirror="z", joint=Joint("ball", damping=0.01)),
    Body("knee", "hip_pitch", (0.12, 0.0, 0.0045), (0.70711, -0.70711, 0, 0.70711, 0.70711, 0),
         (0.023, 0.03207, -0.002181), 0.7578, (0.001376, 0.0010335, 0.0021637, -0.00039744, -4.085e-05, -5.374e-05),
         mirror="z", joint=Joint("hinge", (-164.0, -37.0), ref_deg=-45.0, damping=1.0, armature=0.09344)),
    Body("knee_spring", "knee", (0.06068, 0.08241, 0.0), None,
         (0.0836, 0.0034, 0.0), 0.186, (5.215e-05, 0.00041205, 0.0003669, 6.87e-06, 0.0, 0.0),
         mirror="z"),
    Body("shin", "knee", (0.06068, 0.04741, 0.0), None,
         (0.18338, 0.001169, 0.0002123), 0.577, (0.00035939, 0.014728, 0.014707, -0.00020981, 2.266e-05, -1.2e-07),
         mirror="z", joint=Joint("hinge", (-20.0, 20.0), damping=0.1, stiffness=1500.0),
         collision=(Capsule(0.04, (0.0, 0.0, 0.0), (0.43476, 0.02, 0.0)),)),
    Body("tarsus", "shin", (0.43476, 0.02, 0.0), (0.52992, 0.84805, 0, -0.84805, 0.52992, 0),
         (0.11046, -0.03058, -0.00131), 0.782, (0.00039238, 0.013595, 0.013674, 0.00023651, -4.987e-05, -4.82e-06),
         mirror="z", joint=Joint("hinge", (50.0, 170.0), ref_deg=58.0, damping=0.1),
         collision=(Capsule(0.04, (-0.01269, -0.03059, 0.00092), (0.408, -0.04, 0.0)),)),
    Body("heel_spring", "tarsus", (-0.01269, -0.03059, 0.00092),
         (-0.91211, 0.40829, 0.036948, -0.40992, -0.90952, -0.068841),
         (0.081, 0.0022, 0.0), 0.126, (2.959e-05, 0.00022231, 0.0002007, 7.15e-06, -6e-07, 1e-07),
         mirror="z", joint=Joint("hinge", stiffness=1250.0)),
    Body("foot_crank", "tarsus", (0.058, -0.034, 0.02275), None,
         (0.00493, 2e-05, -0.00215), 0.1261, (2.6941e-05, 4.9621e-05, 6.3362e-05, -2.1e-09, -3.9623e-06, -1.09e-08),
         mirror="z", joint=Joint("hinge", (-140.0, -30.0), damping=1.0)),
    Body("plantar_rod", "foot_crank", (0.055, 0.0, -0.00791), None,
         (0.17792, 0.0, 0.0), 0.1186, (2.779e-06, 0.001774, 0.001775, -2.34e-08, -8.1e-09, 0.0),
         mirror="z", joint=Joint("hinge")),
    Body("foot", "tarsus", (0.408, -0.04, 0.0), None,
         (0.00474, 0.02748, -0.00014), 0.1498, (0.00017388, 0.00016793, 0.00033261, 0.00011814, 1.36e-06, -4e-07),
         mirror="z", joint=Joint("hinge", (-140.0, -30.0), damping=1.0, armature=0.01225),
         collision=(Capsule(0.02, (-0.052821, 0.092622, 0.0), (0.069746, -0.010224, 0.0)),)),
)
# fmt: on

# The two four-bar closures of each leg: (body1, body2, anchor in body1's frame).
LOOP_CLOSURES = (
    ("plantar_rod", "foot", (0.35012, 0.0, 0.0)),
    ("achilles_rod", "heel_spring", (0.5012, 0.0, 0.0)),
)

# Constraint and contact softness (MuJoCo solref: time constant [s], damping ratio).
SOLREF = (0.005, 1.0)
FLOOR_FRICTION = 1.0
