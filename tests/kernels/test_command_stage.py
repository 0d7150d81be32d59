"""The clock-and-command stage kernel on many worlds, without physics."""

import numpy as np
import pytest
import warp as wp

from cassie_warp.config import EnvCfg
from cassie_warp.kernels import commands
from cassie_warp.params import GAMMA_MODES
from cassie_warp.params import command_params as make_params
from cassie_warp.state import EnvBuffers


def run_stage(p, b: EnvBuffers, foot_pos: wp.array, step: int, seed: int = 7):
    b.step_counter.assign([step])
    args = commands.clock_and_commands_inputs(p, seed, b, foot_pos)
    wp.launch(commands.clock_and_commands, dim=b.phase.shape[0], inputs=args)


def test_resampling_rate_and_only_at_touchdown():
    n, steps = 4000, 50
    cfg = EnvCfg()
    p = make_params(cfg)
    b = EnvBuffers.allocate(n, 10)
    b.gamma.fill_(0.0)  # frozen clock: no touchdown can happen
    b.phase.fill_(0.3)
    foot_pos = wp.zeros((n, 2), dtype=wp.vec3)
    changes = 0
    prev = b.pending_cmd.numpy().copy()
    foot_cmd0, target0 = b.foot_cmd.numpy().copy(), b.target.numpy().copy()
    for step in range(steps):
        # A resampled gamma would unfreeze the clock; keep it frozen to isolate resampling.
        run_stage(p, b, foot_pos, step)
        b.gamma.fill_(0.0)
        now = b.pending_cmd.numpy().copy()
        changes += int(np.any(now != prev, axis=1).sum())
        prev = now
    rate = changes / (n * steps)
    sigma = np.sqrt((1 / 50) * (1 - 1 / 50) / (n * steps))
    assert abs(rate - 1 / 50) < 4 * sigma
    # Resampled commands wait for a touchdown: nothing a foot is walking to has changed.
    assert np.array_equal(b.foot_cmd.numpy(), foot_cmd0)
    assert np.array_equal(b.target.numpy(), target0)
    assert b.touchdown.numpy().sum() == 0


def test_touchdown_sets_target_from_stance_foot_plus_command():
    n = 64
    cfg = EnvCfg()
    p = make_params(cfg)
    p.resample_prob = 0.0
    b = EnvBuffers.allocate(n, 10)
    rng = np.random.default_rng(0)
    pending = np.stack([rng.uniform(0, 0.8, n), rng.uniform(-np.pi, np.pi, n)], axis=1).astype(np.float32)
    heading = rng.uniform(-np.pi, np.pi, n).astype(np.float32)
    b.pending_cmd.assign(pending)
    b.heading.assign(heading)
    b.gamma.fill_(1.0)
    b.phase.fill_(0.999)  # the left foot lands on the next step
    old_target = rng.normal(size=(n, 2, 2)).astype(np.float32)
    b.target.assign(old_target)
    feet = rng.normal(size=(n, 2, 3)).astype(np.float32)
    foot_pos = wp.array(feet, dtype=wp.vec3)
    run_stage(p, b, foot_pos, 0)
    td = b.touchdown.numpy()
    assert td[:, 0].all() and not td[:, 1].any()
    expected = feet[:, 0, :2] + pending[:, :1] * np.stack(
        [np.cos(heading + pending[:, 1]), np.sin(heading + pending[:, 1])], axis=1
    )
    assert np.allclose(b.target.numpy()[:, 0], expected, atol=1e-5)
    assert np.allclose(b.target.numpy()[:, 1], old_target[:, 1])  # the other foot keeps its target
    assert np.allclose(b.touchdown_pos.numpy()[:, 0], feet[:, 0, :2])
    err = np.linalg.norm(feet[:, 0, :2] - old_target[:, 0], axis=1)
    assert np.allclose(b.step_error.numpy()[:, 0], err, atol=1e-5)
    assert np.allclose(b.last_cmd.numpy(), pending)
    assert b.stats.numpy()[3] == n


@pytest.mark.parametrize("gamma_mode", ["fixed", "linear", "heuristic"])
def test_gamma_modes_at_touchdown(gamma_mode):
    n = 8
    cfg = EnvCfg()
    cfg.commands.mode, cfg.commands.gamma_mode = "constant", gamma_mode
    p = make_params(cfg)
    b = EnvBuffers.allocate(n, 10)
    b.gamma_rule.fill_(GAMMA_MODES[gamma_mode])
    cmd = np.tile([0.6, 0.0], (n, 1)).astype(np.float32)
    b.constant_cmd.assign(cmd)
    b.cmd_average.assign(np.tile([0.1, 0.0], (n, 1)).astype(np.float32))
    b.gamma.fill_(1.0)
    b.phase.fill_(0.999)
    run_stage(p, b, wp.zeros((n, 2), dtype=wp.vec3), 0)
    expected = {
        "fixed": 1.0,
        "linear": (1 - 0.6 / 0.8) * 0.4 + 0.9,
        "heuristic": float(np.clip(1 / (0.8 + 0.5) ** 2, *cfg.commands.heuristic_gamma)),
    }[gamma_mode]
    assert np.allclose(b.gamma.numpy(), expected, atol=1e-5)


