"""command_bank: the recorded walks of the bank command mode, their file, and the environment's use."""

import math

import numpy as np
import pytest
import torch

from cassie_warp.command_bank import CommandBank
from cassie_warp.config import footstep_env_cfg
from cassie_warp.env import CassieFootstepEnv

WALKS = [(0, [(0.3, 0.1), (0.35, -0.1), (0.4, 0.0)]), (1, [(0.2, 0.5)]), (0, [])]


def test_walks_pad_to_the_longest_and_round_trip(tmp_path):
    bank = CommandBank.from_walks(WALKS, source={"runs": ["a"]})
    assert bank.commands.shape == (2, 3, 2) and bank.lengths.tolist() == [3, 1] and bank.first_foot.tolist() == [0, 1]
    assert np.all(bank.commands[1, 1:] == 0) and bank.num_commands == 4
    bank.save(tmp_path / "b.npz")
    back = CommandBank.load(tmp_path / "b.npz")
    np.testing.assert_array_equal(back.commands, bank.commands)
    assert back.lengths.tolist() == [3, 1] and back.source == {"runs": ["a"]}
    assert not list(tmp_path.glob("*.tmp*"))
    s = bank.summary()
    assert s["walks"] == 2 and s["commands"] == 4
    # Changes are measured within a walk only: 0.3 m -> 0.35 m at +-0.1 rad, then to 0.4 m straight.
    p = [np.array([l * math.cos(t), l * math.sin(t)]) for l, t in WALKS[0][1]]
    assert s["change_m_q10_50_90"][1] == pytest.approx(np.median([np.linalg.norm(p[1] - p[0]), np.linalg.norm(p[2] - p[1])]), abs=1e-3)


def test_change_windows_start_before_each_large_change():
    """Steps of 0.3 m and 0.7 m straight ahead: changes of 0.4 m before entries 2 and 4."""
    seq = [(0.3, 0.0), (0.3, 0.0), (0.7, 0.0), (0.7, 0.0), (0.3, 0.0)]
    bank = CommandBank.from_walks([(0, seq), (1, [(0.2, 0.5)])], source={"runs": ["a"]})
    out = bank.with_change_windows(0.35, lead=1)
    # Windows from entries 1 and 3, their first commands issued by the right foot's touchdowns.
    assert out.lengths.tolist() == [5, 1, 4, 2] and out.first_foot.tolist() == [0, 1, 1, 1]
    np.testing.assert_allclose(out.commands[2, :4], seq[1:], atol=1e-6)
    np.testing.assert_allclose(out.commands[3, :2], seq[3:], atol=1e-6)
    assert out.source["runs"] == ["a"] and out.source["windows"]["count"] == 2
    # A lead past the walk's start begins at its first entry; copies repeat each window.
    far = bank.with_change_windows(0.35, lead=5, copies=2)
    assert far.lengths.tolist() == [5, 1, 5, 5, 5, 5] and far.first_foot.tolist() == [0, 1, 0, 0, 0, 0]
    assert bank.with_change_windows(0.5).lengths.tolist() == [5, 1]
    for kwargs in ({"min_change": 0.0}, {"min_change": 0.3, "lead": -1}, {"min_change": 0.3, "copies": 0}):
        with pytest.raises(ValueError):
            bank.with_change_windows(**kwargs)


@pytest.mark.parametrize(
    "commands, lengths, feet, match",
    [
        (np.zeros((1, 2, 3)), [1], [0], "walks, steps, 2"),
        (np.zeros((1, 2, 2)), [3], [0], "lengths"),
        (np.zeros((1, 2, 2)), [1], [2], "first_foot"),
        (np.full((1, 2, 2), np.nan), [1], [0], "non-finite"),
        (np.array([[[-0.1, 0.0]]]), [1], [0], "non-negative"),
    ],
)
def test_bad_banks_are_refused(commands, lengths, feet, match):
    with pytest.raises(ValueError, match=match):
        CommandBank(commands, np.array(lengths), np.array(feet))


def test_missing_and_foreign_files_are_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="tools/command_bank.py"):
        CommandBank.load(tmp_path / "none.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(ValueError, match="not a command bank"):
        CommandBank.load(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="no walk"):
        CommandBank.from_walks([(0, [])])


def test_config_refuses_the_bank_mode_without_its_file(tmp_path):
    cfg = footstep_env_cfg(num_envs=2)
    cfg.commands.mode = "bank"
    with pytest.raises(ValueError, match="needs commands.bank"):
        CassieFootstepEnv(cfg, device="cpu")
    cfg.commands.bank = str(tmp_path / "none.npz")
    with pytest.raises(ValueError, match="not found"):
        CassieFootstepEnv(cfg, device="cpu")
    cfg.commands.bank, cfg.commands.bank_fraction = "", 1.5
    with pytest.raises(ValueError, match="bank_fraction"):
        cfg.validate()


def test_env_walks_the_bank(tmp_path):
    """On a welded pelvis (clock touchdowns, no falls), every world of a bank-only environment
    issues its walk's commands in order, as the policy observes them."""
    CommandBank.from_walks(WALKS).save(tmp_path / "b.npz")
    cfg = footstep_env_cfg(play=True, num_envs=3)
    cfg.sim.test_stand = True
    cfg.commands.mode, cfg.commands.bank, cfg.commands.bank_fraction = "bank", str(tmp_path / "b.npz"), 1.0
    env = CassieFootstepEnv(cfg, device="cpu")
    seen, picked = [[] for _ in range(3)], {}
    for _ in range(40):
        obs, *_ = env.step(torch.zeros(3, env.num_actions))
        for w, _f in np.argwhere(env.buf.touchdown.numpy()):
            seen[w].append(obs["policy"][w, 40:42].numpy().copy())
            picked.setdefault(w, env.buf.bank_walk.numpy()[w].copy())
    for w in range(3):
        row, start, mirror = picked[w]
        expected = np.array(WALKS[row][1]) * (1, -1 if mirror else 1)
        k = min(len(seen[w]), len(expected))
        assert start == 0 and k >= 1 and len(seen[w]) >= 2
        np.testing.assert_allclose(np.array(seen[w][:k]), expected[:k], atol=1e-5)
