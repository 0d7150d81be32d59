"""The footstep commands a play run walks, made from the evaluation's patterns and command modes.

A command is (L, theta): the offset from a foot's touchdown to that foot's next target, relative to
the heading, theta > 0 to the left (``cassie_warp.kernels.commands``).

  constant  one command, reached through the evaluation's ramp from stepping in place
  sequence  the paper's varying sequence of step lengths, after stepping in place
  random    the environment's random-increment sampler with one of the paper's ranges
  file      steps listed in a JSON or CSV file, the feet alternating, left first
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cassie_warp.evaluation.experiments import random_test_commands
from cassie_warp.evaluation.protocol import (
    LEFT,
    RANDOM_RANGES,
    RIGHT,
    SEQUENCE_LEFT,
    SEQUENCE_RIGHT,
    paper_sequence_steps,
    ramp_tables,
    step_schedule,
)

PATTERNS = ("constant", "sequence", "random", "file")
RAMP_STEPS = 3
"""Steps per foot from stepping in place up to a constant command (the evaluation's)."""
LEAD_IN = 2
"""Gait cycles of stepping in place before a listed sequence starts."""
TAIL = 2
"""Touchdowns per foot of stepping in place after a listed sequence, before its run ends."""
MAX_LENGTH = 1.5
"""Longest step length accepted [m]: training commands reach 0.8 m."""


@dataclass
class Plan:
    """How a pattern drives the environment."""

    label: str
    commands: dict
    """CommandCfg fields (``runner.make_env_cfg``'s keywords)."""
    first: tuple[float, float]
    """Every world's constant command: the first command of the driven modes."""
    table: np.ndarray | None = None
    """(2 feet, S, 2) per-foot command table of the sequence mode."""
    touchdowns: int | None = None
    """Touchdowns (both feet) by which a listed sequence is over; None: no end."""

    def apply(self, env) -> None:
        """Load the commands into every world and restart them."""
        n = env.num_envs
        env.set_constant_commands(np.tile(np.asarray(self.first, np.float32), (n, 1)))
        if self.table is not None:
            env.set_sequence_commands(np.broadcast_to(self.table, (n, *self.table.shape)))
        env.reset()


def check_command(length: float, angle_deg: float, where: str) -> None:
    if not (math.isfinite(length) and 0.0 <= length <= MAX_LENGTH):
        raise ValueError(f"{where}: step length must be in [0, {MAX_LENGTH}] m, got {length}")
    if not (math.isfinite(angle_deg) and -180.0 <= angle_deg <= 180.0):
        raise ValueError(f"{where}: step angle must be in [-180, 180] deg, got {angle_deg}")


def constant(length: float, angle_deg: float) -> Plan:
    check_command(length, angle_deg, "--length/--angle")
    table = ramp_tables([[length, math.radians(angle_deg)]], RAMP_STEPS)[0]
    label = f"constant L = {length:.2f} m, theta = {angle_deg:g} deg"
    return Plan(label, {"mode": "sequence", "gamma_mode": "fixed"}, (0.0, 0.0), table)


def schedule(steps: list[tuple[int, tuple[float, float]]], label: str) -> Plan:
    """Listed (foot, command) steps on consecutive touchdowns after stepping in place."""
    table, slots = step_schedule(steps, LEAD_IN)
    plan = Plan(label, {"mode": "sequence", "gamma_mode": "fixed"}, (0.0, 0.0), table)
    plan.touchdowns = slots[-1] + 1 + 2 * TAIL
    return plan


def sequence() -> Plan:
    lengths = " ".join(f"{a:g}/{b:g}" for a, b in zip(SEQUENCE_LEFT, SEQUENCE_RIGHT))
    return schedule(paper_sequence_steps(), f"the paper's varying sequence (left/right {lengths} m)")


def random_increments(range_index: int) -> Plan:
    if not 0 <= range_index < len(RANDOM_RANGES):
        ranges = ", ".join(f"{i}: {r[0]}" for i, r in enumerate(RANDOM_RANGES))
        raise ValueError(f"--random-range must be one of {ranges}; got {range_index}")
    label = f"random increments {RANDOM_RANGES[range_index][0]}"
    return Plan(label, random_test_commands("fixed", range_index), (0.0, 0.0))


def from_file(path: Path) -> Plan:
    steps = read_steps(path)
    feet = [LEFT if i % 2 == 0 else RIGHT for i in range(len(steps))]
    return schedule(list(zip(feet, steps)), f"{len(steps)} steps from {path}")


def read_steps(path: str | Path) -> list[tuple[float, float]]:
    """(L [m], theta [rad]) of each step listed in ``path``, which gives theta in degrees.

    JSON: a list of [L, theta] pairs. CSV: one step per row, L then theta; a header row, blank
    rows and rows starting with # are skipped."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".csv"):
        raise ValueError(f"--steps-file must end in .json or .csv, got {path}")
    with open(path, newline="") as f:
        if suffix == ".json":
            try:
                rows = json.load(f)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path} is not valid JSON: {exc}") from None
            if not isinstance(rows, list):
                raise ValueError(f"{path}: expected a list of [L, theta] pairs, got {type(rows).__name__}")
            numbered = [(i + 1, row) for i, row in enumerate(rows)]
        else:
            numbered = [
                (i + 1, row)
                for i, row in enumerate(csv.reader(f))
                if row and "".join(row).strip() and not row[0].lstrip().startswith("#")
            ]
            if numbered and not _numeric(numbered[0][1]):
                numbered = numbered[1:]
    what = "entry" if suffix == ".json" else "row"
    steps = []
    for number, row in numbered:
        if not (isinstance(row, (list, tuple)) and len(row) == 2 and _numeric(row)):
            raise ValueError(f"{path} {what} {number}: expected L, theta (two numbers), got {row!r}")
        length, angle = (float(v) for v in row)
        check_command(length, angle, f"{path} {what} {number}")
        steps.append((length, math.radians(angle)))
    if not steps:
        raise ValueError(f"{path} lists no steps")
    return steps


def _numeric(row) -> bool:
    try:
        [float(v) for v in row]
    except (TypeError, ValueError):
        return False
    return not any(isinstance(v, bool) for v in row)
