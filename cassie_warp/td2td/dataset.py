"""TD2TD data on disk: compressed ``.npz`` shards plus a JSON manifest, both written atomically.

A shard holds whole reset states (one row each) and is self-describing: its ``meta`` entry is the
JSON of the grid and collection it came from. Arrays per shard (S states, grid nx x ny):

  state_id (S,) int64          global reset-state index of the collection
  obs (S, 42) float32          the policy observation at the switching touchdown (noise-free)
  critic_obs (S, C) float32    the privileged observation at that instant
  pelvis_vel (S, 3) float32    pelvis linear velocity, reference-heading frame [m/s]
  foot (S,) int8               the foot that had just touched down (0 left, 1 right)
  walker_command (S, 2)        the random command (L, theta) walked with before the switch
  gamma, swing_ratio (S,)      the clock's step frequency and swing ratio
  error (S, nx, ny) float32    step error of each cell's command [m]; NaN: not collected or fell
  fell (S, nx, ny) bool        that branch fell before its touchdown
  reached (S, nx, ny, 2)       the touchdown offset actually reached, heading frame [m]; kept
                               on disk as ``miss`` float16, its difference to the cell's offset
  next_obs_cell (S, K) int16   K flat cells per state that reached their touchdown (-1: none)
  next_obs (S, K, 42)          the policy observation at that touchdown, for the state model
                               (``cassie_warp.td2td.state_model``); older shards hold the whole
                               grid, (S, nx, ny, 42) and no next_obs_cell

The manifest lists finished shards; a collection that resumes skips them.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cassie_warp import jsonio
from cassie_warp.rl import atomic_savez, atomic_write_json
from cassie_warp.td2td.grid import GridSpec

MANIFEST = "manifest.json"
FORMAT = "cassie_warp.td2td/1"
REQUIRED = ("state_id", "obs", "pelvis_vel", "foot", "error", "fell")


def config_hash(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


def shard_name(index: int) -> str:
    return f"shard_{index:05d}.npz"


def write_shard(path: str | os.PathLike, arrays: dict[str, np.ndarray], meta: dict) -> None:
    atomic_savez(path, meta=np.array(jsonio.dumps(meta)), **arrays)


def read_shard(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "meta"}
        meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise ValueError(f"{path} is not a TD2TD shard (missing {missing})")
    if "miss" in arrays:
        grid = GridSpec.from_dict(meta["grid"])
        target = grid.cell_xy().reshape(grid.nx, grid.ny, 2)
        arrays["reached"] = (target + arrays.pop("miss")).astype(np.float32)
    return arrays, meta


class Manifest:
    """The manifest of a collection folder: its configuration and the finished shards."""

    def __init__(self, folder: Path, data: dict):
        self.folder, self.data = Path(folder), data

    @classmethod
    def open(cls, folder: str | os.PathLike, config: dict, info: dict) -> Manifest:
        """Open the folder's manifest, or start one; refuse one made with another configuration."""
        folder = Path(folder)
        path = folder / MANIFEST
        digest = config_hash(config)
        if path.is_file():
            data = json.loads(path.read_text())
            if data.get("config_hash") != digest:
                old = data.get("config", {})
                diff = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
                raise SystemExit(
                    f"{folder} holds a collection made with another configuration (differs in {diff}); "
                    "use another --out or the same settings"
                )
            return cls(folder, data)
        data = {"format": FORMAT, "config": config, "config_hash": digest, **info, "shards": {}}
        m = cls(folder, data)
        m.save()
        return m

    @classmethod
    def load(cls, folder: str | os.PathLike) -> Manifest:
        folder = Path(folder)
        return cls(folder, json.loads((folder / MANIFEST).read_text()))

    def save(self) -> None:
        atomic_write_json(self.folder / MANIFEST, self.data)

    @property
    def shards(self) -> dict[str, dict]:
        return self.data["shards"]

    def is_done(self, index: int) -> bool:
        """Finished: listed and present. A shard on disk but unlisted (a crash between the two
        writes) is adopted if it reads back whole."""
        entry = self.shards.get(str(index))
        path = self.folder / shard_name(index)
        if entry is not None:
            return path.is_file()
        if path.is_file():
            try:
                arrays, _ = read_shard(path)
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
                return False
            self.add(index, arrays, seconds=float("nan"))
            return True
        return False

    def add(self, index: int, arrays: dict[str, np.ndarray], seconds: float) -> None:
        # A sample is a branch run to its end: a measured touchdown or a fall.
        samples = np.isfinite(arrays["error"]) | arrays["fell"]
        self.shards[str(index)] = {
            "file": shard_name(index),
            "states": len(arrays["state_id"]),
            "samples": int(samples.sum()),
            "fell": int(arrays["fell"].sum()),
            "seconds": seconds,
        }
        self.save()

    def totals(self) -> dict:
        s = self.shards.values()
        return {
            "shards": len(self.shards),
            "states": sum(e["states"] for e in s),
            "samples": sum(e["samples"] for e in s),
            "fell": sum(e["fell"] for e in s),
        }


