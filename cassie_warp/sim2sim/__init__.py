"""Sim-to-sim validation: the footstep environment's own pipeline on C MuJoCo, against Newton.

Both simulators are the physics layer's backends (``cassie_warp.sim``); this package holds what
validation adds:

  suite       the validation tests, run on either simulator, and their scores
  report      the Newton-vs-MuJoCo table, verdict and stress sweep
  render      MP4 and live viewer of a MuJoCo world
  model_diff  the compiled models' differences

Submodules are imported where used: ``render`` must be importable before ``mujoco`` is, so that a
headless caller can still choose MuJoCo's OpenGL backend.
"""
