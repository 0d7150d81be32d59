"""USD export on CPU: a 1 s clip of 2 worlds under a tiny policy, read back with pxr and compared
with what the simulator held during the rollout."""

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from helpers import load_script

from cassie_warp import robot
from cassie_warp.usd_export import error_color, frame_stride, time_codes

REPO = Path(__file__).resolve().parents[1]


export_usd = load_script("export_usd_tool", REPO / "tools" / "export_usd.py")

SPACING = (0.0, 2.5, 0.0)
FPS = 40.0


@pytest.fixture(scope="module")
def clip(tmp_path_factory, tiny_checkpoint):
    """Export the clip and keep, at every policy step, the simulator's body poses and touchdowns."""
    root = tmp_path_factory.mktemp("usd")
    checkpoint = tiny_checkpoint

    seen = {"body_q": {}, "touchdowns": [], "heading": {}}

    def on_step(step, env):
        seen["body_q"][step] = env.sim.body_q.numpy().copy()
        seen["heading"][step] = env.buf.heading.numpy().copy()
        td, err, pos = env.buf.touchdown.numpy(), env.buf.step_error.numpy(), env.sim.foot_pos.numpy()
        for w, f in zip(*np.nonzero(td)):
            seen["touchdowns"].append((int(w), int(f), step, pos[w, f].copy(), float(err[w, f])))

    out = export_usd.main(
        export_usd.Args(
            out=root / "clip.usda",
            policy=checkpoint,
            worlds=2,
            seconds=1.0,
            fps=FPS,
            commands=[0.0, 0.0, 0.15, 0.0],
            spacing=SPACING,
        ),
        on_step=on_step,
    )
    return Usd.Stage.Open(str(out)), seen


def _layout(seen, w: int):
    """The stage frame of world w: turned so that its (constant) heading points along +x, then
    moved to its slot in the row."""
    heading = seen["heading"][1][w]
    assert all(h[w] == heading for h in seen["heading"].values())
    c, s = np.cos(-heading), np.sin(-heading)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    turn = np.array([0.0, 0.0, np.sin(-heading / 2), np.cos(-heading / 2)])  # xyzw
    return rot, turn, np.array(SPACING) * w


def _quat_mul(a, b):
    """Hamilton product of xyzw quaternions."""
    (ax, ay, az, aw), (bx, by, bz, bw) = a, b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def _world_pose(stage, path: str, code: float):
    m = UsdGeom.Xformable(stage.GetPrimAtPath(path)).ComputeLocalToWorldTransform(Usd.TimeCode(code))
    q = m.ExtractRotationQuat()
    return np.array(m.ExtractTranslation()), np.array([*q.GetImaginary(), q.GetReal()])


def test_stage_metadata_and_prims(clip):
    stage, _ = clip
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == FPS
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 40.0)
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert stage.GetPrimAtPath("/World/Ground").IsA(UsdGeom.Mesh)
    for w in range(2):
        robot_prim = stage.GetPrimAtPath(f"/World/world_{w:03d}/Robot")
        names = {p.GetName() for p in robot_prim.GetChildren()}
        assert len(names) == 25 and {"pelvis", "left_foot", "right_foot", "left_shin"} <= names
        pelvis = stage.GetPrimAtPath(f"/World/world_{w:03d}/Robot/pelvis")
        assert pelvis.GetAttribute("xformOp:translate").GetNumTimeSamples() == 41
        kinds = {p.GetTypeName() for p in pelvis.GetChildren()}
        assert {"Cube", "Sphere"} <= kinds
        foot = stage.GetPrimAtPath(f"/World/world_{w:03d}/Robot/left_foot/left_foot_geom_0")
        assert foot.IsA(UsdGeom.Capsule) and UsdGeom.Imageable(foot).ComputePurpose() == UsdGeom.Tokens.default_
    # Geometry is authored once; the class prims holding it are not part of the scene.
    rendered = [p for p in stage.Traverse() if p.IsA(UsdGeom.Gprim)]
    assert not any(str(p.GetPath()).startswith("/Prototypes") for p in rendered)


def test_body_transforms_match_the_simulator(clip):
    stage, seen = clip
    bodies = [p.GetName() for p in stage.GetPrimAtPath("/World/world_000/Robot").GetChildren()]
    for step in (13, 40):
        body_q = seen["body_q"][step]
        for w in range(2):
            rot, turn, offset = _layout(seen, w)
            for b, name in enumerate(bodies):
                pos, quat = _world_pose(stage, f"/World/world_{w:03d}/Robot/{name}", step)
                np.testing.assert_allclose(pos, rot @ body_q[w, b, :3] + offset, atol=1e-5)
                assert abs(np.dot(quat, _quat_mul(turn, body_q[w, b, 3:]))) == pytest.approx(1.0, abs=1e-5)
    # The worlds start at random headings, so the layout's turn is part of the comparison, and the
    # robot moved, so the comparison is not against a constant pose.
    assert np.all(np.abs(seen["heading"][1]) > 1e-3)
    assert not np.allclose(seen["body_q"][13], seen["body_q"][40], atol=1e-3)


