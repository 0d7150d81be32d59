"""The physics layer: N replicated Cassies under joint PD, behind one interface (``Simulator``).

Two backends implement it: Newton's MuJoCo Warp (``newton``: any Warp device, CUDA graphs on a
GPU) and C MuJoCo on a thread pool (``mujoco``: the CPU). ``BACKENDS`` names them for command
lines; the environment takes a name, a ``Backend`` or a plain factory.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cassie_warp.sim.config import SimCfg
from cassie_warp.sim.interface import Simulator
from cassie_warp.sim.mujoco import MujocoCassieSim, MujocoOptions, mujoco_env_cfg, torch_threads_beside
from cassie_warp.sim.newton import CassieSim, build_model


@dataclass(frozen=True)
class Backend:
    """How to build one kind of simulator for the environment."""

    name: str
    build: Callable[..., Simulator]
    """``build(sim_cfg, num_worlds, device, options) -> Simulator``."""
    env_cfg: Callable = lambda cfg, options: cfg
    """``env_cfg(cfg, options)``: the environment configuration this backend actually runs."""
    device: str | None = None
    """The only device it runs on (None: any Warp device)."""


NEWTON = Backend("newton", build=lambda cfg, n, device, options: CassieSim(cfg, n, device))
MUJOCO = Backend(
    "mujoco", build=lambda cfg, n, device, options: MujocoCassieSim(cfg, n, options), env_cfg=mujoco_env_cfg, device="cpu"
)
BACKENDS = {b.name: b for b in (NEWTON, MUJOCO)}


def backend(spec: str | Backend | Callable) -> Backend:
    """A backend from its name, itself, or a factory ``(sim_cfg, num_worlds, device) -> Simulator``."""
    if isinstance(spec, Backend):
        return spec
    if isinstance(spec, str):
        if spec not in BACKENDS:
            raise ValueError(f"unknown backend {spec!r}; choose one of {tuple(BACKENDS)}")
        return BACKENDS[spec]
    return Backend(getattr(spec, "__name__", "custom"), build=lambda cfg, n, device, options: spec(cfg, n, device))


__all__ = [
    "BACKENDS",
    "MUJOCO",
    "NEWTON",
    "Backend",
    "CassieSim",
    "MujocoCassieSim",
    "MujocoOptions",
    "SimCfg",
    "Simulator",
    "backend",
    "build_model",
    "torch_threads_beside",
]
