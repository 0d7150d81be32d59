"""Stepping-stone fields in the simulators: one Newton model whose stones move per world, and a C
MuJoCo model per field (C MuJoCo's batch shares one geometry, so a field is one model).

Newton: ``stone_model_xml`` writes the robot's MJCF with every box of the field (tops at 0, the
floor sunk into a pit) for ``SimCfg.model_xml``; the boxes are the world body's geoms after the
floor, which ``CassieSim`` treats as terrain tiles, and ``apply_fields`` sinks each world's missing
stones with ``CassieSim.set_terrain_heights``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import mujoco
import numpy as np

from cassie_warp.mjcf.build import MODEL_XML, STONE_HALF_HEIGHT, add_stepping_stones, spec_to_xml
from cassie_warp.planning.stones import StoneField, StoneFieldCfg


def stone_spec(cfg: StoneFieldCfg, model_xml: Path | str = MODEL_XML) -> mujoco.MjSpec:
    """The robot over a pit with every box of ``cfg`` present."""
    spec = mujoco.MjSpec.from_file(str(model_xml))
    add_stepping_stones(spec, cfg.boxes(), cfg.pit_depth)
    return spec


def stone_model_xml(cfg: StoneFieldCfg, folder: Path | str, model_xml: Path | str = MODEL_XML) -> Path:
    """Write the field's MJCF under ``folder`` (named by its content) and return its path."""
    text = spec_to_xml(stone_spec(cfg, model_xml))
    path = Path(folder) / f"stones_{hashlib.sha256(text.encode()).hexdigest()[:12]}.xml"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return path


def apply_fields(sim, fields: list[StoneField]) -> None:
    """Give every world of a Newton ``CassieSim`` (built from ``stone_model_xml``) its own field."""
    heights = np.stack([f.heights() for f in fields])
    if heights.shape[1] != len(sim.tile_geoms):
        raise ValueError(f"the model has {len(sim.tile_geoms)} terrain boxes, the fields {heights.shape[1]}")
    sim.set_terrain_heights(heights)


def mujoco_field_spec(field: StoneField, model_xml: Path | str = MODEL_XML) -> mujoco.MjSpec:
    """One field for C MuJoCo: the same boxes, missing stones sunk as in Newton."""
    spec = stone_spec(field.cfg, model_xml)
    for k, top in enumerate(field.heights()):
        g = spec.geom(f"stone_{k}")
        g.pos = [g.pos[0], g.pos[1], float(top) - STONE_HALF_HEIGHT]
    return spec


def mujoco_field_xml(field: StoneField, folder: Path | str, model_xml: Path | str = MODEL_XML) -> Path:
    """Write one field's C MuJoCo MJCF (e.g. for the sim-to-sim tool's ``SimCfg.model_xml``)."""
    text = spec_to_xml(mujoco_field_spec(field, model_xml))
    path = Path(folder) / f"field_{hashlib.sha256(text.encode()).hexdigest()[:12]}.xml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def box_tops(model: mujoco.MjModel) -> np.ndarray:
    """(number of stones, 3) centre x, y and top z of a compiled model's ``stone_k`` geoms."""
    ids = []
    while (g := mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"stone_{len(ids)}")) >= 0:
        ids.append(g)
    pos = model.geom_pos[ids]
    return np.column_stack([pos[:, :2], pos[:, 2] + model.geom_size[ids, 2]])
