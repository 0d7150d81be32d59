"""A world whose state diverges (non-finite, or finite but huge) is reset and counted before any
of its numbers reach the step error, the reward, the observations or the learner."""

import json

import numpy as np
import torch
from helpers import load_script
from rsl_rl.modules import EmpiricalNormalization

from cassie_warp import robot
from cassie_warp.config import footstep_env_cfg
from cassie_warp.env import CassieFootstepEnv
from cassie_warp.rl import read_checkpoint
from test_train import REPO, tiny_args


def make_env(n=3) -> CassieFootstepEnv:
    cfg = footstep_env_cfg(num_envs=n)
    cfg.seed = 3
    return CassieFootstepEnv(cfg, device="cpu")


def test_huge_velocity_resets_one_world_and_leaves_the_rest_and_the_normaliser_alone():
    clean, hit = make_env(), make_env()
    actions = torch.randn(6, 3, 10, generator=torch.Generator().manual_seed(0)) * 0.3
    for a in actions[:3]:
        clean.step(a)
        hit.step(a)
    qvel = hit.sim.qvel.numpy()[1].copy()
    qvel[6] = 1e8  # finite: a non-finite guard alone lets it through
    hit.sim.set_state(hit.sim.qpos.numpy()[1], qvel, worlds=[1])
    norm_clean, norm_hit = EmpiricalNormalization(42), EmpiricalNormalization(42)
    for a in actions[3:]:
        obs_clean, rew_clean, _, _ = clean.step(a)
        obs_hit, rew_hit, dones_hit, _ = hit.step(a)
        norm_clean.train()(obs_clean["policy"])
        norm_hit.train()(obs_hit["policy"])
        assert torch.isfinite(rew_hit).all()
        assert obs_hit["policy"].abs().max() <= hit.cfg.observations.clip
    stats = hit.read_stats()
    assert stats["unstable_resets"] == 1 and clean.read_stats()["unstable_resets"] == 0
    assert np.isfinite(stats["step_error_mean"]) or stats["touchdowns"] == 0
    # The other worlds never saw it.
    for w in (0, 2):
        assert np.array_equal(hit.sim.qpos.numpy()[w], clean.sim.qpos.numpy()[w])
        assert torch.equal(obs_hit["policy"][w], obs_clean["policy"][w])
    # The injected world re-entered from a reset: its inputs to the normaliser are ordinary, so
    # the statistics stay where the clean run's are (a 1e8 sample would move the mean by ~1e7).
    assert (norm_hit.mean - norm_clean.mean).abs().max() < 1.0
    assert norm_hit.std.max() < 10.0 * norm_clean.std.max()


def test_training_survives_a_nan_world(tmp_path, monkeypatch):
    """NaN injected into one world mid-run: training goes on, the world is counted, losses stay finite."""
    train = load_script("train_task", REPO / "tasks" / "train.py")
    original = CassieFootstepEnv.step
    calls = {"n": 0}

    def step(self, actions):
        calls["n"] += 1
        if calls["n"] == 6:
            qvel = np.zeros(robot.NV)
            qvel[10] = np.nan
            self.sim.set_state(robot.STANDING_QPOS, qvel, worlds=[1])
        return original(self, actions)

    monkeypatch.setattr(CassieFootstepEnv, "step", step)
    checkpoint = train.main(tiny_args(tmp_path))
    rows = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2]
    assert sum(r["unstable_resets"] for r in rows) == 1
    data = read_checkpoint(checkpoint)
    assert all(torch.isfinite(v).all() for v in data["actor_state_dict"].values())
    assert all(torch.isfinite(v).all() for v in data["critic_state_dict"].values())
