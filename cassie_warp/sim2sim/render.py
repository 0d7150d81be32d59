"""Looking at a MuJoCo run: an MP4 of one world (offscreen ``mujoco.Renderer``) or a live viewer.

Both are ``on_step`` hooks for ``suite.run_suite``: after every policy step they copy the chosen
world's qpos into an MjData of their own and show it (the video from a camera following the pelvis).

MuJoCo picks its OpenGL backend when its renderer is first imported, so a headless caller chooses
``MUJOCO_GL`` (egl or osmesa) before that; ``pick_gl_backend`` (``cassie_warp.render``) probes
which works in a subprocess.
"""

from __future__ import annotations

import time
from pathlib import Path

# The shared pieces live in cassie_warp.render; tools/sim2sim.py and its tests reach them here.
from cassie_warp.render import (  # noqa: F401
    Mp4Writer,
    RenderUnavailable,
    ffmpeg_executable,
    has_display,
    offscreen_renderer,
    pick_gl_backend,
)


def _world_index(layout: list[tuple[str, int]], test: str | None, index: int) -> int:
    names = list(dict.fromkeys(name for name, _ in layout))
    for w, (name, i) in enumerate(layout):
        if (test is None or name == test) and i == index:
            return w
    raise KeyError(f"no world {index} of test {test!r} here (tests: {names})")


class _WorldFollower:
    """Shared bookkeeping: find the chosen world in the first environment that has it."""

    def __init__(self, test: str | None, index: int):
        self.test, self.index = test, index
        self.env = self.world = self.model = self.data = None

    def _attach(self, env, layout) -> bool:
        if self.env is env:
            return True
        if self.env is not None:
            return False
        try:
            self.world = _world_index(layout, self.test, self.index)
        except KeyError:
            return False
        import mujoco

        self.env, self.model = env, env.sim.model
        self.data = mujoco.MjData(self.model)
        self._opened()
        return True

    def _camera(self):
        """A side view that follows the pelvis from 3 m, looking slightly down."""
        import mujoco

        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
        cam.distance, cam.azimuth, cam.elevation = 3.0, 90.0, -15.0
        return cam

    def _pose(self) -> None:
        import mujoco

        self.data.qpos[:] = self.env.sim.mj_qpos()[self.world]
        mujoco.mj_forward(self.model, self.data)

    def _opened(self) -> None:
        pass


class VideoRecorder(_WorldFollower):
    """Stream one world's run into an MP4 at the policy rate (40 fps: real time)."""

    def __init__(self, path: str | Path, test: str | None = None, index: int = 0, width: int = 640, height: int = 480):
        super().__init__(test, index)
        self.path, self.width, self.height = Path(path), width, height
        if ffmpeg_executable() is None:
            raise RenderUnavailable("--video needs an MP4 encoder: pip install imageio-ffmpeg, or put ffmpeg on PATH")
        self.renderer = self.writer = None

    def _opened(self) -> None:
        self.renderer = offscreen_renderer(self.model, self.width, self.height)
        self.cam = self._camera()
        self.writer = Mp4Writer(self.path, self.width, self.height, round(1.0 / self.env.cfg.sim.policy_dt))

    def __call__(self, env, step: int, layout) -> None:
        if not self._attach(env, layout):
            return
        self._pose()
        self.renderer.update_scene(self.data, camera=self.cam)
        self.writer.write(self.renderer.render())

    def close(self) -> dict:
        frames = self.writer.close() if self.writer is not None else 0
        if self.renderer is not None:
            self.renderer.close()
        if self.env is None:
            return {"path": None, "error": f"no world {self.index} of test {self.test!r} ran"}
        return {"path": str(self.path), "frames": frames, "world": self.world}


class LiveViewer(_WorldFollower):
    """mujoco.viewer's passive window on one world, paced to real time."""

    def __init__(self, test: str | None = None, index: int = 0):
        super().__init__(test, index)
        if not has_display():
            raise RenderUnavailable("--view needs a display (DISPLAY or WAYLAND_DISPLAY is not set)")
        self.viewer = None
        self.last = None

    def _opened(self) -> None:
        import mujoco.viewer

        try:
            self.viewer = mujoco.viewer.launch_passive(self.model, self.data)
        except Exception as exc:
            raise RenderUnavailable(f"cannot open the viewer ({type(exc).__name__}: {exc})") from exc

    def __call__(self, env, step: int, layout) -> None:
        if not self._attach(env, layout) or not self.viewer.is_running():
            return
        with self.viewer.lock():
            self._pose()
        self.viewer.sync()
        now = time.perf_counter()
        if self.last is not None:
            time.sleep(max(0.0, env.cfg.sim.policy_dt - (now - self.last)))
        self.last = time.perf_counter()

    def close(self) -> dict:
        if self.viewer is not None:
            self.viewer.close()
        return {"world": self.world}