def test_near_cap_statistics_count_only_commands_close_to_the_cap():
    n = 64
    cfg = EnvCfg()
    p = make_params(cfg)
    p.resample_prob = 0.0
    b = EnvBuffers.allocate(n, 10)
    b.command_length_max.fill_(0.5)
    b.cap_band.fill_(0.1)
    lengths = np.linspace(0.0, 0.5, n).astype(np.float32)
    foot_cmd = np.zeros((n, 2, 2), np.float32)
    foot_cmd[:, 0, 0] = lengths
    b.foot_cmd.assign(foot_cmd)
    target = np.zeros((n, 2, 2), np.float32)
    target[:, 0, 0] = 0.3  # the left foot lands 0.3 m from its target
    b.target.assign(target)
    b.gamma.fill_(1.0)
    b.phase.fill_(0.999)
    unstable = np.zeros(n, np.int32)
    unstable[-1] = 1  # an unstable world measures nothing
    b.unstable.assign(unstable)
    run_stage(p, b, wp.zeros((n, 2), dtype=wp.vec3), 0)
    near = (lengths >= 0.4 - 1e-6) & (unstable == 0)
    count, err = b.near_cap.numpy()
    assert count == near.sum() and err == pytest.approx(0.3 * near.sum(), rel=1e-5)
    assert b.stats.numpy()[3] == n - 1 and b.touchdown.numpy()[-1].sum() == 0


def _bank_walks(n: int, fraction: float, steps: int, seed: int = 7):
    """Worlds on a two-walk bank from phase 0 (the left foot lands first) with the clock at gamma 1;
    per world, the (foot, command) each touchdown issued, and the stage's buffers."""
    from cassie_warp.command_bank import CommandBank

    cfg = EnvCfg()
    cfg.commands.mode, cfg.commands.bank_fraction = "bank", fraction
    p = make_params(cfg)
    bank = CommandBank.from_walks([(0, [(0.3, 0.1), (0.31, 0.2), (0.32, 0.3)]), (1, [(0.5, -0.2), (0.51, -0.3)])])
    b = EnvBuffers.allocate(n, 10)
    b.bank_cmd = wp.array(bank.commands, dtype=wp.vec2)
    b.bank_len = wp.array(bank.lengths, dtype=int)
    b.bank_foot = wp.array(bank.first_foot, dtype=int)
    b.increment.fill_(wp.vec2(0.3, 0.0))
    b.gamma.fill_(1.0)
    b.phase.fill_(0.999)
    issued = [[] for _ in range(n)]
    walks = []
    for step in range(steps):
        run_stage(p, b, wp.zeros((n, 2), dtype=wp.vec3), step, seed)
        td, cmd = b.touchdown.numpy(), b.last_cmd.numpy()
        for w, foot in zip(*np.nonzero(td)):
            issued[w].append((int(foot), cmd[w].copy()))
        if step == 0:
            walks = b.bank_walk.numpy().copy()
    return bank, issued, walks, b


def test_bank_walks_its_picked_walk_in_order_mirrored_for_the_other_foot():
    bank, issued, walks, _ = _bank_walks(200, 1.0, 46)
    assert set(walks[:, 0]) == {0, 1} and np.all(walks[:, 1] == 0)
    assert 0.35 < np.mean(walks[:, 0] == 1) < 0.65
    for w, (row, _, mirror) in enumerate(walks):
        feet = [f for f, _ in issued[w]]
        assert feet[:3] == [0, 1, 0]
        # Walk 1 starts on the right foot, so a world whose left foot lands first walks it mirrored.
        assert mirror == (row == 1)
        expected = bank.commands[row, : bank.lengths[row]].copy()
        if mirror:
            expected[:, 1] *= -1
        got = np.array([c for _, c in issued[w][: bank.lengths[row]]])
        assert np.allclose(got, expected, atol=1e-6)


def test_bank_continues_a_finished_walk_at_an_entry_near_its_last_command():
    bank, issued, _, b = _bank_walks(300, 1.0, 76)
    entries = {}
    for row in range(2):
        for j in range(bank.lengths[row]):
            for mirror in (0, 1):
                foot = (bank.first_foot[row] + j + mirror) % 2
                c = bank.commands[row, j] * (1, -1 if mirror else 1)
                entries.setdefault(foot, []).append(c)
    def point(c):
        return c[0] * np.array([np.cos(c[1]), np.sin(c[1])])

    chained, baseline = [], []
    for w in range(len(issued)):
        seq = issued[w]
        assert len(seq) >= 5
        for k in range(1, len(seq)):
            foot, c = seq[k]
            # Every command is a bank entry of the foot that issued it.
            assert min(np.abs(c - e).max() for e in entries[foot]) < 1e-6
            gap = np.linalg.norm(point(c) - point(seq[k - 1][1]))
            chained.append(gap)
            baseline.append(np.mean([np.linalg.norm(point(e) - point(seq[k - 1][1])) for e in entries[foot]]))
    assert np.mean(chained) < 0.6 * np.mean(baseline)
    assert np.all(b.bank_walk.numpy()[:, 1] > 0)  # every world went past its first walk


def test_bank_fraction_leaves_the_other_episodes_on_disc_increments():
    bank, issued, walks, _ = _bank_walks(400, 0.25, 2)
    on_bank = walks[:, 0] >= 0
    assert 0.18 < on_bank.mean() < 0.32
    first = np.array([issued[w][0][1] for w in range(400)])
    flat = bank.commands.reshape(-1, 2)
    entries = np.concatenate([flat, flat * (1, -1)])
    in_bank = np.array([np.abs(entries - c).max(axis=1).min() < 1e-6 for c in first])
    assert np.array_equal(in_bank, on_bank)
    # Off the bank the first command moves the zero command within the disc's 0.3 m.
    assert np.all(first[~on_bank][:, 0] <= 0.3 + 1e-5)
