"""The TD2TD network (42-d state -> step-error map over the command grid) and its predict API.

    from cassie_warp.td2td import TD2TDModel
    model = TD2TDModel.load("runs/td2td/model/td2td_model.pt", device="cuda:0")
    errors = model.predict(states)          # (B, 42) -> (B, nx, ny) metres, numpy or torch in/out
    ok = model.reachable(states)            # errors < 0.15 m
    commands = model.grid.cell_commands()   # (nx * ny, 2) polar command of each flat cell

The network normalises the raw observation with the training set's statistics (stored with the
weights), maps it through fully connected layers to a coarse feature image, and upsamples that
with stacked 2-D transposed convolutions to the grid: neighbouring commands lead to similar
touchdowns, and the convolutions build that smoothness in.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import torch
from torch import nn

from cassie_warp.rl import atomic_write_bytes
from cassie_warp.td2td.grid import GridSpec

FORMAT = "cassie_warp.td2td.model/1"
REACHABLE_ERROR = 0.15
"""Step error [m] below which a command counts as reachable (the paper's threshold)."""


class TD2TDNet(nn.Module):
    """Raw observation (B, in_dim) -> predicted step error (B, nx, ny)."""

    def __init__(
        self, nx: int, ny: int, in_dim: int = 42, hidden: int = 256, channels: tuple[int, ...] = (128, 64, 32)
    ):
        super().__init__()
        self.nx, self.ny, self.in_dim = nx, ny, in_dim
        self.hidden, self.channels = hidden, tuple(channels)
        up = 2 ** len(channels)
        # The coarse image doubles once per stage and is centre-cropped to the grid (30 -> 4x4 -> 32x32).
        self.bx, self.by = max(1, math.ceil(nx / up)), max(1, math.ceil(ny / up))
        self.register_buffer("obs_mean", torch.zeros(in_dim))
        self.register_buffer("obs_std", torch.ones(in_dim))
        self.fc = nn.Sequential(
            nn.Linear(in_dim, hidden),
            nn.ELU(),
            nn.Linear(hidden, channels[0] * self.bx * self.by),
            nn.ELU(),
        )
        layers: list[nn.Module] = []
        for c_in, c_out in zip(channels, channels[1:] + channels[-1:]):
            layers += [nn.ConvTranspose2d(c_in, c_out, kernel_size=4, stride=2, padding=1), nn.ELU()]
        layers.append(nn.ConvTranspose2d(channels[-1], 1, kernel_size=3, stride=1, padding=1))
        self.up = nn.Sequential(*layers)

    def arch(self) -> dict:
        return {
            "nx": self.nx,
            "ny": self.ny,
            "in_dim": self.in_dim,
            "hidden": self.hidden,
            "channels": list(self.channels),
        }

    def set_normalisation(self, mean: np.ndarray, std: np.ndarray, min_std: float = 1e-2) -> None:
        """Constant inputs (std ~ 0, e.g. a fixed swing ratio) get ``min_std`` so that a value
        never seen in training is not blown up."""
        self.obs_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.obs_std.copy_(torch.as_tensor(np.maximum(std, min_std), dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = (obs - self.obs_mean) / self.obs_std
        h = self.fc(x).view(-1, self.channels[0], self.bx, self.by)
        h = self.up(h)[:, 0]
        ox, oy = (h.shape[1] - self.nx) // 2, (h.shape[2] - self.ny) // 2
        return h[:, ox : ox + self.nx, oy : oy + self.ny]


class TD2TDModel:
    """A trained TD2TD network with its grid: batched prediction on CPU or GPU."""

    def __init__(self, net: TD2TDNet, grid: GridSpec, info: dict | None = None):
        if (net.nx, net.ny) != grid.shape:
            raise ValueError(f"network output {(net.nx, net.ny)} does not match grid {grid.shape}")
        self.net, self.grid, self.info = net.eval(), grid, dict(info or {})

    @property
    def device(self) -> torch.device:
        return self.net.obs_mean.device

    def to(self, device) -> TD2TDModel:
        self.net.to(device)
        return self

    @torch.no_grad()
    def predict(self, states, batch_size: int = 65536):
        """Predicted step error [m] of every grid command: (B, 42) -> (B, nx, ny); a single (42,)
        state gives (nx, ny). numpy in, numpy out; torch in, torch out (on the model's device)."""
        as_numpy = not isinstance(states, torch.Tensor)
        x = torch.as_tensor(np.asarray(states, dtype=np.float32) if as_numpy else states)
        single = x.dim() == 1
        x = x.reshape(-1, self.net.in_dim).to(self.device, torch.float32)
        out = (
            torch.cat([self.net(x[i : i + batch_size]) for i in range(0, len(x), batch_size)])
            if len(x)
            else (torch.zeros((0, *self.grid.shape), device=self.device))
        )
        out = out.clamp_min(0.0)
        out = out[0] if single else out
        return out.cpu().numpy() if as_numpy else out

    def reachable(self, states, threshold: float = REACHABLE_ERROR):
        """Boolean map of commands predicted to land within ``threshold`` metres."""
        return self.predict(states) < threshold

    def save(self, path: str | os.PathLike, info: dict | None = None) -> None:
        if info is not None:
            self.info = dict(info)
        write_model_file(path, FORMAT, self.net, self.grid, self.info)

    @classmethod
    def load(cls, path: str | os.PathLike, device: str = "cpu") -> TD2TDModel:
        blob = read_model_file(path, FORMAT, "TD2TD model")
        arch = blob["arch"]
        net = TD2TDNet(arch["nx"], arch["ny"], arch["in_dim"], arch["hidden"], tuple(arch["channels"]))
        net.load_state_dict(blob["state_dict"])
        return cls(net, GridSpec.from_dict(blob["grid"]), blob.get("info")).to(device)


def write_model_file(path: str | os.PathLike, fmt: str, net: torch.nn.Module, grid: GridSpec, info) -> None:
    """One self-describing file: format tag, architecture, grid, weights and training info."""
    blob = {
        "format": fmt,
        "arch": net.arch(),
        "grid": grid.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
        "info": info,
    }
    atomic_write_bytes(path, lambda tmp: torch.save(blob, tmp))


def read_model_file(path: str | os.PathLike, fmt: str, what: str) -> dict:
    """The contents of a file written by ``write_model_file`` with format ``fmt``; a clear error otherwise."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("format") != fmt:
        raise ValueError(f"{path} is not a {what} ({fmt})")
    return blob
