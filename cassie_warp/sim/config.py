"""Simulation settings, stated explicitly: Newton's SolverMuJoCo defaults differ from MuJoCo's."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from cassie_warp.mjcf.build import MODEL_XML

INTEGRATORS = ("euler", "implicitfast", "implicit", "rk4")
SOLVERS = ("newton", "cg")
CONES = ("pyramidal", "elliptic")


@dataclass
class SimCfg:
    physics_dt: float = 0.0005
    """Physics timestep [s]. Cassie's reference simulator runs at 2 kHz."""
    policy_dt: float = 0.025
    """Policy period [s]; must be a whole number of physics steps (40 Hz policy: 50 steps at 2 kHz)."""
    integrator: str = "euler"
    """MuJoCo integrator: euler (MuJoCo's default and the reference's), implicitfast, implicit or rk4."""
    solver: str = "newton"
    """Constraint solver: newton or cg (MuJoCo Warp has no PGS)."""
    iterations: int = 100
    """Constraint solver iterations (MuJoCo's default 100)."""
    ls_iterations: int = 50
    """Line-search iterations (MuJoCo's default 50)."""
    tolerance: float = 1e-8
    """Solver early-termination tolerance (MuJoCo's default 1e-8)."""
    ls_tolerance: float = 0.01
    """Line-search tolerance (MuJoCo's default 0.01)."""
    cone: str = "pyramidal"
    """Friction cone, pyramidal as in the reference model."""
    impratio: float = 1.0
    """Frictional-to-normal impedance ratio (MuJoCo's default)."""
    njmax: int = 80
    """Constraint rows per world: 12 loop-closure rows, joint limits, and 4 rows per contact."""
    nconmax: int = 24
    """Contacts per world (two feet, self-contacts between the legs, and a fall's extra contacts)."""
    model_xml: Path = field(default_factory=lambda: MODEL_XML)
    """The robot's MJCF."""
    test_stand: bool = False
    """Weld the pelvis to the world at its initial pose (a test stand) instead of letting it fly."""
    terrain_tiles: int = 0
    """Uneven ground: a square grid of this many tiles per side (0: flat floor only). Each world's
    tile heights are set with ``CassieSim.set_terrain_heights``."""
    terrain_tile_size: float = 0.4
    """Edge length of a terrain tile [m]."""
    terrain_keep_clear: float = 0.5
    """Tiles whose centre is closer than this to the origin [m] are left out (the robot starts there)."""
    torque_delay_max: int = 8
    """Depth of the torque delay line [physics steps]: it holds the commands of the last
    ``torque_delay_max + 1`` steps, and a world's (fractional) delay is at most this."""
    torque_speed_limit: bool = False
    """Limit each motor's torque by its torque-speed curve (full torque to half the no-load speed, zero at it)."""
    use_cuda_graph: bool = True
    """On CUDA, capture the whole substep loop in one graph."""

    @property
    def substeps(self) -> int:
        return int(round(self.policy_dt / self.physics_dt))

    def delay_line_steps(self, delay: float) -> int:
        """The ``torque_delay_max`` that a delay of ``delay`` seconds needs at this timestep.

        A fractional delay of k + f steps blends the commands k and k + 1 steps old, so the line
        must reach ceil(delay / physics_dt); the tolerance keeps 4 ms at 0.5 ms at 8 steps, not 9.
        """
        return max(0, math.ceil(delay / self.physics_dt - 1e-9))

    def validate(self) -> None:
        """Raise ValueError on values the simulator cannot honour."""
        if not self.physics_dt > 0 or not self.policy_dt > 0:
            raise ValueError(f"physics_dt and policy_dt must be positive, got {self.physics_dt}, {self.policy_dt}")
        n = self.policy_dt / self.physics_dt
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ValueError(
                f"policy_dt={self.policy_dt} is not a whole number of physics steps of {self.physics_dt}"
            )
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {self.integrator!r}; choose one of {INTEGRATORS}")
        if self.solver not in SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}; choose one of {SOLVERS}")
        if self.cone not in CONES:
            raise ValueError(f"unknown cone {self.cone!r}; choose one of {CONES}")
        for name in ("iterations", "ls_iterations", "njmax", "nconmax"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.terrain_tiles < 0 or self.terrain_tile_size <= 0:
            raise ValueError("terrain_tiles must be >= 0 and terrain_tile_size positive")
        if self.torque_delay_max < 0:
            raise ValueError(f"torque_delay_max must be >= 0, got {self.torque_delay_max}")
        if not Path(self.model_xml).is_file():
            raise FileNotFoundError(f"model file not found: {self.model_xml}")
