"""Figures of the evaluation (matplotlib, headless); each function returns a Figure."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

FOOT_COLORS = ("tab:blue", "tab:red")
FOOT_LABELS = ("left", "right")


def _edges(c: np.ndarray) -> np.ndarray:
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def sweep_heatmap(xs, ys, mean, incomplete, threshold: float, vmax: float = 0.4, length_max: float = 0.8):
    """Mean step error per commanded same-side offset, seen from above: forward up, left on the left."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    data = np.ma.masked_invalid(mean)
    mesh = ax.pcolormesh(_edges(ys), _edges(xs), data, cmap="viridis", vmin=0.0, vmax=vmax, shading="flat")
    fig.colorbar(mesh, ax=ax, extend="max", label="mean step error [m]")
    if np.isfinite(mean).sum() >= 4 and len(xs) > 1 and len(ys) > 1:
        ax.contour(ys, xs, np.nan_to_num(mean, nan=vmax), levels=[threshold], colors="white", linewidths=1.2)
    bad = np.argwhere(incomplete)
    if len(bad):
        ax.scatter(
            ys[bad[:, 1]], xs[bad[:, 0]], marker="x", color="red", s=14, label="fell before its steps were recorded"
        )
        ax.legend(loc="lower left", fontsize=7)
    t = np.linspace(-np.pi / 2, np.pi / 2, 200)
    ax.plot(length_max * np.sin(t), length_max * np.cos(t), "w--", linewidth=0.8)
    ax.set_xlim(_edges(ys)[0], _edges(ys)[-1])
    ax.set_ylim(_edges(xs)[0], _edges(xs)[-1])
    ax.invert_xaxis()
    ax.set_aspect("equal")
    ax.set_xlabel("Y command (left +) [m]")
    ax.set_ylabel("X command (forward) [m]")
    ax.set_title(f"Constant commands: mean step error (white: {threshold} m; dashed: L = {length_max} m)", fontsize=9)
    return fig


def random_bars(tests: list[dict]):
    """Mean +- std step error per increment range and gamma mode, next to the paper's."""
    ranges = list(dict.fromkeys(t["range"] for t in tests))
    modes = list(dict.fromkeys(t["gamma_mode"] for t in tests))
    fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
    width = 0.8 / max(len(modes), 1)
    for i, mode in enumerate(modes):
        for j, label in enumerate(ranges):
            t = next((t for t in tests if t["gamma_mode"] == mode and t["range"] == label), None)
            if t is None or t["stats"]["mean"] is None:
                continue
            x = j + (i - 0.5 * (len(modes) - 1)) * width
            ax.bar(
                x,
                t["stats"]["mean"],
                width * 0.9,
                yerr=t["stats"]["std"],
                color=f"C{i}",
                capsize=2,
                label=mode if j == 0 else None,
            )
            if t["paper"] is not None:
                ax.errorbar(
                    x + 0.3 * width,
                    t["paper"][0],
                    yerr=t["paper"][1],
                    fmt="kD",
                    markersize=4,
                    capsize=2,
                    label="paper" if i == 0 and j == 0 else None,
                )
    ax.set_xticks(range(len(ranges)), ranges)
    ax.set_xlabel("range of the increment dU")
    ax.set_ylabel("step error [m]")
    ax.set_title("Random commands U_next = U_prev + dU: ours (bars) and the paper (diamonds)", fontsize=9)
    ax.legend(fontsize=8)
    return fig


