"""Package a trained model, a small sample of its data and the collection's touchdown states for
committing (assets/td2td/).

The sample holds test-split states only, so ``evaluate --split all`` on it scores the model on
states it never trained on.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cassie_warp.planning.models import save_walker_states
from cassie_warp.rl import atomic_write_bytes, atomic_write_json
from cassie_warp.td2td.dataset import load_data, write_sample
from cassie_warp.td2td.evaluate import select
from cassie_warp.td2td.model import TD2TDModel


@dataclass
class PackageCfg:
    model: Path = Path("runs/td2td/model/td2td_model.pt")
    """The trained model."""
    data: Path = Path("runs/td2td/data")
    """The collection it was trained on (the sample is drawn from its test split)."""
    metrics: Path | None = Path("runs/td2td/eval/metrics.json")
    """Evaluation results to record with the model (skipped if missing)."""
    out: Path = Path("assets/td2td")
    """Destination folder."""
    sample_states: int = 100
    """States in the sample shard (fewer if it would pass max_bytes)."""
    max_bytes: int = 2_000_000
    """Size limit of the sample shard."""
    walker_states: bool = True
    """Also write walker_states.npz: every state's touchdown observation, without its labels,
    which the planner chains (planning.models.WalkerStates)."""


def package(cfg: PackageCfg) -> dict:
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    model = TD2TDModel.load(cfg.model)
    data = load_data(cfg.data)
    rows = select(data, model, "test")
    if len(rows) == 0:
        rows = np.arange(len(data))
    written = write_sample(data, rows[: cfg.sample_states], out / "sample_shard.npz", cfg.max_bytes)
    walkers = save_walker_states(data, out / "walker_states.npz") if cfg.walker_states else 0
    atomic_write_bytes(out / "td2td_model.pt", lambda tmp: shutil.copyfile(cfg.model, tmp))
    record = {"model": model.info, "grid": model.grid.to_dict(), "sample_states": written, "walker_states": walkers}
    sidecar = Path(cfg.model).with_suffix(".json")
    if sidecar.is_file():
        record["training"] = json.loads(sidecar.read_text())
    manifest = Path(cfg.data) / "manifest.json"
    if manifest.is_file():
        m = json.loads(manifest.read_text())
        record["collection"] = {k: m.get(k) for k in ("config", "policy", "totals", "runs")}
    if cfg.metrics is not None and Path(cfg.metrics).is_file():
        record["evaluation"] = json.loads(Path(cfg.metrics).read_text())
    atomic_write_json(out / "td2td_model.json", record)
    return record
