"""Multi-step reachability in simulation, to score the chained model against.

From saved walker states (the TD2TD collection's phase A), every world walks one sequence of k
grid commands with the same foot: the first replaces the command issued at the switching
touchdown, and each later one is issued at that foot's next touchdown (the other foot's
touchdowns in between repeat the current command, as in the data). A sequence is reachable when
no step falls and every step's error is under the threshold. The k-step reachable set of a state
is estimated from ``sequences`` sampled sequences: smooth ones (each command near the previous
one, as a walker changes its steps) and, as many, ones the chained model calls reachable, so that
both sides of its boundary are sampled.

Scores per number of steps: the IoU of the reachable sequences (model vs simulation) and the IoU
of the lattice points their targets reach (``reachability.ReachSet`` coordinates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from cassie_warp.planning.models import StepModel
from cassie_warp.planning.reachability import iou
from cassie_warp.td2td.model import REACHABLE_ERROR


@dataclass
class SimReachCfg:
    policy: Path
    """The walking policy (training checkpoint or exported/policy.pt)."""
    states: int = 8
    """Walker states to branch from."""
    sequences: int = 256
    """Command sequences simulated per state."""
    steps: int = 3
    """Commands per sequence (the longest reachability scored)."""
    max_change: float = 0.25
    """Largest change of the Cartesian offset between consecutive commands of a smooth sequence [m]."""
    max_length: float = 0.8
    """Commands are drawn from grid cells no longer than this [m]."""
    threshold: float = REACHABLE_ERROR
    """A step is reachable with an error below this [m]."""
    seed: int = 0
    """Seed of the walkers and the sequences."""
    switch_touchdown: int = 5
    """The walkers' touchdown (either foot) at which the sequences start, as in the collection."""
    cycle_steps: float | None = None
    """Gait cycle [policy steps] (None: the collection default)."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when present)."""


def sample_sequences(model: StepModel, state, cfg: SimReachCfg, rng) -> np.ndarray:
    """(sequences, steps) flat cells: half smooth random walks, half chained-model-reachable ones."""
    g = model.grid
    xy = g.cell_xy()
    allowed = np.flatnonzero(g.cell_commands()[:, 0] <= cfg.max_length)
    half = cfg.sequences // 2
    seq = np.zeros((cfg.sequences, cfg.steps), dtype=np.int64)
    seq[:, 0] = rng.choice(allowed, cfg.sequences)
    for k in range(1, cfg.steps):
        step = xy[seq[:half, k - 1]] + rng.uniform(-cfg.max_change, cfg.max_change, (half, 2))
        cell = g.xy_to_cell(step)
        seq[:half, k] = np.where(np.isin(cell, allowed), cell, seq[:half, k - 1])
    # Model-guided: each command drawn among those the chain still calls reachable (if any).
    states = np.repeat(np.asarray(state, dtype=np.float32)[None], cfg.sequences - half, 0)
    for k in range(cfg.steps):
        ok = model.errors(states) < cfg.threshold
        ok[:, np.setdiff1d(np.arange(g.num_cells), allowed)] = False
        for r in range(len(states)):
            choices = np.flatnonzero(ok[r])
            seq[half + r, k] = rng.choice(choices) if len(choices) else rng.choice(allowed)
        if k + 1 < cfg.steps:
            states = model.next_states(states, seq[half:, k])
    return seq


def chained_errors(model: StepModel, state, seq: np.ndarray) -> np.ndarray:
    """(sequences, steps) predicted error of each step along each sequence."""
    states = np.repeat(np.asarray(state, dtype=np.float32)[None], len(seq), 0)
    out = np.zeros(seq.shape)
    for k in range(seq.shape[1]):
        err = model.errors(states)
        out[:, k] = err[np.arange(len(seq)), seq[:, k]]
        if k + 1 < seq.shape[1]:
            states = model.next_states(states, seq[:, k])
    return out


