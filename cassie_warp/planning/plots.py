"""Figures of the planning evaluation: a field with planned and executed footsteps, success vs gap."""

from __future__ import annotations

import numpy as np

from cassie_warp.planning.stones import StoneField


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def field_figure(field: StoneField, touchdowns, plans=(), title: str = "", reachable=None, stance=None):
    """Stones (missing ones dashed), the first plan's targets per foot (``plans``: planner
    ``PlanResult``s), and every executed touchdown;
    ``reachable`` = (points (K, 2), on_stones (K,)) adds the first step's reachable landings, and
    ``stance`` the foot they start from."""
    plt = _plt()
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(8, 3.6))
    for (x, y, hx, hy), there in zip(field.boxes, field.present):
        ax.add_patch(
            Rectangle(
                (x - hx, y - hy), 2 * hx, 2 * hy, fill=there, alpha=0.35 if there else 1.0,
                facecolor="0.5", edgecolor="0.3", linestyle="-" if there else ":",
            )
        )  # fmt: skip
    if reachable is not None:
        points, ok = (np.asarray(a) for a in reachable)
        points = points.reshape(-1, 2)
        ax.plot(*points[~ok].T, ".", color="tab:orange", ms=3, label="reachable first step, off the stones' margins")
        ax.plot(*points[ok].T, ".", color="tab:blue", ms=4, label="reachable first step, safe")
    if stance is not None:
        ax.plot(*np.asarray(stance), "s", color="k", ms=6, label="stance foot")
    for result in plans[:1]:
        t, feet = np.asarray(result.targets).reshape(-1, 2), np.asarray(result.feet)
        for foot, colour, name in ((0, "tab:blue", "stance foot"), (1, "tab:purple", "other foot")):
            m = feet == foot
            if m.any():
                ax.plot(t[m, 0], t[m, 1], "o--", color=colour, mfc="none", label=f"first plan ({name})")
    td = np.asarray(touchdowns, dtype=float).reshape(-1, 5)
    for foot, colour, name in ((0, "tab:red", "left"), (1, "tab:green", "right")):
        m = td[:, 0] == foot
        if not m.any():
            continue
        ax.plot(td[m, 1], td[m, 2], "x", color=colour, label=f"{name} touchdowns")
    ax.plot(*field.goal, "*", color="gold", ms=12, label="goal")
    ax.set_aspect("equal")
    b = field.boxes
    ax.set_xlim((b[:, 0] - b[:, 2]).min() - 0.1, (b[:, 0] + b[:, 2]).max() + 0.1)
    ax.set_ylim((b[:, 1] - b[:, 3]).min() - 0.1, (b[:, 1] + b[:, 3]).max() + 0.1)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def success_figure(rows: list[dict], densities, controllers):
    """Crossing success rate against gap width, one panel per stone density."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(densities), figsize=(3.2 * len(densities), 3), sharey=True, squeeze=False)
    for ax, d in zip(axes[0], densities):
        for c in controllers:
            r = sorted((x for x in rows if x["density"] == d and x["controller"] == c), key=lambda x: x["gap"])
            ax.plot([x["gap"] for x in r], [x["success"] for x in r], "o-", label=c)
        ax.set_title(f"stone density {d:g}", fontsize=9)
        ax.set_xlabel("gap width [m]")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("fields crossed")
    axes[0, -1].legend(fontsize=8)
    fig.tight_layout()
    return fig
