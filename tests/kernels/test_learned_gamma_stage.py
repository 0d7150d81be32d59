"""The clock under learned gamma, without physics: the policy's gamma stays in range, is held from
the step after one touchdown to the step after the next, and the phase only moves forward."""

import numpy as np
import pytest
import warp as wp

from cassie_warp.config import EnvCfg
from cassie_warp.kernels.commands import unsquash
from cassie_warp.params import GAMMA_MODES, command_params
from cassie_warp.state import EnvBuffers
from test_command_stage import run_stage


@pytest.mark.parametrize("learn_ratio", [False, True])
def test_learned_gamma_in_range_held_per_half_cycle_and_phase_monotone(learn_ratio):
    n, steps = 256, 120
    cfg = EnvCfg()
    cfg.commands.gamma_mode = "learned"
    cfg.commands.learn_swing_ratio = learn_ratio
    c = cfg.commands
    p = command_params(cfg)
    b = EnvBuffers.allocate(n, 10)
    b.gamma_rule.fill_(GAMMA_MODES["learned"])
    b.gamma.fill_(c.fixed_gamma)
    b.swing_ratio.fill_(c.fixed_swing_ratio)
    rng = np.random.default_rng(0)
    b.phase.assign(rng.uniform(0, 1, n).astype(np.float32))
    foot_pos = wp.zeros((n, 2), dtype=wp.vec3)
    for step in range(steps):
        # Wild actions too: far outside any squashing range, infinite, not a number.
        a = rng.normal(0.0, 3.0, (n, 2)).astype(np.float32)
        a[::17] = 1e6
        a[1::19] = -np.inf
        a[2::23] = np.nan
        b.clock_action.assign(a)
        before = {k: getattr(b, k).numpy().copy() for k in ("phase", "gamma", "swing_ratio", "touchdown")}
        first = b.episode_step.numpy() == 0
        run_stage(p, b, foot_pos, step)
        b.episode_step.fill_(step + 1)
        gamma, phase, ratio = b.gamma.numpy(), b.phase.numpy(), b.swing_ratio.numpy()
        # The range as the kernel holds it, in single precision.
        assert gamma.min() >= np.float32(c.gamma[0]) and gamma.max() <= np.float32(c.gamma[1])
        if learn_ratio:
            assert ratio.min() >= np.float32(c.swing_ratio[0]) and ratio.max() <= np.float32(c.swing_ratio[1])
        # The clock integrates this step's gamma: it moves forward by gamma / cycle_steps, never back.
        advance = np.mod(phase - before["phase"], 1.0)
        assert np.allclose(advance, gamma / cfg.clock.cycle_steps, atol=1e-5)
        assert (advance > 0).all()
        latched = first | (before["touchdown"].sum(axis=1) > 0)
        assert np.array_equal(gamma[~latched], before["gamma"][~latched])
        finite = np.isfinite(a[:, 0]) & latched
        expected = c.gamma[0] + 0.5 * (c.gamma[1] - c.gamma[0]) * (1 + np.tanh(a[finite, 0].astype(np.float64)))
        assert np.allclose(gamma[finite], expected, atol=1e-5)
        assert np.allclose(gamma[latched & ~np.isfinite(a[:, 0])], np.mean(c.gamma), atol=1e-6)
    assert b.touchdown.numpy().sum() > 0 and b.td_count.numpy().min() >= 2


def test_unsquash_inverts_the_kernel_mapping():
    lo, hi = EnvCfg().commands.gamma
    a = unsquash(1.0, lo, hi)
    assert lo + 0.5 * (hi - lo) * (1 + np.tanh(a)) == pytest.approx(1.0, abs=1e-12)
