"""Cassie in C MuJoCo behind the ``Simulator`` interface, so that the environment's own Warp
pipeline drives it unchanged: the CPU backend, and the plain-MuJoCo side of sim-to-sim checks.

The robots are a ``mujoco.batch.Batch`` (one MjData each, stepped on a thread pool). Every physics
step runs the simulator's PD kernel (``cassie_warp.sim.kernels.pd_control``) on Warp's CPU device
against float32 mirrors of qpos/qvel, exactly as ``CassieSim`` does against MuJoCo Warp's data.
Foot contact forces and foot speeds, summed over a policy step's physics steps as ``CassieSim``
sums them, come from sensors added to the model: a contact sensor between each foot and the world
body (the floor and any terrain) and a velocimeter at each foot-centre site.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
from types import SimpleNamespace

import mujoco
import numpy as np
import warp as wp
from mujoco import batch as mj_batch

from cassie_warp import robot
from cassie_warp.sim import kernels
from cassie_warp.sim.config import SimCfg
from cassie_warp.sim.interface import allocate_interface, model_source

MJ_SOLVERS = {
    "newton": mujoco.mjtSolver.mjSOL_NEWTON,
    "pgs": mujoco.mjtSolver.mjSOL_PGS,
    "cg": mujoco.mjtSolver.mjSOL_CG,
}
MJ_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
MJ_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
PGS_ITERATIONS = 50
"""Iterations of the original Cassie simulator's PGS solver."""
# Contacts reported per foot sensor; a capsule on a plane makes at most two.
_CONTACT_SLOTS = 4
# The model fields that the environment's reset kernel randomizes, as MuJoCo Warp names them.
DYNAMICS_FIELDS = ("body_mass", "body_inertia", "body_ipos", "dof_damping", "geom_friction")
_VEL = mujoco.mjtStage.mjSTAGE_VEL


@dataclass
class MujocoOptions:
    """C MuJoCo's physics; ``None`` follows the environment's ``SimCfg``."""

    solver: str = "newton"
    """Constraint solver: newton (what Newton's SolverMuJoCo runs), pgs (the original Cassie
    simulator's) or cg."""
    iterations: int | None = None
    """Solver iterations (default: the SimCfg's; PGS: 50 as in the original simulator)."""
    ls_iterations: int | None = None
    """Line-search iterations (default: the SimCfg's)."""
    timestep: float | None = None
    """Physics timestep [s] (default: the SimCfg's); must divide the policy period."""
    integrator: str | None = None
    """euler, implicitfast, implicit or rk4 (default: the SimCfg's)."""
    friction_scale: float = 1.0
    """Factor on every geom's sliding friction (the floor's and the feet's)."""
    added_mass: float = 0.0
    """Payload [kg] added to the pelvis, its inertia growing in proportion."""
    torque_delay: float | None = None
    """Torque delay [s] of every robot, fractional in physics steps where it falls between them
    (default: what the environment's reset draws)."""
    torque_speed_limit: bool | None = None
    """Motor torque-speed limit (default: the SimCfg's)."""
    threads: int = 0
    """Threads stepping the robots (0: every CPU)."""

    def validate(self) -> None:
        if self.solver not in MJ_SOLVERS:
            raise ValueError(f"unknown MuJoCo solver {self.solver!r}; choose one of {tuple(MJ_SOLVERS)}")
        if self.integrator is not None and self.integrator not in MJ_INTEGRATORS:
            raise ValueError(f"unknown integrator {self.integrator!r}; choose one of {tuple(MJ_INTEGRATORS)}")
        for name in ("iterations", "ls_iterations"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"{name} must be at least 1, got {v}")
        if self.timestep is not None and not self.timestep > 0:
            raise ValueError(f"timestep must be positive, got {self.timestep}")
        if not self.friction_scale > 0:
            raise ValueError(f"friction_scale must be positive, got {self.friction_scale}")
        if self.added_mass < 0:
            raise ValueError(f"added_mass must be non-negative, got {self.added_mass}")
        if self.torque_delay is not None and not 0 <= self.torque_delay <= 0.05:
            raise ValueError(f"torque_delay is in seconds and must be in [0, 0.05], got {self.torque_delay}")

    def sim_cfg(self, base: SimCfg) -> SimCfg:
        """The SimCfg that the environment's kernels see: its timestep decides substeps and delays."""
        cfg = replace(base)
        if self.timestep is not None:
            cfg.physics_dt = self.timestep
        if self.integrator is not None:
            cfg.integrator = self.integrator
        if self.torque_speed_limit is not None:
            cfg.torque_speed_limit = self.torque_speed_limit
        if self.torque_delay is not None:
            cfg.torque_delay_max = max(cfg.torque_delay_max, cfg.delay_line_steps(self.torque_delay))
        return cfg

    def resolved(self, cfg: SimCfg) -> dict:
        """Every physics setting as it is applied, for reports."""
        iterations = self.iterations or (PGS_ITERATIONS if self.solver == "pgs" else cfg.iterations)
        return {
            "solver": self.solver,
            "iterations": iterations,
            "ls_iterations": self.ls_iterations or cfg.ls_iterations,
            "timestep": cfg.physics_dt,
            "integrator": cfg.integrator,
            "cone": cfg.cone,
            "friction_scale": self.friction_scale,
            "added_mass": self.added_mass,
            "torque_delay": self.torque_delay,
            "torque_speed_limit": bool(cfg.torque_speed_limit),
        }


