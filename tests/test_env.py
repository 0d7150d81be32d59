"""The environment end to end on CPU: the rsl-rl VecEnv contract, observations, falls, NaN resets."""

import numpy as np
import pytest
import torch

from cassie_warp import robot
from cassie_warp.config import footstep_env_cfg
from cassie_warp.env import CassieFootstepEnv
from cassie_warp.kernels.observations import CRITIC_EXTRA_LAYOUT, NUM_CRITIC_OBS, POLICY_OBS_LAYOUT


def small_env(n=3, **overrides) -> CassieFootstepEnv:
    cfg = footstep_env_cfg(play=True, num_envs=n)
    for key, value in overrides.items():
        obj = cfg
        *path, last = key.split(".")
        for part in path:
            obj = getattr(obj, part)
        setattr(obj, last, value)
    return CassieFootstepEnv(cfg, device="cpu")


@pytest.fixture(scope="module")
def env():
    return small_env()


def test_vecenv_contract(env):
    obs = env.get_observations()
    assert set(obs.keys()) == {"policy", "critic"}
    assert obs["policy"].shape == (3, 42) and obs["critic"].shape == (3, NUM_CRITIC_OBS)
    assert sum(n for _, n in POLICY_OBS_LAYOUT) == 42
    assert NUM_CRITIC_OBS == 42 + sum(n for _, n in CRITIC_EXTRA_LAYOUT)
    obs, rew, dones, extras = env.step(torch.zeros(3, env.num_actions))
    for t in (obs["policy"], obs["critic"], rew, dones, extras["time_outs"]):
        assert t.dtype == torch.float32 and t.device.type == "cpu"
        assert torch.isfinite(t).all()
    assert rew.shape == dones.shape == extras["time_outs"].shape == (3,)
    assert env.num_actions == 10 and env.max_episode_length == 300
    for key in ("Metrics/step_error_m", "Metrics/fall_rate", "Reward/step"):
        assert key in extras["log"]


def test_observation_matches_simulator_state(env):
    env.step(torch.zeros(3, 10))
    obs = env.get_observations()["policy"].numpy()
    qpos, qvel = env.sim.qpos.numpy(), env.sim.qvel.numpy()
    assert np.allclose(obs[:, 0:3], qvel[:, 3:6], atol=1e-6)
    assert np.allclose(obs[:, 7:21], qpos[:, robot.MEASURED_QPOS], atol=1e-6)
    assert np.allclose(obs[:, 21:35], qvel[:, robot.MEASURED_QVEL], atol=1e-6)
    # Orientation relative to the reference heading: the heading's yaw is removed.
    heading = env.buf.heading.numpy()
    for w in range(3):
        q = qpos[w, 3:7]
        yaw = np.arctan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
        rel = obs[w, 3:7]
        rel_yaw = np.arctan2(2 * (rel[0] * rel[3] + rel[1] * rel[2]), 1 - 2 * (rel[2] ** 2 + rel[3] ** 2))
        assert np.isclose(np.angle(np.exp(1j * (yaw - heading[w] - rel_yaw))), 0.0, atol=1e-4)
        assert rel[0] >= 0 and np.isclose(np.linalg.norm(rel), 1.0, atol=1e-5)
    phase = env.buf.phase.numpy()
    assert np.allclose(obs[:, 35], np.sin(2 * np.pi * phase), atol=1e-5)
    assert np.allclose(obs[:, 36], np.cos(2 * np.pi * phase), atol=1e-5)
    ratio = env.buf.swing_ratio.numpy()
    assert np.allclose(obs[:, 37], ratio) and np.allclose(obs[:, 38], 1 - ratio)
    assert np.allclose(obs[:, 40:42], env.buf.last_cmd.numpy())


def test_pushed_over_world_terminates_and_resets():
    env = small_env()
    tilted = robot.STANDING_QPOS.copy()
    tilted[3:7] = [np.cos(0.5), np.sin(0.5), 0.0, 0.0]  # 57 degrees of roll
    env.sim.set_state(tilted, worlds=[1])
    _, _, dones, extras = env.step(torch.zeros(3, 10))
    assert dones.tolist() == [0.0, 1.0, 0.0]
    assert extras["time_outs"][1] == 0.0
    q = env.sim.qpos.numpy()[1]
    assert abs(q[2] - robot.STANDING_PELVIS_HEIGHT) < 0.01 and abs(q[4]) < 1e-6 and abs(q[5]) < 1e-6
    assert env.buf.episode_step.numpy()[1] == 0
    stats = env.read_stats()
    assert stats["episodes"] == 1 and stats["falls"] == 1


def test_nonfinite_world_is_reset_and_counted():
    env = small_env()
    bad = np.zeros(robot.NV)
    bad[8] = np.nan
    env.sim.set_state(robot.STANDING_QPOS, bad, worlds=[2])
    obs, rew, dones, _ = env.step(torch.zeros(3, 10))
    assert dones[2] == 1.0 and dones[:2].sum() == 0
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all() and torch.isfinite(rew).all()
    assert np.isfinite(env.sim.qpos.numpy()).all() and np.isfinite(env.sim.qvel.numpy()).all()
    assert env.read_stats()["unstable_resets"] == 1


