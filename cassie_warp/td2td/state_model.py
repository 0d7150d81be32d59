"""Touchdown-to-touchdown state model: the robot's state at the next same-foot touchdown.

Beside the step-error map, a planner that looks more than one step ahead needs to know where a
command leaves the robot: ``StateModel.predict(states, cells)`` maps the 42-d observation at a
touchdown and a grid command to the 42-d observation at that foot's next touchdown (the one the
error map scores). Chained with the map it gives k-step reachability
(``cassie_warp.planning.reachability``).

The network is a plain MLP over (normalised state, command offset) that predicts the change of
the normalised state: a step changes the joint state and velocities a lot and the clock, swing
ratio and turn rate hardly at all, and the residual form lets the unchanged parts cost nothing.
Unlike the map network it is evaluated per (state, command) pair, so a search only pays for the
commands it expands.

Training data is the branching collection's ``next_obs`` (one sample per branch that reached its
touchdown; a fall has none). Shards from before it was recorded are refused with a clear error.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from cassie_warp.rl import atomic_write_json
from cassie_warp.td2td.dataset import TD2TDData, load_data, split_states
from cassie_warp.td2td.grid import GridSpec
from cassie_warp.td2td.model import read_model_file, write_model_file

FORMAT = "cassie_warp.td2td.state_model/1"


def transitions(data: TD2TDData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(state row, flat cell, state, next state) of every branch that reached its touchdown."""
    if "next_obs" not in data.arrays:
        raise ValueError(
            "this TD2TD data has no next-touchdown states (next_obs): it was collected before they were "
            "recorded, or mixes such shards with newer ones; collect it again into a new folder"
        )
    if "next_obs_cell" in data.arrays:
        rows, slot = np.nonzero(data["next_obs_cell"] >= 0)
        cells = data["next_obs_cell"][rows, slot].astype(np.int64)
        return rows, cells, data["obs"][rows], data["next_obs"][rows, slot]
    nxt = data["next_obs"].reshape(len(data), data.grid.num_cells, -1)
    ok = np.isfinite(nxt).all(-1) & ~data["fell"].reshape(len(data), -1)
    rows, cells = np.nonzero(ok)
    return rows, cells, data["obs"][rows], nxt[rows, cells]


