"""Generate Cassie's MJCF from the tables in ``tables.py`` with ``mujoco.MjSpec``.

``python -m cassie_warp.mjcf`` rewrites ``assets/cassie/cassie.xml``; a test checks that the
checked-in file matches what this module generates.
"""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np

from cassie_warp import robot
from cassie_warp.mjcf import tables

ASSET_DIR = Path(__file__).resolve().parents[2] / "assets" / "cassie"
MODEL_XML = ASSET_DIR / "cassie.xml"

_MIRROR = {"y": np.diag([1.0, -1.0, 1.0]), "z": np.diag([1.0, 1.0, -1.0])}
# Collision filtering: the legs collide with each other and with the floor; pelvis and hips
# only with the floor.
_CONTYPE = {"body": (1, 0), "left": (2, 4), "right": (4, 2)}
_FLOOR_CONAFFINITY = 15


def _rot_from_xyaxes(xyaxes) -> np.ndarray:
    if xyaxes is None:
        return np.eye(3)
    x = np.asarray(xyaxes[:3], dtype=float)
    y = np.asarray(xyaxes[3:], dtype=float)
    x /= np.linalg.norm(x)
    y -= x * (x @ y)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def _quat_from_rot(rot: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    return quat


def _inertia_matrix(i) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = i
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _inertia_tuple(m: np.ndarray) -> list[float]:
    return [m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]]


def side_bodies(side: str) -> list[dict]:
    """Resolved rows (names prefixed, right side mirrored) for one leg, in tree order."""
    frames = {b.name: b.mirror for b in tables.LEFT_LEG}
    frames["pelvis"] = tables.PELVIS.mirror
    rows = []
    for b in tables.LEFT_LEG:
        rot = _rot_from_xyaxes(b.xyaxes)
        pos = np.array(b.pos, dtype=float)
        ipos = np.array(b.ipos, dtype=float)
        inertia = _inertia_matrix(b.inertia)
        capsules = [(c.radius, np.array(c.start, float), np.array(c.end, float)) for c in b.collision]
        joint_range = None if b.joint is None or b.joint.range_deg is None else tuple(b.joint.range_deg)
        if side == "right":
            mp, ms = _MIRROR[frames[b.parent]], _MIRROR[b.mirror]
            pos = mp @ pos
            rot = mp @ rot @ ms
            ipos = ms @ ipos
            inertia = ms @ inertia @ ms
            capsules = [(r, ms @ a, ms @ e) for r, a, e in capsules]
            # A hinge about z turns the other way once the lateral axis of its frame is y.
            if joint_range is not None and b.mirror == "y":
                joint_range = (-joint_range[1], -joint_range[0])
        parent = "pelvis" if b.parent == "pelvis" else f"{side}_{b.parent}"
        rows.append(
            dict(
                name=f"{side}_{b.name}",
                parent=parent,
                pos=pos,
                quat=_quat_from_rot(rot),
                ipos=ipos,
                mass=b.mass,
                inertia=_inertia_tuple(inertia),
                joint=b.joint,
                joint_range=joint_range,
                capsules=capsules,
            )
        )
    return rows


def _add_defaults(spec: mujoco.MjSpec) -> None:
    spec.default.geom.contype = 0
    spec.default.geom.conaffinity = 0
    spec.default.geom.condim = 1
    spec.default.geom.solref = list(tables.SOLREF)
    spec.default.equality.solref = list(tables.SOLREF)
    visual = spec.add_default("visual", spec.default)
    visual.geom.group = 2
    visual.geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    visual.geom.rgba = [0.85, 0.55, 0.15, 1.0]
    collision = spec.add_default("collision", spec.default)
    collision.geom.group = 3
    collision.geom.contype, collision.geom.conaffinity = _CONTYPE["body"]
    collision.geom.rgba = [0.2, 0.5, 0.9, 0.5]
    for side in robot.SIDES:
        d = spec.add_default(f"collision_{side}", collision)
        d.geom.contype, d.geom.conaffinity = _CONTYPE[side]


def _set_inertial(body, row_ipos, mass, inertia) -> None:
    body.ipos = list(row_ipos)
    body.mass = mass
    body.fullinertia = list(inertia)
    body.explicitinertial = True


