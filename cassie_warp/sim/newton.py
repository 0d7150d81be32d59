"""N replicated Cassies in Newton's SolverMuJoCo (MuJoCo Warp), under joint PD at the physics rate.

The canonical state is MuJoCo's: ``qpos`` (N, 35) and ``qvel`` (N, 32) as laid out in
``robot.py``, read straight from MuJoCo Warp's data after each step, so that one observation
function serves this simulator and plain C MuJoCo alike. Newton's double-buffered states carry
the same state between steps and give body poses and velocities.
"""

from __future__ import annotations

import numpy as np
import warp as wp

import newton
from mujoco_warp import OverflowType
from cassie_warp import robot
from cassie_warp.graph import GraphRunner
from cassie_warp.mjcf.build import TERRAIN_TILE_HALF_HEIGHT
from cassie_warp.sim import kernels
from cassie_warp.sim.config import SimCfg
from cassie_warp.sim.interface import allocate_interface, model_source


def _body_index(labels: list[str], name: str) -> int:
    hits = [i for i, label in enumerate(labels) if label.rsplit("/", 1)[-1] == name]
    if len(hits) != 1:
        raise ValueError(f"expected one body named {name!r} per world, found {len(hits)}")
    return hits[0]


def build_model(cfg: SimCfg, num_worlds: int, device: str) -> newton.Model:
    """Cassie replicated into ``num_worlds`` independent worlds (they never collide)."""
    cassie = newton.ModelBuilder()
    source, _ = model_source(cfg)
    # Keeping the loop closures as MuJoCo equalities (rather than Newton loop joints) keeps
    # Newton's coordinates identical to MuJoCo's 35/32 layout.
    cassie.add_mjcf(source, convert_mjc_equality_constraints=False, parse_mujoco_options=False)
    builder = newton.ModelBuilder()
    builder.replicate(cassie, num_worlds)
    return builder.finalize(device=device)


