"""The paper's evaluation protocol as data: test ranges, command grids, touchdown schedules, and
the paper's numbers to compare against.

Commands are U = (L, theta): the offset from a foot's touchdown to that foot's next touchdown,
heading-relative, theta > 0 to the left (see ``cassie_warp.kernels.commands``). The step
frequency rules (fixed, linear, heuristic) and the random-increment sampler live in that module
and run inside the environment; nothing here re-implements them.
"""

from __future__ import annotations

import math

import numpy as np

from cassie_warp.state import SEQUENCE_CAPACITY

LEFT, RIGHT = 0, 1
FOOT_NAMES = ("left", "right")

TOUCHDOWN_MEASUREMENT = (
    "Touchdown position: the foot-centre point of each foot body (`robot.FOOT_CENTER`, the midpoint "
    "of the foot capsule's toe and heel ends), in world coordinates, taken after the last physics "
    "substep of the policy step in which that leg's clock phase wraps past 1 (the clock touchdown; "
    "contact forces play no part), projected onto the ground plane (x, y) "
    "(`env.buf.touchdown_pos`). Step error: the Euclidean distance in the ground "
    "plane between that point and the foot's target, which was set at the foot's previous clock "
    "touchdown as that touchdown's position plus the command's offset "
    "(`kernels/commands.py: clock_and_commands`). Same-side step length: the ground-plane distance "
    "between consecutive clock touchdowns of the same foot."
)

GAMMA_RULES = {
    "fixed": "gamma = 1, swing ratio 0.45",
    "linear": "gamma = (1 - L / L_max)(gamma_max - gamma_min) + gamma_min at each touchdown, L_max = 0.8 m, "
    "gamma in [0.9, 1.3]; swing ratio 0.45",
    "heuristic": "the paper's heuristic from a moving average of the commands (kernels/commands.py: "
    "gamma_heuristic), clamped to [0.9, 1.3]; swing ratio 0.45",
    "learned": "the policy's 11th action squashed into [0.9, 1.3], taken one policy step after each touchdown "
    "and held until one after the next (kernels/commands.py: clock_and_commands); swing ratio 0.45 unless learned",
}

# (label, half-width of the increment of L [m], half-width of the increment of theta [deg])
RANDOM_RANGES = (
    ("±0.3 m, ±0°", 0.3, 0.0),
    ("±0.3 m, ±20°", 0.3, 20.0),
    ("±0.7 m, ±0°", 0.7, 0.0),
    ("±0.7 m, ±20°", 0.7, 20.0),
)
RANDOM_GAMMA_MODES = ("fixed", "linear", "heuristic")

PAPER_RANDOM = {
    "fixed": ((0.11, 0.06), (0.14, 0.08), (0.19, 0.12), (0.23, 0.13)),
    "linear": ((0.12, 0.06), (0.15, 0.09), (0.18, 0.13), (0.22, 0.14)),
    "heuristic": ((0.09, 0.05), (0.14, 0.10), (0.17, 0.09), (0.17, 0.10)),
}
"""Mean and std of the step error [m] in simulation, per gamma mode, in ``RANDOM_RANGES`` order."""

PAPER_HARDWARE = {0.3: (0.32, 0.03), 0.5: (0.46, 0.04), 0.8: (0.62, 0.06)}
"""Measured same-side step length [m] (mean, std over 50 steps) on the robot, per commanded length."""

SEQUENCE_LEFT = (0.1, 0.5, 0.7, 0.4)
SEQUENCE_RIGHT = (0.3, 0.7, 0.5, 0.2)
"""The paper's varying sequence of step lengths [m], walked forward, starting with the left foot."""

HIT_THRESHOLD = 0.1
"""A step error below this [m] counts as reaching the target (the paper's constant-command figure)."""


