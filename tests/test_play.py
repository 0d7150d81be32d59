"""tasks/play.py: an MP4 of a tiny run with its footsteps drawn in, the summary line, the footstep
files it reads, and one-line refusals of bad input."""

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from helpers import load_script

from cassie_warp import cli
from cassie_warp.play import commands
from cassie_warp.play.footsteps import FootstepLog, Touchdown
from cassie_warp.play.scene import PENDING_RGBA, WorldScene, render_model
from cassie_warp.render import error_color, ffmpeg_executable, pick_gl_backend
from cassie_warp.sim import CassieSim
from cassie_warp.sim import MujocoCassieSim

REPO = Path(__file__).resolve().parents[1]
play = load_script("play_task", REPO / "tasks" / "play.py")


def _gl_backend() -> tuple[str | None, str | None]:
    """The OpenGL backend that renders offscreen here, or None and why not, leaving MUJOCO_GL as
    it was."""
    if ffmpeg_executable() is None:
        return None, "no MP4 encoder (imageio-ffmpeg) installed"
    before = os.environ.get("MUJOCO_GL")
    try:
        backend = pick_gl_backend()
    finally:
        if before is None:
            os.environ.pop("MUJOCO_GL", None)
    if backend is None:
        return None, "no OpenGL backend renders offscreen here (Mesa's EGL or OSMesa: libegl-mesa0 or libosmesa6)"
    return backend, None


@pytest.mark.slow
def test_tiny_run_writes_a_decodable_mp4_with_a_summary(tiny_checkpoint, tmp_path):
    backend, missing = _gl_backend()
    if missing:
        # CI provides a backend (.ci/run): there a missing one fails instead of skipping.
        if os.environ.get("CI"):
            pytest.fail(f"{missing}; .ci/run should have installed it")
        pytest.skip(missing)
    import imageio_ffmpeg

    out = tmp_path / "walk.mp4"
    argv = ["--policy", str(tiny_checkpoint), "--worlds", "2", "--seconds", "0.5", "--commands", "sequence"]
    argv += ["--width", "160", "--height", "120", "--fps", "20", "--out", str(out)]
    proc = subprocess.run(
        [sys.executable, str(REPO / "tasks" / "play.py"), *argv],
        env=dict(os.environ, MUJOCO_GL=backend),
        check=False,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    # 20 policy steps at 40 Hz, a frame every second step, and the first frame before any step.
    summary = proc.stdout.strip().splitlines()[-1]
    pattern = (
        r"2 world\(s\), 0\.5 s: \d+ touchdowns?, mean step error (n/a|\d+\.\d{3} m), \d+ falls?; "
        rf"wrote {re.escape(str(out))} \(11 frames, 160x120, 20 fps\) in \d+\.\d s"
    )
    assert re.fullmatch(pattern, summary), proc.stdout
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(120, 160, 3) for f in reader]
    assert meta["size"] == (160, 120) and len(frames) == 11
    # A picture, not a blank buffer: sky, floor and robot differ.
    assert all(f.std() > 10 for f in frames)


class _Buffers:
    """The environment buffers FootstepLog reads, as Warp arrays answer ``numpy()``."""

    def __init__(self, n):
        self.arrays = {
            "target": np.zeros((n, 2, 2)),
            "touchdown": np.zeros((n, 2), int),
            "step_error": np.zeros((n, 2)),
            "touchdown_pos": np.zeros((n, 2, 2)),
        }

    def __getattr__(self, name):
        return SimpleNamespace(numpy=lambda: self.arrays[name])


def test_footstep_log_pairs_each_touchdown_with_the_target_it_answered():
    buf = _Buffers(2)
    env = SimpleNamespace(num_envs=2, buf=buf)
    buf.arrays["target"][:] = [[[0.3, 0.1], [0.0, -0.1]], [[0.3, 0.1], [0.0, -0.1]]]
    log = FootstepLog(env, trail=2)
    # Both worlds' left feet land; the kernel has already replaced their targets.
    buf.arrays["touchdown"][:, 0] = 1
    buf.arrays["step_error"][:, 0] = [0.05, 0.2]
    buf.arrays["touchdown_pos"][:, 0] = [[0.33, 0.14], [0.5, 0.1]]
    buf.arrays["target"][:, 0] = [0.6, 0.1]
    log.update(env, np.array([False, True]))
    # World 1 fell in that step: its touchdown is not counted and its trail starts afresh.
    assert log.touchdowns == 1 and log.errors == [0.05] and log.falls == 1
    (td,) = log.trail[0]
    assert td.foot == 0 and np.allclose(td.target, [0.3, 0.1]) and np.allclose(td.position, [0.33, 0.14])
    assert not log.trail[1] and np.allclose(log.pending[:, 0], [0.6, 0.1])
    buf.arrays["touchdown"][:] = 0
    buf.arrays["touchdown"][0, 1] = 1
    buf.arrays["step_error"][0, 1] = 0.15
    for _ in range(3):
        log.update(env, np.zeros(2, bool))
    assert len(log.trail[0]) == 2 and log.touchdowns == 4
    assert log.summary() == "4 touchdowns, mean step error 0.125 m, 1 fall"


