"""TD2TD data collection: walkers reach their k-th touchdown, then branch into the command grid.

Phase A (walkers): every world resets into a random state and walks with a random constant
command (and its own step frequency and swing ratio) until its ``switch_touchdown``-th touchdown
of either foot. At that step the world is saved whole (``WorldStore``); worlds get there at
different steps and each is saved when it does. A walker that falls starts over.

Phase B (branches): ``states_per_batch`` saved walkers x the grid's cells fill the environment.
Every world is restored from its walker's snapshot, identical to it, and the grid command then
replaces the command issued at that touchdown. Each branch runs until the same foot's next clock
touchdown; the step error there is the cell's label. The other foot's touchdown in between issues
the grid command too (the environment runs in constant-command mode), so the command the robot
walks with is the new one throughout, as when a planner switches commands.

Walkers of one round serve many batches: a round's walkers fill ``num_cells`` shards of
``states_per_batch`` states each. Shard s belongs to round s // num_cells. A round's random draws
depend only on the seed and the round, so a resumed collection redoes a round's walk and picks up
at its first unfinished shard.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from cassie_warp.config import EnvCfg, footstep_env_cfg
from cassie_warp.td2td.branching import WorldStore, switch_commands
from cassie_warp.td2td.dataset import Manifest, shard_name, write_shard
from cassie_warp.td2td.grid import GridSpec, rotate
from cassie_warp.td2td.walkers import walk

def _play_env_cfg() -> EnvCfg:
    return footstep_env_cfg(play=True)


@dataclass
class CollectCfg:
    policy: Path
    """The walking policy: a training checkpoint or the TorchScript export (the ONNX export runs
    one world at a time and is not accepted)."""
    out: Path = Path("runs/td2td/data")
    """Collection folder: shards and manifest.json; an existing one is resumed."""
    num_states: int = 1000
    """Reset states to collect (paper: 10^4); raising it later extends a collection."""
    states_per_batch: int = 8
    """Reset states branched at once: the environment has states_per_batch x cells worlds."""
    grid: GridSpec = field(default_factory=GridSpec)
    """The command grid (rows x, columns y; see cassie_warp.td2td.grid)."""
    cells: tuple[int, ...] | None = None
    """Branch only these flat cell indices (the others stay NaN); default every cell."""
    switch_touchdown: int = 5
    """Switch the command at this touchdown (of either foot) after the reset."""
    walker_length: tuple[float, float] = (0.0, 0.8)
    """Range of the walkers' random command length L [m]."""
    walker_angle: tuple[float, float] = (-math.pi, math.pi)
    """Range of the walkers' random command direction theta [rad]."""
    walker_change: float = 0.0
    """Largest change [m] of a walker's command at each of its touchdowns before the switching
    one, as heading-frame offsets (uniform in a disc of this radius, its length kept within
    ``walker_length``). 0: one constant command per walker, as in the paper. Above 0 the walkers
    arrive at the switch with a command that changes at every touchdown, as a planner's does."""
    walker_gamma: tuple[float, float] = (1.0, 1.0)
    """Range of the walkers' step frequency gamma, kept through the branch (the policy does not
    observe it, so by default it stays at the nominal 1)."""
    walker_swing_ratio: tuple[float, float] = (0.45, 0.45)
    """Range of the walkers' swing ratio (observed; nominal 0.45 by default)."""
    max_walk_steps: int = 240
    """Policy steps a round's walkers get to reach the switching touchdown."""
    seed: int = 0
    """Seed of the walkers' draws (commands, clocks, reset noise)."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when present)."""
    max_minutes: float | None = None
    """Stop after the shard that passes this wall-clock budget (resume later)."""
    max_new_shards: int | None = None
    """Stop after writing this many shards in this invocation."""
    next_obs_cells: int = 16
    """Branches per reset state whose next-touchdown observation is kept for the state model,
    drawn at random among those that reached it; the whole grid would cost 151 kB per state."""
    quiet: bool = False
    """No progress line."""
    env: EnvCfg = field(default_factory=_play_env_cfg)
    """Environment configuration; collection forces constant commands, external gamma and
    noise-free observations. Default: the training physics, no dynamics randomization."""


