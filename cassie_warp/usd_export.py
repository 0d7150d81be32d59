"""USD stages of Cassie clips: every world's bodies with their primitive geometry, animated by time
samples, the ground, and each footstep target and touchdown as a marker coloured by its step error.

Stage layout (``www`` = zero-padded world index). A world's layout (its slot in the row, and a turn
that points its initial heading along +x) sits on its Xform alone, so everything below it, markers
included, is in the simulator's own frame of that world:

  /World                     default prim; up axis Z, metres, timeCodesPerSecond = fps
    Ground                   grey quad at z = 0 under all worlds
    world_www                Xform: translate to the world's slot, rotateZ; cassie:initialHeading
      Robot/<body>           Xform: translate + orient of the body in its world, one sample a frame
        <shape>              Sphere / Capsule / Cube / Cylinder at the shape's pose in the body
      Footsteps/<foot>_kkk   the k-th target of that foot; ``cassie:*`` attributes hold its numbers
        target               neutral disc at the target, visible while the target is pending
        target_reached       the same disc in the step-error colour, from the touchdown on
        touchdown            sphere at the foot centre at the touchdown, in the step-error colour
  /Prototypes/<body>         class prims with each body's geometry, referenced by every world

Collision-only shapes are ``guide`` purpose (viewers hide them by default), except on bodies that
have no visual shape (the feet), which would otherwise be missing from the picture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt

import newton
from cassie_warp import jsonio, robot
from cassie_warp.config import EnvCfg, footstep_env_cfg
from cassie_warp.render import MarkerStyle, error_color

NEUTRAL_COLOR = (0.92, 0.92, 0.92)
GROUND_COLOR = (0.55, 0.56, 0.58)


@dataclass
class Footstep:
    """One target of one foot, and the touchdown that answered it (if the clip reached it)."""

    world: int
    foot: int  # 0 left, 1 right (robot.SIDES)
    index: int  # k-th target of this foot in the clip
    target: np.ndarray  # (2,) world ground-plane target [m], in the world's own frame
    issued: int  # policy step at which the target was issued
    touchdown_step: int | None = None
    touchdown_pos: np.ndarray | None = None  # (3,) foot centre at the touchdown [m]
    step_error: float | None = None
    abandoned: int | None = None  # policy step at which a reset replaced the target unreached


@dataclass
class Rollout:
    policy_dt: float
    frame_steps: np.ndarray  # (F,) policy step of each frame
    body_q: np.ndarray  # (F, N, B, 7) body position + quaternion (xyzw), in each world's own frame
    footsteps: list[Footstep] = field(default_factory=list)
    headings: np.ndarray | None = None  # (N,) each world's reference heading at the start [rad]

    @property
    def num_frames(self) -> int:
        return len(self.frame_steps)

    @property
    def num_worlds(self) -> int:
        return self.body_q.shape[1]


def clip_env_cfg(num_worlds: int, steps: int, mode: str = "constant", fast_physics: bool = True) -> EnvCfg:
    """The play configuration driven by commands, at a fixed step frequency, with no episode end
    during the clip."""
    cfg = footstep_env_cfg(play=True, num_envs=num_worlds, fast_physics=fast_physics)
    cfg.commands.mode = mode
    cfg.commands.gamma_mode = "fixed"
    # A fallen robot stays where it fell: a reset would teleport it mid-clip, and would move its
    # feet before a touchdown in the same step could be read.
    cfg.termination.min_pelvis_height = -1.0e3
    cfg.termination.max_tilt = math.pi
    cfg.termination.episode_steps = steps + 1
    return cfg


def frame_stride(policy_dt: float, fps: float) -> int:
    """Policy steps per frame when the policy rate is a multiple of ``fps``; otherwise every step is
    kept, at fractional time codes (viewers interpolate)."""
    ratio = 1.0 / (policy_dt * fps)
    return max(int(round(ratio)), 1) if abs(ratio - round(ratio)) < 1e-6 else 1


def record_rollout(env, steps: int, policy=None, stride: int = 1, on_step=None) -> Rollout:
    """Run ``steps`` policy steps (``policy.act`` or zero actions) and keep the body poses every
    ``stride`` steps and every footstep. ``on_step(step, env)`` runs after each step."""
    n = env.num_envs
    if policy is not None:
        policy.reset(n)
    obs = env.get_observations()
    frames, frame_steps = [env.sim.body_q.numpy().copy()], [0]
    first = env.buf.target.numpy()
    headings = env.buf.heading.numpy().copy()
    pending = {(w, f): Footstep(w, f, 0, first[w, f].copy(), 0) for w in range(n) for f in range(2)}
    closed = []
    zeros = torch.zeros(n, env.num_actions, device=env.device)
    for step in range(1, steps + 1):
        actions = zeros if policy is None else policy.act(obs["policy"]).to(env.device)
        obs, _, dones, _ = env.step(actions)
        if policy is not None:
            policy.reset_done(dones)
        touchdown = env.buf.touchdown.numpy() != 0
        reset = env.sim.world_mask.numpy().astype(bool)
        if touchdown.any() or reset.any():
            error, foot_pos, target = env.buf.step_error.numpy(), env.sim.foot_pos.numpy(), env.buf.target.numpy()
            for w, f in zip(*np.nonzero(touchdown | reset[:, None])):
                fs = pending[(w, f)]
                if reset[w]:
                    fs.abandoned = step
                else:
                    fs.touchdown_step, fs.touchdown_pos, fs.step_error = step, foot_pos[w, f].copy(), float(error[w, f])
                closed.append(fs)
                pending[(w, f)] = Footstep(int(w), int(f), fs.index + 1, target[w, f].copy(), step)
        if on_step is not None:
            on_step(step, env)
        if step % stride == 0:
            frames.append(env.sim.body_q.numpy().copy())
            frame_steps.append(step)
    footsteps = sorted(closed + list(pending.values()), key=lambda s: (s.world, s.foot, s.index))
    return Rollout(env.cfg.sim.policy_dt, np.array(frame_steps), np.stack(frames), footsteps, headings)


def static_rollout(body_q: np.ndarray, policy_dt: float = 0.025) -> Rollout:
    """One frame of poses (N, B, 7): written without time samples."""
    return Rollout(policy_dt, np.zeros(1, dtype=int), np.asarray(body_q)[None])


def time_codes(steps, policy_dt: float, fps: float) -> np.ndarray:
    """Time codes of policy steps (rounded, so that whole frames land on whole codes)."""
    return np.round(np.asarray(steps, dtype=np.float64) * policy_dt * fps, 6)


def world_offsets(num_worlds: int, spacing) -> np.ndarray:
    return np.arange(num_worlds, dtype=np.float64)[:, None] * np.asarray(spacing, dtype=np.float64)[None, :]


# ---------------------------------------------------------------------------------- geometry
def _template(model: newton.Model):
    """Body names and, per body, its shapes as (shape index, purpose) in world 0."""
    bodies = model.body_count // model.world_count
    names = [_prim_name(label) for label in list(model.body_label)[:bodies]]
    body, flags, world = model.shape_body.numpy(), model.shape_flags.numpy(), model.shape_world.numpy()
    visible = flags & int(newton.ShapeFlags.VISIBLE) != 0
    collides = flags & int(newton.ShapeFlags.COLLIDE_SHAPES) != 0
    shapes = {b: [] for b in range(bodies)}
    for s in np.flatnonzero((world == 0) & (body >= 0) & (body < bodies)):
        b = int(body[s])
        if visible[s]:
            shapes[b].append((int(s), UsdGeom.Tokens.default_))
        elif collides[s]:
            has_visual = any(visible[t] for t in np.flatnonzero((body == b) & (world == 0)))
            shapes[b].append((int(s), UsdGeom.Tokens.guide if has_visual else UsdGeom.Tokens.default_))
    return names, shapes


def _vec(values) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def _prim_name(label: str) -> str:
    return Tf.MakeValidIdentifier(label.rsplit("/", 1)[-1])


def _set_pose(xf: UsdGeom.Xformable, pos, quat_xyzw, scale=None) -> None:
    xf.AddTranslateOp().Set(Gf.Vec3d(*_vec(pos)))
    q = _vec(quat_xyzw)
    xf.AddOrientOp().Set(Gf.Quatf(q[3], q[0], q[1], q[2]))
    if scale is not None:
        xf.AddScaleOp().Set(Gf.Vec3f(*_vec(scale)))


def _color(gprim: UsdGeom.Gprim, color, opacity: float = 1.0) -> None:
    gprim.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*_vec(color))]))
    if opacity < 1.0:
        gprim.CreateDisplayOpacityAttr(Vt.FloatArray([opacity]))


def _define_shape(stage: Usd.Stage, path: str, geo_type: int, size, tf) -> UsdGeom.Gprim | None:
    """A Newton shape as a USD gprim (Newton's capsules and cylinders lie along Z, as USD's do)."""
    scale = None
    if geo_type == newton.GeoType.SPHERE:
        g = UsdGeom.Sphere.Define(stage, path)
        g.CreateRadiusAttr(float(size[0]))
    elif geo_type in (newton.GeoType.CAPSULE, newton.GeoType.CYLINDER):
        g = (UsdGeom.Capsule if geo_type == newton.GeoType.CAPSULE else UsdGeom.Cylinder).Define(stage, path)
        g.CreateRadiusAttr(float(size[0]))
        g.CreateHeightAttr(2.0 * float(size[1]))
        g.CreateAxisAttr(UsdGeom.Tokens.z)
    elif geo_type == newton.GeoType.BOX:
        g = UsdGeom.Cube.Define(stage, path)
        g.CreateSizeAttr(2.0)
        scale = size[:3]
    elif geo_type == newton.GeoType.ELLIPSOID:
        g = UsdGeom.Sphere.Define(stage, path)
        g.CreateRadiusAttr(1.0)
        scale = size[:3]
    else:
        return None
    _set_pose(g, tf[:3], tf[3:7], scale)
    g.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(g, Usd.TimeCode.Default()))
    return g


def _disc(stage, path, xy, style: MarkerStyle, color) -> UsdGeom.Cylinder:
    g = UsdGeom.Cylinder.Define(stage, path)
    g.CreateRadiusAttr(style.target_radius)
    g.CreateHeightAttr(style.disc_height)
    g.CreateAxisAttr(UsdGeom.Tokens.z)
    g.AddTranslateOp().Set(Gf.Vec3d(float(xy[0]), float(xy[1]), 0.5 * style.disc_height))
    g.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(g, Usd.TimeCode.Default()))
    _color(g, color)
    return g


def _visible_between(prim: UsdGeom.Imageable, start: float, end: float | None = None) -> None:
    # Before its first sample an attribute holds that sample's value, so hiding must be authored at 0.
    vis = prim.CreateVisibilityAttr()
    if start > 0:
        vis.Set(UsdGeom.Tokens.invisible, 0.0)
    vis.Set(UsdGeom.Tokens.inherited, start)
    if end is not None:
        vis.Set(UsdGeom.Tokens.invisible, end)


# ---------------------------------------------------------------------------------- stage
def write_stage(
    path: str | Path,
    model: newton.Model,
    rollout: Rollout,
    fps: float = 40.0,
    spacing=(0.0, 2.5, 0.0),
    align_headings: bool = True,
    style: MarkerStyle = MarkerStyle(),
    metadata: dict | None = None,
) -> Path:
    """Write ``rollout`` as a stage (.usda text, .usd/.usdc binary). A one-frame rollout gives a
    static stage: default values only, no time samples.

    World w sits at ``w * spacing``; with ``align_headings`` it is also turned about its origin so
    that its initial reference heading points along +x (worlds start at random headings)."""
    path = Path(path)
    n = rollout.num_worlds
    if n > model.world_count:
        raise ValueError(f"rollout has {n} worlds, the model {model.world_count}")
    static = rollout.num_frames == 1
    codes = time_codes(rollout.frame_steps, rollout.policy_dt, fps)
    offsets = world_offsets(n, spacing)
    turns = -rollout.headings if align_headings and rollout.headings is not None else np.zeros(n)
    # Built in memory and exported: Usd.Stage.CreateNew refuses a path whose layer is already open in
    # this process (a second export to the same file).
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    if not static:
        stage.SetTimeCodesPerSecond(fps)
        stage.SetFramesPerSecond(fps)
        stage.SetStartTimeCode(0.0)
        stage.SetEndTimeCode(float(codes[-1]))
    layer = stage.GetRootLayer()
    info = {"policy_dt": rollout.policy_dt, "num_worlds": n, **(metadata or {})}
    # Layer metadata holds scalars and strings; lists would need a registered VtValue vector type.
    info = {k: v if isinstance(v, (bool, int, float, str)) else jsonio.dumps(v) for k, v in info.items()}
    layer.customLayerData = {"cassie_warp": info}
    root = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(root.GetPrim())

    names, shapes = _template(model)
    shape_type, shape_scale = model.shape_type.numpy(), model.shape_scale.numpy()
    shape_tf, shape_color = model.shape_transform.numpy(), model.shape_color.numpy()
    labels = list(model.shape_label)
    stage.CreateClassPrim("/Prototypes")
    for b, name in enumerate(names):
        UsdGeom.Xform.Define(stage, f"/Prototypes/{name}")
        for s, purpose in shapes[b]:
            prim_path = f"/Prototypes/{name}/{_prim_name(labels[s])}"
            g = _define_shape(stage, prim_path, int(shape_type[s]), shape_scale[s], shape_tf[s])
            if g is None:
                continue
            g.CreatePurposeAttr(purpose)
            _color(g, shape_color[s], 1.0 if purpose == UsdGeom.Tokens.default_ else 0.5)

    body_paths = []
    for w in range(n):
        world = UsdGeom.Xform.Define(stage, f"/World/world_{w:03d}")
        world.AddTranslateOp().Set(Gf.Vec3d(*offsets[w]))
        if turns[w] != 0.0:
            world.AddRotateZOp().Set(math.degrees(float(turns[w])))
        if rollout.headings is not None:
            heading = world.GetPrim().CreateAttribute("cassie:initialHeading", Sdf.ValueTypeNames.Double)
            heading.Set(float(rollout.headings[w]))
        UsdGeom.Scope.Define(stage, f"/World/world_{w:03d}/Robot")
        for name in names:
            xf = UsdGeom.Xform.Define(stage, f"/World/world_{w:03d}/Robot/{name}")
            xf.GetPrim().GetReferences().AddInternalReference(f"/Prototypes/{name}")
            xf.AddTranslateOp()
            xf.AddOrientOp()
            body_paths.append(xf.GetPath())
    # Sdf-level samples in one change block: a third of the time of per-sample Usd attribute sets.
    q = rollout.body_q[:, :n].reshape(rollout.num_frames, -1, 7).astype(np.float64)
    with Sdf.ChangeBlock():
        for i, p in enumerate(body_paths):
            t_attr = layer.GetAttributeAtPath(p.AppendProperty("xformOp:translate"))
            o_attr = layer.GetAttributeAtPath(p.AppendProperty("xformOp:orient"))
            for f in range(rollout.num_frames):
                pos, rot = Gf.Vec3d(*q[f, i, :3]), Gf.Quatf(q[f, i, 6], q[f, i, 3], q[f, i, 4], q[f, i, 5])
                if static:
                    t_attr.default, o_attr.default = pos, rot
                else:
                    layer.SetTimeSample(t_attr.path, float(codes[f]), pos)
                    layer.SetTimeSample(o_attr.path, float(codes[f]), rot)

    _write_footsteps(stage, rollout, fps, style)
    _write_ground(stage, rollout, offsets, turns)
    layer.Export(str(path))
    return path


def _write_footsteps(stage: Usd.Stage, rollout: Rollout, fps: float, style: MarkerStyle) -> None:
    def code(step):
        return None if step is None else float(time_codes(step, rollout.policy_dt, fps))

    for w in sorted({fs.world for fs in rollout.footsteps}):
        UsdGeom.Scope.Define(stage, f"/World/world_{w:03d}/Footsteps")
    for fs in rollout.footsteps:
        base = f"/World/world_{fs.world:03d}/Footsteps/{robot.SIDES[fs.foot]}_{fs.index:03d}"
        prim = UsdGeom.Xform.Define(stage, base).GetPrim()
        prim.CreateAttribute("cassie:target", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(*_vec(fs.target)))
        prim.CreateAttribute("cassie:issuedTime", Sdf.ValueTypeNames.Double).Set(fs.issued * rollout.policy_dt)
        pending = _disc(stage, f"{base}/target", fs.target, style, NEUTRAL_COLOR)
        end = fs.touchdown_step if fs.touchdown_step is not None else fs.abandoned
        _visible_between(pending, code(fs.issued), code(end))
        if fs.touchdown_step is None:
            continue
        t_down = fs.touchdown_step * rollout.policy_dt
        prim.CreateAttribute("cassie:touchdownTime", Sdf.ValueTypeNames.Double).Set(t_down)
        prim.CreateAttribute("cassie:stepError", Sdf.ValueTypeNames.Float).Set(fs.step_error)
        pos = Gf.Vec3f(*_vec(fs.touchdown_pos))
        prim.CreateAttribute("cassie:touchdownPosition", Sdf.ValueTypeNames.Float3).Set(pos)
        color = error_color(fs.step_error, style)
        _visible_between(_disc(stage, f"{base}/target_reached", fs.target, style, color), code(fs.touchdown_step))
        ball = UsdGeom.Sphere.Define(stage, f"{base}/touchdown")
        ball.CreateRadiusAttr(style.touchdown_radius)
        ball.AddTranslateOp().Set(Gf.Vec3d(pos))
        ball.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(ball, Usd.TimeCode.Default()))
        _color(ball, color)
        _visible_between(ball, code(fs.touchdown_step))


def _write_ground(stage: Usd.Stage, rollout: Rollout, offsets: np.ndarray, turns: np.ndarray) -> None:
    """A quad 1 m beyond every body position and target of the clip, in stage coordinates."""
    c, s = np.cos(turns), np.sin(turns)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (N, 2, 2)
    xy = [np.einsum("nij,fnbj->fnbi", rot, rollout.body_q[..., :2]) + offsets[None, :, None, :2]]
    xy += [rot[fs.world] @ fs.target + offsets[fs.world, :2] for fs in rollout.footsteps]
    xy = np.concatenate([np.reshape(v, (-1, 2)) for v in xy])
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    ground = UsdGeom.Mesh.Define(stage, "/World/Ground")
    corners = ((lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1]))
    ground.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(float(x), float(y), 0.0) for x, y in corners]))
    ground.CreateFaceVertexCountsAttr(Vt.IntArray([4]))
    ground.CreateFaceVertexIndicesAttr(Vt.IntArray([0, 1, 2, 3]))
    ground.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * 4))
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    ground.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(ground, Usd.TimeCode.Default()))
    _color(ground, GROUND_COLOR)