def _scene(num_worlds: int):
    from cassie_warp.config import footstep_env_cfg

    model = render_model(footstep_env_cfg(play=True).sim)
    return model, WorldScene(model, num_worlds, spacing=1.5)


def test_markers_are_drawn_in_the_error_colour_beside_each_world():
    model, scene = _scene(2)
    good, bad = 0.02, 0.5
    log = SimpleNamespace(
        pending=np.array([[[1.0, 0.1], [1.0, -0.1]], [[2.0, 0.1], [2.0, -0.1]]]),
        trail=[
            [Touchdown(0, np.array([0.3, 0.1]), np.array([0.31, 0.1]), good)],
            [Touchdown(1, np.array([0.3, -0.1]), np.array([0.8, -0.1]), bad)],
        ],
    )
    qpos = np.tile(model.qpos0, (2, 1))
    data = mujoco.MjData(model)
    scene.pose(data, qpos[1], 1)
    one_robot = mujoco.MjvScene(model, maxgeom=1000)
    mujoco.mjv_addGeoms(model, data, scene.option, scene.perturb, int(mujoco.mjtCatBit.mjCAT_DYNAMIC), one_robot)
    scn = mujoco.MjvScene(model, maxgeom=1000)
    scene.decorate(scn, qpos, log)
    added = [scn.geoms[i] for i in range(scn.ngeom)]
    # The second world's robot, then per world a disc, a sphere and a line per touchdown and two
    # pending discs; markers belong to no model object.
    robot, markers = added[: one_robot.ngeom], added[one_robot.ngeom :]
    assert one_robot.ngeom > 10 and all(g.objid >= 0 for g in robot)
    assert len(markers) == 2 * (3 + 2) and all(g.objid == -1 for g in markers)
    np.testing.assert_allclose(robot[0].pos, one_robot.geoms[0].pos)
    offsets = scene.offsets[:, 1]
    assert offsets[0] < 0 < offsets[1] and math.isclose(offsets[1] - offsets[0], 1.5)
    for w, error in ((0, good), (1, bad)):
        disc, sphere, line = markers[5 * w : 5 * w + 3]
        assert disc.type == mujoco.mjtGeom.mjGEOM_CYLINDER and sphere.type == mujoco.mjtGeom.mjGEOM_SPHERE
        assert line.type == mujoco.mjtGeom.mjGEOM_LINE
        np.testing.assert_allclose(disc.rgba[:3], error_color(error), atol=1e-6)
        np.testing.assert_allclose(sphere.rgba[:3], error_color(error), atol=1e-6)
        # Each world's markers move with it.
        assert math.isclose(disc.pos[1], log.trail[w][0].target[1] + offsets[w], abs_tol=1e-6)
        assert math.isclose(sphere.pos[0], log.trail[w][0].position[0], abs_tol=1e-6)
        for pending in markers[5 * w + 3 : 5 * w + 5]:
            np.testing.assert_allclose(pending.rgba, PENDING_RGBA, atol=1e-6)
    assert not np.allclose(error_color(good), error_color(bad))


def test_the_camera_follows_the_worlds_with_a_lag():
    model, scene = _scene(1)
    qpos = np.tile(model.qpos0, (1, 1))
    scene.follow(qpos, 0.0)
    assert np.allclose(scene.camera.lookat[:2], qpos[0, :2])
    qpos[0, 0] += 1.0
    scene.follow(qpos, 0.05)
    moved = scene.camera.lookat[0] - model.qpos0[0]
    assert 0.0 < moved < 0.2
    for _ in range(200):
        scene.follow(qpos, 0.05)
    assert math.isclose(scene.camera.lookat[0], qpos[0, 0], abs_tol=1e-3)


