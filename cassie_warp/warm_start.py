"""A new run's networks taken from another run's checkpoint, across a change of the action count.

The learned-gamma variant's actor has one or two outputs more than the base task's (the clock's
actions, ``commands.clock_actions``); everything before the output layer has the same shape. A
base policy therefore seeds the variant: every tensor is copied, and the output layer and the
action noise gain rows for the new actions. Those rows start at zero weight and bias, so the
new action is 0 (gamma 1.1, the middle of its range) whatever the observation, and at the fresh
network's noise, so the policy explores them from the first iteration.
"""

from __future__ import annotations

import os

import torch

from cassie_warp import robot


def check_seed_interface(data: dict, expected: dict, path: str | os.PathLike) -> dict:
    """The interface of checkpoint ``data``, refused where its networks cannot seed this run:
    another observation or network shape, or more actions than the environment has."""
    from cassie_warp.rl import CheckpointError

    infos = data.get("infos")
    found = infos.get("interface") if isinstance(infos, dict) else None
    if found is None:
        raise CheckpointError(f"{path} records no interface; it was not written by this project's trainer")
    diffs = {k: (found.get(k), v) for k, v in expected.items() if k != "num_actions" and found.get(k) != v}
    if diffs:
        detail = ", ".join(f"{k}: checkpoint {a} vs env/network {b}" for k, (a, b) in diffs.items())
        raise CheckpointError(f"checkpoint {path}: its networks do not fit this run ({detail})")
    have, want = int(found.get("num_actions", robot.NU)), int(expected["num_actions"])
    if have > want:
        raise CheckpointError(
            f"checkpoint {path} has {have} actions, this environment {want}; "
            "a policy can seed a variant with more actions, not fewer"
        )
    return found


def widen_actor_state(old: dict, fresh: dict, old_actions: int, new_actions: int) -> dict:
    """The actor state ``fresh`` (the new run's, for ``new_actions``) holding ``old``'s weights.

    Tensors of equal shape are copied. A tensor whose first dimension is ``old_actions`` in ``old``
    and ``new_actions`` in ``fresh`` is an output: its first ``old_actions`` rows are copied, the
    rest are zero in the output layer and keep the fresh network's values in the noise
    (``distribution.*``). Any other difference is an error naming the tensor."""
    if set(old) != set(fresh):
        missing, extra = sorted(set(fresh) - set(old)), sorted(set(old) - set(fresh))
        raise ValueError(f"actor tensors differ: missing {missing}, unexpected {extra}")
    out = {}
    for name, target in fresh.items():
        source = old[name]
        if source.shape == target.shape:
            out[name] = source.clone().to(target.dtype)
            continue
        widened = source.dim() >= 1 and source.shape[0] == old_actions and target.shape[0] == new_actions
        if not widened or source.shape[1:] != target.shape[1:]:
            raise ValueError(f"actor tensor {name}: shape {tuple(source.shape)} cannot become {tuple(target.shape)}")
        rows = target.clone() if name.startswith("distribution.") else torch.zeros_like(target)
        rows[:old_actions] = source.to(target.dtype)
        out[name] = rows
    return out
