"""The footstep-constrained Cassie environment as an rsl-rl ``VecEnv``; orchestration only.

One policy step launches, in order: actions -> PD setpoints, the physics substeps, the clock and
command stage, rewards and terminations, resets of finished worlds, observations. On CUDA the
whole step is one captured graph, replayed without a host sync.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import warp as wp
from tensordict import TensorDict

from cassie_warp import params, robot
from cassie_warp.command_bank import CommandBank
from cassie_warp.config import REWARD_TERMS, EnvCfg
from cassie_warp.graph import GraphRunner
from cassie_warp.kernels import actions as action_kernels
from cassie_warp.kernels import commands, events, observations, rewards
from cassie_warp import sim as sim_backends
from cassie_warp.sim import Backend
from cassie_warp.env_io import CommandInputs, EnvReports
from cassie_warp.state import EnvBuffers

from rsl_rl.env import VecEnv

class CassieFootstepEnv(EnvReports, CommandInputs, VecEnv):
    """N Cassies walking to commanded footsteps. Observations: ``policy`` (42) and ``critic``."""

    def __init__(self, cfg: EnvCfg, device: str | None = None, backend: str | Backend | Callable = "newton", options=None):
        """``backend``: the simulator, by name (``sim.BACKENDS``: newton, mujoco), a ``sim.Backend``,
        or a factory ``(sim_cfg, num_worlds, device) -> Simulator``; ``options`` are the backend's
        own (``sim.MujocoOptions`` for mujoco)."""
        sim_backend = sim_backends.backend(backend)
        cfg = sim_backend.env_cfg(cfg, options)
        cfg.validate()
        self.cfg = cfg
        self.backend = sim_backend.name
        self.wp_device = wp.get_device(sim_backend.device or device)
        self.device = "cpu" if self.wp_device.is_cpu else f"cuda:{self.wp_device.ordinal}"
        self.num_envs = cfg.num_envs
        self.num_actions = cfg.num_actions
        self.max_episode_length = cfg.termination.episode_steps
        n = self.num_envs
        with wp.ScopedDevice(self.wp_device):
            self.sim = sim_backend.build(cfg.sim, n, self.wp_device, options)
            self.buf = EnvBuffers.allocate(n, len(REWARD_TERMS))
            self._make_params()
            self._copy_nominal_dynamics()
            self._standing_qpos = wp.array(self.sim.standing_qpos, dtype=float)
            self._motor_qpos = wp.array(robot.MOTOR_QPOS, dtype=int)
            self._measured_qpos = wp.array(robot.MEASURED_QPOS, dtype=int)
            self._measured_qvel = wp.array(robot.MEASURED_QVEL, dtype=int)
            self._neutral = wp.array(robot.NEUTRAL_MOTOR_POS, dtype=float)
            self.buf.external_gamma.fill_(1.0)
            self.buf.external_ratio.fill_(cfg.commands.fixed_swing_ratio)
            self.set_command_rules([cfg.commands.gamma_mode] * n, [(cfg.commands.increment_length, cfg.commands.increment_angle)] * n)
        if self.wp_device.is_cuda:
            # One stream for Warp and torch: the captured step and the learner then order
            # themselves without explicit synchronisation.
            torch.cuda.set_stream(wp.stream_to_torch(self.wp_device.stream))
        self._torch_views()
        self._log_state = torch.zeros(4, device=self.device)
        self._step_runner = GraphRunner(self._step_body, self.wp_device, cfg.sim.use_cuda_graph)
        if cfg.commands.mode == "bank":
            self.set_command_bank(CommandBank.load(cfg.commands.bank))
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _make_params(self) -> None:
        substeps = self.sim.substeps
        self.command_params = params.command_params(self.cfg)
        self.reward_params = params.reward_params(self.cfg, substeps)
        self.obs_params = params.observation_params(self.cfg, substeps)
        self.reset_params = params.reset_params(self.cfg, self.sim.mujoco_body_id(robot.PELVIS_BODY))

    def _copy_nominal_dynamics(self) -> None:
        m = self.sim.solver.mjw_model
        self._nominal = {
            name: wp.array(getattr(m, name).numpy()[0], dtype=getattr(m, name).dtype)
            for name in ("body_mass", "body_inertia", "body_ipos", "dof_damping", "geom_friction")
        }
        self._nominal["geom_bodyid"] = wp.array(m.geom_bodyid.numpy().reshape(-1), dtype=int)

    def _torch_views(self) -> None:
        b = self.buf
        self.obs_policy = wp.to_torch(b.policy_obs)
        self.obs_critic = wp.to_torch(b.critic_obs)
        self.rewards = wp.to_torch(b.reward)
        self.terminated = wp.to_torch(b.terminated)
        self.time_outs = wp.to_torch(b.time_out)
        self.actions = wp.to_torch(b.action)
        self._clock_action = wp.to_torch(b.clock_action)
        self._episode_step = wp.to_torch(b.episode_step)
        self._terms = wp.to_torch(b.terms)
        self._step_error = wp.to_torch(b.step_error)
        self._touchdown = wp.to_torch(b.touchdown)

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self._episode_step

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # The kernels keep reading the same buffer, so copy rather than rebind.
        self._episode_step.copy_(value.to(self._episode_step))

    # ------------------------------------------------------------------ stages
    def _reset_selected(self) -> None:
        """Reset the worlds in ``sim.world_mask``: state, dynamics, clock, commands, targets."""
        b, sim, m = self.buf, self.sim, self.sim.solver.mjw_model
        nom = self._nominal
        wp.launch(
            events.reset_worlds,
            dim=self.num_envs,
            inputs=[
                self.reset_params,
                self.command_params,
                self.cfg.seed,
                b.step_counter,
                b.command_length_max,
                self._standing_qpos,
                self._motor_qpos,
                b.constant_cmd,
                b.external_gamma,
                b.external_ratio,
                b.gamma_rule,
                nom["body_mass"],
                nom["body_inertia"],
                nom["body_ipos"],
                nom["dof_damping"],
                nom["geom_friction"],
                nom["geom_bodyid"],
                sim.world_mask,
            ],
            outputs=[
                sim.reset_qpos,
                sim.reset_qvel,
                sim.torque_delay,
                m.body_mass,
                m.body_inertia,
                m.body_ipos,
                m.dof_damping,
                m.geom_friction,
                b.phase,
                b.gamma,
                b.swing_ratio,
                b.heading,
                b.turn_rate,
                b.pending_cmd,
                b.foot_cmd,
                b.last_cmd,
                b.cmd_average,
                b.td_count,
                b.episode_step,
                b.episode_terms,
                b.prev_action,
                b.prev_torque,
            ],
        )
        sim.apply_reset()
        wp.launch(
            events.init_targets,
            dim=self.num_envs,
            inputs=[sim.world_mask, sim.foot_pos, b.foot_cmd, b.heading, sim.qpos, sim.qvel],
            outputs=[b.target, b.prev_pelvis_pos, b.prev_pelvis_vel, b.prev_mid_target],
        )

    def _compute_observations(self) -> None:
        b, sim = self.buf, self.sim
        wp.launch(
            observations.compute_observations,
            dim=self.num_envs,
            inputs=[
                self.obs_params,
                self.cfg.seed,
                b.step_counter,
                self._measured_qpos,
                self._measured_qvel,
                sim.qpos,
                sim.qvel,
                sim.foot_pos,
                sim.foot_force,
                sim.foot_speed,
                b.phase,
                b.gamma,
                b.swing_ratio,
                b.heading,
                b.turn_rate,
                b.last_cmd,
                b.foot_cmd,
                b.target,
            ],
            outputs=[b.policy_obs, b.critic_obs],
        )

    def _step_body(self) -> None:
        b, sim = self.buf, self.sim
        wp.launch(
            action_kernels.actions_to_targets,
            dim=(self.num_envs, robot.NU),
            inputs=[b.action, self._neutral, self.cfg.action_scale, self.cfg.action_clip],
            outputs=[sim.pd_target],
        )
        sim.simulate()
        t = self.cfg.termination
        wp.launch(
            events.flag_unstable,
            dim=self.num_envs,
            inputs=[t.max_abs_qpos, t.max_abs_qvel, sim.qpos, sim.qvel],
            outputs=[b.unstable],
        )
        wp.launch(
            commands.clock_and_commands,
            dim=self.num_envs,
            inputs=[
                self.command_params,
                self.cfg.seed,
                b.step_counter,
                b.command_length_max,
                b.cap_band,
                sim.foot_pos,
                b.constant_cmd,
                b.sequence_cmd,
                b.bank_cmd,
                b.bank_len,
                b.bank_foot,
                b.external_gamma,
                b.increment,
                b.gamma_rule,
                b.unstable,
                b.episode_step,
                b.clock_action,
            ],
            outputs=[
                b.phase,
                b.gamma,
                b.swing_ratio,
                b.heading,
                b.turn_rate,
                b.pending_cmd,
                b.foot_cmd,
                b.last_cmd,
                b.cmd_average,
                b.target,
                b.td_count,
                b.bank_walk,
                b.touchdown,
                b.touchdown_pos,
                b.step_error,
                b.stats,
                b.step_error_sum,
                b.near_cap,
            ],
        )
        wp.launch(
            rewards.compute_rewards,
            dim=self.num_envs,
            inputs=[
                self.reward_params,
                sim.qpos,
                sim.qvel,
                sim.foot_force,
                sim.foot_speed,
                b.action,
                sim.joint_torque,
                b.phase,
                b.swing_ratio,
                b.gamma,
                b.heading,
                b.foot_cmd,
                b.target,
                b.touchdown,
                b.step_error,
                b.unstable,
            ],
            outputs=[
                b.prev_action,
                b.prev_torque,
                b.prev_pelvis_pos,
                b.prev_pelvis_vel,
                b.prev_mid_target,
                b.episode_step,
                b.episode_terms,
                b.reward,
                b.terms,
                b.terminated,
                b.time_out,
            ],
        )
        wp.launch(
            events.select_resets,
            dim=self.num_envs,
            inputs=[b.terminated, b.time_out, b.unstable],
            outputs=[sim.world_mask, b.stats],
        )
        self._reset_selected()
        self._compute_observations()
        wp.launch(action_kernels.increment_counter, dim=1, inputs=[], outputs=[b.step_counter])

    # ------------------------------------------------------------------ VecEnv
    def get_observations(self) -> TensorDict:
        # Copies: the next step overwrites the buffers in place, and the learner keeps the
        # observation it acted on until that step's transition is stored.
        return TensorDict(
            {"policy": self.obs_policy.clone(), "critic": self.obs_critic.clone()}, batch_size=[self.num_envs]
        )

    def refresh_observations(self) -> TensorDict:
        """Recompute the observations after buffers were edited from outside (e.g. a command switch)."""
        with wp.ScopedDevice(self.wp_device):
            self._compute_observations()
        return self.get_observations()

    def reset(self) -> TensorDict:
        """Reset every world."""
        with wp.ScopedDevice(self.wp_device):
            self.sim.world_mask.fill_(True)
            self._reset_selected()
            self._compute_observations()
        return self.get_observations()

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if actions.shape[-1] != self.num_actions:
            raise ValueError(f"{actions.shape[-1]} actions given; this environment takes {self.num_actions}")
        self.actions.copy_(actions[:, : robot.NU])
        if self.num_actions > robot.NU:
            self._clock_action[:, : self.num_actions - robot.NU].copy_(actions[:, robot.NU :])
        self._step_runner()
        dones = torch.maximum(self.terminated, self.time_outs)
        extras = {"time_outs": self.time_outs.clone(), "log": self._step_log(dones)}
        return self.get_observations(), self.rewards.clone(), dones, extras