class CassieSim:
    """N Cassies in Newton's SolverMuJoCo (MuJoCo Warp): the ``Simulator`` interface on any Warp
    device, the substeps of a policy step captured as one CUDA graph on a GPU. Beyond it: Newton's
    ``body_q`` and ``set_terrain_heights`` for worlds built with terrain tiles."""

    def __init__(self, cfg: SimCfg, num_worlds: int, device: str | None = None):
        cfg.validate()
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be at least 1, got {num_worlds}")
        self.cfg = cfg
        self.num_worlds = num_worlds
        self.device = wp.get_device(device)
        self.substeps = cfg.substeps
        with wp.ScopedDevice(self.device):
            self.model = build_model(cfg, num_worlds, str(self.device))
            self.solver = newton.solvers.SolverMuJoCo(
                self.model,
                separate_worlds=True,
                solver=cfg.solver,
                integrator=cfg.integrator,
                cone=cfg.cone,
                iterations=cfg.iterations,
                ls_iterations=cfg.ls_iterations,
                tolerance=cfg.tolerance,
                ls_tolerance=cfg.ls_tolerance,
                impratio=cfg.impratio,
                njmax=cfg.njmax,
                nconmax=cfg.nconmax,
                kinematic_switchable_roots=False,
            )
            # A capped iteration count is a setting here, not an error: stop MuJoCo Warp from
            # printing a warning from every world that reaches it (thousands of lines per step).
            opt = self.solver.mjw_model.opt
            opt.warn_overflow = int(opt.warn_overflow) & ~int(OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS)
            self._check_layout()
            self.state_0 = self.model.state()
            self.state_1 = self.model.state()
            self.control = self.model.control()
            self._allocate()
            self.standing_qpos = robot.STANDING_QPOS.copy()
            if cfg.test_stand:
                # The stand's weld holds the pelvis at its qpos0 pose; starting elsewhere would
                # yank the robot there (0.5 m) in the first steps.
                self.standing_qpos[:7] = self.solver.mj_model.qpos0[:7]
            self.reset_qpos.assign(np.tile(self.standing_qpos, (num_worlds, 1)).astype(np.float32))
            self.reset_qvel.zero_()
            self.world_mask.fill_(True)
            self.apply_reset()
        self._runner = GraphRunner(self.simulate, self.device, cfg.use_cuda_graph)

    # ------------------------------------------------------------------ set-up
    def _check_layout(self) -> None:
        mjm = self.solver.mj_model
        if (mjm.nq, mjm.nv, mjm.nu) != (robot.NQ, robot.NV, robot.NU):
            raise ValueError(f"model has nq, nv, nu = {mjm.nq}, {mjm.nv}, {mjm.nu}; expected 35, 32, 10")
        labels = list(self.model.body_label)
        self.bodies_per_world = self.model.body_count // self.num_worlds
        template = labels[: self.bodies_per_world]
        self.pelvis_body = _body_index(template, robot.PELVIS_BODY)
        self.foot_bodies = [_body_index(template, name) for name in robot.FOOT_BODIES]
        names = [mjm.body(i).name for i in range(mjm.nbody)]
        mj_feet = [next(i for i, n in enumerate(names) if n.endswith("_" + f)) for f in robot.FOOT_BODIES]
        self.foot_geoms = [int(np.flatnonzero(mjm.geom_bodyid == b)[0]) for b in mj_feet]
        ground = np.flatnonzero(mjm.geom_bodyid == 0)
        # The floor comes first, then the terrain tiles in the order they were added.
        self.tile_geoms = ground[1:]
        if len(self.tile_geoms) and np.any(np.diff(self.tile_geoms) != 1):
            raise ValueError("terrain tiles are not contiguous in the compiled model")
        self._geom_bodyid = wp.array(mjm.geom_bodyid.astype(np.int32), dtype=int)

    def _allocate(self) -> None:
        n = self.num_worlds
        allocate_interface(self, n, self.cfg.torque_delay_max)
        # Newton's solver reset takes one extra entry for the global world; it stays False.
        self._solver_mask = wp.zeros(n + 1, dtype=wp.bool)
        self.world_mask = self._solver_mask[:n]
        self._motor_qpos = wp.array(robot.MOTOR_QPOS, dtype=int)
        self._motor_qvel = wp.array(robot.MOTOR_QVEL, dtype=int)
        self._gear = wp.array(robot.GEAR, dtype=float)
        self._torque_limit = wp.array(robot.MOTOR_TORQUE_LIMIT, dtype=float)
        self._no_load_speed = wp.array(robot.MOTOR_NO_LOAD_SPEED, dtype=float)
        self._foot_body = wp.array(self.foot_bodies, dtype=int)
        self._derived_rows = self._derived_row_views()

    # ------------------------------------------------------------------ accessors
    @property
    def qpos(self) -> wp.array:
        """(N, 35) MuJoCo qpos after the last step."""
        return self.solver.mjw_data.qpos

    @property
    def qvel(self) -> wp.array:
        """(N, 32) MuJoCo qvel after the last step (free joint: world linear, body angular)."""
        return self.solver.mjw_data.qvel

    @property
    def body_q(self) -> wp.array:
        """(N, bodies_per_world) body transforms (position, quaternion xyzw), Newton's layout."""
        return self.state_0.body_q.reshape((self.num_worlds, self.bodies_per_world))

    def mujoco_body_id(self, name: str) -> int:
        """Index of a body of ours in the MuJoCo model the solver runs (Newton prefixes names)."""
        mjm = self.solver.mj_model
        return next(i for i in range(mjm.nbody) if mjm.body(i).name.endswith("_" + name))

    @property
    def graph_captured(self) -> bool:
        """Whether ``step`` replays a captured CUDA graph."""
        return self._runner.graph is not None

    @property
    def physics_dt(self) -> float:
        return self.cfg.physics_dt

    # ------------------------------------------------------------------ stepping
    def _foot_kinematics(self) -> None:
        wp.launch(
            kernels.foot_kinematics,
            dim=(self.num_worlds, 2),
            inputs=[
                self.bodies_per_world,
                self._foot_body,
                self.model.body_com,
                wp.vec3(*robot.FOOT_CENTER),
                self.state_0.body_q,
                self.state_0.body_qd,
            ],
            outputs=[self.foot_pos, self.foot_vel],
        )

    def _physics_step(self) -> None:
        d = self.solver.mjw_data
        wp.launch(
            kernels.pd_control,
            dim=(self.num_worlds, robot.NU),
            inputs=[
                self._motor_qpos,
                self._motor_qvel,
                self._gear,
                self._torque_limit,
                self._no_load_speed,
                int(self.cfg.torque_speed_limit),
                d.qpos,
                d.qvel,
                self.pd_target,
                self.kp,
                self.kd,
                self.torque_delay,
            ],
            outputs=[self.delay_line, self.control.mujoco.ctrl, self.joint_torque],
        )
        self.solver.step(self.state_0, self.state_1, self.control, None, self.cfg.physics_dt)
        self.state_0, self.state_1 = self.state_1, self.state_0
        wp.launch(
            kernels.accumulate_foot_forces,
            dim=d.naconmax,
            inputs=[
                self.foot_geoms[0],
                self.foot_geoms[1],
                self._geom_bodyid,
                d.nacon,
                d.contact.geom,
                d.contact.dim,
                d.contact.worldid,
                d.contact.efc_address,
                d.efc.force,
            ],
            outputs=[self.foot_force],
        )
        self._foot_kinematics()
        wp.launch(kernels.accumulate_foot_speed, dim=(self.num_worlds, 2), inputs=[self.foot_vel], outputs=[self.foot_speed])

    def simulate(self) -> None:
        """One policy period of physics, without graph capture (callers may capture it)."""
        self.foot_force.zero_()
        self.foot_speed.zero_()
        for _ in range(self.substeps):
            self._physics_step()
        if self.substeps % 2 == 1:
            # Keep the result in the buffer a captured graph reads next time.
            self.state_1.assign(self.state_0)
            self.state_0, self.state_1 = self.state_1, self.state_0

    def step(self) -> None:
        """Advance one policy period (``substeps`` physics steps) with the current ``pd_target``."""
        self._runner()

    # ------------------------------------------------------------------ resets
    def apply_reset(self) -> None:
        """Set the worlds selected by ``world_mask`` to ``reset_qpos``/``reset_qvel``. Graph-safe."""
        d = self.solver.mjw_data
        n = self.num_worlds
        wp.launch(kernels.write_masked_rows, dim=(n, robot.NQ), inputs=[self.world_mask, self.reset_qpos], outputs=[d.qpos])
        wp.launch(kernels.write_masked_rows, dim=(n, robot.NV), inputs=[self.world_mask, self.reset_qvel], outputs=[d.qvel])
        # Pull MuJoCo's coordinates into Newton's state (unmasked worlds convert to what they
        # already hold), then clear the solver's warm start and inputs of the reset worlds.
        self.solver._update_newton_state(self.model, self.state_0, d, state_prev=self.state_0)
        self.solver.reset(self.state_0, world_mask=self._solver_mask, flags=0)
        wp.launch(
            kernels.clear_masked_delay_line,
            dim=self.delay_line.shape,
            inputs=[self.world_mask],
            outputs=[self.delay_line],
        )
        # The last policy step's sensor sums of a diverged world may hold non-finite values.
        for rows in (self.foot_force, self.foot_speed, self.joint_torque):
            wp.launch(kernels.clear_masked_rows, dim=rows.shape, inputs=[self.world_mask], outputs=[rows])
        # A diverged world leaves non-finite values in MuJoCo Warp's derived quantities, and the
        # next step reads some of them before renewing them: the reset world would diverge again.
        for rows in self._derived_rows:
            wp.launch(kernels.zero_nonfinite_masked_rows, dim=rows.shape, inputs=[self.world_mask], outputs=[rows])
        self._foot_kinematics()

    def _derived_row_views(self) -> list[wp.array]:
        """Float views, one row per world, of every per-world float array of MuJoCo Warp's data."""
        d, n, views = self.solver.mjw_data, self.num_worlds, []
        for name in sorted(vars(d)):
            a = getattr(d, name)
            if not isinstance(a, wp.array) or a.ndim < 2 or a.shape[0] != n or not a.is_contiguous:
                continue
            if getattr(a.dtype, "_wp_scalar_type_", a.dtype) is not wp.float32:
                continue
            floats = a.size * wp.types.type_size(a.dtype) // n
            views.append(wp.array(ptr=a.ptr, dtype=wp.float32, shape=(n, floats), device=a.device, copy=False))
        return views

    def perturb_velocity(self, dqvel: np.ndarray) -> None:
        """Add ``dqvel`` (N, 32) to every world's qvel, e.g. a push: dv = impulse / mass on the
        pelvis's linear entries. Unlike a reset, nothing else changes (delays, warm start)."""
        d = self.solver.mjw_data
        qvel = d.qvel.numpy() + np.asarray(dqvel, dtype=np.float32).reshape(self.num_worlds, robot.NV)
        with wp.ScopedDevice(self.device):
            d.qvel.assign(qvel)
            self.solver._update_newton_state(self.model, self.state_0, d, state_prev=self.state_0)
            self._foot_kinematics()

    def set_terrain_heights(self, heights: np.ndarray) -> None:
        """Heights [m] of each world's terrain tiles, shape (N, number of tiles)."""
        heights = np.asarray(heights, dtype=np.float32)
        if heights.shape != (self.num_worlds, len(self.tile_geoms)):
            raise ValueError(f"expected heights of shape {(self.num_worlds, len(self.tile_geoms))}, got {heights.shape}")
        if not len(self.tile_geoms):
            return
        with wp.ScopedDevice(self.device):
            wp.launch(
                kernels.set_tile_heights,
                dim=heights.shape,
                inputs=[int(self.tile_geoms[0]), TERRAIN_TILE_HALF_HEIGHT, wp.array(heights, dtype=float)],
                outputs=[self.solver.mjw_model.geom_pos, self.solver.mjw_data.geom_xpos],
            )

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray | None = None, worlds=None) -> None:
        """Host-side convenience: reset ``worlds`` (default all) to the given MuJoCo states."""
        n = self.num_worlds
        sel = np.zeros(n, dtype=bool)
        sel[np.arange(n) if worlds is None else np.asarray(worlds)] = True
        qpos = np.broadcast_to(np.asarray(qpos, dtype=np.float32), (int(sel.sum()), robot.NQ))
        qvel = np.zeros((int(sel.sum()), robot.NV), np.float32) if qvel is None else qvel
        qvel = np.broadcast_to(np.asarray(qvel, dtype=np.float32), (int(sel.sum()), robot.NV))
        all_qpos = self.reset_qpos.numpy()
        all_qvel = self.reset_qvel.numpy()
        all_qpos[sel], all_qvel[sel] = qpos, qvel
        with wp.ScopedDevice(self.device):
            self.reset_qpos.assign(all_qpos)
            self.reset_qvel.assign(all_qvel)
            self.world_mask.assign(sel)
            self.apply_reset()
