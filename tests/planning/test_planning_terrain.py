"""Stepping-stone fields: each world's stones are where its seed says, in Newton and in C MuJoCo."""

import mujoco
import numpy as np
import pytest

from cassie_warp.mjcf.build import STONE_HALF_HEIGHT
from cassie_warp.planning.stones import StoneFieldCfg, field_layout, field_layouts
from cassie_warp.planning.terrain import apply_fields, box_tops, mujoco_field_spec, mujoco_field_xml, stone_model_xml

CFG = StoneFieldCfg(rows=3, cols=3, density=0.5)
SEED = 7


def test_layout_depends_on_seed_and_world_only():
    a = field_layouts(CFG, SEED, 4)
    b = [field_layout(CFG, SEED, w) for w in (3, 1)]
    np.testing.assert_array_equal(a[3].present, b[0].present)
    np.testing.assert_array_equal(a[1].present, b[1].present)
    assert any(not np.array_equal(a[0].present, f.present) for f in a[1:])
    assert not np.array_equal(a[0].present, field_layout(CFG, SEED + 1, 0).present)
    # The platforms are always there; a missing stone is not a foothold.
    f = a[0]
    assert f.present[:2].all()
    centres = f.boxes[:, :2]
    np.testing.assert_array_equal(f.footholds().contains(centres), f.present)


def test_field_geometry():
    boxes = CFG.boxes()
    s, pitch = 0.5 * CFG.stone_size, CFG.pitch
    # Start platform ends at start_x, the first row starts one gap later, rows are one pitch apart.
    assert np.isclose(boxes[0, 0] + boxes[0, 2], CFG.start_x)
    grid = boxes[2:].reshape(CFG.rows, CFG.cols, 4)
    assert np.isclose(grid[0, 0, 0] - s, CFG.start_x + CFG.gap)
    np.testing.assert_allclose(np.diff(grid[:, 0, 0]), pitch)
    np.testing.assert_allclose(np.diff(grid[0, :, 1]), pitch)
    assert np.isclose(boxes[1, 0] - boxes[1, 2], grid[-1, 0, 0] + s + CFG.gap)


def test_c_mujoco_field_matches_the_layout(tmp_path):
    field = field_layout(CFG, SEED, 2)
    m = mujoco_field_spec(field).compile()
    tops = box_tops(m)
    np.testing.assert_allclose(tops[:, :2], field.boxes[:, :2], atol=1e-9)
    np.testing.assert_allclose(tops[:, 2], field.heights(), atol=1e-9)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert np.isclose(m.geom_pos[floor, 2], -CFG.pit_depth)
    # A missing stone lies wholly below the pit floor.
    missing = ~field.present
    assert np.all(tops[missing, 2] < -CFG.pit_depth - 2 * STONE_HALF_HEIGHT)
    # The written file reads back to the same model.
    again = mujoco.MjModel.from_xml_path(str(mujoco_field_xml(field, tmp_path)))
    np.testing.assert_allclose(box_tops(again), tops, atol=1e-9)


def test_newton_worlds_match_their_layouts(tmp_path):
    from cassie_warp.sim.config import SimCfg
    from cassie_warp.sim import CassieSim

    n = 3
    fields = field_layouts(CFG, SEED, n)
    sim = CassieSim(SimCfg(model_xml=stone_model_xml(CFG, tmp_path), nconmax=48, njmax=240), n, "cpu")
    apply_fields(sim, fields)
    pos = sim.solver.mjw_model.geom_pos.numpy()[:, sim.tile_geoms]
    xpos = sim.solver.mjw_data.geom_xpos.numpy()[:, sim.tile_geoms]
    for w, f in enumerate(fields):
        np.testing.assert_allclose(pos[w, :, :2], f.boxes[:, :2], atol=1e-6)
        np.testing.assert_allclose(pos[w, :, 2] + STONE_HALF_HEIGHT, f.heights(), atol=1e-6)
        np.testing.assert_allclose(xpos[w], pos[w], atol=1e-6)
        # Newton's world w and C MuJoCo's model of field w agree box by box.
        np.testing.assert_allclose(box_tops(mujoco_field_spec(f).compile())[:, 2], pos[w, :, 2] + STONE_HALF_HEIGHT, atol=1e-6)
    assert len({tuple(f.present) for f in fields}) > 1
    with pytest.raises(ValueError):
        apply_fields(sim, field_layouts(StoneFieldCfg(rows=2, cols=3), SEED, n))