def simulate_sequences(
    env, policy, store, slots: np.ndarray, seq: np.ndarray, grid, max_steps: int, status=None
) -> np.ndarray:
    """(worlds, steps) measured error of each step (inf after a fall or a lost touchdown); world
    r runs ``seq[r]`` from snapshot ``slots[r]``. ``status`` (a ``StatusLine``) gets a line every
    few seconds."""
    import warp as wp

    from cassie_warp.planning.execute import issue_commands
    from cassie_warp.td2td.branching import switch_commands

    n, steps = env.num_envs, seq.shape[1]
    commands = grid.cell_commands()
    store.restore(slots)
    b, dev = env.buf, env.device
    foot = wp.to_torch(b.touchdown).argmax(1)
    rows = torch.arange(n, device=dev)
    switch_commands(env, foot, wp.to_torch(b.touchdown_pos)[rows, foot].clone(), torch.as_tensor(commands[seq[:, 0]]))
    foot_np = foot.cpu().numpy()
    done_steps = np.zeros(n, dtype=np.int64)
    err = np.full((n, steps), np.inf)
    alive = np.ones(n, dtype=bool)
    obs = env.get_observations()["policy"]
    for t in range(max_steps):
        if status is not None and status.due():
            status(f"step {t} of at most {max_steps}: {int(done_steps.sum())} of {n * steps} steps measured")
        obs, _, dones, _ = env.step(policy.act(obs))
        obs = obs["policy"]
        policy.reset_done(dones)
        alive &= ~((b.terminated.numpy() > 0) | (b.time_out.numpy() > 0))
        td = b.touchdown.numpy()[np.arange(n), foot_np] > 0
        new = alive & td & (done_steps < steps)
        if new.any():
            w = np.flatnonzero(new)
            err[w, done_steps[w]] = b.step_error.numpy()[w, foot_np[w]]
            done_steps[w] += 1
            more = w[done_steps[w] < steps]
            if len(more):
                with wp.ScopedDevice(env.wp_device):
                    issue_commands(env, more, foot_np[more], commands[seq[more, done_steps[more]]])
                obs = env.get_observations()["policy"]
        if not (alive & (done_steps < steps)).any():
            break
    return err


def reach_iou(model: StepModel, cfg: SimReachCfg, status=None) -> dict:
    """Walk to saved states, simulate sampled sequences, and score the chained model per step count.
    ``status`` (a ``StatusLine``) hears what runs."""
    from cassie_warp.policy import load_policy
    from cassie_warp.td2td.branching import WorldStore
    from cassie_warp.td2td.collect import CollectCfg, make_env
    from cassie_warp.td2td.walkers import walk

    device = cfg.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    n = cfg.states * cfg.sequences
    ccfg = CollectCfg(
        policy=cfg.policy, device=device, seed=cfg.seed, quiet=True, grid=model.grid, switch_touchdown=cfg.switch_touchdown
    )
    if cfg.cycle_steps is not None:
        ccfg.env.clock.cycle_steps = cfg.cycle_steps
    env = make_env(ccfg, n)
    policy = load_policy(cfg.policy, device=env.device)
    store = WorldStore(env, policy)
    if status is not None:
        status(f"walking {n} worlds to their switching touchdown")
    walked = walk(env, policy, store, ccfg, 0)
    if len(walked.slots) == 0:
        raise SystemExit("no walker reached its switching touchdown; nothing to branch from")
    rng = np.random.default_rng(cfg.seed)
    picks = rng.choice(walked.slots, cfg.states, replace=len(walked.slots) < cfg.states)
    obs = store.slot("buf.policy_obs", picks).cpu().numpy()
    seqs = np.stack([sample_sequences(model, obs[i], cfg, rng) for i in range(cfg.states)])
    pred = np.stack([chained_errors(model, obs[i], seqs[i]) for i in range(cfg.states)])
    max_steps = cfg.steps * (math.ceil(env.cfg.clock.cycle_steps) + 3)
    if status is not None:
        status(f"simulating {cfg.sequences} sequences of {cfg.steps} steps from each of {cfg.states} states")
    meas = simulate_sequences(
        env, policy, store, np.repeat(picks, cfg.sequences), seqs.reshape(n, -1), model.grid, max_steps, status
    ).reshape(cfg.states, cfg.sequences, -1)
    return score_sequences(model.grid, seqs, pred, meas, cfg.threshold)


def score_sequences(grid, seqs, pred, meas, threshold) -> dict:
    """Per step count k: sequence IoU and lattice-target IoU, each averaged over states."""
    ci, cj = grid.cell_ij(seqs)
    out = {}
    for k in range(1, seqs.shape[-1] + 1):
        p_ok = (pred[..., :k] < threshold).all(-1)
        m_ok = (meas[..., :k] < threshold).all(-1)
        seq_iou, set_iou = [], []
        for s in range(len(seqs)):
            seq_iou.append(iou(p_ok[s], m_ok[s]))
            key = ci[s, :, :k].sum(-1) * (k * grid.ny) + cj[s, :, :k].sum(-1)
            set_iou.append(iou(np.isin(np.unique(key), key[p_ok[s]]), np.isin(np.unique(key), key[m_ok[s]])))
        out[f"{k}_step"] = {
            "sequence_iou": float(np.mean(seq_iou)),
            "target_set_iou": float(np.mean(set_iou)),
            "reachable_measured": float(m_ok.mean()),
            "reachable_predicted": float(p_ok.mean()),
        }
    return out