def chosen_gamma(choices: dict[str, dict], gamma_range: tuple[float, float]):
    """Gamma chosen after each touchdown against the issued command's length and its change of
    direction, per rule (``experiments.chosen_gamma``): what a learned-gamma policy does, beside
    the heuristic's choices under the same commands."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), sharey=True, layout="constrained")
    colors = {"learned": "tab:green", "heuristic": "0.6"}
    for mode, c in choices.items():
        kw = {"s": 10, "alpha": 0.6, "color": colors.get(mode, "tab:blue"), "label": mode, "edgecolors": "none"}
        axes[0].scatter(c["length"], c["gamma"], **kw)
        axes[1].scatter(np.degrees(np.abs(c["turn"])), c["gamma"], **kw)
    for ax in axes:
        for g in gamma_range:
            ax.axhline(g, color="k", linestyle=":", linewidth=0.8)
    axes[0].set_xlabel("length L of the issued command [m]")
    axes[1].set_xlabel("|change of direction| from the previous command [deg]")
    axes[0].set_ylabel("γ of the next half cycle")
    axes[0].legend(fontsize=8)
    lo, hi = gamma_range
    fig.suptitle(f"Step frequency chosen after each touchdown (dotted: the learned γ's range {lo}–{hi})", fontsize=9)
    return fig


def constant_lengths(targets, measured: list[np.ndarray], paper: dict):
    fig, ax = plt.subplots(figsize=(5, 4), layout="constrained")
    data = [m[np.isfinite(m)] if len(m) else np.zeros(0) for m in measured]
    shown = [i for i, d in enumerate(data) if len(d)]
    if shown:
        ax.boxplot([data[i] for i in shown], positions=[targets[i] for i in shown], widths=0.06, manage_ticks=False)
    for t in targets:
        if round(t, 3) in paper:
            m, s = paper[round(t, 3)]
            ax.errorbar(t + 0.04, m, yerr=s, fmt="kD", markersize=4, capsize=2)
    lim = [0, max(targets) + 0.1]
    ax.plot(lim, lim, "k:", linewidth=0.8)
    ax.set_xlim(lim)
    ax.set_ylim(lim)
    ax.set_xlabel("commanded step length [m]")
    ax.set_ylabel("measured same-side step length [m]")
    ax.set_title("Constant step length: simulation (boxes), paper hardware (diamonds)", fontsize=9)
    return fig


def footprints(target, position, foot, commanded, title: str):
    """Top-down targets (hollow) and clock touchdowns (filled), heading frame, x forward."""
    fig, ax = plt.subplots(figsize=(9, 4), layout="constrained")
    for f in (0, 1):
        m = foot == f
        ax.scatter(
            target[m, 0],
            target[m, 1],
            facecolors="none",
            edgecolors=FOOT_COLORS[f],
            s=60,
            label=f"{FOOT_LABELS[f]} target",
        )
        ax.scatter(position[m, 0], position[m, 1], color=FOOT_COLORS[f], s=18, label=f"{FOOT_LABELS[f]} touchdown")
        for tp, p, c in zip(target[m], position[m], commanded[m]):
            ax.plot([tp[0], p[0]], [tp[1], p[1]], color=FOOT_COLORS[f], linewidth=0.6)
            if c > 1e-3:
                ax.annotate(
                    f"{c:.1f}",
                    tp,
                    textcoords="offset points",
                    xytext=(0, 7 if f == 0 else -12),
                    fontsize=7,
                    color=FOOT_COLORS[f],
                    ha="center",
                )
    ax.set_aspect("equal")
    points = np.concatenate([target, position]) if len(target) else np.zeros((1, 2))
    ax.set_ylim(min(-0.4, points[:, 1].min() - 0.1), max(0.4, points[:, 1].max() + 0.1))
    ax.set_xlabel("forward [m]")
    ax.set_ylabel("left [m]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.18))
    return fig


def maneuvers(offsets: dict, length: float):
    """Per step count: the first commanded step's target and actual touchdown, relative to that
    foot's previous touchdown, for every direction."""
    counts = sorted(offsets)
    fig, axes = plt.subplots(
        1, max(len(counts), 1), figsize=(4.2 * max(len(counts), 1), 4), squeeze=False, layout="constrained"
    )
    t = np.linspace(0, 2 * np.pi, 200)
    for ax, c in zip(axes[0], counts):
        target, position, _ = offsets[c]
        ax.plot(length * np.cos(t), length * np.sin(t), "k:", linewidth=0.6)
        if len(target):
            ax.scatter(target[:, 0], target[:, 1], facecolors="none", edgecolors="k", s=50, label="target")
            ax.scatter(position[:, 0], position[:, 1], color="tab:green", s=18, label="touchdown")
            for tp, p in zip(target, position):
                ax.plot([tp[0], p[0]], [tp[1], p[1]], "g-", linewidth=0.6)
        ax.scatter([0], [0], marker="+", color="k")
        ax.set_aspect("equal")
        ax.set_xlabel("forward [m]")
        ax.set_ylabel("left [m]")
        ax.set_title(f"{c}-step maneuvers: first commanded step", fontsize=9)
        ax.legend(fontsize=7)
    return fig


def push_survival(rows: list[dict], walk_lengths, directions):
    fig, axes = plt.subplots(
        1, len(walk_lengths), figsize=(4.5 * len(walk_lengths), 3.6), squeeze=False, layout="constrained"
    )
    for ax, wl in zip(axes[0], walk_lengths):
        mine = [r for r in rows if r["walk_length"] == wl]
        v = [r["speed"] for r in mine]
        for k, d in enumerate(directions):
            ax.plot(
                v,
                [np.nan if r["by_direction"][str(d)] is None else r["by_direction"][str(d)] for r in mine],
                color=plt.cm.hsv(k / max(len(directions), 1)),
                linewidth=0.8,
                label=f"{d:.0f}°",
            )
        ax.plot(v, [np.nan if r["survival"] is None else r["survival"] for r in mine], "k-o", linewidth=2, label="all")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("pelvis velocity change [m/s]")
        ax.set_ylabel("survival rate")
        ax.set_title("stepping in place" if wl == 0 else f"walking, {wl} m steps", fontsize=9)
    axes[0][-1].legend(fontsize=6, ncol=2, title="push direction", title_fontsize=6)
    return fig


def terrain(rows: list[dict]):
    fig, (a, b) = plt.subplots(1, 2, figsize=(8.5, 3.4), layout="constrained")
    h = [r["max_height"] for r in rows]
    a.plot(h, [r["survival"] for r in rows], "k-o")
    a.set_ylim(-0.05, 1.05)
    a.set_xlabel("largest tile height [m]")
    a.set_ylabel("survival rate")
    mean = [np.nan if r["error"]["mean"] is None else r["error"]["mean"] for r in rows]
    std = [np.nan if r["error"]["std"] is None else r["error"]["std"] for r in rows]
    b.errorbar(h, mean, yerr=std, fmt="k-o", capsize=2)
    b.set_xlabel("largest tile height [m]")
    b.set_ylabel("step error [m]")
    fig.suptitle("Uneven ground (random tile heights)", fontsize=9)
    return fig
