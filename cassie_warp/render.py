"""Pictures of MuJoCo scenes without a window: the OpenGL backend, an offscreen renderer, an MP4
encoder, and the colours of footstep markers.

MuJoCo reads ``MUJOCO_GL`` when its renderer module is first imported, so a headless caller picks
a backend (``pick_gl_backend``) before that; this module imports no mujoco at its top. On a
machine without a GPU, EGL and OSMesa both render through Mesa's software rasteriser (llvmpipe).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\".1\"/></worldbody></mujoco>')\n"
    "r = mujoco.Renderer(m, 8, 8); r.update_scene(mujoco.MjData(m)); r.render(); r.close()\n"
)

NO_GL_HINT = (
    "install Mesa's EGL or OSMesa (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri, or libosmesa6)"
)


NO_ENCODER = "writing an MP4 needs an encoder: pip install imageio-ffmpeg, or put ffmpeg on PATH"


class RenderUnavailable(RuntimeError):
    pass


def has_display() -> bool:
    return sys.platform != "linux" or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def pick_gl_backend() -> str | None:
    """Set MUJOCO_GL to a backend that renders offscreen here, unless it is set; return it, or
    None when none works. Call before anything imports mujoco's renderer."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    for backend in (["glfw"] if has_display() else []) + ["egl", "osmesa"]:
        env = dict(os.environ, MUJOCO_GL=backend)
        try:
            # A subprocess, because a backend that fails can take the process with it.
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


def why_no_mp4() -> str | None:
    """Why no MP4 of offscreen frames can be written here (no encoder, no offscreen OpenGL), or
    None; sets MUJOCO_GL like ``pick_gl_backend``."""
    if ffmpeg_executable() is None:
        return NO_ENCODER
    if pick_gl_backend() is None:
        return f"no OpenGL backend renders offscreen here (tried egl and osmesa): {NO_GL_HINT}"
    return None


def offscreen_renderer(model, width: int, height: int):
    """``mujoco.Renderer`` of ``model`` (its offscreen buffer grown to the frame size), or
    RenderUnavailable naming what is missing. Close it before exit: EGL's context otherwise
    complains from its destructor while the interpreter shuts down."""
    import mujoco

    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # GL errors come from several libraries
        raise RenderUnavailable(
            f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} "
            f"({type(exc).__name__}: {exc}); {NO_GL_HINT}"
        ) from exc


class Mp4Writer:
    """RGB frames piped into ffmpeg as H.264 in yuv420p, which every player and browser decodes."""

    def __init__(self, path: str | Path, width: int, height: int, fps: float):
        if width % 2 or height % 2:
            raise ValueError(f"an H.264 frame needs an even width and height, got {width}x{height}")
        ffmpeg = ffmpeg_executable()
        if ffmpeg is None:
            raise RenderUnavailable(NO_ENCODER)
        self.path, self.width, self.height, self.frames = Path(path), width, height, 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"]
        cmd += ["-s", f"{width}x{height}", "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p", str(self.path)]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)

    def write(self, frame: np.ndarray) -> None:
        if frame.shape != (self.height, self.width, 3):
            raise ValueError(f"frame of shape {frame.shape}, expected {(self.height, self.width, 3)}")
        try:
            self.proc.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
        except BrokenPipeError:
            self.close()  # raises with ffmpeg's own message
            raise RuntimeError(f"ffmpeg stopped reading frames for {self.path}") from None
        self.frames += 1

    def close(self) -> int:
        """Finish the file (once; later calls do nothing); return the frames written."""
        if self.proc.returncode is None:
            try:
                self.proc.stdin.close()
            except BrokenPipeError:
                pass  # ffmpeg has ended; its exit status and message tell why
            err = self.proc.stderr.read().decode(errors="replace").strip()
            if self.proc.wait() != 0:
                last = err.splitlines()[-1] if err else f"exit status {self.proc.returncode}"
                raise RuntimeError(f"ffmpeg failed writing {self.path}: {last}")
        return self.frames


@dataclass
class MarkerStyle:
    good_error: float = 0.1
    """Step errors up to this [m] are green."""
    bad_error: float = 0.3
    """Step errors from this [m] on are red (yellow half-way)."""
    target_radius: float = 0.06
    disc_height: float = 0.004
    touchdown_radius: float = 0.03


def error_color(error: float, style: MarkerStyle = MarkerStyle()) -> tuple[float, float, float]:
    """Green -> yellow -> red over [good_error, bad_error]."""
    s = float(np.clip((error - style.good_error) / (style.bad_error - style.good_error), 0.0, 1.0))
    green, yellow, red = np.array([0.1, 0.7, 0.2]), np.array([0.95, 0.8, 0.1]), np.array([0.85, 0.1, 0.1])
    c = green + (yellow - green) * (2 * s) if s < 0.5 else yellow + (red - yellow) * (2 * s - 1)
    return tuple(float(v) for v in c)
