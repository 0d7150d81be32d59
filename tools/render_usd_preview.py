"""A matplotlib preview of a stage written by tools/export_usd.py, read back with pxr alone.

Left: three-quarter views of each world (rows) at a few time codes (columns); right: the view from
above at the last time code, with each world's pelvis path and its footstep markers. The projection is
orthographic, so each convex gprim (sphere, capsule, cylinder, cube) is drawn as the convex hull
of its projected surface samples: its exact silhouette.

    python tools/render_usd_preview.py clip.usd --out docs/images/usd_clip.png
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


@dataclass
class Args:
    stage: tyro.conf.Positional[Path]
    """Stage to render (.usd, .usda, .usdc)."""
    out: Path = Path("usd_preview.png")
    """PNG to write."""
    frames: int = 4
    """Time codes shown (columns), spread evenly over the clip."""
    azimuth: float = 35.0
    """Camera azimuth of the three-quarter views [deg] (0: looking along -x)."""
    elevation: float = 14.0
    """Camera elevation of the three-quarter views [deg]."""
    dpi: int = 100
    """Resolution of the PNG."""
    max_worlds: int = 4
    """Worlds shown in the three-quarter views (rows); the view from above shows all."""


def _fibonacci_sphere(n: int = 60) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r, phi = np.sqrt(1.0 - z * z), np.pi * (1.0 + 5**0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


_SPHERE = _fibonacci_sphere()
_ANGLES = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
_CIRCLE = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)
_AXES = {"X": [1, 2, 0], "Y": [2, 0, 1], "Z": [0, 1, 2]}


def _samples(prim, t) -> np.ndarray | None:
    """Surface points of a gprim in its own frame (local Z along its axis)."""
    from pxr import UsdGeom

    if prim.IsA(UsdGeom.Sphere):
        return _SPHERE * UsdGeom.Sphere(prim).GetRadiusAttr().Get(t)
    if prim.IsA(UsdGeom.Capsule) or prim.IsA(UsdGeom.Cylinder):
        g = UsdGeom.Capsule(prim) if prim.IsA(UsdGeom.Capsule) else UsdGeom.Cylinder(prim)
        r, h = g.GetRadiusAttr().Get(t), g.GetHeightAttr().Get(t)
        if prim.IsA(UsdGeom.Capsule):
            pts = np.concatenate([_SPHERE * r + [0, 0, 0.5 * h], _SPHERE * r - [0, 0, 0.5 * h]])
        else:
            rim = np.concatenate([_CIRCLE * r, np.zeros((len(_CIRCLE), 1))], 1)
            pts = np.concatenate([rim + [0, 0, 0.5 * h], rim - [0, 0, 0.5 * h]])
        # A local Z-axis sample set, permuted so its long axis lies on the gprim's axis.
        out = np.empty_like(pts)
        out[:, _AXES[g.GetAxisAttr().Get(t)]] = pts
        return out
    if prim.IsA(UsdGeom.Cube):
        s = 0.5 * UsdGeom.Cube(prim).GetSizeAttr().Get(t)
        return np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)])
    if prim.IsA(UsdGeom.Mesh):
        return np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(t), dtype=float)
    return None


def _hull(p: np.ndarray) -> np.ndarray:
    """2-D convex hull (monotone chain), counter-clockwise."""
    p = p[np.lexsort((p[:, 1], p[:, 0]))]

    def turn(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(points):
        chain = []
        for q in points:
            while len(chain) >= 2 and turn(chain[-2], chain[-1], q) <= 0:
                chain.pop()
            chain.append(q)
        return chain[:-1]

    return np.array(half(p) + half(p[::-1]))


def _camera(azimuth: float, elevation: float) -> np.ndarray:
    """Rows: right, up, towards the camera."""
    a, e = np.radians(azimuth), np.radians(elevation)
    back = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    return np.stack([right, np.cross(back, right), back])


def _polygons(stage, t: float, cam: np.ndarray) -> list[tuple]:
    """(depth, 2-D polygon, colour, prim path) of every visible, rendered gprim at time code t."""
    from pxr import Usd, UsdGeom

    code = Usd.TimeCode(t)
    cache = UsdGeom.XformCache(code)
    out = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Gprim):
            continue
        g = UsdGeom.Gprim(prim)
        if g.ComputeVisibility(code) == UsdGeom.Tokens.invisible or g.ComputePurpose() != UsdGeom.Tokens.default_:
            continue
        pts = _samples(prim, code)
        if pts is None:
            continue
        m = np.array(cache.GetLocalToWorldTransform(prim))
        view = (pts @ m[:3, :3] + m[3, :3]) @ cam.T
        color = g.GetDisplayColorAttr().Get(code)
        color = tuple(float(c) for c in color[0]) if color else (0.5, 0.5, 0.5)
        out.append((view[:, 2].mean(), _hull(view[:, :2]), color, str(prim.GetPath())))
    # Painter's order; the ground goes first whatever its centroid's depth (it spans the scene).
    out.sort(key=lambda item: (item[3] != "/World/Ground", item[0]))
    return out


def _draw(ax, polys, grid=()) -> None:
    from matplotlib.patches import Polygon

    for k, (_, poly, color, path) in enumerate(polys):
        edge = tuple(0.6 * c for c in color)
        ax.add_patch(Polygon(poly, closed=True, facecolor=color, edgecolor=edge, linewidth=0.4, zorder=k))
        if path == "/World/Ground":
            for seg in grid:
                ax.plot(seg[:, 0], seg[:, 1], color="w", linewidth=0.4, alpha=0.5, zorder=k + 0.5)


def _grid(stage, cam: np.ndarray, step: float = 0.5) -> list[np.ndarray]:
    """Ground lines every ``step`` metres, projected."""
    from pxr import UsdGeom

    pts = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Ground")).GetPointsAttr().Get())
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    segs = [np.array([[x, lo[1], 0.0], [x, hi[1], 0.0]]) for x in np.arange(np.ceil(lo[0] / step) * step, hi[0], step)]
    segs += [np.array([[lo[0], y, 0.0], [hi[0], y, 0.0]]) for y in np.arange(np.ceil(lo[1] / step) * step, hi[1], step)]
    return [seg @ cam[:2].T for seg in segs]


def _bounds(points: list[np.ndarray], pad: float):
    pts = np.concatenate(points)
    return pts.min(axis=0) - pad, pts.max(axis=0) + pad


def _frame(ax, lo, hi) -> None:
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def _pelvis_path(world) -> np.ndarray:
    from pxr import Usd, UsdGeom

    pelvis = world.GetPrimAtPath("Robot/pelvis")
    times = pelvis.GetAttribute("xformOp:translate").GetTimeSamples() or [Usd.TimeCode.Default()]
    xf = UsdGeom.Xformable(pelvis)
    return np.array([xf.ComputeLocalToWorldTransform(t).ExtractTranslation() for t in times])[:, :2]


def _title(n_worlds: int, info: dict) -> str:
    title = f"{n_worlds} world{'s' if n_worlds != 1 else ''}, {info.get('policy', '')}; black: pelvis paths"
    if "sequence" in info:
        steps = " → ".join(f"({length:g}, {theta:g})" for length, theta in json.loads(info["sequence"]))
        title += f"\neach foot's commands (L [m], θ [rad]) at its touchdowns: {steps}, the last repeating"
    return title


def render_preview(
    stage_path: str | Path,
    out: str | Path,
    frames: int = 4,
    azimuth: float = 35.0,
    elevation: float = 14.0,
    dpi: int = 100,
    max_worlds: int = 4,
) -> Path:
    """Rows: worlds (up to ``max_worlds``) at ``frames`` time codes; right: the view from above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LinearSegmentedColormap, Normalize
    from pxr import Usd

    from cassie_warp.usd_export import MarkerStyle, error_color

    stage = Usd.Stage.Open(str(stage_path))
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    fps = stage.GetTimeCodesPerSecond()
    codes = np.unique(np.round(np.linspace(start, end, max(frames, 1))))
    worlds = [p for p in stage.GetPrimAtPath("/World").GetChildren() if p.GetPrimAtPath("Robot/pelvis")]
    shown = worlds[:max_worlds]
    side = _camera(azimuth, elevation)
    info = dict(stage.GetRootLayer().customLayerData.get("cassie_warp", {}))
    # Constant commands, one pair for all worlds or one per world (a sequence is not labelled).
    commands = json.loads(info["commands"]) if "commands" in info else []

    side_polys = [_polygons(stage, c, side) for c in codes]
    # One scale for every cell; each world centred on its own robot and markers over all times.
    boxes = []
    for world in shown:
        prefix = str(world.GetPath()) + "/"
        boxes.append(_bounds([p[1] for polys in side_polys for p in polys if p[3].startswith(prefix)], 0.12))
    half = np.max([hi - lo for lo, hi in boxes], axis=0) / 2
    cols, rows = len(codes), len(shown)
    cell_w = 2.4
    cell_h = cell_w * half[1] / half[0]
    fig = plt.figure(figsize=(cell_w * cols + 4.5, max(cell_h * rows, 4.0) + 0.6))
    layout = fig.add_gridspec(rows, cols + 1, width_ratios=[1.0] * cols + [1.8], wspace=0.03, hspace=0.08)
    segs = _grid(stage, side)
    for r, (world, (lo, hi)) in enumerate(zip(shown, boxes)):
        prefix, centre = str(world.GetPath()) + "/", 0.5 * (lo + hi)
        for k, (code, polys) in enumerate(zip(codes, side_polys)):
            ax = fig.add_subplot(layout[r, k])
            _draw(ax, [p for p in polys if p[3].startswith(prefix) or p[3] == "/World/Ground"], segs)
            _frame(ax, centre - half, centre + half)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"t = {code / fps:.2f} s", fontsize=10)
            if k == 0:
                label = world.GetName()
                if commands:
                    length, theta = commands[r] if len(commands) == len(worlds) else commands[0]
                    label += f"\nL = {length:g} m, θ = {theta:g}"
                ax.set_ylabel(label, fontsize=9)

    top = np.eye(3)
    ax = fig.add_subplot(layout[:, cols])
    polys = _polygons(stage, end, top)
    _draw(ax, polys, _grid(stage, top))
    paths = [_pelvis_path(world) for world in worlds]
    for path in paths:
        ax.plot(path[:, 0], path[:, 1], color="k", linewidth=1.0, alpha=0.7, zorder=len(polys) + 1)
    _frame(ax, *_bounds([p[1] for p in polys if p[3] != "/World/Ground"] + paths, 0.3))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.yaxis.set_label_position("right")
    ax.yaxis.tick_right()
    ax.set_title(f"from above at t = {end / fps:.2f} s", fontsize=10)
    style = MarkerStyle()
    top_error = 1.2 * style.bad_error
    cmap = LinearSegmentedColormap.from_list("step_error", [error_color(e) for e in np.linspace(0, top_error, 64)])
    bar = fig.colorbar(
        plt.cm.ScalarMappable(Normalize(0, top_error), cmap), ax=ax, location="bottom", fraction=0.04, pad=0.08
    )
    bar.set_label("step error [m]: targets (discs) and touchdowns (dots)", fontsize=9)
    fig.suptitle(_title(len(worlds), info), fontsize=11)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


if __name__ == "__main__":
    a = tyro.cli(Args)
    print(f"wrote {render_preview(a.stage, a.out, a.frames, a.azimuth, a.elevation, a.dpi, a.max_worlds)}")