def test_every_touchdown_has_a_marker_at_its_position(clip):
    stage, seen = clip
    touchdowns = seen["touchdowns"]
    # Clock touchdowns in 1 s at gamma 1: right at 0.375 s, left at 0.75 s, in each world.
    assert len(touchdowns) == 4
    markers = [p for p in stage.Traverse() if p.GetName() == "touchdown"]
    assert len(markers) == len(touchdowns)
    for w, f, step, pos, err in touchdowns:
        code = float(time_codes(step, 0.025, FPS))
        footstep = next(
            p.GetParent()
            for p in markers
            if str(p.GetPath()).startswith(f"/World/world_{w:03d}/Footsteps/{robot.SIDES[f]}_")
            and p.GetParent().GetAttribute("cassie:touchdownTime").Get() == pytest.approx(step * 0.025)
        )
        marker = footstep.GetChild("touchdown")
        world_pos, _ = _world_pose(stage, str(marker.GetPath()), code)
        rot, _, offset = _layout(seen, w)
        np.testing.assert_allclose(world_pos, rot @ pos + offset, atol=1e-5)
        assert footstep.GetAttribute("cassie:stepError").Get() == pytest.approx(err, abs=1e-6)
        color = UsdGeom.Gprim(marker).GetDisplayColorAttr().Get()[0]
        np.testing.assert_allclose(color, error_color(err), atol=1e-6)
        imageable = UsdGeom.Imageable(marker)
        assert imageable.ComputeVisibility(Usd.TimeCode(code - 1)) == UsdGeom.Tokens.invisible
        assert imageable.ComputeVisibility(Usd.TimeCode(code)) == UsdGeom.Tokens.inherited
        # The foot's own capsule is centred on the foot point, so it sits on the marker then.
        capsule = f"/World/world_{w:03d}/Robot/{robot.FOOT_BODIES[f]}/{robot.FOOT_BODIES[f]}_geom_0"
        np.testing.assert_allclose(_world_pose(stage, capsule, code)[0], world_pos, atol=1e-5)
        # The target the touchdown answered is replaced by the next one at that moment.
        pending = UsdGeom.Imageable(footstep.GetChild("target"))
        assert pending.ComputeVisibility(Usd.TimeCode(code)) == UsdGeom.Tokens.invisible


def test_static_export_of_the_model(tmp_path):
    out = export_usd.main(export_usd.Args(out=tmp_path / "cassie.usd", static=True, worlds=1))
    stage = Usd.Stage.Open(str(out))
    pelvis = stage.GetPrimAtPath("/World/world_000/Robot/pelvis")
    assert pelvis.GetAttribute("xformOp:translate").GetNumTimeSamples() == 0
    assert not stage.HasAuthoredTimeCodeRange()
    z = UsdGeom.Xformable(pelvis).ComputeLocalToWorldTransform(Usd.TimeCode.Default()).ExtractTranslation()[2]
    assert z == pytest.approx(robot.STANDING_PELVIS_HEIGHT, abs=1e-4)
    assert not stage.GetPrimAtPath("/World/world_000/Footsteps")
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z


def test_frame_rates_and_colours():
    assert [frame_stride(0.025, fps) for fps in (40, 20, 10, 30, 60)] == [1, 2, 4, 1, 1]
    np.testing.assert_allclose(time_codes([0, 3, 7], 0.025, 30.0), [0.0, 2.25, 5.25])
    green, red = error_color(0.05), error_color(0.5)
    assert green[1] > green[0] and red[0] > red[1]
    assert error_color(0.1) == error_color(0.0) and error_color(0.3) == error_color(1.0)
    assert Gf.Vec3f(*error_color(0.2)) != Gf.Vec3f(*error_color(0.1))


render_usd_preview = load_script("render_usd_preview_tool", REPO / "tools" / "render_usd_preview.py")


def test_preview_of_the_clip_is_drawn(clip, tmp_path):
    from matplotlib import image as mpimg

    stage, _ = clip
    out = render_usd_preview.render_preview(stage.GetRootLayer().realPath, tmp_path / "p.png", frames=2, dpi=40)
    image = mpimg.imread(out)
    # Not blank: the ground, bodies and markers give many distinct colours.
    assert image.shape[0] > 50 and len(np.unique(image.reshape(-1, image.shape[-1]), axis=0)) > 20


def test_preview_title_names_the_worlds_and_the_sequence():
    one = render_usd_preview._title(1, {"policy": "p.pt", "sequence": "[[0.0, 0.0], [0.3, 0.25]]"})
    assert one.startswith("1 world, p.pt") and "(0, 0) → (0.3, 0.25)" in one
    assert render_usd_preview._title(3, {}).startswith("3 worlds")