# Fields that steer one invocation only; changing them never invalidates finished shards.
_RUN_FIELDS = ("policy", "out", "num_states", "device", "max_minutes", "max_new_shards", "quiet")


def collection_config(cfg: CollectCfg, policy_sha256: str) -> dict:
    d = {k: v for k, v in asdict(cfg).items() if k not in _RUN_FIELDS}
    # Constant walkers are what collections made before walker_change existed hold: leaving the
    # default out keeps their hash, so they still resume.
    if d.get("walker_change") == 0.0:
        del d["walker_change"]
    d["grid"] = cfg.grid.to_dict()
    d["policy_sha256"] = policy_sha256
    return json.loads(json.dumps(d, default=str))


def active_cells(cfg: CollectCfg) -> np.ndarray:
    cells = np.arange(cfg.grid.num_cells) if cfg.cells is None else np.unique(np.asarray(cfg.cells, dtype=np.int64))
    if len(cells) == 0 or cells.min() < 0 or cells.max() >= cfg.grid.num_cells:
        raise ValueError(f"cells must be flat indices in [0, {cfg.grid.num_cells}), got {cfg.cells}")
    return cells


def prepare_env_cfg(cfg: CollectCfg, num_worlds: int) -> EnvCfg:
    """The collection's environment settings, forced where branching needs them."""
    env_cfg = cfg.env
    env_cfg.num_envs = num_worlds
    env_cfg.seed = cfg.seed
    env_cfg.commands.mode = "constant"
    env_cfg.commands.gamma_mode = "external"
    # Branches of one state must see the same observation; noise would tell them apart.
    env_cfg.observations.noise = False
    return env_cfg


def make_env(cfg: CollectCfg, num_worlds: int):
    from cassie_warp.env import CassieFootstepEnv

    return CassieFootstepEnv(prepare_env_cfg(cfg, num_worlds), device=cfg.device)


class Progress:
    """One status line: done/total, samples/s and ETA, rewritten in place on a terminal."""

    def __init__(self, total: int, quiet: bool = False):
        self.total, self.done, self.quiet = total, 0, quiet
        self.done_here, self.samples, self.t0 = 0, 0, time.time()
        self.last_print = 0.0
        self.tty = sys.stderr.isatty()

    def update(self, shards: int, samples: int) -> None:
        self.done += shards
        self.done_here += shards
        self.samples += samples
        now = time.time()
        # A log file gets a line every few seconds, not one per shard.
        if self.quiet or (not self.tty and now - self.last_print < 5.0 and self.done < self.total):
            return
        self.last_print = now
        dt = max(now - self.t0, 1e-9)
        rate = self.samples / dt
        eta = (self.total - self.done) * dt / max(self.done_here, 1)
        line = (
            f"shard {self.done}/{self.total}  {self.samples:,} samples  {rate:,.0f} samples/s  "
            f"elapsed {dt / 60:.1f} min  ETA {eta / 60:.1f} min"
        )
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.tty and not self.quiet:
            print(file=sys.stderr)


@dataclass
class BranchResult:
    error: np.ndarray  # (S, C) step error per active cell, NaN where fell or lost
    fell: np.ndarray  # (S, C)
    reached: np.ndarray  # (S, C, 2) heading-frame touchdown offset reached
    steps: int  # policy steps the batch ran
    next_obs: np.ndarray | None = None  # (S, C, 42) policy observation at that touchdown, NaN if none


