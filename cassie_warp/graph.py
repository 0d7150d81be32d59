"""Replay a function as one CUDA graph, after a first uncaptured call has loaded its kernels."""

from __future__ import annotations

from collections.abc import Callable

import warp as wp


class GraphRunner:
    """Call ``fn`` through a captured graph on CUDA (directly on CPU, or when ``enabled`` is False).

    The first call runs ``fn`` uncaptured so that exactly the modules it uses get compiled and
    loaded; capturing then needs no module loads (the default would first load every imported
    Warp module, most of which this program never launches).
    """

    def __init__(self, fn: Callable[[], None], device, enabled: bool = True):
        self.fn = fn
        self.device = wp.get_device(device)
        self.enabled = enabled and self.device.is_cuda
        self.calls = 0
        self.graph = None

    def __call__(self) -> None:
        with wp.ScopedDevice(self.device):
            if not self.enabled or self.calls == 0:
                self.fn()
            else:
                if self.graph is None:
                    with wp.ScopedCapture(force_module_load=False) as capture:
                        self.fn()
                    self.graph = capture.graph
                wp.capture_launch(self.graph)
        self.calls += 1

    def invalidate(self) -> None:
        """Capture again on the next call (after launch parameters baked into the graph changed)."""
        self.graph = None