def test_time_out_at_episode_end():
    # A short episode: the same counter ends a 300-step one, at a seventh of the test's time.
    env = small_env(n=2, **{"sim.test_stand": True, "termination.episode_steps": 40})
    for step in range(1, 41):
        _, _, dones, extras = env.step(torch.zeros(2, 10))
        if step < 40:
            assert dones.sum() == 0, step
    assert extras["time_outs"].tolist() == [1.0, 1.0] and dones.tolist() == [1.0, 1.0]
    assert env.buf.episode_step.numpy().tolist() == [0, 0]


def test_invalid_config_is_rejected_before_allocation():
    cfg = footstep_env_cfg(num_envs=2)
    cfg.commands.gamma = (1.3, 0.9)
    with pytest.raises(ValueError, match="reversed"):
        CassieFootstepEnv(cfg, device="cpu")
    cfg = footstep_env_cfg(num_envs=2)
    cfg.commands.resample_prob = -0.1
    with pytest.raises(ValueError, match="resample_prob"):
        CassieFootstepEnv(cfg, device="cpu")
    cfg = footstep_env_cfg(num_envs=2)
    cfg.commands.mode = "teleport"
    with pytest.raises(ValueError, match="commands.mode"):
        CassieFootstepEnv(cfg, device="cpu")
    cfg = footstep_env_cfg(num_envs=2)
    cfg.sim.policy_dt = 0.0251
    with pytest.raises(ValueError, match="whole number"):
        CassieFootstepEnv(cfg, device="cpu")


def test_returned_observations_survive_the_next_step(env):
    """The learner stores the observation it acted on after the following step."""
    obs = env.get_observations()
    kept = obs["policy"].clone()
    env.step(torch.zeros(3, 10))
    assert torch.equal(obs["policy"], kept)


def test_the_observed_command_is_the_point_the_step_reward_scores():
    """Policy observations 40:42 (L, theta of the latest command) describe, from the foot that just
    landed and in the reference heading, the target that foot's next touchdown is scored against;
    landing on it would earn the full step reward."""
    from cassie_warp.config import REWARD_TERMS

    env = small_env(2, **{"sim.test_stand": True})  # a welded pelvis: clock touchdowns, no falls
    zeros = torch.zeros(2, env.num_actions)
    cfg = env.cfg.rewards
    checked = rewarded = 0
    issued = {}  # (world, foot) -> the point its next touchdown is scored against
    for _ in range(80):
        obs, *_ = env.step(zeros)
        td = env.buf.touchdown.numpy()
        landed = env.buf.touchdown_pos.numpy()
        for w, f in np.argwhere(td):
            if (w, f) in issued:
                error = np.linalg.norm(landed[w, f] - issued[w, f])
                assert env.buf.step_error.numpy()[w, f] == pytest.approx(error, abs=1e-5)
                checked += 1
            length, theta = obs["policy"][w, 40:42].numpy()
            heading = env.buf.heading.numpy()[w]
            point = landed[w, f] + length * np.array([np.cos(heading + theta), np.sin(heading + theta)])
            np.testing.assert_allclose(env.buf.target.numpy()[w, f], point, atol=1e-5)
            issued[w, f] = point
        if len(np.argwhere(td)) == 1:
            # One touchdown this step: the step term is that foot's exp(-scale * error) alone.
            w, f = np.argwhere(td)[0]
            expected = cfg.step * np.exp(-cfg.step_error_scale * env.buf.step_error.numpy()[w, f])
            assert env._terms[w, REWARD_TERMS.index("step")].item() == pytest.approx(expected, rel=1e-5)
            rewarded += 1
    assert checked >= 2 and rewarded >= 4


def test_step_tail_charges_the_misses_beyond_its_start():
    from cassie_warp.config import REWARD_TERMS

    env = small_env(2, **{"sim.test_stand": True, "rewards.step_tail_slope": 10.0, "rewards.step_tail_start": 0.02})
    zeros = torch.zeros(2, env.num_actions)
    cfg = env.cfg.rewards
    charged = 0
    for _ in range(80):
        env.step(zeros)
        td = env.buf.touchdown.numpy()
        if len(np.argwhere(td)) == 1:
            w, f = np.argwhere(td)[0]
            error = env.buf.step_error.numpy()[w, f]
            tail = cfg.step_tail_slope * max(error - cfg.step_tail_start, 0.0)
            expected = cfg.step * (np.exp(-cfg.step_error_scale * error) - tail)
            assert env._terms[w, REWARD_TERMS.index("step")].item() == pytest.approx(expected, rel=1e-5, abs=1e-5)
            charged += tail > 0
    assert charged >= 2
