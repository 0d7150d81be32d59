"""Random streams: one independent stream per (stage, policy step, world).

Warp passes a ``uint32`` state to a ``@wp.func`` by value, so a helper that draws must hand the
advanced state back (``value, rng = helper(rng, ...)``); otherwise the caller's next draw repeats
the helper's first one.
"""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})

# Stages that draw random numbers; each gets its own stream in every policy step.
STREAM_COMMANDS = wp.constant(0)
STREAM_RESET = wp.constant(1)
STREAM_OBSERVATIONS = wp.constant(2)
NUM_STREAMS = wp.constant(4)


@wp.func
def element_draw(base: wp.uint32, element: int, lo: float, hi: float) -> float:
    """A uniform draw in [lo, hi) keyed by an element's index (a body, say) under ``base``: the same
    element gets the same draw whatever order, or however many others, a model lists."""
    rng = wp.rand_init(int(base), element)
    return wp.randf(rng, lo, hi)


@wp.func
def stream(seed: int, stage: int, step: int, world: int) -> wp.uint32:
    """The state of ``stage``'s stream of ``world`` at policy step ``step``; distinct
    (stage, step, world) never share a state, unlike additive offsets that can alias."""
    return wp.rand_init(seed, int(wp.rand_init(step * NUM_STREAMS + stage, world)))
