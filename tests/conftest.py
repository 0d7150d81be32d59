"""Tests run on Warp's CPU backend with a handful of worlds."""

import os
from pathlib import Path

import pytest
import warp as wp

wp.config.quiet = True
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
