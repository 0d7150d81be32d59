"""GPU-parallel footstep-constrained walking for the biped Cassie, on Warp and Newton."""

__version__ = "0.1.0"
