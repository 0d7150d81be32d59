"""Sim-to-sim validation: the footstep environment's own pipeline on C MuJoCo, against Newton.

  mujoco_sim  C MuJoCo robots behind CassieSim's interface (PD kernel on Warp's CPU device)
  envs        MujocoFootstepEnv: CassieFootstepEnv with that simulator; make_env for either backend
  suite       the validation tests, run on either simulator, and their scores
  report      the Newton-vs-MuJoCo table, verdict and stress sweep
  render      MP4 and live viewer of a MuJoCo world

Submodules are imported where used: ``render`` must be importable before ``mujoco`` is, so that a
headless caller can still choose MuJoCo's OpenGL backend.
"""
