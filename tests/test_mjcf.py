"""The generated Cassie MJCF: checked-in copy, MuJoCo and Newton loading, parity with the public model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cassie_warp import robot
from cassie_warp.mjcf import MODEL_XML, generate_xml


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MODEL_XML))


@pytest.fixture
def reference(reference_mjcf) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(reference_mjcf))


def _reference_name(name: str) -> str:
    return "cassie-pelvis" if name == robot.PELVIS_BODY else name.replace("_", "-")


def _id(m: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(m, obj, name)
    assert i >= 0, f"{name!r} not found"
    return i


def _rot(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def _inertia_in_body_frame(m: mujoco.MjModel, body: int) -> np.ndarray:
    # Principal moments and axes are not unique (ordering, signs), the matrix is.
    r = _rot(m.body_iquat[body])
    return r @ np.diag(m.body_inertia[body]) @ r.T


def _joint_pairs(model, reference):
    for j in range(model.njnt):
        name = model.jnt(j).name
        # The reference's free joint is unnamed; it is joint 0 in both models.
        rj = 0 if name == robot.PELVIS_BODY else _id(reference, mujoco.mjtObj.mjOBJ_JOINT, _reference_name(name))
        yield name, j, rj


def test_checked_in_xml_is_generated():
    assert MODEL_XML.read_text() == generate_xml(), "run `python -m cassie_warp.mjcf` to regenerate"


def test_sizes(model):
    assert (model.nq, model.nv, model.nu, model.neq) == (35, 32, 10, 4)
    assert (model.nq, model.nv, model.nu) == (robot.NQ, robot.NV, robot.NU)
    assert all(model.eq_type == mujoco.mjtEq.mjEQ_CONNECT)


class TestAgainstReference:
    def test_mass(self, model, reference):
        assert model.body_mass.sum() == pytest.approx(33.312, abs=1e-9)
        assert model.body_mass.sum() == pytest.approx(reference.body_mass.sum(), abs=1e-9)
        for b in range(1, model.nbody):
            rb = _id(reference, mujoco.mjtObj.mjOBJ_BODY, _reference_name(model.body(b).name))
            assert model.body_mass[b] == pytest.approx(reference.body_mass[rb], abs=1e-9), model.body(b).name

    def test_inertia(self, model, reference):
        for b in range(1, model.nbody):
            name = model.body(b).name
            rb = _id(reference, mujoco.mjtObj.mjOBJ_BODY, _reference_name(name))
            ours, theirs = _inertia_in_body_frame(model, b), _inertia_in_body_frame(reference, rb)
            # MuJoCo's eigen-decomposition round trip loses ~1e-7 kg·m² on these ~1e-2 inertias.
            np.testing.assert_allclose(ours, theirs, atol=1e-7, rtol=1e-5, err_msg=name)
            # The reference's right hip roll has the left one's lateral CoM offset (0.1 mm), not its mirror.
            atol = 2.5e-4 if name == "right_hip_roll" else 1e-9
            np.testing.assert_allclose(model.body_ipos[b], reference.body_ipos[rb], atol=atol, err_msg=name)

    def test_body_frames(self, model, reference):
        for b in range(1, model.nbody):
            name = model.body(b).name
            rb = _id(reference, mujoco.mjtObj.mjOBJ_BODY, _reference_name(name))
            pos, ref_pos = model.body_pos[b].copy(), reference.body_pos[rb].copy()
            if name == robot.PELVIS_BODY:
                # Our pelvis starts at standing height, the reference's in the air.
                pos[2] = ref_pos[2] = 0.0
            np.testing.assert_allclose(pos, ref_pos, atol=1e-9, err_msg=name)
            # Compare rotations, not quaternions (q and -q are the same frame); the reference's
            # frames are written to 5-6 digits.
            np.testing.assert_allclose(_rot(model.body_quat[b]), _rot(reference.body_quat[rb]), atol=2e-6, err_msg=name)

    def test_joints(self, model, reference):
        for name, j, rj in _joint_pairs(model, reference):
            assert model.jnt_type[j] == reference.jnt_type[rj], name
            assert model.jnt_limited[j] == reference.jnt_limited[rj], name
            # Ranges are written in degrees to 3-4 digits in both models.
            np.testing.assert_allclose(model.jnt_range[j], reference.jnt_range[rj], atol=1e-5, err_msg=name)
            np.testing.assert_allclose(model.jnt_axis[j], reference.jnt_axis[rj], atol=1e-12, err_msg=name)
            assert model.jnt_stiffness[j] == pytest.approx(reference.jnt_stiffness[rj]), name
            qa, rqa = model.jnt_qposadr[j], reference.jnt_qposadr[rj]
            assert model.qpos_spring[qa] == pytest.approx(reference.qpos_spring[rqa], abs=1e-5), name
            dofs = {mujoco.mjtJoint.mjJNT_FREE: 6, mujoco.mjtJoint.mjJNT_BALL: 3}.get(model.jnt_type[j], 1)
            da, rda = model.jnt_dofadr[j], reference.jnt_dofadr[rj]
            np.testing.assert_allclose(model.dof_damping[da : da + dofs], reference.dof_damping[rda : rda + dofs])
            np.testing.assert_allclose(model.dof_armature[da : da + dofs], reference.dof_armature[rda : rda + dofs])

    def test_actuators(self, model, reference):
        for a in range(model.nu):
            ra = _id(reference, mujoco.mjtObj.mjOBJ_ACTUATOR, _reference_name(model.actuator(a).name))
            np.testing.assert_allclose(model.actuator_gear[a], reference.actuator_gear[ra])
            np.testing.assert_allclose(model.actuator_ctrlrange[a], reference.actuator_ctrlrange[ra])
            assert model.actuator_ctrllimited[a] == reference.actuator_ctrllimited[ra]
            joint = model.jnt(model.actuator_trnid[a, 0]).name
            assert reference.jnt(reference.actuator_trnid[ra, 0]).name == _reference_name(joint)

    def test_equality_anchors(self, model, reference):
        assert model.neq == reference.neq
        body_name = lambda m, i: m.body(i).name  # noqa: E731
        ref_eqs = {
            (body_name(reference, reference.eq_obj1id[e]), body_name(reference, reference.eq_obj2id[e])): e
            for e in range(reference.neq)
        }
        for e in range(model.neq):
            pair = tuple(_reference_name(body_name(model, i)) for i in (model.eq_obj1id[e], model.eq_obj2id[e]))
            re = ref_eqs[pair]
            assert model.eq_type[e] == reference.eq_type[re]
            np.testing.assert_allclose(model.eq_data[e, :3], reference.eq_data[re, :3], atol=1e-12)
            # The second anchor is compiled from the bodies' poses at qpos0: our frames agree to ~1e-6.
            np.testing.assert_allclose(model.eq_data[e, 3:6], reference.eq_data[re, 3:6], atol=5e-6)
            np.testing.assert_allclose(model.eq_solref[e], reference.eq_solref[re])
            np.testing.assert_allclose(model.eq_solimp[e], reference.eq_solimp[re])


def test_standing_pose_closes_loops_and_touches_floor(model):
    d = mujoco.MjData(model)
    d.qpos[:] = robot.STANDING_QPOS
    mujoco.mj_forward(model, d)
    equality = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert equality.sum() == 12  # four connects, three rows each
    assert np.abs(d.efc_pos[equality]).max() < 1e-5
    for side in robot.SIDES:
        foot = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_foot")
        body_geoms = np.flatnonzero(model.geom_bodyid == foot)
        geoms = [g for g in body_geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
        assert len(geoms) == 1
        g = geoms[0]
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
        radius, half_length = model.geom_size[g, :2]
        axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
        ends_z = d.geom_xpos[g, 2] + np.array([1.0, -1.0]) * half_length * axis[2]
        assert abs(ends_z.min() - radius) < 1e-3, side
    for j in range(model.njnt):
        if model.jnt_limited[j]:
            q = d.qpos[model.jnt_qposadr[j]]
            assert model.jnt_range[j, 0] <= q <= model.jnt_range[j, 1], model.jnt(j).name


def test_robot_index_tables(model):
    for name, adr in robot.JOINT_QPOS.items():
        j = _id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.jnt_qposadr[j] == adr, name
        assert model.jnt_dofadr[j] == robot.JOINT_QVEL[name], name
    assert len(robot.JOINT_QPOS) == model.njnt - 1  # every joint but the free one
    assert tuple(model.actuator(a).name for a in range(model.nu)) == robot.ACTUATOR_NAMES
    motor_joints = model.actuator_trnid[:, 0]
    np.testing.assert_array_equal(model.jnt_qposadr[motor_joints], robot.MOTOR_QPOS)
    np.testing.assert_array_equal(model.jnt_dofadr[motor_joints], robot.MOTOR_QVEL)
    np.testing.assert_allclose(model.actuator_gear[:, 0], robot.GEAR)
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], robot.MOTOR_TORQUE_LIMIT)
    passive = [f"{s}_{j}" for s in robot.SIDES for j in robot.MEASURED_PASSIVE_JOINTS]
    passive_ids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in passive]
    np.testing.assert_array_equal(model.jnt_qposadr[passive_ids], robot.PASSIVE_QPOS)
    np.testing.assert_array_equal(model.jnt_dofadr[passive_ids], robot.PASSIVE_QVEL)
    np.testing.assert_allclose(robot.STANDING_QPOS[robot.MOTOR_QPOS], robot.NEUTRAL_MOTOR_POS, atol=1e-4)
    stiff = {model.jnt(j).name: model.jnt_stiffness[j] for j in range(model.njnt) if model.jnt_stiffness[j]}
    springs = (("shin", robot.SHIN_STIFFNESS), ("heel_spring", robot.HEEL_SPRING_STIFFNESS))
    assert stiff == {f"{s}_{j}": k for s in robot.SIDES for j, k in springs}
    foot_site = _id(model, mujoco.mjtObj.mjOBJ_SITE, "left_foot_center")
    np.testing.assert_allclose(model.site_pos[foot_site], robot.FOOT_CENTER)


def test_loads_in_newton(model):
    from cassie_warp.sim import CassieSim, SimCfg

    sim = CassieSim(SimCfg(), num_worlds=2, device="cpu")
    mjm = sim.solver.mj_model
    assert (mjm.nq, mjm.nv, mjm.nu, mjm.neq) == (model.nq, model.nv, model.nu, model.neq)
    np.testing.assert_allclose(mjm.qpos0, model.qpos0, atol=1e-6)
    np.testing.assert_allclose(mjm.actuator_gear[:, 0], model.actuator_gear[:, 0])
    np.testing.assert_allclose(mjm.actuator_ctrlrange, model.actuator_ctrlrange, rtol=1e-6)
    np.testing.assert_allclose(mjm.body_mass.sum(), model.body_mass.sum(), rtol=1e-6)
    np.testing.assert_allclose(sim.qpos.numpy(), np.tile(robot.STANDING_QPOS, (2, 1)), atol=1e-6)
