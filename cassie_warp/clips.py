"""Clips of a policy while it trains: every N iterations a checkpoint walks for a few seconds in C
MuJoCo, in a process of its own, into ``<run>/videos/model_<it>.mp4``; the finished clip goes to
TensorBoard as an animated image (``Clips/walk``).

The clip's process renders offscreen and picks its own OpenGL backend, so a training process that
has already imported MuJoCo, or one on a GPU whose cores are busy, is never held up or taken down
by it: training goes on while a clip renders, and a clip that fails is reported and skipped.
"""

from __future__ import annotations

import io
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class ClipCfg:
    """What a training clip shows."""

    seconds: float = 8.0
    """Length of a clip [s]."""
    width: int = 320
    """Frame width [px]."""
    height: int = 240
    """Frame height [px]."""
    fps: int = 10
    """Frames per second (a divisor of the 40 Hz policy rate)."""
    random_range: int = 0
    """The paper's random-increment range walked (0: ±0.3 m, ±0°; up to 3: ±0.7 m, ±20°)."""

    def validate(self) -> None:
        if not self.seconds > 0:
            raise ValueError(f"video.seconds must be positive, got {self.seconds}")
        if self.width < 16 or self.height < 16 or self.width % 2 or self.height % 2:
            raise ValueError(f"video frames need an even width and height of at least 16, got {self.width}x{self.height}")
        if self.fps < 1 or 40 % self.fps:
            raise ValueError(f"video.fps must divide the 40 Hz policy rate, got {self.fps}")
        if self.random_range not in (0, 1, 2, 3):
            raise ValueError(f"video.random_range must be 0, 1, 2 or 3, got {self.random_range}")


def play_command(play_script: Path, checkpoint: Path, out: Path, cfg: ClipCfg) -> list[str]:
    """The command that renders one clip (C MuJoCo on the CPU, one world, a fixed seed, so that
    clips of successive checkpoints walk the same commands)."""
    return [
        sys.executable, str(play_script), "--policy", str(checkpoint), "--out", str(out),
        "--backend", "mujoco", "--commands", "random", "--random-range", str(cfg.random_range),
        "--seconds", f"{cfg.seconds:g}", "--width", str(cfg.width), "--height", str(cfg.height),
        "--fps", str(cfg.fps), "--seed", "0",
    ]  # fmt: skip


def read_mp4(path: Path) -> tuple[np.ndarray, float]:
    """Frames (T, H, W, 3) uint8 of an MP4, and its frame rate."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3) for f in reader]
    if not frames:
        raise ValueError(f"{path} holds no frames")
    return np.stack(frames), float(meta["fps"])


def gif_bytes(frames: np.ndarray, fps: float) -> bytes:
    """An animated GIF of frames (T, H, W, 3) uint8, looping."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    duration = max(20, round(1000.0 / fps))  # ms per frame; browsers treat less than 20 ms as 100 ms
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    return buf.getvalue()


def add_clip(writer, tag: str, frames: np.ndarray, fps: float, step: int) -> bool:
    """Log frames as an animated image, the way TensorBoard shows videos; False for a writer that
    is not TensorBoard's."""
    from tensorboard.compat.proto.summary_pb2 import Summary
    from torch.utils.tensorboard import SummaryWriter

    if not isinstance(writer, SummaryWriter):
        return False
    _, h, w, c = frames.shape
    image = Summary.Image(height=h, width=w, colorspace=c, encoded_image_string=gif_bytes(frames, fps))
    writer._get_file_writer().add_summary(Summary(value=[Summary.Value(tag=tag, image=image)]), step)
    writer.flush()
    return True


class TrainingClips:
    """Schedules clips at checkpoints and logs them when their process is done; one at a time."""

    def __init__(self, interval: int, cfg: ClipCfg, run_dir: Path, play_script: Path, log=print):
        if interval < 0:
            raise ValueError(f"the clip interval must be >= 0 (0: no clips), got {interval}")
        self.interval, self.cfg, self.dir, self.play_script, self.log = interval, cfg, Path(run_dir) / "videos", play_script, log
        self.next_due: int | None = None
        self.running: tuple[subprocess.Popen, int, Path] | None = None
        self.recorded: list[Path] = []

    def after_checkpoint(self, iteration: int, checkpoint: Path, writer) -> None:
        """Called after each checkpoint: log a finished clip, start the next one if it is due."""
        if self.interval <= 0:
            return
        self.poll(writer)
        if self.next_due is None:
            # A resumed run records at the first checkpoint it writes, then on the interval's multiples.
            self.next_due = iteration
        # A clip due while the last one still renders waits for the next checkpoint.
        if iteration < self.next_due or self.running is not None:
            return
        self.next_due = (iteration // self.interval + 1) * self.interval
        out = self.dir / f"model_{iteration}.mp4"
        self.dir.mkdir(parents=True, exist_ok=True)
        cmd = play_command(self.play_script, checkpoint, out, self.cfg)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.running = (proc, iteration, out)

    def poll(self, writer, timeout: float | None = 0.0) -> None:
        """Log the running clip if its process has ended (waiting up to ``timeout`` s; None: until it ends)."""
        if self.running is None:
            return
        proc, iteration, out = self.running
        try:
            output, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            if timeout == 0.0:
                return
            proc.kill()
            output, _ = proc.communicate()
            self.log(f"clip of iteration {iteration} not finished in {timeout:g} s: stopped")
            self.running = None
            return
        self.running = None
        lines = (output or "").strip().splitlines()
        if proc.returncode != 0 or not out.is_file():
            self.log(f"clip of iteration {iteration} failed: {lines[-1] if lines else f'exit status {proc.returncode}'}")
            return
        self.recorded.append(out)
        try:
            frames, fps = read_mp4(out)
            logged = writer is not None and add_clip(writer, "Clips/walk", frames, fps, iteration)
        except (OSError, ValueError, RuntimeError) as exc:
            self.log(f"clip of iteration {iteration}: {out} written, not logged to TensorBoard ({exc})")
            return
        summary = lines[-1].split(": ", 1)[-1].split(";")[0] if lines else ""
        self.log(f"clip of iteration {iteration}: {out}{' (TensorBoard Clips/walk)' if logged else ''}; {summary}")

    def finish(self, iteration: int, checkpoint: Path, writer, timeout: float = 300.0) -> None:
        """Wait for the clip still rendering and log it; then record the last checkpoint's clip if
        one was due that had to wait."""
        self.poll(writer, timeout=timeout)
        self.after_checkpoint(iteration, checkpoint, writer)
        self.poll(writer, timeout=timeout)
