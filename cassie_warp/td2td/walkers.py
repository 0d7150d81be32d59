"""Phase A of the TD2TD collection: every world walks to its switching touchdown and is saved
(see cassie_warp.td2td.collect for the whole collection)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from cassie_warp.td2td.branching import WorldStore, switch_commands
from cassie_warp.td2td.grid import cartesian_to_polar, polar_to_cartesian

if TYPE_CHECKING:
    from cassie_warp.td2td.collect import CollectCfg

# Step counter a round's environment random streams start from; rounds never overlap.
_ROUND_COUNTER = 100_000


@dataclass
class Walk:
    """The saved walkers of one round, in world order."""

    slots: np.ndarray  # walker worlds that reached the switching touchdown
    step: np.ndarray  # (N,) policy step at which each was saved (-1: never)


def changed_commands(rng: np.random.Generator, commands: np.ndarray, change: float, length: tuple[float, float]) -> np.ndarray:
    """Polar commands (K, 2) moved by a uniform draw in a disc of radius ``change`` [m] of their
    heading-frame offsets; the new length is clipped to ``length``."""
    r = change * np.sqrt(rng.uniform(0.0, 1.0, len(commands)))
    a = rng.uniform(-np.pi, np.pi, len(commands))
    xy = polar_to_cartesian(commands) + np.stack([r * np.cos(a), r * np.sin(a)], -1)
    out = cartesian_to_polar(xy)
    out[:, 0] = np.clip(out[:, 0], *length)
    return out


def _change_walkers(env, td: torch.Tensor, saved: torch.Tensor, rng, cfg: CollectCfg, obs):
    """Walkers that touched down before their switch get a changed command; returns the policy
    observation, fresh where one changed."""
    import warp as wp

    rows = torch.nonzero((td.sum(1) > 0) & ~saved).flatten()
    if len(rows) == 0:
        return obs
    current = wp.to_torch(env.buf.constant_cmd)[rows].cpu().numpy()
    new = torch.as_tensor(changed_commands(rng, current, cfg.walker_change, cfg.walker_length))
    foot = torch.argmax(td[rows], 1)
    switch_commands(env, foot, wp.to_torch(env.buf.touchdown_pos)[rows, foot], new, rows=rows)
    return env.get_observations()["policy"]


def walk(env, policy, store: WorldStore, cfg: CollectCfg, round_index: int) -> Walk:
    """Phase A: every world walks to its switching touchdown and is saved into its own slot."""
    import warp as wp

    n, dev = env.num_envs, env.device
    rng = np.random.default_rng([cfg.seed, round_index])
    command = np.stack([rng.uniform(*cfg.walker_length, n), rng.uniform(*cfg.walker_angle, n)], -1)
    env.set_constant_commands(command)
    env.set_external_gamma(rng.uniform(*cfg.walker_gamma, n), rng.uniform(*cfg.walker_swing_ratio, n))
    start_phase = rng.uniform(0.0, 1.0, n)
    env.buf.step_counter.assign(np.array([round_index * _ROUND_COUNTER], dtype=np.int32))
    env.reset()
    # Driven command modes start every world at phase 0, which would make the k-th touchdown the
    # same foot in every walker; a random start phase gives both feet.
    env.buf.phase.assign(start_phase.astype(np.float32))
    env.refresh_observations()
    policy.reset(n)
    td, td_count = wp.to_torch(env.buf.touchdown), wp.to_torch(env.buf.td_count)
    change_rng = np.random.default_rng([cfg.seed, round_index, 1])
    saved = torch.zeros(n, dtype=torch.bool, device=dev)
    step = torch.full((n,), -1, dtype=torch.long, device=dev)
    obs = env.get_observations()["policy"]
    for t in range(cfg.max_walk_steps):
        obs, _, dones, _ = env.step(policy.act(obs))
        obs = obs["policy"]
        policy.reset_done(dones)
        # A walker that fell this step was reset (its count restarts at zero), so this is the
        # switching touchdown itself and never a stale one.
        new = (td.sum(1) > 0) & (td_count.sum(1) == cfg.switch_touchdown) & ~saved
        store.capture(new)
        step = torch.where(new, t + 1, step)
        saved |= new
        if cfg.walker_change > 0:
            obs = _change_walkers(env, td, saved, change_rng, cfg, obs)
        if bool(saved.all()):
            break
    step_np = step.cpu().numpy()
    return Walk(slots=np.flatnonzero(step_np >= 0), step=step_np)
