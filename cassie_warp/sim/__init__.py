"""Newton simulation core: N replicated Cassies under joint PD."""

from cassie_warp.sim.config import SimCfg
from cassie_warp.sim.simulator import CassieSim, build_model

__all__ = ["CassieSim", "SimCfg", "build_model"]
