"""Snapshots of whole worlds (simulator, environment buffers, LSTM state) and restoring them.

A TD2TD branch must continue exactly as the snapshotted world would have: the same physics state,
clock, targets, previous action/torque, torque delay line and recurrent hidden state. Everything
per-world is therefore copied, not a hand-picked subset; a buffer added to ``EnvBuffers`` later is
picked up automatically. Copies go through torch views of the Warp arrays, so they run on the
device, stay ordered with the environment's kernels (the env puts torch on Warp's stream) and need
no host round trip.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import torch
import warp as wp

from cassie_warp.state import EnvBuffers

# EnvBuffers fields that are not per world, or that a branch must not inherit: the random streams
# and counters stay global, and the sequence table is unused by the command mode a collection runs.
_GLOBAL_BUFFERS = {"stats", "step_error_sum", "step_counter", "command_length_max", "sequence_cmd"}
# Simulator buffers that ``apply_reset`` clears or recomputes and that a faithful restore must put
# back afterwards (the delay line carries the torques still in flight).
_SIM_BUFFERS = (
    "delay_line",
    "torque_delay",
    "pd_target",
    "kp",
    "kd",
    "joint_torque",
    "foot_force",
    "foot_speed",
    "foot_pos",
    "foot_vel",
)
_DATA_BUFFERS = ("qacc_warmstart", "act", "ctrl")
# Per-world dynamics that the environment randomizes at reset.
_MODEL_BUFFERS = ("body_mass", "body_inertia", "body_ipos", "dof_damping", "geom_friction")


def _per_world(arr, n: int) -> bool:
    return (
        isinstance(arr, wp.array)
        and arr.ndim >= 1
        and arr.shape[0] == n
        and arr.size > 0
        and all(s > 0 for s in arr.strides)
    )


def live_views(env) -> dict[str, torch.Tensor]:
    """Torch views of every per-world array a restore writes, keyed ``group.name``; row w is world w."""
    n, sim = env.num_envs, env.sim
    views = {}
    d, m = sim.solver.mjw_data, sim.solver.mjw_model
    views["data.qpos"], views["data.qvel"] = wp.to_torch(d.qpos), wp.to_torch(d.qvel)
    for f in fields(EnvBuffers):
        arr = getattr(env.buf, f.name)
        if f.name not in _GLOBAL_BUFFERS and _per_world(arr, n):
            views[f"buf.{f.name}"] = wp.to_torch(arr)
    for group, obj, names in (("sim", sim, _SIM_BUFFERS), ("data", d, _DATA_BUFFERS), ("model", m, _MODEL_BUFFERS)):
        for name in names:
            arr = getattr(obj, name, None)
            if arr is not None and _per_world(arr, n):
                views[f"{group}.{name}"] = wp.to_torch(arr)
    return views


class WorldStore:
    """``capacity`` saved world states of one environment, plus the policy's LSTM state.

    ``capture(mask)`` saves world w into slot w where mask[w]; ``restore(src)`` sets every world w
    to slot src[w]. Slots live on the environment's device.
    """

    def __init__(self, env, policy):
        self.env, self.policy = env, policy
        n = env.num_envs
        self.saved = {k: torch.zeros_like(v) for k, v in live_views(env).items()}
        layers, hidden = policy.num_layers, policy.hidden_size
        self.saved_h = torch.zeros((n, layers, hidden), device=env.device)
        self.saved_c = torch.zeros_like(self.saved_h)

    def capture(self, mask: torch.Tensor) -> None:
        mask = mask.to(self.env.device, torch.bool)
        for k, v in live_views(self.env).items():
            m = mask.view(-1, *([1] * (v.dim() - 1)))
            self.saved[k].copy_(torch.where(m, v, self.saved[k]))
        m = mask.view(-1, 1, 1)
        self.saved_h.copy_(torch.where(m, self.policy.h.permute(1, 0, 2), self.saved_h))
        self.saved_c.copy_(torch.where(m, self.policy.c.permute(1, 0, 2), self.saved_c))

    def restore(self, src) -> None:
        """Every world w becomes a copy of saved slot src[w] (src: (N,) slot indices)."""
        env, sim = self.env, self.env.sim
        src = torch.as_tensor(np.asarray(src), device=env.device, dtype=torch.long)
        if src.shape != (env.num_envs,):
            raise ValueError(f"restore needs one slot per world, shape ({env.num_envs},), got {tuple(src.shape)}")
        with wp.ScopedDevice(env.wp_device):
            wp.to_torch(sim.reset_qpos).copy_(self.saved["data.qpos"][src])
            wp.to_torch(sim.reset_qvel).copy_(self.saved["data.qvel"][src])
            sim.world_mask.fill_(True)
            sim.apply_reset()
            for k, v in live_views(env).items():
                v.copy_(self.saved[k][src])
            # The mask must not leave every world marked for the environment's next reset pass.
            sim.world_mask.fill_(False)
        self.policy.h = self.saved_h[src].permute(1, 0, 2).contiguous()
        self.policy.c = self.saved_c[src].permute(1, 0, 2).contiguous()

    def slot(self, key: str, slots) -> torch.Tensor:
        """Saved values of ``key`` (e.g. ``buf.policy_obs``) for the given slots."""
        return self.saved[key][torch.as_tensor(np.asarray(slots), device=self.env.device, dtype=torch.long)]


def heading_offset_to_world(offset_xy: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
    """Heading-frame ground offsets (..., 2) -> world frame, as the env's ``command_offset``."""
    c, s = torch.cos(heading), torch.sin(heading)
    return torch.stack(
        [c * offset_xy[..., 0] - s * offset_xy[..., 1], s * offset_xy[..., 0] + c * offset_xy[..., 1]], -1
    )


def switch_commands(
    env, foot: torch.Tensor, touchdown_xy: torch.Tensor, command: torch.Tensor, rows: torch.Tensor | None = None
) -> None:
    """Make ``command`` (K, 2) the one just issued at the touchdown of ``foot`` (K,) in worlds
    ``rows`` (K,; default every world, K = N).

    It replaces the command the environment issued at that touchdown: the foot's command and
    target (touchdown position + offset, as the command stage computes it), the command the policy
    observes, and the constant-mode command every later touchdown issues. Observations are
    recomputed so the policy's next action sees it.
    """
    b, dev = env.buf, env.device
    rows = torch.arange(env.num_envs, device=dev) if rows is None else rows.to(dev, torch.long)
    foot = foot.to(dev, torch.long)
    command = command.to(dev, torch.float32).reshape(-1, 2)
    heading = wp.to_torch(b.heading)[rows]
    offset = heading_offset_to_world(
        torch.stack([command[:, 0], torch.zeros_like(command[:, 0])], -1), heading + command[:, 1]
    )
    wp.to_torch(b.foot_cmd)[rows, foot] = command
    wp.to_torch(b.target)[rows, foot] = touchdown_xy.to(dev, torch.float32).reshape(-1, 2) + offset
    for name in ("last_cmd", "constant_cmd", "pending_cmd"):
        wp.to_torch(getattr(b, name))[rows] = command
    env.refresh_observations()