def branch(env, policy, store: WorldStore, slots: np.ndarray, commands: np.ndarray, max_steps: int) -> BranchResult:
    """Phase B: worlds (state r, cell c) at r * C + c restored from slot slots[r], then switched
    to commands[c]; run until each branch's foot touches down again."""
    import warp as wp

    n, dev = env.num_envs, env.device
    c = len(commands)
    s = len(slots)
    src = np.full(n, slots[0], dtype=np.int64)
    src[: s * c] = np.repeat(slots, c)
    store.restore(src)
    heading = wp.to_torch(env.buf.heading).clone()
    td_now = wp.to_torch(env.buf.touchdown)
    foot = td_now.argmax(1)
    rows = torch.arange(n, device=dev)
    touchdown_pos = wp.to_torch(env.buf.touchdown_pos)
    td_xy = touchdown_pos[rows, foot].clone()
    # Padding worlds (a short last batch) branch too, but nothing reads them.
    cmd = torch.as_tensor(commands[np.arange(n) % c], dtype=torch.float32)
    switch_commands(env, foot, td_xy, cmd)

    b = env.buf
    touchdown, step_error = wp.to_torch(b.touchdown), wp.to_torch(b.step_error)
    terminated, time_out = wp.to_torch(b.terminated), wp.to_torch(b.time_out)
    labelled = torch.zeros(n, dtype=torch.bool, device=dev)
    fell = torch.zeros_like(labelled)
    lost = torch.zeros_like(labelled)
    error = torch.full((n,), float("nan"), device=dev)
    reached = torch.full((n, 2), float("nan"), device=dev)
    # The next touchdown's state, as the walkers' own: the observation the policy acts on after it.
    policy_obs = wp.to_torch(b.policy_obs)
    next_obs = torch.full_like(policy_obs, float("nan"))
    active = torch.zeros_like(labelled)
    active[: s * c] = True
    obs = env.get_observations()["policy"]
    steps = 0
    for steps in range(1, max_steps + 1):
        obs, _, dones, _ = env.step(policy.act(obs))
        obs = obs["policy"]
        policy.reset_done(dones)
        pending = ~(labelled | fell | lost)
        fell_now = pending & (terminated > 0)
        lost_now = pending & ~fell_now & (time_out > 0)
        new = pending & ~fell_now & ~lost_now & (touchdown[rows, foot] > 0)
        error = torch.where(new, step_error[rows, foot], error)
        reached = torch.where(new[:, None], touchdown_pos[rows, foot] - td_xy, reached)
        next_obs = torch.where(new[:, None], policy_obs, next_obs)
        labelled |= new
        fell |= fell_now
        lost |= lost_now
        if bool((labelled | fell | lost | ~active).all()):
            break
    offset = rotate(reached.cpu().numpy(), -heading.cpu().numpy())
    k = s * c
    return BranchResult(
        error=error.cpu().numpy()[:k].reshape(s, c),
        fell=fell.cpu().numpy()[:k].reshape(s, c),
        reached=offset[:k].reshape(s, c, 2).astype(np.float32),
        steps=steps,
        next_obs=next_obs.cpu().numpy()[:k].reshape(s, c, -1).astype(np.float32),
    )


