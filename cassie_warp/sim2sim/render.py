"""Looking at a MuJoCo run: an MP4 of one world (offscreen ``mujoco.Renderer``) or a live viewer.

Both are ``on_step`` hooks for ``suite.run_suite``: after every policy step they copy the chosen
world's qpos into an MjData of their own and show it (the video from a camera following the pelvis).

MuJoCo picks its OpenGL backend when ``mujoco`` is first imported, so a headless caller chooses
``MUJOCO_GL`` (egl or osmesa) before that; ``pick_gl_backend`` probes which works in a subprocess.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\".1\"/></worldbody></mujoco>')\n"
    "r = mujoco.Renderer(m, 8, 8); r.update_scene(mujoco.MjData(m)); r.render()\n"
)


def has_display() -> bool:
    return sys.platform != "linux" or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def pick_gl_backend() -> str | None:
    """Set MUJOCO_GL to a backend that renders offscreen here, unless it is set; return it, or
    None when none works. Call before anything imports mujoco."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    for backend in (["glfw"] if has_display() else []) + ["egl", "osmesa"]:
        env = dict(os.environ, MUJOCO_GL=backend)
        try:
            ok = (
                subprocess.run(
                    [sys.executable, "-c", _PROBE], env=env, check=False, capture_output=True, timeout=60
                ).returncode
                == 0
            )
        except (OSError, subprocess.TimeoutExpired):
            ok = False
        if ok:
            os.environ["MUJOCO_GL"] = backend
            return backend
    return None


def ffmpeg_executable() -> str | None:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return shutil.which("ffmpeg")


class RenderUnavailable(RuntimeError):
    pass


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
        self.ffmpeg = ffmpeg_executable()
        if self.ffmpeg is None:
            raise RenderUnavailable("--video needs an MP4 encoder: pip install imageio-ffmpeg, or put ffmpeg on PATH")
        self.renderer = self.proc = None
        self.frames = 0

    def _opened(self) -> None:
        import mujoco

        try:
            self.renderer = mujoco.Renderer(self.model, self.height, self.width)
        except Exception as exc:  # GL errors come from several libraries
            raise RenderUnavailable(
                f"offscreen rendering failed ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl or MUJOCO_GL=osmesa "
                "(with libegl1 or libosmesa6 installed)"
            ) from exc
        self.cam = self._camera()
        fps = round(1.0 / self.env.cfg.sim.policy_dt)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        cmd = [self.ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"]
        cmd += ["-s", f"{self.width}x{self.height}", "-r", str(fps), "-i", "-", "-pix_fmt", "yuv420p", str(self.path)]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)

    def __call__(self, env, step: int, layout) -> None:
        if not self._attach(env, layout):
            return
        self._pose()
        self.renderer.update_scene(self.data, camera=self.cam)
        self.proc.stdin.write(self.renderer.render().tobytes())
        self.frames += 1

    def close(self) -> dict:
        if self.proc is not None:
            self.proc.stdin.close()
            self.proc.wait()
        if self.renderer is not None:
            self.renderer.close()
        if self.env is None:
            return {"path": None, "error": f"no world {self.index} of test {self.test!r} ran"}
        return {"path": str(self.path), "frames": self.frames, "world": self.world}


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
