"""What a play run looks like: the worlds side by side in one MuJoCo scene, their footstep targets
and touchdowns as extra geoms coloured by step error, and a camera that follows them.

Every world simulates its own robot about the same origin; the picture moves world w sideways by
``offsets[w]`` (added to its pelvis position), and its markers with it. The first world is posed
in the scene's MjData, the others are added with ``mjv_addGeoms``, so an offscreen renderer's
scene and an interactive viewer's ``user_scn`` are decorated by the same code.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from cassie_warp.play.footsteps import FootstepLog
from cassie_warp.render import MarkerStyle, error_color
from cassie_warp.sim.interface import model_source

PENDING_RGBA = (0.95, 0.95, 0.95, 0.85)
_EYE = np.eye(3).ravel()
_UP_TO = 0.75  # height [m] the camera looks at, about the pelvis's


def render_model(sim_cfg) -> mujoco.MjModel:
    """The simulated model with a tiled floor and a sky, which give the eye a sense of speed; the
    physics never sees it."""
    source, _ = model_source(sim_cfg)
    spec = mujoco.MjSpec.from_string(source) if source.lstrip().startswith("<") else mujoco.MjSpec.from_file(source)
    spec.add_texture(
        name="play_tiles",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.56, 0.58, 0.6],
        rgb2=[0.46, 0.48, 0.5],
        width=256,
        height=256,
    )
    tiles = spec.add_material(name="play_tiles", texrepeat=[2, 2], texuniform=True)
    tiles.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "play_tiles"
    spec.add_texture(
        name="play_sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.75, 0.85, 0.95],
        rgb2=[0.3, 0.4, 0.5],
        width=64,
        height=64,
    )
    floor = next(g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE)
    floor.material = "play_tiles"
    floor.rgba = [1.0, 1.0, 1.0, 1.0]
    return spec.compile()


def _add(scene: mujoco.MjvScene, kind, size, pos, rgba) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom, int(kind), np.asarray(size, float), np.asarray(pos, float), _EYE, np.asarray(rgba, np.float32)
    )
    # mjv_initGeom leaves these as the slot's previous geom had them (a robot part, last frame).
    geom.objtype, geom.objid, geom.segid = int(mujoco.mjtObj.mjOBJ_UNKNOWN), -1, -1
    geom.category, geom.transparent = int(mujoco.mjtCatBit.mjCAT_DECOR), int(rgba[3] < 1.0)
    # Markers glow a little, so that their colour reads the same in light and in shade.
    geom.emission = 0.4
    scene.ngeom += 1
    return geom


class WorldScene:
    """Poses, markers and camera of ``num_worlds`` worlds shown ``spacing`` metres apart."""

    def __init__(self, model: mujoco.MjModel, num_worlds: int, spacing: float, style: MarkerStyle | None = None):
        self.model, self.style = model, style or MarkerStyle()
        self.data = mujoco.MjData(model)
        self.offsets = np.zeros((num_worlds, 3))
        self.offsets[:, 1] = (np.arange(num_worlds) - (num_worlds - 1) / 2) * spacing
        self.option, self.perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        # In front of the robots and to their right, looking back at them as they walk along +x.
        self.camera.azimuth, self.camera.elevation = 150.0, -22.0
        self.camera.distance = 3.6 + 0.9 * spacing * (num_worlds - 1)
        self._centre: np.ndarray | None = None

    def pose(self, data: mujoco.MjData, qpos: np.ndarray, world: int) -> None:
        data.qpos[:] = qpos
        data.qpos[:3] += self.offsets[world]
        mujoco.mj_kinematics(self.model, data)
        # Lights are placed after the kinematics: without this the sun has no direction.
        mujoco.mj_comPos(self.model, data)
        mujoco.mj_camlight(self.model, data)

    def follow(self, qpos: np.ndarray, dt: float, lag: float = 0.6) -> None:
        """Move the camera toward the worlds' mean pelvis position, ``lag`` seconds behind it
        (the pelvis sways with every step; a camera fixed to it shakes the picture)."""
        centre = (qpos[:, :2] + self.offsets[:, :2]).mean(axis=0)
        if self._centre is None:
            self._centre = centre
        else:
            self._centre = self._centre + (1.0 - math.exp(-dt / lag)) * (centre - self._centre)
        self.camera.lookat[:] = (*self._centre, _UP_TO)

    def decorate(self, scene: mujoco.MjvScene, qpos: np.ndarray, log: FootstepLog, first_world: int = 1) -> None:
        """Add the robots of worlds ``first_world``.. and every world's footstep markers."""
        for w in range(first_world, len(self.offsets)):
            self.pose(self.data, qpos[w], w)
            mujoco.mjv_addGeoms(
                self.model, self.data, self.option, self.perturb, int(mujoco.mjtCatBit.mjCAT_DYNAMIC), scene
            )
        s = self.style
        disc = (s.target_radius, s.target_radius, s.disc_height / 2)
        for w, offset in enumerate(self.offsets):
            for td in log.trail[w]:
                rgba = (*error_color(td.error, s), 1.0)
                target = (*(td.target + offset[:2]), s.disc_height / 2 + 1e-3)
                landed = (*(td.position + offset[:2]), s.touchdown_radius)
                _add(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, disc, target, rgba)
                _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [s.touchdown_radius] * 3, landed, rgba)
                line = _add(scene, mujoco.mjtGeom.mjGEOM_LINE, [1, 1, 1], landed, rgba)
                if line is not None:
                    mujoco.mjv_connector(
                        line, int(mujoco.mjtGeom.mjGEOM_LINE), 3.0, np.asarray(target), np.asarray(landed)
                    )
            for f in (0, 1):
                target = (*(log.pending[w, f] + offset[:2]), s.disc_height / 2 + 2e-3)
                _add(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, disc, target, PENDING_RGBA)

    def render(self, renderer: mujoco.Renderer, qpos: np.ndarray, log: FootstepLog) -> np.ndarray:
        self.pose(self.data, qpos[0], 0)
        renderer.update_scene(self.data, camera=self.camera)
        self.decorate(renderer.scene, qpos, log)
        return renderer.render()
