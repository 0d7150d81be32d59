"""Training clips: when they are recorded, what reaches TensorBoard, and failures that leave the
run going. The clip's renderer is replaced by a small script that writes a real MP4, so that these
tests need no OpenGL (tests/test_play.py renders for real)."""

import io
import textwrap
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from torch.utils.tensorboard import SummaryWriter

from cassie_warp.clips import ClipCfg, TrainingClips, add_clip, gif_bytes, play_command, read_mp4
from cassie_warp.render import ffmpeg_executable

needs_ffmpeg = pytest.mark.skipif(ffmpeg_executable() is None, reason="no MP4 encoder (imageio-ffmpeg)")

FAKE_PLAY = textwrap.dedent(
    """
    import sys
    import numpy as np
    from cassie_warp.render import Mp4Writer
    args = dict(zip(sys.argv[1::2], sys.argv[2::2]))
    if args["--policy"].endswith("broken.pt"):
        print("cannot read checkpoint"); sys.exit(2)
    w, h = int(args["--width"]), int(args["--height"])
    writer = Mp4Writer(args["--out"], w, h, int(args["--fps"]))
    for i in range(4):
        writer.write(np.full((h, w, 3), 60 * i, dtype=np.uint8))
    writer.close()
    print("1 world(s), 2.0 s: 3 touchdowns, mean step error 0.120 m, 0 falls; wrote it")
    """
)


def _tensorboard_images(log_dir: Path, tag: str) -> list:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(log_dir), size_guidance={"images": 0})
    events.Reload()
    return events.Images(tag) if tag in events.Tags()["images"] else []


@pytest.fixture
def fake_play(tmp_path):
    script = tmp_path / "play.py"
    script.write_text(FAKE_PLAY)
    return script


def test_the_gif_holds_every_frame():
    frames = np.stack([np.full((8, 10, 3), v, dtype=np.uint8) for v in (0, 120, 250)])
    gif = Image.open(io.BytesIO(gif_bytes(frames, fps=10)))
    assert gif.format == "GIF" and gif.size == (10, 8) and gif.n_frames == 3
    assert gif.info["duration"] == 100


def test_a_clip_reaches_tensorboard(tmp_path):
    frames = np.zeros((3, 12, 16, 3), dtype=np.uint8)
    frames[1, :, :, 0] = 255
    writer = SummaryWriter(log_dir=str(tmp_path))
    assert add_clip(writer, "Clips/walk", frames, 10.0, step=7)
    writer.close()
    (image,) = _tensorboard_images(tmp_path, "Clips/walk")
    assert (image.step, image.width, image.height) == (7, 16, 12)
    assert image.encoded_image_string.startswith(b"GIF8")
    assert not add_clip(object(), "Clips/walk", frames, 10.0, step=7)


def test_the_clip_command_is_play_on_the_cpu():
    cmd = play_command(Path("tasks/play.py"), Path("runs/x/model_5.pt"), Path("runs/x/videos/model_5.mp4"), ClipCfg())
    args = dict(zip(cmd[2::2], cmd[3::2]))
    assert args["--policy"] == "runs/x/model_5.pt" and args["--backend"] == "mujoco"
    assert args["--commands"] == "random" and args["--seed"] == "0"


@pytest.mark.parametrize(
    "field, value", [("seconds", 0.0), ("width", 15), ("height", 17), ("fps", 7), ("random_range", 4)]
)
def test_bad_clip_settings_are_refused(field, value):
    cfg = ClipCfg(**{field: value})
    with pytest.raises(ValueError, match=field):
        cfg.validate()
    with pytest.raises(ValueError, match="interval"):
        TrainingClips(-1, ClipCfg(), Path("."), Path("play.py"))


@needs_ffmpeg
def test_clips_follow_the_interval_and_reach_tensorboard(tmp_path, fake_play):
    writer = SummaryWriter(log_dir=str(tmp_path))
    said = []
    clips = TrainingClips(20, ClipCfg(width=16, height=16), tmp_path, fake_play, log=said.append)
    # A resumed run records at its first checkpoint, then on multiples of the interval; a clip due
    # while one renders waits for the next checkpoint.
    for it in (13, 17, 21, 25, 40, 45):
        clips.after_checkpoint(it, tmp_path / f"model_{it}.pt", writer)
        clips.poll(writer, timeout=None)
    clips.finish(45, tmp_path / "model_45.pt", writer)
    writer.close()
    assert [p.name for p in clips.recorded] == ["model_13.mp4", "model_21.mp4", "model_40.mp4"]
    frames, fps = read_mp4(clips.recorded[0])
    assert frames.shape == (4, 16, 16, 3) and fps == 10
    assert [image.step for image in _tensorboard_images(tmp_path, "Clips/walk")] == [13, 21, 40]
    assert any("3 touchdowns, mean step error 0.120 m, 0 falls" in line for line in said)


@needs_ffmpeg
def test_a_waiting_clip_is_recorded_at_the_end(tmp_path, fake_play):
    clips = TrainingClips(10, ClipCfg(width=16, height=16), tmp_path, fake_play, log=lambda _: None)
    clips.after_checkpoint(10, tmp_path / "model_10.pt", None)
    clips.after_checkpoint(20, tmp_path / "model_20.pt", None)  # still rendering 10: waits
    clips.finish(20, tmp_path / "model_20.pt", None)
    assert [p.name for p in clips.recorded] == ["model_10.mp4", "model_20.mp4"]


@needs_ffmpeg
def test_a_failed_clip_is_reported_and_training_goes_on(tmp_path, fake_play):
    said = []
    clips = TrainingClips(5, ClipCfg(width=16, height=16), tmp_path, fake_play, log=said.append)
    clips.after_checkpoint(5, tmp_path / "broken.pt", None)
    clips.poll(None, timeout=None)
    assert clips.recorded == [] and said == ["clip of iteration 5 failed: cannot read checkpoint"]
    clips.after_checkpoint(10, tmp_path / "model_10.pt", None)
    clips.finish(10, tmp_path / "model_10.pt", None)
    assert [p.name for p in clips.recorded] == ["model_10.mp4"]
