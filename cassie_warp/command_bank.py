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
        change = np.concatenate([_changes(seq) for _, seq in self.walks()])
        return {
            "walks": int(len(self.lengths)),
            "commands": self.num_commands,
            "walk_length_q10_50_90": _deciles(self.lengths),
            "length_m_q10_50_90": _deciles(flat[:, 0]),
            "lateral_m_q10_50_90": _deciles(points[:, 1]),
            "angle_deg_q10_50_90": _deciles(np.degrees(flat[:, 1])),
            "change_m_q10_50_90": _deciles(change),
        }

    def walks(self) -> list[tuple[int, np.ndarray]]:
        """The walks as ``(first_foot, (n, 2) commands)`` pairs."""
        return [(int(f), self.commands[i, :n]) for i, (f, n) in enumerate(zip(self.first_foot, self.lengths))]

    def with_change_windows(self, min_change: float, lead: int = 3, copies: int = 1) -> CommandBank:
        """The bank plus, ``copies`` times for every change of at least ``min_change`` [m] between
        successive commands of a walk, the rest of that walk from ``lead`` commands before the
        change. Episodes draw walks uniformly, so the windows raise the share of episodes that meet
        a large change within a few touchdowns of their start. For walks recovered from crossing
        logs (``planning.replay.logged_walks``, heading 0) the change between commands k and k+1
        is the stride change (``planning.execute.command_changes``) of the touchdown that command
        k+1 is aimed at."""
        if min_change <= 0:
            raise ValueError(f"min_change must be positive, got {min_change}")
        if lead < 0 or copies < 1:
            raise ValueError(f"lead must be >= 0 and copies >= 1, got {lead} and {copies}")
        walks = self.walks()
        windows = []
        for foot, seq in walks:
            for k in np.flatnonzero(_changes(seq) >= min_change) + 1:
                start = max(0, int(k) - lead)
                windows += [((foot + start) % 2, seq[start:])] * copies
        source = dict(self.source, windows={"min_change_m": min_change, "lead": lead, "copies": copies, "count": len(windows)})
        return CommandBank.from_walks(walks + windows, source)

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


def _changes(seq: np.ndarray) -> np.ndarray:
    """(n - 1,) distances [m] between the target offsets of successive (L, theta) commands."""
    xy = np.stack([seq[:, 0] * np.cos(seq[:, 1]), seq[:, 0] * np.sin(seq[:, 1])], axis=-1)
    return np.linalg.norm(np.diff(xy, axis=0), axis=-1)


def _deciles(values) -> list[float]:
    """The 10th, 50th and 90th percentiles, rounded to the millimetre."""
    return [round(float(x), 3) for x in np.percentile(values, (10, 50, 90))] if len(values) else []
