"""Where a play run's pictures go: an MP4 file (offscreen) or MuJoCo's interactive viewer."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import mujoco
import numpy as np

from cassie_warp import robot
from cassie_warp.play.footsteps import FootstepLog
from cassie_warp.play.scene import WorldScene
from cassie_warp.render import Mp4Writer, RenderUnavailable, has_display, offscreen_renderer


class Video:
    """Frames of the scene into an MP4."""

    def __init__(self, path: Path, scene: WorldScene, width: int, height: int, fps: float, high_quality: bool = False):
        self.scene = scene
        # Mesa's software rasteriser spends most of a frame resolving the multisampled buffer and
        # on the shadow map and the floor's reflection: without them a frame renders about four
        # times faster, with jagged edges.
        scene.model.vis.quality.offsamples = 4 if high_quality else 0
        self.renderer = offscreen_renderer(scene.model, width, height)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            self.renderer.scene.flags[flag] = high_quality
        try:
            self.writer = Mp4Writer(path, width, height, fps)
        except Exception:
            self.renderer.close()
            raise

    def show(self, qpos: np.ndarray, log: FootstepLog) -> bool:
        self.writer.write(self.scene.render(self.renderer, qpos, log))
        return True

    def close(self) -> int:
        """Finish the file; return the frames written."""
        try:
            return self.writer.close()
        finally:
            self.renderer.close()


class Viewer:
    """MuJoCo's passive viewer on the scene, paced to real time; it follows the first world's
    pelvis and leaves the camera to the mouse."""

    def __init__(self, scene: WorldScene, frame_dt: float):
        if not has_display():
            raise RenderUnavailable(
                "--viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); leave it out to write an MP4"
            )
        import mujoco.viewer

        self.scene, self.frame_dt, self.last = scene, frame_dt, None
        self.data = mujoco.MjData(scene.model)
        before = set(threading.enumerate())
        try:
            self.handle = mujoco.viewer.launch_passive(scene.model, self.data)
        except Exception as exc:  # GLFW's and the GL driver's errors differ
            raise RenderUnavailable(f"cannot open MuJoCo's viewer ({type(exc).__name__}: {exc})") from exc
        self.threads = [t for t in threading.enumerate() if t not in before]
        cam = self.handle.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, robot.PELVIS_BODY)
        cam.distance, cam.azimuth, cam.elevation = scene.camera.distance, scene.camera.azimuth, scene.camera.elevation

    def show(self, qpos: np.ndarray, log: FootstepLog) -> bool:
        """Draw one frame; False once the window is closed."""
        if not self.handle.is_running():
            return False
        with self.handle.lock():
            self.scene.pose(self.data, qpos[0], 0)
            self.handle.user_scn.ngeom = 0
            self.scene.decorate(self.handle.user_scn, qpos, log)
        self.handle.sync()
        now = time.perf_counter()
        if self.last is not None:
            time.sleep(max(0.0, self.frame_dt - (now - self.last)))
        self.last = time.perf_counter()
        return True

    def close(self) -> int:
        self.handle.close()
        # The viewer's window thread is a daemon: exiting while it tears its GL context down
        # crashes the interpreter.
        for thread in self.threads:
            thread.join(timeout=10.0)
        return 0
