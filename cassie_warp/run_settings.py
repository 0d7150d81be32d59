"""A training run's own settings, as a checkpoint records them, so that a resumed run keeps them.

The settings are the world count and the environment, PPO and curriculum configurations: what
decides the data the learner sees. The machine's choices (backend, device, threads) and the paths
of this checkout (``sim.model_xml``) are not settings of the run and are never restored.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path

# Configuration fields that belong to the machine or the checkout, not to the run.
MACHINE_FIELDS = frozenset({"env.sim.model_xml", "env.num_envs", "env.seed"})


def dataclass_from_dict(cls, data: dict, prefix: str = ""):
    """``cls`` with the fields of ``data`` (nested dataclasses too); fields it lacks keep their
    defaults, keys the class no longer has are ignored, lists become tuples where the default is one.
    ``prefix`` names ``cls`` within the record (``env.``), for the fields never restored."""
    hints = typing.get_type_hints(cls)
    out = cls()
    for f in dataclasses.fields(cls):
        path = f"{prefix}{f.name}"
        if f.name not in data or path in MACHINE_FIELDS:
            continue
        value, current = data[f.name], getattr(out, f.name)
        if dataclasses.is_dataclass(hints[f.name]) and isinstance(value, dict):
            value = dataclass_from_dict(hints[f.name], value, f"{path}.")
        elif isinstance(current, tuple) and isinstance(value, list):
            value = tuple(value)
        setattr(out, f.name, value)
    return out


def record(num_envs: int, env, ppo, curriculum) -> dict:
    """What a checkpoint stores: worlds per process and the three configurations."""
    return {
        "num_envs": int(num_envs),
        "env": dataclasses.asdict(env),
        "ppo": dataclasses.asdict(ppo),
        "curriculum": dataclasses.asdict(curriculum),
    }


def saved(data: dict, path: str | Path) -> dict | None:
    """The run settings of a checkpoint: its own record, or else the ``config.json`` of the run
    folder it lies in (checkpoints written before the record existed); None when neither exists."""
    found = (data.get("infos") or {}).get("run_settings")
    if found is not None:
        return found
    config_path = Path(path).parent / "config.json"
    if not config_path.is_file():
        return None
    config = json.loads(config_path.read_text())
    if not all(k in config for k in ("env", "ppo", "curriculum")):
        return None
    num_envs = config["env"].get("num_envs")
    return {"num_envs": num_envs, "env": config["env"], "ppo": config["ppo"], "curriculum": config["curriculum"]}


def _flatten(obj, prefix: str = "") -> dict[str, object]:
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    if isinstance(obj, (list, tuple)):
        return {prefix[:-1]: [float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x for x in obj]}
    return {prefix[:-1]: obj}


def changes(old: dict, new: dict) -> list[str]:
    """``name: old -> new`` for every setting that differs (numbers compared as numbers)."""

    def norm(v):
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v

    a, b = _flatten(old), _flatten(new)
    out = []
    for key in sorted(set(a) | set(b)):
        if key in MACHINE_FIELDS:
            continue
        if norm(a.get(key)) != norm(b.get(key)):
            out.append(f"{key}: {a.get(key)} -> {b.get(key)}")
    return out
