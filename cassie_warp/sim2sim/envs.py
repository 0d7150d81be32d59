"""The footstep environment on C MuJoCo, built from the same ``EnvCfg`` as the Newton one.

``MujocoFootstepEnv`` is ``CassieFootstepEnv`` with its simulator swapped: actions -> PD setpoints,
the clock and command stage, rewards and terminations, resets and observations are the parent's
methods launching the parent's Warp kernels with the parent's parameter structs, on Warp's CPU
device. Only the physics differs, so any difference between the two is the simulators'.
"""

from __future__ import annotations

import copy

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
        longest = cfg.sim.delay_line_steps(cfg.randomization.torque_delay[1])
        cfg.sim.torque_delay_max = max(cfg.sim.torque_delay_max, longest)
        super().__init__(cfg, device="cpu", sim_factory=self._make_sim)

    def _make_sim(self, sim_cfg, num_worlds: int, device) -> MujocoCassieSim:
        return MujocoCassieSim(sim_cfg, num_worlds, self.mujoco_options)


def torch_threads_beside(pool_threads: int) -> int:
    """Torch's intra-op threads for a CPU run whose MuJoCo pool has ``pool_threads``: half of them.

    Torch's OpenMP workers spin for a while after each policy evaluation and then contend with
    MuJoCo's pool; on 2 shared cores one torch thread trained faster than two (docs/cpu_training.md).
    """
    return max(1, pool_threads // 2)


def make_env(backend: str, cfg: EnvCfg, device: str | None = None, options: MujocoOptions | None = None):
    """A footstep environment on ``backend`` (newton on ``device``, or mujoco on the CPU)."""
    if backend == "newton":
        return CassieFootstepEnv(cfg, device=device)
    if backend == "mujoco":
        return MujocoFootstepEnv(cfg, options)
    raise ValueError(f"unknown backend {backend!r}; choose one of {BACKENDS}")


def clean_start(cfg: EnvCfg) -> EnvCfg:
    """Start every episode from the standing pose at rest, facing +x: no hip-joint or pelvis
    velocity noise and zero yaw. Driven command modes already start at phase 0."""
    cfg.randomization.init_joint_noise = 0.0
    cfg.randomization.init_pelvis_vel = 0.0
    cfg.randomization.init_yaw = (0.0, 0.0)
    return cfg
