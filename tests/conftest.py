"""Tests run on Warp's CPU backend with a handful of worlds."""

import os
from pathlib import Path

import pytest
import warp as wp
from helpers import load_script

wp.config.log_level = wp.LOG_WARNING  # no per-module load lines in test output
wp.set_device("cpu")

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("CASSIE_WARP_SHARED", REPO.parent / "shared"))
REFERENCE_MJCF = SHARED / "reference" / "cassie" / "mujoco_menagerie" / "agility_cassie" / "cassie.xml"


@pytest.fixture
def reference_mjcf() -> Path:
    """The public reference model, read for facts only; tests that need it skip without it."""
    if not REFERENCE_MJCF.is_file():
        pytest.skip("reference models (../shared) not available")
    return REFERENCE_MJCF


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """A checkpoint after one tiny training iteration: untrained, but every real file format
    (its run folder also holds exported/policy.pt and exported/policy.onnx)."""
    train = load_script("train_task", REPO / "tasks" / "train.py")
    args = train.TrainArgs(device="cpu", num_envs=2, max_iterations=1, run_dir=tmp_path_factory.mktemp("tiny_policy"))
    args.ppo.num_steps_per_env = 4
    # Recurrent mini-batches split the worlds: no more batches than worlds.
    args.ppo.num_mini_batches = 1
    return train.main(args)