def shard_arrays(
    store: WorldStore, cfg: CollectCfg, cells: np.ndarray, slots, state_id, result: BranchResult, walk_step
) -> dict:
    """The shard of the states saved in ``slots`` (global ids ``state_id``) and their branches."""
    g = cfg.grid
    s = len(slots)
    heading = store.slot("buf.heading", slots).cpu().numpy()
    qvel = store.slot("data.qvel", slots).cpu().numpy()
    vel = np.concatenate([rotate(qvel[:, :2], -heading), qvel[:, 2:3]], -1)
    foot = store.slot("buf.touchdown", slots).cpu().numpy().argmax(1)

    def grid_of(per_cell, fill, dtype):
        out = np.full((s, g.num_cells) + per_cell.shape[2:], fill, dtype=dtype)
        out[:, cells] = per_cell
        return out.reshape((s, g.nx, g.ny) + per_cell.shape[2:])

    arrays = {
        "state_id": np.asarray(state_id, dtype=np.int64),
        "walker": np.asarray(slots, dtype=np.int64),
        "obs": store.slot("buf.policy_obs", slots).cpu().numpy().astype(np.float32),
        "critic_obs": store.slot("buf.critic_obs", slots).cpu().numpy().astype(np.float32),
        "pelvis_vel": vel.astype(np.float32),
        "foot": foot.astype(np.int8),
        "walker_command": store.slot("buf.constant_cmd", slots).cpu().numpy().astype(np.float32),
        "gamma": store.slot("buf.gamma", slots).cpu().numpy().astype(np.float32),
        "swing_ratio": store.slot("buf.swing_ratio", slots).cpu().numpy().astype(np.float32),
        "walk_steps": np.asarray(walk_step, dtype=np.int32)[np.asarray(slots)],
        "error": grid_of(result.error, np.nan, np.float32),
        "fell": grid_of(result.fell, False, bool),
        # The miss, not the reached offset, in half precision: it is small, so 16 bits keep it to
        # about 0.1 mm, and it is the largest array of a shard.
        "miss": (grid_of(result.reached, np.nan, np.float32) - g.cell_xy().reshape(g.nx, g.ny, 2)).astype(np.float16),
    }
    if result.next_obs is not None and cfg.next_obs_cells > 0:
        arrays["next_obs_cell"], arrays["next_obs"] = sample_next_obs(result, cells, state_id, cfg)
    return arrays


def sample_next_obs(result: BranchResult, cells: np.ndarray, state_id, cfg: CollectCfg):
    """(S, K) flat cells and (S, K, 42) next-touchdown observations of K branches per state that
    reached their touchdown, drawn from the state's id so a resumed collection draws the same;
    cell -1 and NaN pad a state with fewer."""
    k = cfg.next_obs_cells
    s, _, d = result.next_obs.shape
    cell_out = np.full((s, k), -1, dtype=np.int16)
    obs_out = np.full((s, k, d), np.nan, dtype=np.float32)
    for row, sid in enumerate(state_id):
        ok = np.flatnonzero(np.isfinite(result.next_obs[row]).all(-1))
        pick = np.random.default_rng([cfg.seed, int(sid)]).permutation(ok)[:k]
        cell_out[row, : len(pick)] = cells[pick]
        obs_out[row, : len(pick)] = result.next_obs[row, pick]
    return cell_out, obs_out


