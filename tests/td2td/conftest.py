"""Small CPU collection settings for the TD2TD tests."""

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_policy(tiny_checkpoint) -> Path:
    return tiny_checkpoint


@pytest.fixture(scope="session")
def small_collect(tiny_policy):
    """A factory of small CPU collection settings."""
    from cassie_warp.td2td.collect import CollectCfg

    def make(out: Path, **kw) -> "CollectCfg":
        kw.setdefault("switch_touchdown", 2)
        cfg = CollectCfg(policy=tiny_policy, out=out, device="cpu", quiet=True, **kw)
        # A short gait cycle (a touchdown every 4 policy steps) keeps CPU runs short and lets the
        # untrained policy reach its touchdowns before it falls.
        cfg.env.clock.cycle_steps = 8.0
        return cfg

    return make
