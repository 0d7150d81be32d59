"""Seeding a run from a checkpoint with fewer actions: the tensors copied, the new rows zero."""

import pytest
import torch

from cassie_warp.rl import CheckpointError, PPOCfg, interface_signature
from cassie_warp.warm_start import check_seed_interface, widen_actor_state


def actor_state(actions: int, hidden: int = 8, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {
        "obs_normalizer._mean": torch.randn(1, 5, generator=g),
        "rnn.rnn.weight_ih_l0": torch.randn(4 * hidden, 5, generator=g),
        "mlp.0.weight": torch.randn(hidden, hidden, generator=g),
        "mlp.2.weight": torch.randn(actions, hidden, generator=g),
        "mlp.2.bias": torch.randn(actions, generator=g),
        "distribution.log_std_param": torch.full((actions,), -0.7),
    }


def test_outputs_gain_zero_rows_and_fresh_noise():
    old, fresh = actor_state(10, seed=1), actor_state(11, seed=2)
    fresh["distribution.log_std_param"][:] = -0.5
    out = widen_actor_state(old, fresh, 10, 11)
    for name in ("obs_normalizer._mean", "rnn.rnn.weight_ih_l0", "mlp.0.weight"):
        assert torch.equal(out[name], old[name])
    assert torch.equal(out["mlp.2.weight"][:10], old["mlp.2.weight"])
    assert torch.equal(out["mlp.2.bias"][:10], old["mlp.2.bias"])
    assert not out["mlp.2.weight"][10].any() and out["mlp.2.bias"][10] == 0
    assert torch.equal(out["distribution.log_std_param"][:10], old["distribution.log_std_param"])
    assert out["distribution.log_std_param"][10] == -0.5
    # The fresh state is a template, not modified.
    assert fresh["mlp.2.weight"][10].any()


def test_same_action_count_is_a_copy():
    old = actor_state(10, seed=1)
    out = widen_actor_state(old, actor_state(10, seed=2), 10, 10)
    assert all(torch.equal(out[k], old[k]) for k in old)


def test_other_shape_changes_are_refused():
    with pytest.raises(ValueError, match=r"rnn.rnn.weight_ih_l0: shape \(32, 5\) cannot become \(64, 5\)"):
        widen_actor_state(actor_state(10, hidden=8), actor_state(11, hidden=16), 10, 11)
    old = actor_state(10)
    del old["mlp.2.bias"]
    with pytest.raises(ValueError, match=r"missing \['mlp.2.bias'\]"):
        widen_actor_state(old, actor_state(11), 10, 11)


def seed(interface: dict | None) -> dict:
    return {"infos": {"interface": interface}}


def test_the_seed_must_fit_the_network_and_have_no_more_actions():
    ppo = PPOCfg()
    check_seed_interface(seed(interface_signature(ppo, 10)), interface_signature(ppo, 11), "x.pt")
    check_seed_interface(seed(interface_signature(ppo, 11)), interface_signature(ppo, 11), "x.pt")
    with pytest.raises(CheckpointError, match="has 11 actions, this environment 10"):
        check_seed_interface(seed(interface_signature(ppo, 11)), interface_signature(ppo, 10), "x.pt")
    wider = PPOCfg(rnn_hidden_dim=64)
    with pytest.raises(CheckpointError, match="rnn_hidden_dim: checkpoint 64 vs env/network 128"):
        check_seed_interface(seed(interface_signature(wider, 10)), interface_signature(ppo, 11), "x.pt")
    with pytest.raises(CheckpointError, match="records no interface"):
        check_seed_interface(seed(None), interface_signature(ppo, 11), "x.pt")
