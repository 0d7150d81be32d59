"""The footstep-constrained Cassie environment as an rsl-rl ``VecEnv``; orchestration only.

One policy step launches, in order: actions -> PD setpoints, the physics substeps, the clock and
command stage, rewards and terminations, resets of finished worlds, observations. On CUDA the
whole step is one captured graph, replayed without a host sync.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp
from tensordict import TensorDict

from cassie_warp import params, robot
from cassie_warp.config import REWARD_TERMS, EnvCfg
from cassie_warp.graph import GraphRunner
from cassie_warp.kernels import actions as action_kernels
from cassie_warp.kernels import commands, events, observations, rewards
from cassie_warp.sim import CassieSim
from cassie_warp.state import STAT_EPISODES, STAT_FALLS, STAT_UNSTABLE, STAT_TOUCHDOWNS, EnvBuffers

from rsl_rl.env import VecEnv

# Decay of the running step-error and fall-rate estimates reported every step in extras["log"].
_LOG_DECAY = 0.98


class CassieFootstepEnv(VecEnv):
    """N Cassies walking to commanded footsteps. Observations: ``policy`` (42) and ``critic``."""

    def __init__(self, cfg: EnvCfg, device: str | None = None, sim_factory=CassieSim):
        """``sim_factory(sim_cfg, num_worlds, device)`` builds the simulator (Newton by default;
        the sim-to-sim tool passes C MuJoCo's)."""
        cfg.validate()
        self.cfg = cfg
        self.wp_device = wp.get_device(device)
        self.device = "cpu" if self.wp_device.is_cpu else f"cuda:{self.wp_device.ordinal}"
        self.num_envs = cfg.num_envs
        self.num_actions = cfg.num_actions
        self.max_episode_length = cfg.termination.episode_steps
        n = self.num_envs
        with wp.ScopedDevice(self.wp_device):
            self.sim = sim_factory(cfg.sim, n, self.wp_device)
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
            outputs=[b.target, b.prev_pelvis_pos, b.prev_pelvis_vel],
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

    def _step_log(self, dones: torch.Tensor) -> dict[str, torch.Tensor]:
        """Device-side per-step metrics (no host sync): term means and running error/fall rates."""
        td = self._touchdown.float()
        falls = self.terminated * (1.0 - self.time_outs)
        s = self._log_state
        s.mul_(_LOG_DECAY)
        s[0] += (self._step_error * td).sum()
        s[1] += td.sum()
        s[2] += falls.sum()
        s[3] += dones.sum()
        means = self._terms.mean(dim=0)
        log = {f"Reward/{name}": means[k] for k, name in enumerate(REWARD_TERMS)}
        log["Metrics/step_error_m"] = s[0] / s[1].clamp(min=1e-6)
        log["Metrics/fall_rate"] = s[2] / s[3].clamp(min=1e-6)
        return log

    # ------------------------------------------------------------------ statistics
    def read_stats(self, clear: bool = True, reduce_ranks: bool = False) -> dict[str, float]:
        """Episode counters since the last read (one host sync; call once per iteration, not per step).

        ``reduce_ranks`` sums the counters over the processes of a torch.distributed group.
        """
        stats = self.buf.stats.numpy().astype(np.float64)
        err = float(self.buf.step_error_sum.numpy()[0])
        near_count, near_err = (float(x) for x in self.buf.near_cap.numpy())
        if clear:
            self.buf.stats.zero_()
            self.buf.step_error_sum.zero_()
            self.buf.near_cap.zero_()
        if reduce_ranks:
            packed = torch.tensor([*stats, err, near_count, near_err], dtype=torch.float64)
            torch.distributed.all_reduce(packed)
            stats, (err, near_count, near_err) = packed[:4].numpy(), packed[4:].tolist()
        episodes, touchdowns = int(stats[STAT_EPISODES]), int(stats[STAT_TOUCHDOWNS])
        return {
            "episodes": episodes,
            "falls": int(stats[STAT_FALLS]),
            "unstable_resets": int(stats[STAT_UNSTABLE]),
            "touchdowns": touchdowns,
            "fall_rate": stats[STAT_FALLS] / episodes if episodes else float("nan"),
            "step_error_mean": err / touchdowns if touchdowns else float("nan"),
            "near_cap_touchdowns": int(near_count),
            "near_cap_step_error_mean": near_err / near_count if near_count else float("nan"),
        }

    def set_command_length_max(self, length: float, band: float | None = None) -> None:
        """Cap the length of sampled training commands (graph-safe: read on the device); commands
        within ``band`` [m] below the cap count as near it in ``read_stats``."""
        self.buf.command_length_max.fill_(float(length))
        if band is not None:
            self.buf.cap_band.fill_(float(band))

    def set_constant_commands(self, commands: np.ndarray) -> None:
        """Per-world (L, theta) of the constant mode (and the first command of every driven mode);
        it takes effect at each world's next reset (call ``reset()`` to start over now)."""
        self.buf.constant_cmd.assign(np.asarray(commands, dtype=np.float32).reshape(self.num_envs, 2))

    def set_sequence_commands(self, table: np.ndarray) -> None:
        """(N, 2 feet, S, 2) per-foot command tables of the sequence mode; the last entry repeats."""
        table = np.asarray(table, dtype=np.float32)
        full = np.repeat(table[:, :, -1:, :], self.buf.sequence_cmd.shape[2], axis=2)
        s = min(table.shape[2], full.shape[2])
        full[:, :, :s] = table[:, :, :s]
        self.buf.sequence_cmd.assign(full)

    def set_command_rules(self, gamma_modes, increments) -> None:
        """Per-world gamma mode (names of config.GAMMA_MODES) and random_increment half-widths
        (L [m], theta [rad]), so that one environment runs several test conditions at once."""
        unknown = sorted(set(gamma_modes) - set(params.GAMMA_MODES))
        if unknown:
            raise ValueError(f"unknown gamma modes {unknown}; choose from {tuple(params.GAMMA_MODES)}")
        if "learned" in gamma_modes and self.cfg.commands.clock_actions == 0:
            raise ValueError("gamma mode learned needs an environment with commands.gamma_mode learned")
        rules = np.array([params.GAMMA_MODES[m] for m in gamma_modes], dtype=np.int32).reshape(self.num_envs)
        halves = np.asarray(increments, dtype=np.float32).reshape(self.num_envs, 2)
        if (halves < 0).any():
            raise ValueError("increment half-widths must be non-negative")
        self.buf.gamma_rule.assign(rules)
        self.buf.increment.assign(halves)

    def set_external_gamma(self, gamma: np.ndarray, swing_ratio: np.ndarray | None = None) -> None:
        self.buf.external_gamma.assign(np.asarray(gamma, dtype=np.float32).reshape(self.num_envs))
        if swing_ratio is not None:
            self.buf.external_ratio.assign(np.asarray(swing_ratio, dtype=np.float32).reshape(self.num_envs))
