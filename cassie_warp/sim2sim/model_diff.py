"""What Newton's SolverMuJoCo actually simulates, against the C MuJoCo model: the first place to look
when the two disagree (solver options, contact parameters, the MJCF's import into Newton)."""

from __future__ import annotations

import mujoco
import numpy as np

# MuJoCo Warp keeps impratio as 1/sqrt(impratio); the others are as in MjOption.
OPT_FIELDS = (
    "timestep",
    "integrator",
    "solver",
    "iterations",
    "ls_iterations",
    "tolerance",
    "ls_tolerance",
    "cone",
    "impratio",
    "noslip_iterations",
    "ccd_iterations",
    "disableflags",
    "enableflags",
    "gravity",
)
MODEL_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_pos",
    "body_quat",
    "qpos0",
    "qpos_spring",
    "jnt_stiffness",
    "jnt_range",
    "dof_damping",
    "dof_armature",
    "dof_frictionloss",
    "eq_data",
    "eq_solref",
    "eq_solimp",
    "actuator_gear",
    "actuator_ctrlrange",
    "geom_friction",
    "geom_solref",
    "geom_solimp",
    "geom_margin",
    "geom_gap",
    "geom_condim",
    "geom_priority",
    "geom_solmix",
    "geom_size",
)


def _value(x) -> np.ndarray | None:
    if x is None:
        return None
    return np.asarray(x.numpy() if hasattr(x, "numpy") else x, dtype=np.float64)


def _newton_opt(solver, name: str):
    opt = solver.mjw_model.opt
    if name == "impratio":
        inv = _value(getattr(opt, "impratio_invsqrt", None))
        return None if inv is None else 1.0 / inv.reshape(-1)[0] ** 2
    v = _value(getattr(opt, name, None))
    if v is None:
        v = _value(getattr(solver.mj_model.opt, name))
    # Batched options are (nworld,) or (nworld, 3); every world of our model has the same.
    return v.reshape(-1, *np.shape(getattr(solver.mj_model.opt, name)))[0] if v.ndim else v


def _newton_field(solver, name: str, native_shape: tuple) -> np.ndarray:
    v = _value(getattr(solver.mjw_model, name, None))
    if v is None or (v.shape != native_shape and v.shape[1:] != native_shape):
        v = _value(getattr(solver.mj_model, name))
    return v[0] if v.shape[1:] == native_shape and v.shape != native_shape else v


def _differs(a: np.ndarray, b: np.ndarray, rtol: float, atol: float) -> bool:
    return a.shape != b.shape or not np.allclose(a, b, rtol=rtol, atol=atol)


def _show(v: np.ndarray):
    v = np.asarray(v)
    if v.size <= 6:
        return v.astype(int).tolist() if np.all(v == np.round(v)) and np.all(np.abs(v) < 2**31) else v.tolist()
    return f"{v.shape} array, min {v.min():.6g}, max {v.max():.6g}"


def model_differences(solver, native: mujoco.MjModel, rtol: float = 1e-5, atol: float = 1e-5) -> list[dict]:
    """Options and model fields where Newton's ``solver`` (a SolverMuJoCo of one or more identical
    worlds) differs from ``native`` beyond float32 rounding (options: beyond ``rtol``). Newton keeps
    only collision geoms; ours are matched to them in order. Call it after the solver has stepped:
    SolverMuJoCo takes its timestep from each step call."""
    out = []
    for name in OPT_FIELDS:
        a, b = _newton_opt(solver, name), _value(getattr(native.opt, name))
        if a is not None and _differs(np.asarray(a), b, rtol, 0.0):
            out.append({"field": f"opt.{name}", "newton": _show(a), "mujoco": _show(b)})
    collision = np.flatnonzero((native.geom_contype != 0) | (native.geom_conaffinity != 0))
    newton_ngeom = int(solver.mj_model.ngeom)
    for name in MODEL_FIELDS:
        b = _value(getattr(native, name))
        if name.startswith("geom_") and newton_ngeom != native.ngeom:
            if len(collision) != newton_ngeom:
                out.append({"field": "ngeom (collision)", "newton": newton_ngeom, "mujoco": len(collision)})
                continue
            b = b[collision]
        a = _newton_field(solver, name, b.shape)
        if name == "jnt_range":
            # Unlimited joints' ranges mean nothing (Newton writes +-1e10, MuJoCo zeros).
            limited = native.jnt_limited != 0
            a, b = a[limited], b[limited]
        elif name == "geom_size":
            # A plane's size only sets how it is drawn.
            types = native.geom_type[collision] if newton_ngeom != native.ngeom else native.geom_type
            solid = types != mujoco.mjtGeom.mjGEOM_PLANE
            a, b = a[solid], b[solid]
        if _differs(a, b, rtol, atol):
            entry = {"field": name, "newton": _show(a), "mujoco": _show(b)}
            if a.shape == b.shape:
                d = np.abs(a - b)
                entry["max_abs_diff"] = float(d.max())
                entry["where"] = np.unravel_index(int(d.argmax()), d.shape)[0].item()
            out.append(entry)
    return out


def differences_table(rows: list[dict]) -> str:
    if not rows:
        return "No differences beyond float32 rounding."
    lines = ["| field | Newton (SolverMuJoCo) | C MuJoCo | max abs diff |", "|---|---|---|---|"]
    for r in rows:
        diff = r.get("max_abs_diff")
        lines.append(f"| {r['field']} | {r['newton']} | {r['mujoco']} | {'-' if diff is None else f'{diff:.3g}'} |")
    return "\n".join(lines)