def test_footstep_files(tmp_path):
    listed = [[0.2, 0], [0.4, 15], [0.4, -15]]
    as_json = tmp_path / "steps.json"
    as_json.write_text(json.dumps(listed))
    as_csv = tmp_path / "steps.csv"
    as_csv.write_text("L,theta\n# the first step\n0.2,0\n\n0.4, 15\n0.4,-15\n")
    expected = [(length, math.radians(angle)) for length, angle in listed]
    for path in (as_json, as_csv):
        assert np.allclose(commands.read_steps(path), expected)
    plan = commands.from_file(as_csv)
    # Left foot first, alternating, each on a consecutive touchdown after stepping in place.
    left, right = ([tuple(np.round(c, 6)) for c in foot if np.any(c)] for foot in plan.table)
    assert left == [(0.2, 0.0), (0.4, round(math.radians(-15), 6))]
    assert right == [(0.4, round(math.radians(15), 6))]
    assert plan.commands["mode"] == "sequence" and plan.touchdowns is not None


@pytest.fixture
def no_simulator(monkeypatch):
    def built(*args, **kwargs):
        raise AssertionError("a simulator was built before the input was checked")

    monkeypatch.setattr(CassieSim, "__init__", built)
    monkeypatch.setattr(MujocoCassieSim, "__init__", built)
    # A refusal comes before any rendering: no backend needs probing.
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL") or "egl")


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--fps", "7"], "--fps must divide the policy rate of 40 Hz"),
        (["--width", "161"], "--width must be an even number"),
        (["--worlds", "0"], "--worlds must be in [1, 16]"),
        (["--out", "walk.gif"], "--out must be an .mp4 file"),
        (["--out", "{folder}"], "--out must be an .mp4 file"),
        (["--length", "-0.2"], "step length must be in [0, 1.5] m"),
        (["--commands", "random", "--random-range", "7"], "--random-range must be one of 0: ±0.3 m, ±0°"),
        (["--commands", "file"], "--commands file needs --steps-file"),
        (["--commands", "random", "--steps-file", "{csv}"], "--steps-file is for --commands file"),
        (["--steps-file", "{missing}"], "steps file not found"),
        (["--steps-file", "{bad_row}"], "row 2: expected L, theta (two numbers)"),
        (["--steps-file", "{bad_json}"], "is not valid JSON"),
        (["--steps-file", "{txt}"], "--steps-file must end in .json or .csv"),
        (["--policy", "{missing}"], "policy file not found"),
    ],
)
def test_refusals(capsys, tmp_path, no_simulator, argv, expected):
    files = {
        "csv": tmp_path / "ok.csv",
        "missing": tmp_path / "missing.csv",
        "bad_row": tmp_path / "bad.csv",
        "bad_json": tmp_path / "bad.json",
        "txt": tmp_path / "steps.txt",
        "folder": tmp_path / "clips.mp4",
    }
    files["folder"].mkdir()
    files["csv"].write_text("0.3,0\n")
    files["bad_row"].write_text("0.3,0\n0.3,left\n")
    files["bad_json"].write_text("[[0.3, 0],")
    files["txt"].write_text("0.3 0\n")
    argv = [a.format(**files) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "walk.mp4")]
    with pytest.raises(SystemExit) as exc:
        cli.run(lambda: play.main(cli.parse(play.PlayArgs, args=argv)))
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2, err
    assert "Traceback" not in err and len(err.splitlines()) == 1 and "error: " in err, err
    assert expected in err, err
    assert not (tmp_path / "walk.mp4").exists()


def test_viewer_without_a_display_is_refused(capsys, monkeypatch, no_simulator):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SystemExit) as exc:
        cli.run(lambda: play.main(cli.parse(play.PlayArgs, args=["--viewer"])))
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and len(err.splitlines()) == 1, err
    assert "--viewer needs a display" in err, err


def test_default_policy_is_the_newest_checkpoint_under_runs(tmp_path, monkeypatch):
    monkeypatch.setattr(play, "REPO", tmp_path)
    path, why = play.default_policy()
    assert path == tmp_path / play.SNAPSHOT and "committed base policy" in why
    for i, name in enumerate(("a/model_10.pt", "b/model_2.pt", "b/model_best.pt")):
        f = tmp_path / "runs" / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(b"")
        os.utime(f, (1000 + i, 1000 + i))
    # b/model_2.pt is newer than a/model_10.pt; model_best.pt is no training checkpoint.
    path, why = play.default_policy()
    assert path == tmp_path / "runs" / "b" / "model_2.pt" and "newest" in why
