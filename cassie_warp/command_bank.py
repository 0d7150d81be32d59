"""A bank of recorded command walks, the source of the ``bank`` command mode.

A walk is the sequence of commands (L [m], theta [rad], heading frame) a controller issued, one
per touchdown, the feet alternating from ``first_foot`` (0 left, 1 right). In the bank mode each
training episode walks one of them from its start (``kernels.commands.bank_command``), so that the
policy trains on the command sequences a footstep planner issues rather than on random ones.

    bank = CommandBank.from_walks([(0, [(0.3, 0.0), (0.35, 0.1)]), ...], source={...})
    bank.save("assets/commands/planner_walks.npz"); CommandBank.load(path)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class CommandBank:
    commands: np.ndarray
    """(B, S, 2) float32 (L, theta) of each walk, padded with zeros past its length."""
    lengths: np.ndarray
    """(B,) int32 commands in each walk, at least 1."""
    first_foot: np.ndarray
    """(B,) int32 foot whose touchdown issued each walk's first command: 0 left, 1 right."""
    source: dict = field(default_factory=dict)
    """Where the walks come from (folders, controllers, counts), kept in the file."""

    def __post_init__(self):
        c = np.asarray(self.commands, dtype=np.float32)
        n = np.asarray(self.lengths, dtype=np.int32)
        f = np.asarray(self.first_foot, dtype=np.int32)
        if c.ndim != 3 or c.shape[2] != 2 or c.shape[0] < 1:
            raise ValueError(f"a command bank's commands are (walks, steps, 2) with at least one walk, got {c.shape}")
        if n.shape != (c.shape[0],) or f.shape != (c.shape[0],):
            raise ValueError(f"a command bank needs one length and one first foot per walk: {n.shape}, {f.shape} for {c.shape[0]}")
        if n.min() < 1 or n.max() > c.shape[1]:
            raise ValueError(f"walk lengths must lie in [1, {c.shape[1]}], got [{n.min()}, {n.max()}]")
        if not np.isin(f, (0, 1)).all():
            raise ValueError("first_foot must be 0 (left) or 1 (right)")
        used = np.arange(c.shape[1])[None, :] < n[:, None]
        if not np.isfinite(c[used]).all():
            raise ValueError("a command bank holds a non-finite command")
        if (c[used][:, 0] < 0).any():
            raise ValueError("a command's length L must be non-negative")
        self.commands, self.lengths, self.first_foot = c, n, f

    @classmethod
    def from_walks(cls, walks, source: dict | None = None) -> CommandBank:
        """From ``(first_foot, [(L, theta), ...])`` pairs; empty walks are dropped."""
        walks = [(int(foot), list(seq)) for foot, seq in walks if len(seq)]
        if not walks:
            raise ValueError("no walk with a command to put in the bank")
        longest = max(len(seq) for _, seq in walks)
        commands = np.zeros((len(walks), longest, 2), np.float32)
        for i, (_, seq) in enumerate(walks):
            commands[i, : len(seq)] = np.asarray(seq, dtype=np.float32).reshape(-1, 2)
        lengths = [len(seq) for _, seq in walks]
        return cls(commands, np.asarray(lengths), np.asarray([f for f, _ in walks]), dict(source or {}))

    @property
    def num_commands(self) -> int:
        return int(self.lengths.sum())

    def summary(self) -> dict:
        """Counts and the spread of lengths, directions and command-to-command changes."""
        used = np.arange(self.commands.shape[1])[None, :] < self.lengths[:, None]
        length, angle = self.commands[..., 0], self.commands[..., 1]
        xy = np.stack([length * np.cos(angle), length * np.sin(angle)], axis=-1)
        flat, points = self.commands[used], xy[used]
        change = np.linalg.norm(np.diff(xy, axis=1), axis=-1)[used[:, 1:]]
        return {
            "walks": int(len(self.lengths)),
            "commands": self.num_commands,
            "walk_length_q10_50_90": _deciles(self.lengths),
            "length_m_q10_50_90": _deciles(flat[:, 0]),
            "lateral_m_q10_50_90": _deciles(points[:, 1]),
            "angle_deg_q10_50_90": _deciles(np.degrees(flat[:, 1])),
            "change_m_q10_50_90": _deciles(change),
        }

    def save(self, path: str | Path) -> None:
        """Written to a temporary file and moved into place, so that no half-written bank is left."""
        from cassie_warp.rl import atomic_savez

        source = np.array(json.dumps(self.source))
        atomic_savez(path, commands=self.commands, lengths=self.lengths, first_foot=self.first_foot, source=source)

    @classmethod
    def load(cls, path: str | Path) -> CommandBank:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"command bank {path} not found (make one with tools/command_bank.py)")
        with np.load(path) as data:
            missing = {"commands", "lengths", "first_foot"} - set(data.files)
            if missing:
                raise ValueError(f"{path} is not a command bank: it lacks {sorted(missing)}")
            source = json.loads(str(data["source"])) if "source" in data.files else {}
            return cls(data["commands"], data["lengths"], data["first_foot"], source)


def _deciles(values) -> list[float]:
    """The 10th, 50th and 90th percentiles, rounded to the millimetre."""
    return [round(float(x), 3) for x in np.percentile(values, (10, 50, 90))] if len(values) else []
