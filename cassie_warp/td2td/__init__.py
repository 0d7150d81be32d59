"""TD2TD transition model: from the robot's state at a touchdown, the step error of every
next-step command on a grid (which footsteps the walking policy can reach next).

``collect`` (data from the simulator, branching one state into the whole grid), ``train`` (a
transposed-convolution network), ``evaluate`` (MSE, reachable-set IoU, figures) and the
``TD2TDModel.predict`` API a planner calls. The CLI is ``tasks/td2td.py``; see docs/td2td.md.
"""

from cassie_warp.td2td.grid import GridSpec, cartesian_to_polar, polar_to_cartesian
from cassie_warp.td2td.model import REACHABLE_ERROR, TD2TDModel, TD2TDNet

__all__ = ["REACHABLE_ERROR", "GridSpec", "TD2TDModel", "TD2TDNet", "cartesian_to_polar", "polar_to_cartesian"]