def polar(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Commands (L, theta) of Cartesian same-side offsets (x forward, y left), shape (..., 2)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return np.stack([np.hypot(x, y), np.arctan2(y, x)], axis=-1)


def grid_axes(x_min: float, x_max: float, y_max: float, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres along X (forward) and Y (left, symmetric about 0)."""
    if spacing <= 0:
        raise ValueError(f"grid spacing must be positive, got {spacing}")
    xs = np.round(np.arange(x_min, x_max + 0.5 * spacing, spacing), 6)
    ny = int(round(y_max / spacing))
    ys = np.round(np.arange(-ny, ny + 1) * spacing, 6)
    return xs, ys


def touchdown_foot(slot: int) -> int:
    """The foot of the ``slot``-th touchdown after a reset: the right foot lands first (phase 1/2)."""
    return RIGHT if slot % 2 == 0 else LEFT


def ramp_tables(commands: np.ndarray, ramp_steps: int) -> np.ndarray:
    """(N, 2, S, 2) sequence tables that walk each world's feet from stepping in place up to its
    command in ``ramp_steps`` equal steps of L per foot, then hold it.

    Starting from a large command at once asks a standing robot for a long first stride; the ramp
    gets it there the way an operator would. The first touchdown of either foot measured against
    the full command is that foot's touchdown number ``ramp_steps``.
    """
    commands = np.asarray(commands, dtype=np.float32).reshape(-1, 2)
    fractions = np.arange(1, ramp_steps + 1) / ramp_steps if ramp_steps > 0 else np.ones(1)
    table = np.zeros((len(commands), 2, len(fractions), 2), np.float32)
    table[..., 0] = commands[:, None, None, 0] * fractions[None, None, :]
    table[..., 1] = commands[:, None, None, 1]
    return table


def first_full_index(ramp_steps: int) -> int:
    """Per-foot touchdown index of the first touchdown measured against the full command of
    ``ramp_tables`` (the reset's in-place target comes first when there is a ramp)."""
    return ramp_steps


def step_schedule(steps: list[tuple[int, tuple[float, float]]], lead_in: int) -> tuple[np.ndarray, list[int]]:
    """Per-foot sequence tables (2, S, 2) that make the listed (foot, command) steps land on
    consecutive touchdowns after ``lead_in`` gait cycles of stepping in place, and step in place
    again afterwards. Returns the tables and each step's touchdown slot.

    Touchdowns alternate right, left, right, ... (slot 0 is the right foot's first); the target of
    slot s is issued at slot s - 2, the same foot's previous touchdown, from that foot's table entry
    s // 2 - 1. Consecutive listed steps must alternate feet.
    """
    if not steps:
        raise ValueError("a schedule needs at least one step")
    for (a, _), (b, _) in zip(steps, steps[1:]):
        if a == b:
            raise ValueError("consecutive steps of a schedule must alternate feet")
    first = max(2, 2 * lead_in)
    if touchdown_foot(first) != steps[0][0]:
        first += 1
    slots = [first + i for i in range(len(steps))]
    length = slots[-1] // 2 + 1
    if length > SEQUENCE_CAPACITY:
        raise ValueError(f"schedule needs {length} table entries; the environment holds {SEQUENCE_CAPACITY}")
    table = np.zeros((2, length, 2), np.float32)
    for slot, (foot, command) in zip(slots, steps):
        table[foot, slot // 2 - 1] = command
    return table, slots


def paper_sequence_steps(left=SEQUENCE_LEFT, right=SEQUENCE_RIGHT) -> list[tuple[int, tuple[float, float]]]:
    """The varying sequence as alternating forward steps, left foot first."""
    steps = []
    for lo, ro in zip(left, right):
        steps += [(LEFT, (float(lo), 0.0)), (RIGHT, (float(ro), 0.0))]
    return steps


def maneuver_steps(direction_deg: float, length: float, count: int) -> list[tuple[int, tuple[float, float]]]:
    """A one- or two-step maneuver: the foot on the side of the motion steps ``length`` metres in the
    direction; with two steps the other foot follows by the same offset, so the feet end level."""
    theta = math.radians(direction_deg)
    lead = RIGHT if math.sin(theta) < -1e-9 else LEFT
    steps = [(lead, (length, theta))]
    if count >= 2:
        steps.append((1 - lead, (length, theta)))
    return steps


def maneuver_directions(count: int) -> list[float]:
    """``count`` directions evenly spaced from straight ahead [deg], in (-180, 180]."""
    out = []
    for k in range(count):
        d = 360.0 * k / count
        out.append(d - 360.0 if d > 180.0 else d)
    return out