def _add_foot_sensors(spec: mujoco.MjSpec) -> None:
    for side in robot.SIDES:
        s = spec.add_sensor(name=f"{side}_foot_ground_contact", type=mujoco.mjtSensor.mjSENS_CONTACT)
        s.objtype, s.objname = mujoco.mjtObj.mjOBJ_BODY, f"{side}_foot"
        s.reftype, s.refname = mujoco.mjtObj.mjOBJ_BODY, "world"
        # data = found | force (contact frame: the first component is the normal), no reduction.
        s.intprm[0], s.intprm[1], s.intprm[2] = 1 | 2, 0, _CONTACT_SLOTS
        v = spec.add_sensor(name=f"{side}_foot_velocity", type=mujoco.mjtSensor.mjSENS_VELOCIMETER)
        v.objtype, v.objname = mujoco.mjtObj.mjOBJ_SITE, f"{side}_foot_center"


def build_mj_model(cfg: SimCfg, options: MujocoOptions) -> mujoco.MjModel:
    """Our MJCF (test stand and terrain as the SimCfg asks) with C MuJoCo's physics options.

    ``cfg`` is already ``options.sim_cfg(...)``: its timestep and integrator are the ones to use.
    """
    source, _ = model_source(cfg)
    spec = mujoco.MjSpec.from_string(source) if source.lstrip().startswith("<") else mujoco.MjSpec.from_file(source)
    _add_foot_sensors(spec)
    m = spec.compile()
    m.opt.timestep = cfg.physics_dt
    m.opt.integrator = MJ_INTEGRATORS[cfg.integrator]
    m.opt.solver = MJ_SOLVERS[options.solver]
    res = options.resolved(cfg)
    m.opt.iterations, m.opt.ls_iterations = res["iterations"], res["ls_iterations"]
    m.opt.tolerance, m.opt.ls_tolerance = cfg.tolerance, cfg.ls_tolerance
    m.opt.cone = MJ_CONES[cfg.cone]
    m.opt.impratio = cfg.impratio
    # Newton's SolverMuJoCo disables multi-point CCD; C MuJoCo's auto-reset would silently put a
    # diverged robot back at qpos0, where MuJoCo Warp lets the state go non-finite (a detected fall).
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD) | int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    m.geom_friction[:, 0] *= options.friction_scale
    if options.added_mass > 0:
        pelvis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.PELVIS_BODY)
        scale = (m.body_mass[pelvis] + options.added_mass) / m.body_mass[pelvis]
        m.body_mass[pelvis] *= scale
        m.body_inertia[pelvis] *= scale
        mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def check_foot_sites(m: mujoco.MjModel) -> list[int]:
    """The foot-centre sites, checked to be ``robot.FOOT_CENTER`` on the foot bodies (CassieSim's
    foot position: that point of each foot body)."""
    sites = []
    for side, body in zip(robot.SIDES, robot.FOOT_BODIES):
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_foot_center")
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        if sid < 0 or m.site_bodyid[sid] != bid or not np.allclose(m.site_pos[sid], robot.FOOT_CENTER, atol=1e-9):
            raise ValueError(f"site {side}_foot_center is not robot.FOOT_CENTER on body {body}")
        sites.append(sid)
    return sites


