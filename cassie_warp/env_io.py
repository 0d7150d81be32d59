"""What the footstep environment reports and what callers set between its steps.

``EnvReports`` gives the per-step device logs and the per-iteration episode statistics;
``CommandInputs`` the command inputs of the training curriculum and the test protocols (constant
commands, sequences, per-world gamma rules). Both are mixed into ``CassieFootstepEnv`` and read or
write its buffers (``self.buf``, ``EnvBuffers``) outside the captured step.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from cassie_warp import params
from cassie_warp.config import REWARD_TERMS
from cassie_warp.state import STAT_EPISODES, STAT_FALLS, STAT_TOUCHDOWNS, STAT_UNSTABLE

# Decay of the running step-error and fall-rate estimates reported every step in extras["log"].
_LOG_DECAY = 0.98


class EnvReports:
    """Logs and statistics of ``CassieFootstepEnv`` (needs ``buf``, ``_log_state`` and its torch views)."""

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

    def read_stats(self, clear: bool = True, reduce_ranks: bool = False) -> dict[str, float]:
        """Episode counters since the last read (one host sync; call once per iteration, not per step).

        ``reduce_ranks`` sums the counters over the processes of a torch.distributed group.
        """
        stats = self.buf.stats.numpy().astype(np.float64)
        err = float(self.buf.step_error_sum.numpy()[0])
        near_count, near_err = (float(x) for x in self.buf.near_cap.numpy())
        # This process's worlds at this instant: each holds its gamma for a half cycle, so the
        # snapshot samples the step frequencies in use (the learned-gamma policy's choices).
        gamma = self.buf.gamma.numpy().astype(np.float64)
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
            "gamma_mean": float(gamma.mean()),
            "gamma_std": float(gamma.std()),
        }


class CommandInputs:
    """Command inputs of ``CassieFootstepEnv`` (needs ``buf``, ``num_envs``, ``cfg`` and
    ``_step_runner``); each takes effect where its docstring says, never inside a captured step."""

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

    def set_command_bank(self, bank) -> None:
        """The recorded walks (``command_bank.CommandBank``) of the bank mode; each world picks one
        at its next episode's first touchdown. The arrays are replaced, so a captured step is
        captured again."""
        with wp.ScopedDevice(self.buf.bank_walk.device):
            self.buf.bank_cmd = wp.array(bank.commands, dtype=wp.vec2)
            self.buf.bank_len = wp.array(bank.lengths, dtype=int)
            self.buf.bank_foot = wp.array(bank.first_foot, dtype=int)
        self._step_runner.invalidate()

    def set_command_rules(self, gamma_modes, increments) -> None:
        """Per-world gamma mode (names of config.GAMMA_MODES) and increment sizes: random_increment
        half-widths (L [m], theta [rad]), or (radius [m], unused) for disc_increment, so that one
        environment runs several test conditions at once."""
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
