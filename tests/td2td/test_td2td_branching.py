"""Branching: worlds restored from one snapshot are identical, continue as the snapshotted world
would have, and differ only in the command once it is switched."""

import numpy as np
import pytest
import torch
import warp as wp

from cassie_warp.policy import load_policy
from cassie_warp.td2td.branching import WorldStore, live_views, switch_commands
from cassie_warp.td2td.collect import make_env
from cassie_warp.td2td.grid import GridSpec, rotate

N = 6
CONTINUE = 6


@pytest.fixture(scope="module")
def branched(small_collect, tiny_policy, tmp_path_factory):
    cfg = small_collect(tmp_path_factory.mktemp("branch"))
    env = make_env(cfg, N)
    policy = load_policy(tiny_policy)
    store = WorldStore(env, policy)
    env.reset()
    policy.reset(N)
    touchdown = wp.to_torch(env.buf.touchdown)
    obs = env.get_observations()["policy"]
    for _ in range(20):
        obs, _, dones, _ = env.step(policy.act(obs))
        obs = obs["policy"]
        policy.reset_done(dones)
        if touchdown[0].any():
            break
    assert touchdown[0].any(), "world 0 never touched down"
    store.capture(torch.ones(N, dtype=torch.bool))
    # World 0 walks on from its snapshot: the reference a restored branch must reproduce.
    reference = []
    for _ in range(CONTINUE):
        obs, _, dones, _ = env.step(policy.act(obs))
        obs = obs["policy"]
        policy.reset_done(dones)
        reference.append((env.sim.qpos.numpy()[0].copy(), obs[0].clone()))
    return env, policy, store, reference


def test_restored_worlds_are_identical_to_the_snapshot(branched):
    env, policy, store, _ = branched
    store.restore(np.zeros(N, dtype=np.int64))
    views = live_views(env)
    assert {"data.qpos", "data.qvel", "buf.phase", "buf.target", "buf.policy_obs", "sim.delay_line"} <= set(views)
    for key, v in views.items():
        assert torch.equal(v, v[:1].expand_as(v)), f"{key} differs between branches"
        assert torch.equal(v[0], store.saved[key][0]), f"{key} differs from the snapshot"
    for h, saved in ((policy.h, store.saved_h), (policy.c, store.saved_c)):
        assert h.shape == (policy.num_layers, N, policy.hidden_size)
        assert torch.equal(h, h[:, :1].expand_as(h)) and torch.equal(h[:, 0], saved[0])
    obs = env.get_observations()["policy"]
    assert torch.equal(obs, obs[:1].expand_as(obs))


def test_restored_worlds_continue_as_the_original(branched):
    env, policy, store, reference = branched
    store.restore(np.zeros(N, dtype=np.int64))
    obs = env.get_observations()["policy"]
    for qpos_ref, obs_ref in reference:
        obs, _, dones, _ = env.step(policy.act(obs))
        obs = obs["policy"]
        policy.reset_done(dones)
        qpos = env.sim.qpos.numpy()
        # Not bit-exact (contacts of different worlds accumulate in another order), but far below
        # anything physical.
        assert np.abs(qpos - qpos_ref).max() < 1e-4
        # Joint velocities of the stiff springs magnify micrometre differences to ~1e-3 rad/s.
        assert torch.allclose(obs, obs_ref.expand_as(obs), atol=1e-2)


def test_switching_the_command_changes_only_the_command(branched):
    env, _, store, _ = branched
    store.restore(np.zeros(N, dtype=np.int64))
    before = env.get_observations()["policy"].clone()
    target_before = wp.to_torch(env.buf.target).clone()
    g = GridSpec()
    cells = np.array([0, 29, 435, 464, 870, 899])
    commands = torch.as_tensor(g.cell_commands()[cells], dtype=torch.float32)
    foot = wp.to_torch(env.buf.touchdown).argmax(1)
    rows = torch.arange(N)
    td_xy = wp.to_torch(env.buf.touchdown_pos)[rows, foot].clone()
    assert torch.allclose(td_xy, wp.to_torch(env.sim.foot_pos)[rows, foot, :2])
    switch_commands(env, foot, td_xy, commands)
    after = env.get_observations()["policy"]
    assert torch.equal(after[:, :40], before[:, :40])
    assert torch.allclose(after[:, 40:42], commands)
    b = env.buf
    assert torch.allclose(wp.to_torch(b.foot_cmd)[rows, foot], commands)
    assert torch.allclose(wp.to_torch(b.constant_cmd), commands) and torch.allclose(wp.to_torch(b.last_cmd), commands)
    # The switched foot's target is its touchdown plus the cell's offset turned by the heading;
    # the other foot's target is untouched.
    heading = wp.to_torch(b.heading).numpy()
    offset = wp.to_torch(b.target)[rows, foot].numpy() - td_xy.numpy()
    assert np.allclose(rotate(offset, -heading), g.cell_xy()[cells], atol=1e-5)
    other = 1 - foot
    assert torch.equal(wp.to_torch(b.target)[rows, other], target_before[rows, other])