@dataclass
class TD2TDData:
    """A loaded dataset: every shard's arrays concatenated along the state axis."""

    arrays: dict[str, np.ndarray]
    grid: GridSpec
    meta: dict

    def __len__(self) -> int:
        return len(self.arrays["state_id"])

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def subset(self, rows) -> TD2TDData:
        return TD2TDData({k: v[rows] for k, v in self.arrays.items()}, self.grid, self.meta)

    @property
    def speed(self) -> np.ndarray:
        """Horizontal pelvis speed at the switching touchdown [m/s]."""
        v = self.arrays["pelvis_vel"]
        return np.hypot(v[:, 0], v[:, 1])


def load_data(source: str | os.PathLike) -> TD2TDData:
    """A collection folder (its manifest's shards) or a single shard file."""
    source = Path(source)
    if source.is_dir():
        manifest = Manifest.load(source)
        files = [source / e["file"] for _, e in sorted(manifest.shards.items(), key=lambda kv: int(kv[0]))]
    elif source.is_file():
        files = [source]
    else:
        raise FileNotFoundError(f"no TD2TD data at {source}")
    parts, meta = [], None
    for f in files:
        arrays, m = read_shard(f)
        if meta is None:
            meta = m
        elif m.get("grid") != meta.get("grid"):
            raise ValueError(f"{f} uses another grid than {files[0]}")
        if len(arrays["state_id"]):
            parts.append(arrays)
    if meta is None:
        raise ValueError(f"{source} holds no shards")
    keys = set.intersection(*(set(p) for p in parts)) if parts else set()
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in sorted(keys)}
    if not arrays:
        raise ValueError(f"{source} holds no reset states")
    return TD2TDData(arrays, GridSpec.from_dict(meta["grid"]), meta)


def split_states(state_ids: np.ndarray, fractions: tuple[float, float, float], seed: int) -> dict[str, np.ndarray]:
    """Row indices of a train/validation/test split by reset state: every grid map of one state
    lands in one part, and a state's part depends only on its id and the seed."""
    if len(fractions) != 3 or min(fractions) < 0 or not np.isclose(sum(fractions), 1.0):
        raise ValueError(f"split fractions must be three non-negative numbers summing to 1, got {fractions}")
    ids = np.asarray(state_ids, dtype=np.int64)
    # A hash of (seed, id) gives each state a stable uniform draw, independent of the data's order
    # and of which other states were collected.
    u = np.array([int(hashlib.sha256(f"{seed}:{i}".encode()).hexdigest()[:12], 16) / 16**12 for i in ids])
    edges = np.cumsum(fractions)
    part = np.searchsorted(edges[:-1], u, side="right")
    return {name: np.flatnonzero(part == k) for k, name in enumerate(("train", "val", "test"))}


def write_sample(data: TD2TDData, rows, path: str | os.PathLike, max_bytes: int = 2_000_000) -> int:
    """Write ``rows`` of ``data`` as one shard no larger than ``max_bytes`` (fewer rows if needed);
    returns the number of states written."""
    rows = np.asarray(rows)
    n = len(rows)
    while n > 0:
        sub = data.subset(rows[:n])
        write_shard(path, sub.arrays, {**data.meta, "sample_of": data.meta.get("collection", "")})
        size = Path(path).stat().st_size
        if size <= max_bytes:
            return n
        n = max(0, min(n - 1, int(n * max_bytes / size * 0.95)))
    raise ValueError("not even one state fits the sample's size limit")
