"""How rsl-rl's learner is fed without waiting on the GPU during collection, and its progress report.

rsl-rl resets the recurrent state of finished worlds with boolean indexing and moves each step's
finished episodes to the host; both wait for the device, once per policy step and network. The
classes here keep rsl-rl's algorithm and numbers and do the same work with masks on the device,
so that the host queues the next step while the GPU still runs the last.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import time

import torch
from rsl_rl.models import RNNModel
from rsl_rl.utils.logger import Logger

from cassie_warp import jsonio


class SyncFreeRNNModel(RNNModel):
    """rsl-rl's RNNModel; finished worlds' hidden states are zeroed with a mask instead of indexing."""

    def reset(self, dones: torch.Tensor | None = None, hidden_state=None) -> None:
        state = self.rnn.hidden_state
        if dones is None or hidden_state is not None or state is None:
            super().reset(dones, hidden_state)
            return
        done = (dones == 1)[:, None]
        for tensor in state if isinstance(state, tuple) else (state,):
            tensor.masked_fill_(done, 0.0)


class EpisodeBook:
    """Finished episodes' returns and lengths, held on the device until ``flush`` (once per iteration).

    Flushing yields them in the order rsl-rl's per-step bookkeeping would: by step, then by world.
    """

    def __init__(self, num_envs: int, steps: int, device):
        self.reward = torch.zeros(steps, num_envs, device=device)
        self.length = torch.zeros(steps, num_envs, device=device)
        self.done = torch.zeros(steps, num_envs, dtype=torch.bool, device=device)
        self.count = 0

    def add(self, cur_reward: torch.Tensor, cur_length: torch.Tensor, dones: torch.Tensor) -> bool:
        """Record this step's finished episodes and clear their running sums; False when full."""
        if self.count == self.done.shape[0]:
            return False
        done = dones > 0
        self.reward[self.count].copy_(cur_reward)
        self.length[self.count].copy_(cur_length)
        self.done[self.count].copy_(done)
        cur_reward.masked_fill_(done, 0.0)
        cur_length.masked_fill_(done, 0.0)
        self.count += 1
        return True

    def flush(self) -> tuple[list[float], list[float]]:
        n, self.count = self.count, 0
        done = self.done[:n]
        return self.reward[:n][done].tolist(), self.length[:n][done].tolist()


