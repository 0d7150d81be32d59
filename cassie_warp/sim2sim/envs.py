"""The footstep environment on C MuJoCo, built from the same ``EnvCfg`` as the Newton one.

``MujocoFootstepEnv`` is ``CassieFootstepEnv`` with its simulator swapped: actions -> PD setpoints,
the clock and command stage, rewards and terminations, resets and observations are the parent's
methods launching the parent's Warp kernels with the parent's parameter structs, on Warp's CPU
device. Only the physics differs, so any difference between the two is the simulators'.
"""

from __future__ import annotations

import copy
import math

import mujoco

import cassie_warp.env as env_module
from cassie_warp.config import EnvCfg
from cassie_warp.env import CassieFootstepEnv
from cassie_warp.sim2sim.mujoco_sim import MujocoCassieSim, MujocoOptions

BACKENDS = ("newton", "mujoco")


class MujocoFootstepEnv(CassieFootstepEnv):
    """N Cassies in C MuJoCo behind the footstep environment's VecEnv interface (CPU only)."""

    def __init__(self, cfg: EnvCfg, options: MujocoOptions | None = None):
        self.mujoco_options = options or MujocoOptions()
        self.mujoco_options.validate()
        cfg = copy.deepcopy(cfg)
        cfg.sim = self.mujoco_options.sim_cfg(cfg.sim)
        # A finer timestep needs a longer delay line for the same randomized delay in seconds.
        longest = math.ceil(cfg.randomization.torque_delay[1] / cfg.sim.physics_dt - 1e-9)
        cfg.sim.torque_delay_max = max(cfg.sim.torque_delay_max, longest)
        # The parent builds its simulator through this module-level name; swap it only while the
        # parent's constructor runs.
        original = env_module.CassieSim
        env_module.CassieSim = self._make_sim
        try:
            super().__init__(cfg, device="cpu")
        finally:
            env_module.CassieSim = original
        self._check_sim()

    def _make_sim(self, sim_cfg, num_worlds: int, device) -> MujocoCassieSim:
        return MujocoCassieSim(sim_cfg, num_worlds, self.mujoco_options)

    def _check_sim(self) -> None:
        if not isinstance(self.sim, MujocoCassieSim):
            raise TypeError("CassieFootstepEnv no longer builds its simulator through cassie_warp.env.CassieSim")

    def _mj_body_id(self, name: str) -> int:
        self._check_sim()
        return mujoco.mj_name2id(self.sim.model, mujoco.mjtObj.mjOBJ_BODY, name)


def make_env(backend: str, cfg: EnvCfg, device: str | None = None, options: MujocoOptions | None = None):
    """A footstep environment on ``backend`` (newton on ``device``, or mujoco on the CPU)."""
    if backend == "newton":
        return CassieFootstepEnv(cfg, device=device)
    if backend == "mujoco":
        return MujocoFootstepEnv(cfg, options)
    raise ValueError(f"unknown backend {backend!r}; choose one of {BACKENDS}")


def use_clean_start(env: CassieFootstepEnv) -> None:
    """Start every later episode from the standing pose at rest, facing +x (yaw 0).

    The reset kernel's hip-joint and pelvis-velocity noise are switched off, and with
    ``free_base = 0`` it keeps the standing pose's pelvis pose (zero yaw) instead of drawing a yaw.
    Driven command modes already start at phase 0 with the per-world command buffer.
    """
    rp = env.reset_params
    rp.joint_noise = 0.0
    rp.pelvis_vel_noise = 0.0
    rp.free_base = 0
    env.reset_params = rp