class MujocoCassieSim:
    """N Cassies in C MuJoCo with the ``Simulator`` buffers, stepping and reset semantics.

    Buffers are Warp CPU arrays (``cassie_warp.sim.interface.Simulator``); ``qpos`` and
    ``qvel`` are float32 mirrors of the MuJoCo state, refreshed after every physics step.
    ``solver.mjw_model`` holds per-world copies of the fields the environment's reset kernel
    randomizes; rows that differ from the model's are written to the batch at a reset.
    """

    def __init__(self, cfg: SimCfg, num_worlds: int, options: MujocoOptions | None = None):
        options = options or MujocoOptions()
        options.validate()
        cfg = options.sim_cfg(cfg)
        cfg.validate()
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be at least 1, got {num_worlds}")
        self.cfg, self.options, self.num_worlds = cfg, options, num_worlds
        self.device = wp.get_device("cpu")
        self.substeps = cfg.substeps
        self.model = build_mj_model(cfg, options)
        if (self.model.nq, self.model.nv, self.model.nu) != (robot.NQ, robot.NV, robot.NU):
            raise ValueError(f"model has nq, nv, nu = {self.model.nq}, {self.model.nv}, {self.model.nu}")
        self.foot_sites = check_foot_sites(self.model)
        self.batch = mj_batch.Batch(self.model, num_worlds, nthread=options.threads, persistent=True)
        self._bind()
        self.standing_qpos = robot.STANDING_QPOS.copy()
        if cfg.test_stand:
            self.standing_qpos[:7] = self.model.qpos0[:7]
        with wp.ScopedDevice(self.device):
            self._allocate()
        self.reset_qpos.assign(np.tile(self.standing_qpos, (num_worlds, 1)).astype(np.float32))
        self.world_mask.fill_(True)
        self.apply_reset()

    # ------------------------------------------------------------------ set-up
    def _bind(self) -> None:
        b, m = self.batch, self.model
        self._mj_qpos, self._mj_qvel, self._mj_ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self._site_xpos, self._site_xmat, self._sensordata = (
            b.bind("site_xpos"),
            b.bind("site_xmat"),
            b.bind("sensordata"),
        )
        adr = {m.sensor(i).name: int(m.sensor_adr[i]) for i in range(m.nsensor)}
        contact = [adr[f"{s}_foot_ground_contact"] for s in robot.SIDES]
        # Each contact slot is (found, normal, tangent 1, tangent 2); empty slots are zero.
        self._normal_cols = np.array([[a + 4 * k + 1 for k in range(_CONTACT_SLOTS)] for a in contact])
        self._vel_cols = np.array([[adr[f"{s}_foot_velocity"] + i for i in range(3)] for s in robot.SIDES])
        self._dynamics_nominal = {name: getattr(m, name).copy() for name in DYNAMICS_FIELDS}
        self._expanded: dict[str, np.ndarray] = {}

    def _allocate(self) -> None:
        n, nu, m = self.num_worlds, robot.NU, self.model
        allocate_interface(self, n, self.cfg.torque_delay_max)
        self.world_mask = wp.zeros(n, dtype=wp.bool)
        self.qpos = wp.zeros((n, robot.NQ), dtype=float)
        self.qvel = wp.zeros((n, robot.NV), dtype=float)
        self.ctrl = wp.zeros(n * nu, dtype=float)
        vec3 = {"body_inertia", "body_ipos", "geom_friction"}
        self.solver = SimpleNamespace(
            mj_model=m,
            mjw_model=SimpleNamespace(
                **{
                    name: wp.array(
                        np.tile(getattr(m, name), (n,) + (1,) * getattr(m, name).ndim).astype(np.float32),
                        dtype=wp.vec3 if name in vec3 else float,
                    )
                    for name in DYNAMICS_FIELDS
                },
                geom_bodyid=wp.array(m.geom_bodyid, dtype=int),
            ),
        )
        # CPU Warp arrays share memory with these views.
        self._np = {name: getattr(self, name).numpy() for name in (
            "qpos", "qvel", "ctrl", "foot_force", "foot_speed", "foot_pos", "foot_vel", "world_mask", "torque_delay",
            "delay_line", "joint_torque", "reset_qpos", "reset_qvel",
        )}  # fmt: skip
        self._pd = wp.launch(
            kernels.pd_control,
            dim=(n, nu),
            inputs=[
                wp.array(robot.MOTOR_QPOS, dtype=int),
                wp.array(robot.MOTOR_QVEL, dtype=int),
                wp.array(robot.GEAR, dtype=float),
                wp.array(robot.MOTOR_TORQUE_LIMIT, dtype=float),
                wp.array(robot.MOTOR_NO_LOAD_SPEED, dtype=float),
                int(self.cfg.torque_speed_limit),
                self.qpos,
                self.qvel,
                self.pd_target,
                self.kp,
                self.kd,
                self.torque_delay,
            ],
            outputs=[self.delay_line, self.ctrl, self.joint_torque],
            record_cmd=True,
        )

    # ------------------------------------------------------------------ accessors
    def mujoco_body_id(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)

    @property
    def physics_dt(self) -> float:
        return self.cfg.physics_dt

    def mj_qpos(self) -> np.ndarray:
        """(N, 35) float64 MuJoCo qpos (a live view: do not write)."""
        return self._mj_qpos

    # ------------------------------------------------------------------ stepping
    def _sync_state(self) -> None:
        self._sync_joints()
        self._sync_feet()

    def _sync_joints(self) -> None:
        self._np["qpos"][:] = self._mj_qpos
        self._np["qvel"][:] = self._mj_qvel

    def _sync_feet(self) -> None:
        a = self._np
        a["foot_pos"][:] = self._site_xpos[:, self.foot_sites]
        v_local = self._sensordata[:, self._vel_cols]
        a["foot_vel"][:] = np.einsum("nfij,nfj->nfi", self._site_xmat[:, self.foot_sites].reshape(-1, 2, 3, 3), v_local)

    def _physics_step(self) -> None:
        self._pd.launch()
        self._mj_ctrl[:] = self._np["ctrl"].reshape(self.num_worlds, robot.NU)
        # Computing the position and velocity stages at the new state makes the foot sites and
        # velocimeters current (as CassieSim's post-step foot kinematics); the contact sensors keep
        # the forces of the step just taken (as CassieSim's efc forces).
        self.batch.step(stage=_VEL)
        # The PD law reads the joints every step; the foot positions and world-frame velocities
        # are read only after the policy period (the foot-speed sum uses the velocimeters' norm).
        self._sync_joints()
        self._np["foot_force"] += self._sensordata[:, self._normal_cols].sum(axis=2)
        self._np["foot_speed"] += np.linalg.norm(self._sensordata[:, self._vel_cols], axis=2)

    def simulate(self) -> None:
        """One policy period of physics with the current ``pd_target``."""
        self._np["foot_force"][:] = 0.0
        self._np["foot_speed"][:] = 0.0
        for _ in range(self.substeps):
            self._physics_step()
        self._sync_feet()

    def step(self) -> None:
        self.simulate()

    # ------------------------------------------------------------------ resets
    def _write_dynamics(self, ids: np.ndarray) -> None:
        # As in the Newton environment, mj_setConst's derived constants keep their nominal values.
        for name in DYNAMICS_FIELDS:
            rows = (
                getattr(self.solver.mjw_model, name)
                .numpy()[ids]
                .reshape((len(ids),) + self._dynamics_nominal[name].shape)
            )
            if name not in self._expanded:
                if np.allclose(rows, self._dynamics_nominal[name].astype(np.float32)):
                    continue
                self._expanded[name] = self.batch.expand(name)
            self._expanded[name][ids] = rows

    def apply_reset(self) -> None:
        """Set the worlds selected by ``world_mask`` to ``reset_qpos``/``reset_qvel``, with a clear
        solver warm start, controls and delay line, as CassieSim.apply_reset."""
        a = self._np
        ids = np.flatnonzero(a["world_mask"])
        if len(ids):
            self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
            self._mj_qpos[ids] = a["reset_qpos"][ids]
            self._mj_qvel[ids] = a["reset_qvel"][ids]
            self._write_dynamics(ids)
            self.batch.forward(ids, stage=_VEL)
            if self.options.torque_delay is not None:
                a["torque_delay"][ids] = self.options.torque_delay / self.cfg.physics_dt
            for name in ("delay_line", "foot_force", "foot_speed", "joint_torque"):
                a[name][ids] = 0.0
        self._sync_state()

    def perturb_velocity(self, dqvel: np.ndarray) -> None:
        """Add ``dqvel`` (N, 32) to every world's qvel (a push), as CassieSim.perturb_velocity."""
        self._mj_qvel += np.asarray(dqvel, dtype=np.float64).reshape(self.num_worlds, robot.NV)
        self.batch.forward(stage=_VEL)
        self._sync_state()

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray | None = None, worlds=None) -> None:
        """Reset ``worlds`` (default all) to the given MuJoCo states, as CassieSim.set_state."""
        sel = np.zeros(self.num_worlds, dtype=bool)
        sel[np.arange(self.num_worlds) if worlds is None else np.asarray(worlds)] = True
        k = int(sel.sum())
        a = self._np
        a["reset_qpos"][sel] = np.broadcast_to(np.asarray(qpos, dtype=np.float32), (k, robot.NQ))
        a["reset_qvel"][sel] = (
            0.0 if qvel is None else np.broadcast_to(np.asarray(qvel, dtype=np.float32), (k, robot.NV))
        )
        a["world_mask"][:] = sel
        self.apply_reset()


def mujoco_env_cfg(cfg, options: MujocoOptions | None):
    """The environment configuration that C MuJoCo runs: a copy with the options' physics (their
    timestep decides substeps and delays) and a delay line long enough for the randomized delay."""
    cfg = copy.deepcopy(cfg)
    cfg.sim = (options or MujocoOptions()).sim_cfg(cfg.sim)
    # A finer timestep needs a longer delay line for the same randomized delay in seconds.
    longest = cfg.sim.delay_line_steps(cfg.randomization.torque_delay[1])
    cfg.sim.torque_delay_max = max(cfg.sim.torque_delay_max, longest)
    return cfg


def torch_threads_beside(pool_threads: int) -> int:
    """Torch's intra-op threads for a CPU run whose MuJoCo pool has ``pool_threads``: half of them.

    Torch's OpenMP workers spin for a while after each policy evaluation and then contend with
    MuJoCo's pool; on 2 shared cores one torch thread trained faster than two (docs/cpu_training.md).
    """
    return max(1, pool_threads // 2)
