"""The sync-free collection path against rsl-rl's own: the same hidden states and episode records."""

import torch
from rsl_rl.models import RNNModel
from rsl_rl.utils.logger import Logger
from tensordict import TensorDict

from cassie_warp.learner import ProgressLogger, SyncFreeRNNModel
from cassie_warp.rl import PPOCfg, _model_cfg


def _models(num_envs=6):
    cfg = {k: v for k, v in _model_cfg(PPOCfg(), stochastic=True).items() if k != "class_name"}
    obs = TensorDict({"policy": torch.randn(num_envs, 42)}, batch_size=[num_envs])
    torch.manual_seed(0)
    ours = SyncFreeRNNModel(obs, {"actor": ["policy"]}, "actor", 10, **cfg)
    theirs = RNNModel(obs, {"actor": ["policy"]}, "actor", 10, **cfg)
    theirs.load_state_dict(ours.state_dict())
    return ours, theirs, obs


def test_masked_reset_matches_indexed_reset_over_a_rollout():
    ours, theirs, obs = _models()
    gen = torch.Generator().manual_seed(1)
    resets = 0
    with torch.inference_mode():
        for _ in range(12):
            step = obs.clone()
            step["policy"] = torch.randn(step["policy"].shape, generator=gen)
            a, b = ours(step), theirs(step)
            assert torch.equal(a, b)
            dones = (torch.rand(6, generator=gen) < 0.3).float()
            ours.reset(dones)
            theirs.reset(dones)
            for x, y in zip(ours.get_hidden_state(), theirs.get_hidden_state()):
                assert torch.equal(x, y)
            assert (ours.get_hidden_state()[0][:, dones == 1] == 0).all()
            resets += int(dones.sum())
    assert resets > 5


def test_a_non_finite_hidden_state_is_cleared_like_rsl_rl():
    ours, theirs, obs = _models()
    with torch.inference_mode():
        ours(obs), theirs(obs)
        for model in (ours, theirs):
            model.get_hidden_state()[1][:, 2] = float("nan")
            model.reset(torch.tensor([0.0, 0, 1, 0, 0, 0]))
    assert all(torch.isfinite(h).all() for h in ours.get_hidden_state())
    assert torch.equal(ours.get_hidden_state()[1], theirs.get_hidden_state()[1])


class _Env:
    def read_stats(self, reduce_ranks=False):
        nan = float("nan")
        return {"step_error_mean": nan, "near_cap_step_error_mean": nan, "fall_rate": nan, "unstable_resets": 0}


def _logger(cls, num_envs, steps, **kw):
    cfg = {"num_steps_per_env": steps, "algorithm": {}}
    logger = cls(log_dir=None, cfg=cfg, env_cfg={}, num_envs=num_envs, is_distributed=False, gpu_world_size=1,
                 gpu_global_rank=0, device="cpu", **kw)
    logger.writer = object()  # rsl-rl keeps its books only with a writer
    return logger


def test_episode_records_match_rsl_rl_in_content_and_order():
    num_envs, steps = 5, 4
    ours = _logger(ProgressLogger, num_envs, steps, env=_Env(), curriculum=None)
    theirs = _logger(Logger, num_envs, steps)
    gen = torch.Generator().manual_seed(3)
    for i in range(3 * steps + 2):  # more steps than one iteration holds, then a partial one
        rewards = torch.randn(num_envs, generator=gen)
        dones = (torch.rand(num_envs, generator=gen) < 0.4).float()
        extras = {"log": {"x": rewards.mean()}}
        ours.process_env_step(rewards, dones, extras)
        theirs.process_env_step(rewards, dones, extras)
        if i % steps == steps - 1:
            ours._flush_episodes()
    ours._flush_episodes()
    assert len(theirs.rewbuffer) > 10
    assert list(ours.rewbuffer) == list(theirs.rewbuffer)
    assert list(ours.lenbuffer) == list(theirs.lenbuffer)
    assert torch.equal(ours.cur_reward_sum, theirs.cur_reward_sum)
    assert len(ours.ep_extras) == len(theirs.ep_extras)