def _add_visual_links(body, visual, child_positions, radius: float) -> None:
    for p in child_positions:
        if np.linalg.norm(p) < 1e-6:
            continue
        body.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0, 0], fromto=[0.0, 0.0, 0.0, *p])


def build_spec() -> mujoco.MjSpec:
    """Cassie standing on a floor plane."""
    spec = mujoco.MjSpec()
    spec.modelname = "cassie"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = 0.0005
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    _add_defaults(spec)
    visual = spec.find_default("visual")
    collision_class = {s: spec.find_default(f"collision_{s}") for s in robot.SIDES}
    collision_body = spec.find_default("collision")

    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    floor.condim = 3
    floor.conaffinity = _FLOOR_CONAFFINITY
    floor.friction = [tables.FLOOR_FRICTION, 0.005, 0.0001]
    floor.rgba = [0.6, 0.6, 0.6, 1.0]
    spec.worldbody.add_light(name="sun", pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)

    p = tables.PELVIS
    pelvis = spec.worldbody.add_body(name=p.name, pos=list(p.pos))
    _set_inertial(pelvis, p.ipos, p.mass, p.inertia)
    pelvis.add_freejoint(name="pelvis")
    radius, centre = tables.PELVIS_COLLISION_SPHERE
    pelvis.add_geom(collision_body, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], pos=list(centre))
    pelvis.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.09, 0.13, 0.07], pos=[0.03, 0.0, 0.02])
    pelvis.add_site(name="imu", pos=list(tables.IMU_POS), size=[0.01, 0, 0])
    pelvis.add_camera(name="track", pos=[0, -3, 0.3], xyaxes=[1, 0, 0, 0, 0, 1], mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACK)

    bodies = {"pelvis": pelvis}
    closure_links = {b1: [np.array(anchor)] for b1, _, anchor in tables.LOOP_CLOSURES}
    for side in robot.SIDES:
        rows = side_bodies(side)
        children: dict[str, list[np.ndarray]] = {}
        for r in rows:
            children.setdefault(r["parent"], []).append(r["pos"])
        for r in rows:
            body = bodies[r["parent"]].add_body(name=r["name"], pos=list(r["pos"]), quat=list(r["quat"]))
            _set_inertial(body, r["ipos"], r["mass"], r["inertia"])
            bodies[r["name"]] = body
            j = r["joint"]
            if j is not None:
                jt = body.add_joint(name=r["name"])
                jt.type = mujoco.mjtJoint.mjJNT_BALL if j.kind == "ball" else mujoco.mjtJoint.mjJNT_HINGE
                if j.kind == "hinge":
                    jt.axis = [0.0, 0.0, 1.0]
                    jt.ref = np.deg2rad(j.ref_deg)
                if r["joint_range"] is not None:
                    jt.range = list(np.deg2rad(r["joint_range"]))
                    jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                jt.damping = [j.damping, 0.0, 0.0]
                jt.armature = j.armature
                jt.stiffness = [j.stiffness, 0.0, 0.0]
            # The hips touch only the floor, like the pelvis; the lower legs also touch each other.
            cls = collision_body if r["name"].endswith("hip_pitch") else collision_class[side]
            for radius, a, e in r["capsules"]:
                body.add_geom(cls, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0, 0], fromto=[*a, *e])
            _add_visual_links(body, visual, children.get(r["name"], []) + closure_links.get(r["name"][len(side) + 1 :], []), 0.02)
        foot = bodies[f"{side}_foot"]
        foot.add_site(name=f"{side}_foot_center", pos=list(robot.FOOT_CENTER), size=[0.005, 0, 0])

    for side in robot.SIDES:
        for b1, b2, anchor in tables.LOOP_CLOSURES:
            eq = spec.add_equality(name=f"{side}_{b1}_{b2}")
            eq.type = mujoco.mjtEq.mjEQ_CONNECT
            eq.objtype = mujoco.mjtObj.mjOBJ_BODY
            eq.name1, eq.name2 = f"{side}_{b1}", f"{side}_{b2}"
            eq.data[:3] = anchor
            eq.solref = list(tables.SOLREF)

    for name, gear, limit in zip(robot.ACTUATOR_NAMES, robot.GEAR, robot.MOTOR_TORQUE_LIMIT):
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.gear[0] = gear
        act.ctrlrange = [-limit, limit]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE

    spec.add_key(name="standing", qpos=list(robot.STANDING_QPOS), qvel=list(robot.STANDING_QVEL))
    return spec


