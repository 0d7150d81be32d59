"""Helpers that drive the clock-and-command stage kernel without physics."""

from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from cassie_warp import params
from cassie_warp.config import REWARD_TERMS
from cassie_warp.evaluation.runner import EvalSettings, make_env_cfg
from cassie_warp.kernels import commands
from cassie_warp.state import EnvBuffers


class Stage:
    """N worlds' command buffers and the stage kernel, as the environment launches it."""

    def __init__(self, n: int, seed: int = 7, **command_settings):
        self.cfg = make_env_cfg(EvalSettings(seed=seed), n, 1000, **command_settings)
        self.p = params.command_params(self.cfg)
        self.n, self.seed, self.step = n, seed, 0
        self.b = EnvBuffers.allocate(n, len(REWARD_TERMS))
        self.foot_pos = wp.zeros((n, 2), dtype=wp.vec3)
        self.b.gamma.fill_(self.cfg.commands.fixed_gamma)
        self.b.swing_ratio.fill_(self.cfg.commands.fixed_swing_ratio)
        c = self.cfg.commands
        # The environment's per-world rules, taken from the configuration as the env does.
        self.b.increment.fill_(wp.vec2(c.increment_length, c.increment_angle))
        self.b.gamma_rule.fill_(params.GAMMA_MODES[c.gamma_mode])

    def fake_env(self):
        """What the rollout recorder reads from an environment."""
        return SimpleNamespace(buf=self.b, num_envs=self.n, device="cpu")

    def launch(self) -> None:
        b = self.b
        b.step_counter.assign([self.step])
        args = commands.clock_and_commands_inputs(self.p, self.seed, b, self.foot_pos)
        wp.launch(commands.clock_and_commands, dim=self.n, inputs=args)
        self.step += 1

    def set_tables(self, table: np.ndarray) -> None:
        """Per-world sequence tables (N, 2, S, 2), the last entry repeating (as the environment does)."""
        table = np.broadcast_to(np.asarray(table, np.float32), (self.n, *np.shape(table)[-3:]))
        cap = self.b.sequence_cmd.shape[2]
        full = np.concatenate([table, np.repeat(table[:, :, -1:], cap - table.shape[2], axis=2)], axis=2)
        self.b.sequence_cmd.assign(np.ascontiguousarray(full))

    def set_feet(self, xy: np.ndarray) -> None:
        pos = np.zeros((self.n, 2, 3), np.float32)
        pos[..., :2] = xy
        pos[..., 2] = 0.02
        self.foot_pos.assign(pos)


@pytest.fixture
def stage():
    return Stage