class StateNet(nn.Module):
    """(B, in_dim) state and (B, 2) command offset -> (B, in_dim) next state, in raw units."""

    def __init__(self, in_dim: int = 42, hidden: int = 256, layers: int = 3):
        super().__init__()
        self.in_dim, self.hidden, self.layers = in_dim, hidden, layers
        self.register_buffer("obs_mean", torch.zeros(in_dim))
        self.register_buffer("obs_std", torch.ones(in_dim))
        self.register_buffer("delta_std", torch.ones(in_dim))
        dims = [in_dim + 2] + [hidden] * layers
        body: list[nn.Module] = []
        for a, b in zip(dims[:-1], dims[1:]):
            body += [nn.Linear(a, b), nn.ELU()]
        self.mlp = nn.Sequential(*body, nn.Linear(dims[-1], in_dim))

    def arch(self) -> dict:
        return {"in_dim": self.in_dim, "hidden": self.hidden, "layers": self.layers}

    def set_normalisation(self, obs: np.ndarray, delta: np.ndarray, min_std: float = 1e-2) -> None:
        self.obs_mean.copy_(torch.as_tensor(obs.mean(0), dtype=torch.float32))
        self.obs_std.copy_(torch.as_tensor(np.maximum(obs.std(0), min_std), dtype=torch.float32))
        self.delta_std.copy_(torch.as_tensor(np.maximum(delta.std(0), min_std), dtype=torch.float32))

    def normalised_delta(self, obs: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        x = torch.cat([(obs - self.obs_mean) / self.obs_std, offset], -1)
        return self.mlp(x)

    def forward(self, obs: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        return obs + self.normalised_delta(obs, offset) * self.delta_std


class StateModel:
    """A trained ``StateNet`` with its command grid: batched next-touchdown prediction."""

    def __init__(self, net: StateNet, grid: GridSpec, info: dict | None = None):
        self.net, self.grid, self.info = net.eval(), grid, dict(info or {})

    @property
    def device(self) -> torch.device:
        return self.net.obs_mean.device

    def to(self, device) -> StateModel:
        self.net.to(device)
        return self

    @torch.no_grad()
    def predict(self, states, cells, batch_size: int = 65536) -> np.ndarray:
        """Next-touchdown states (B, 42) after commanding flat grid cells ``cells`` (B,) from
        ``states`` (B, 42); numpy in, numpy out."""
        states = np.asarray(states, dtype=np.float32).reshape(-1, self.net.in_dim)
        offset = self.grid.cell_xy()[np.asarray(cells, dtype=np.int64).reshape(-1)].astype(np.float32)
        if len(states) != len(offset):
            raise ValueError(f"{len(states)} states but {len(offset)} cells")
        out = np.empty_like(states)
        for i in range(0, len(states), batch_size):
            x = torch.as_tensor(states[i : i + batch_size], device=self.device)
            u = torch.as_tensor(offset[i : i + batch_size], device=self.device)
            out[i : i + batch_size] = self.net(x, u).cpu().numpy()
        return out

    def save(self, path: str | os.PathLike) -> None:
        write_model_file(path, FORMAT, self.net, self.grid, self.info)

    @classmethod
    def load(cls, path: str | os.PathLike, device: str = "cpu") -> StateModel:
        blob = read_model_file(path, FORMAT, "TD2TD state model")
        a = blob["arch"]
        net = StateNet(a["in_dim"], a["hidden"], a["layers"])
        net.load_state_dict(blob["state_dict"])
        return cls(net, GridSpec.from_dict(blob["grid"]), blob.get("info")).to(device)


@dataclass
class StateTrainCfg:
    data: Path = Path("runs/td2td/data")
    """Collection folder (or one shard file) with next-touchdown states."""
    out: Path = Path("runs/td2td/state_model")
    """Where state_model.pt and state_model.json go."""
    epochs: int = 60
    """Passes over the training transitions."""
    batch_size: int = 4096
    """Transitions per batch."""
    lr: float = 1e-3
    """Adam learning rate (cosine-decayed to 5 % over the epochs)."""
    hidden: int = 256
    """Width of the hidden layers."""
    layers: int = 3
    """Hidden layers."""
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)
    """Train/validation/test fractions of the reset states (the error map's default, so that
    both models hold out the same states)."""
    split_seed: int = 0
    """Seed of the split."""
    seed: int = 0
    """Seed of the initial weights and batch order."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when present)."""
    quiet: bool = False
    """No per-epoch lines."""


@torch.no_grad()
def _mse(net: StateNet, x, u, y, batch: int = 65536) -> float:
    if len(x) == 0:
        return float("nan")
    se = 0.0
    for i in range(0, len(x), batch):
        d = (y[i : i + batch] - x[i : i + batch]) / net.delta_std
        se += float(((net.normalised_delta(x[i : i + batch], u[i : i + batch]) - d) ** 2).sum())
    return se / (len(x) * x.shape[1])


def train_state_model(cfg: StateTrainCfg) -> Path:
    """Fit the next-touchdown state model; keeps the best-validation weights, returns their path."""
    if cfg.device is None:
        cfg.device = "cuda:0" if torch.cuda.is_available() else "cpu"
    torch.manual_seed(cfg.seed)
    data = load_data(cfg.data)
    rows, cells, x_all, y_all = transitions(data)
    parts = split_states(data["state_id"], cfg.split, cfg.split_seed)
    part_of = np.zeros(len(data), dtype=np.int64)
    for k, name in enumerate(("train", "val", "test")):
        part_of[parts[name]] = k
    u_all = data.grid.cell_xy()[cells].astype(np.float32)
    dev = torch.device(cfg.device)

    def tensors(k: int):
        m = part_of[rows] == k
        return tuple(torch.as_tensor(a[m], device=dev) for a in (x_all, u_all, y_all))

    train, val, test = tensors(0), tensors(1), tensors(2)
    if len(train[0]) == 0:
        raise SystemExit(f"no training transitions in {cfg.data}")
    if len(val[0]) == 0:
        val = train
    net = StateNet(x_all.shape[1], cfg.hidden, cfg.layers).to(dev)
    net.set_normalisation(x_all[part_of[rows] == 0], (y_all - x_all)[part_of[rows] == 0])
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(cfg.epochs, 1), eta_min=0.05 * cfg.lr)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "state_model.pt"
    info = {
        "data": str(cfg.data),
        "collection": data.meta.get("collection"),
        "transitions": {"train": len(train[0]), "val": len(val[0]), "test": len(test[0])},
        "train_cfg": json.loads(json.dumps(asdict(cfg), default=str)),
    }
    gen = torch.Generator(device="cpu").manual_seed(cfg.seed)
    best, best_epoch, history, t0 = float("inf"), 0, [], time.time()
    for epoch in range(1, cfg.epochs + 1):
        net.train()
        order = torch.randperm(len(train[0]), generator=gen).to(dev)
        for i in range(0, len(order), cfg.batch_size):
            idx = order[i : i + cfg.batch_size]
            x, u, y = (t[idx] for t in train)
            loss = ((net.normalised_delta(x, u) - (y - x) / net.delta_std) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        sched.step()
        net.eval()
        val_mse = _mse(net, *val)
        history.append({"epoch": epoch, "val_mse": val_mse, "seconds": time.time() - t0})
        if val_mse < best:
            best, best_epoch = val_mse, epoch
            StateModel(net, data.grid, {**info, "best_epoch": epoch, "val_mse": val_mse}).save(ckpt)
        if not cfg.quiet and (epoch == 1 or epoch % 10 == 0 or epoch == cfg.epochs):
            print(f"epoch {epoch:4d}  val {val_mse:.5f}  best {best:.5f} @ {best_epoch}")
    model = StateModel.load(ckpt, device=cfg.device)
    # MSE of the state change in units of its own spread (per coordinate).
    info.update(best_epoch=best_epoch, val_mse=best, test_mse=_mse(model.net, *test), device=cfg.device)
    model.info = info
    model.save(ckpt)
    atomic_write_json(out / "state_model.json", {**info, "history": history})
    return ckpt