def collect(cfg: CollectCfg) -> Manifest:
    """Run (or resume) a collection; returns its manifest."""
    from cassie_warp.policy import file_sha256, load_policy

    if cfg.device is None:
        cfg.device = "cuda:0" if torch.cuda.is_available() else "cpu"
    if Path(cfg.policy).suffix == ".onnx":
        raise SystemExit("collect needs a batched policy: pass the training checkpoint or exported/policy.pt")
    if cfg.states_per_batch < 1 or cfg.num_states < 1 or cfg.switch_touchdown < 1:
        raise SystemExit("num_states, states_per_batch and switch_touchdown must be at least 1")
    if cfg.walker_change < 0:
        raise SystemExit(f"walker_change must be 0 or more, got {cfg.walker_change}")
    if cfg.next_obs_cells < 0:
        raise SystemExit(f"next_obs_cells must be 0 or more, got {cfg.next_obs_cells}")
    cells = active_cells(cfg)
    commands = cfg.grid.cell_commands()[cells]
    r = cfg.states_per_batch
    n = r * len(cells)
    prepare_env_cfg(cfg, n)
    policy_sha = file_sha256(cfg.policy)
    config = collection_config(cfg, policy_sha)
    info = {"grid": cfg.grid.to_dict(), "policy": {"path": str(cfg.policy), "sha256": policy_sha}}
    manifest = Manifest.open(cfg.out, config, info)
    total = math.ceil(cfg.num_states / r)
    todo = [s for s in range(total) if not manifest.is_done(s)]
    progress = Progress(total, cfg.quiet)
    progress.done = total - len(todo)
    if not todo:
        progress.close()
        return manifest

    env = make_env(cfg, n)
    policy = load_policy(cfg.policy, device=env.device)
    store = WorldStore(env, policy)
    # Compile the kernels and capture the step graph before the clock starts.
    env.step(torch.zeros(n, env.num_actions, device=env.device))
    per_round = len(cells)
    # One gait cycle at the slowest clock, plus a margin for the touchdown's own step.
    max_branch = math.ceil(env.cfg.clock.cycle_steps / min(cfg.walker_gamma)) + 3
    meta = {"grid": cfg.grid.to_dict(), "cells": cells.tolist(), "collection": manifest.data["config_hash"]}
    startup = time.time() - progress.t0
    progress.t0 = t_start = time.time()
    written = 0
    phase_s = {"walk_s": 0.0, "branch_s": 0.0}
    device_name = torch.cuda.get_device_name(env.device) if env.device.startswith("cuda") else "cpu"
    for round_index in sorted({s // per_round for s in todo}):
        t0 = time.time()
        walked = walk(env, policy, store, cfg, round_index)
        phase_s["walk_s"] += time.time() - t0
        if len(walked.slots) < n // 2:
            print(
                f"\nround {round_index}: only {len(walked.slots)} of {n} walkers reached touchdown "
                f"{cfg.switch_touchdown} in {cfg.max_walk_steps} steps",
                file=sys.stderr,
            )
        for s in (s for s in todo if s // per_round == round_index):
            t0 = time.time()
            k = s % per_round
            # Shard s owns walkers k * r ... k * r + r - 1 of its round, so a walker that failed
            # to reach its touchdown leaves a gap rather than shifting later shards onto walkers
            # another shard already used. States past num_states are not collected.
            block = np.arange(k * r, (k + 1) * r)
            ids = s * r + np.arange(r)
            keep = (walked.step[block] >= 0) & (ids < cfg.num_states)
            slots, ids = block[keep], ids[keep]
            if len(slots):
                result = branch(env, policy, store, slots, commands, max_branch)
                phase_s["branch_s"] += time.time() - t0
            else:
                result = BranchResult(
                    np.zeros((0, len(cells))), np.zeros((0, len(cells)), bool), np.zeros((0, len(cells), 2)), 0
                )
            arrays = shard_arrays(store, cfg, cells, slots, ids, result, walked.step)
            write_shard(cfg.out / shard_name(s), arrays, meta)
            manifest.add(s, arrays, seconds=time.time() - t0)
            written += 1
            progress.update(1, int(np.isfinite(arrays["error"]).sum() + arrays["fell"].sum()))
            over_time = cfg.max_minutes is not None and (time.time() - t_start) / 60 > cfg.max_minutes
            if over_time or (cfg.max_new_shards is not None and written >= cfg.max_new_shards):
                progress.close()
                _record_rate(manifest, progress, {"device": device_name, "worlds": n, "startup_s": startup, **phase_s})
                return manifest
    progress.close()
    _record_rate(manifest, progress, {"device": device_name, "worlds": n, "startup_s": startup, **phase_s})
    return manifest


def _record_rate(manifest: Manifest, progress: Progress, info: dict) -> None:
    runs = manifest.data.setdefault("runs", [])
    seconds = time.time() - progress.t0
    runs.append(
        {
            **{k: round(v, 2) if isinstance(v, float) else v for k, v in info.items()},
            "seconds": round(seconds, 2),
            "samples": progress.samples,
            "samples_per_s": round(progress.samples / max(seconds, 1e-9), 1),
        }
    )
    manifest.data["totals"] = manifest.totals()
    manifest.save()
