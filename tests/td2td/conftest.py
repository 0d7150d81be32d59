"""A tiny untrained policy for the TD2TD tests, trained once per session as tests/test_train.py does."""

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _train_module():
    if "train_task" in sys.modules:
        return sys.modules["train_task"]
    spec = importlib.util.spec_from_file_location("train_task", REPO / "tasks" / "train.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["train_task"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def tiny_policy(tmp_path_factory) -> Path:
    train = _train_module()
    args = train.TrainArgs(device="cpu", num_envs=2, max_iterations=1, run_dir=tmp_path_factory.mktemp("policy"))
    args.ppo.num_steps_per_env = 4
    # Recurrent mini-batches split the worlds: no more batches than worlds.
    args.ppo.num_mini_batches = 1
    return train.main(args)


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