def spec_to_xml(spec: mujoco.MjSpec) -> str:
    # MjSpec writes only the components of solref that differ from MuJoCo's default, but a
    # one-number solref reads as (timeconst, 0) in Newton's importer; write both.
    return re.sub(r'solref="([^" ]+)"', r'solref="\1 1"', spec.to_xml())


def generate_xml() -> str:
    return spec_to_xml(build_spec())


TERRAIN_TILE_HALF_HEIGHT = 0.1


def add_terrain_tiles(spec: mujoco.MjSpec, tiles: int, size: float, keep_clear: float) -> int:
    """Add a grid of static box tiles (tops at the floor until raised); return how many."""
    count = 0
    half = 0.5 * size
    for i in range(tiles):
        for j in range(tiles):
            x, y = (i - 0.5 * (tiles - 1)) * size, (j - 0.5 * (tiles - 1)) * size
            if np.hypot(x, y) < keep_clear:
                continue
            _add_ground_box(spec, f"tile_{count}", x, y, half, half, [0.45, 0.5, 0.55, 1.0])
            count += 1
    return count


def _add_ground_box(spec: mujoco.MjSpec, name: str, x: float, y: float, hx: float, hy: float, rgba) -> None:
    """A static box of the world body with its top at the floor, colliding like the floor."""
    g = spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, TERRAIN_TILE_HALF_HEIGHT],
        pos=[x, y, -TERRAIN_TILE_HALF_HEIGHT],
    )
    g.condim = 3
    g.conaffinity = _FLOOR_CONAFFINITY
    g.friction = [tables.FLOOR_FRICTION, 0.005, 0.0001]
    g.rgba = rgba


STONE_HALF_HEIGHT = TERRAIN_TILE_HALF_HEIGHT


def add_stepping_stones(spec: mujoco.MjSpec, boxes, pit_depth: float) -> int:
    """Add static box stones with tops at z = 0, ``boxes[k] = (x, y, half_x, half_y)``, and sink the
    floor plane to ``-pit_depth`` so that the ground between stones is a hole; return how many.

    Stones follow each other as geoms of the world body (as terrain tiles do), so a simulator can
    move each world's stones with ``CassieSim.set_terrain_heights``: a stone lowered below the pit
    floor is a missing one.
    """
    floor = spec.geom("floor")
    if floor is None:
        raise ValueError("the model has no floor geom to sink")
    floor.pos = [0.0, 0.0, -float(pit_depth)]
    count = 0
    for x, y, hx, hy in np.asarray(boxes, dtype=float).reshape(-1, 4):
        _add_ground_box(spec, f"stone_{count}", x, y, hx, hy, [0.55, 0.5, 0.45, 1.0])
        count += 1
    return count


TEST_STAND_SOLREF = (0.002, 1.0)


def add_test_stand(spec: mujoco.MjSpec, height: float = 1.5) -> None:
    """Weld the pelvis to the world at ``height`` metres, feet clear of the floor.

    A weld keeps the free joint, so qpos/qvel keep the free-floating layout of ``robot.py``.
    """
    pelvis = spec.body(robot.PELVIS_BODY)
    pelvis.pos = [0.0, 0.0, height]
    weld = spec.add_equality(name="test_stand")
    weld.type = mujoco.mjtEq.mjEQ_WELD
    weld.objtype = mujoco.mjtObj.mjOBJ_BODY
    weld.name1 = robot.PELVIS_BODY
    # Anchor at the pelvis origin; a zero relative pose means "as at qpos0".
    weld.data[:11] = [0.0] * 10 + [1.0]
    weld.solref = list(TEST_STAND_SOLREF)
    for key in list(spec.keys):
        spec.delete(key)


def test_stand_xml(model_xml: Path | str = MODEL_XML, height: float = 1.5) -> str:
    """The model on a test stand (see ``add_test_stand``), as MJCF text."""
    spec = mujoco.MjSpec.from_file(str(model_xml))
    add_test_stand(spec, height)
    return spec_to_xml(spec)


def main() -> None:
    ASSET_DIR.mkdir(parents=True, exist_ok=True)
    MODEL_XML.write_text(generate_xml())
    print(f"wrote {MODEL_XML}")