class ProgressLogger(Logger):
    """rsl-rl's logger (TensorBoard and all), printing one line per iteration and writing metrics.jsonl."""

    def __init__(
        self,
        *args,
        env,
        curriculum,
        verbose: bool = False,
        sync_free: bool = True,
        learned_gamma: bool = False,
        **kwargs,
    ):
        super().__init__(*args, **kwargs)
        self.sync_free = sync_free
        self.env = env
        self.curriculum = curriculum
        self.verbose = verbose
        # The progress line then shows the step frequencies the policy chooses.
        self.learned_gamma = learned_gamma
        self.start_time = time.time()
        # Training time and samples of the earlier pieces of a resumed run: counted as they were
        # collected, since a piece may run another world count than the one before.
        self.wall_clock_offset = 0.0
        self.samples_offset = 0
        self.history: list[dict] = []
        # The iteration the whole invocation runs to (learn() is called in chunks of it).
        self.target_iteration: int | None = None
        self.iterations_timed = 0
        self.book = EpisodeBook(self.num_envs, self.cfg["num_steps_per_env"], self.device)

    def wall_clock(self) -> float:
        return self.wall_clock_offset + time.time() - self.start_time

    def samples(self) -> int:
        """Samples collected by the whole run so far, every process and every earlier piece."""
        return self.samples_offset + self.tot_timesteps

    def init_logging_writer(self) -> None:
        # learn() runs in chunks and asks for a writer each time: one event file per run.
        if self.writer is not None:
            return
        # rsl-rl announces where it stores the code state; only --verbose shows that.
        with contextlib.redirect_stdout(io.StringIO()) if not self.verbose else contextlib.nullcontext():
            super().init_logging_writer()

    def process_env_step(self, rewards, dones, extras, intrinsic_rewards=None) -> None:
        if self.writer is None or intrinsic_rewards is not None or not self.sync_free:
            super().process_env_step(rewards, dones, extras, intrinsic_rewards)
            return
        self.ep_extras.append(extras["episode"] if "episode" in extras else extras["log"])
        self.cur_reward_sum += rewards
        self.cur_episode_length += 1
        if not self.book.add(self.cur_reward_sum, self.cur_episode_length, dones):
            self._flush_episodes()
            self.book.add(self.cur_reward_sum, self.cur_episode_length, dones)

    def _flush_episodes(self) -> None:
        returns, lengths = self.book.flush()
        self.rewbuffer.extend(returns)
        self.lenbuffer.extend(lengths)

    def log(self, it, start_it, total_it, collect_time, learn_time, **kwargs):
        self._flush_episodes()
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer) if not self.verbose else contextlib.nullcontext():
            super().log(it=it, start_it=start_it, total_it=total_it, collect_time=collect_time, learn_time=learn_time, **kwargs)
        stats = self.env.read_stats(reduce_ranks=self.gpu_world_size > 1)
        self.curriculum.update(stats)
        rewards = list(self.rewbuffer)
        lengths = list(self.lenbuffer)
        samples = self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size
        row = {
            "iteration": it + 1,
            "samples": self.samples(),
            "wall_clock_s": self.wall_clock(),
            "steps_per_s": samples / max(collect_time + learn_time, 1e-9),
            "collect_s": collect_time,
            "learn_s": learn_time,
            "mean_reward": sum(rewards) / len(rewards) if rewards else math.nan,
            "mean_episode_length": sum(lengths) / len(lengths) if lengths else math.nan,
            "step_error_m": stats["step_error_mean"],
            "near_cap_step_error_m": stats["near_cap_step_error_mean"],
            "fall_rate": stats["fall_rate"],
            "unstable_resets": stats["unstable_resets"],
            "action_std": float(kwargs["action_std"].detach().mean()),
            "command_length_max": self.curriculum.length,
            "gamma_mean": stats["gamma_mean"],
            "gamma_std": stats["gamma_std"],
        }
        self.history.append(row)
        target = self.target_iteration or total_it
        self.iterations_timed += 1
        eta = self.tot_time / self.iterations_timed * max(target - it - 1, 0)
        if not self.disable_logs:
            if rewards:
                episodes = f"reward {row['mean_reward']:7.2f}  ep.len {row['mean_episode_length']:6.1f}  "
            else:
                episodes = "no finished episode yet  "
            falls = f"{row['fall_rate']:.3f}" if math.isfinite(row["fall_rate"]) else "-"
            error = f"{row['step_error_m']:.3f} m" if math.isfinite(row["step_error_m"]) else "- (no touchdown)"
            gamma = f"  gamma {row['gamma_mean']:.2f}+-{row['gamma_std']:.2f}" if self.learned_gamma else ""
            print(
                f"it {it + 1:5d}/{target}  {row['steps_per_s']:9.0f} steps/s  ETA {eta / 60:5.1f} min  {episodes}"
                f"step err {error}  falls {falls}  std {row['action_std']:.2f}  "
                f"L<={self.curriculum.length:.2f}  unstable {row['unstable_resets']}{gamma}",
                flush=True,
            )
            if self.writer is not None:
                self.writer.add_scalar("Metrics/step_error_exact_m", row["step_error_m"], it)
                self.writer.add_scalar("Metrics/fall_rate_exact", row["fall_rate"], it)
                self.writer.add_scalar("Metrics/command_length_max", row["command_length_max"], it)
                self.writer.add_scalar("Metrics/near_cap_step_error_m", row["near_cap_step_error_m"], it)
                self.writer.add_scalar("Metrics/unstable_resets", row["unstable_resets"], it)
                self.writer.add_scalar("Metrics/gamma_mean", row["gamma_mean"], it)
                self.writer.add_scalar("Metrics/gamma_std", row["gamma_std"], it)
            if self.log_dir is not None:
                # JSON has no NaN: a quantity without evidence this iteration is null.
                with open(os.path.join(self.log_dir, "metrics.jsonl"), "a") as f:
                    f.write(jsonio.dumps(row) + "\n")
