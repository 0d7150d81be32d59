"""Watching a policy walk (``tasks/play.py``).

  commands   the command patterns a run walks, made from the evaluation's, and footstep files
  footsteps  each world's targets and touchdowns, read from the environment, and the run's totals
  scene      the worlds side by side in one MuJoCo scene, markers coloured by step error, camera
  output     an MP4 through an offscreen renderer, or MuJoCo's interactive viewer

``scene`` and ``output`` import mujoco's renderer: a headless caller picks ``MUJOCO_GL`` first
(``cassie_warp.render.pick_gl_backend``).
"""
