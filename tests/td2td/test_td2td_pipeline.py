"""collect -> train -> evaluate -> package on CPU, with an interrupted and resumed collection."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import tyro

from cassie_warp.td2td import TD2TDModel
from cassie_warp.td2td.collect import collect
from cassie_warp.td2td.dataset import Manifest, load_data, read_shard, shard_name

REPO = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("td2td_task", REPO / "tasks" / "td2td.py")
td2td = importlib.util.module_from_spec(spec)
sys.modules["td2td_task"] = td2td
spec.loader.exec_module(td2td)

# A few cells of the full 30 x 30 grid: straight ahead, in place, left, right, behind, a corner.
CELLS = (4 * 30 + 15, 12 * 30 + 14, 12 * 30 + 27, 12 * 30 + 2, 22 * 30 + 15, 29 * 30 + 29)
NUM_STATES = 3


@pytest.fixture(scope="module")
def collected(small_collect, tmp_path_factory):
    out = tmp_path_factory.mktemp("td2td") / "data"
    first = collect(small_collect(out, num_states=NUM_STATES, states_per_batch=1, cells=CELLS, max_new_shards=1))
    assert first.totals()["shards"] == 1
    shard0 = (out / shard_name(0)).read_bytes()
    mtime0 = (out / shard_name(0)).stat().st_mtime_ns
    resumed = collect(small_collect(out, num_states=NUM_STATES, states_per_batch=1, cells=CELLS))
    return out, shard0, mtime0, resumed


def test_resume_skips_finished_shards(collected, small_collect):
    out, shard0, mtime0, manifest = collected
    assert sorted(manifest.shards) == ["0", "1", "2"]
    assert (out / shard_name(0)).read_bytes() == shard0
    assert (out / shard_name(0)).stat().st_mtime_ns == mtime0
    runs = manifest.data["runs"]
    # The resumed run collected only the two missing shards: 2 states x 6 cells.
    assert [r["samples"] for r in runs] == [len(CELLS), 2 * len(CELLS)]
    assert all(r["samples_per_s"] > 0 for r in runs)
    # A finished collection is left alone, and another configuration is refused.
    again = collect(small_collect(out, num_states=NUM_STATES, states_per_batch=1, cells=CELLS))
    assert len(again.data["runs"]) == 2
    with pytest.raises(SystemExit, match="another configuration"):
        collect(small_collect(out, num_states=NUM_STATES, states_per_batch=1, cells=CELLS, seed=1))
    assert not list(out.glob("*.tmp"))


def test_collected_data(collected):
    out, *_ = collected
    data = load_data(out)
    g = data.grid
    assert len(data) == NUM_STATES and list(data["state_id"]) == [0, 1, 2]
    assert data["obs"].shape == (NUM_STATES, 42) and data["error"].shape == (NUM_STATES, 30, 30)
    flat_err = data["error"].reshape(NUM_STATES, -1)
    flat_fell = data["fell"].reshape(NUM_STATES, -1)
    others = np.setdiff1d(np.arange(g.num_cells), CELLS)
    assert np.isnan(flat_err[:, others]).all() and not flat_fell[:, others].any()
    # Every collected cell has a label or fell; the observation holds the walkers' command.
    assert (np.isfinite(flat_err[:, list(CELLS)]) | flat_fell[:, list(CELLS)]).all()
    assert np.isfinite(flat_err[:, list(CELLS)]).any()
    assert np.allclose(data["obs"][:, 40:42], data["walker_command"])
    # The label is the distance from the reached touchdown to the cell's target (heading frame).
    reached = data["reached"].reshape(NUM_STATES, -1, 2)
    ok = np.isfinite(flat_err)
    dist = np.linalg.norm(reached - g.cell_xy()[None], axis=-1)
    # The reached offset is stored as its half-precision miss.
    assert np.allclose(dist[ok], flat_err[ok], atol=5e-4)
    assert set(np.unique(data["foot"])) <= {0, 1}
    meta = read_shard(out / shard_name(0))[1]
    assert meta["cells"] == sorted(CELLS) and meta["grid"]["nx"] == 30


def test_resumed_collection_matches_an_uninterrupted_one(collected, small_collect, tmp_path):
    out, *_ = collected
    whole = collect(small_collect(tmp_path / "whole", num_states=NUM_STATES, states_per_batch=1, cells=CELLS))
    assert whole.totals()["shards"] == 3
    a, b = load_data(out), load_data(tmp_path / "whole")
    for key in ("obs", "error", "fell", "walk_steps"):
        assert np.allclose(a[key], b[key], equal_nan=True, atol=1e-4), key


def test_train_evaluate_package_predict(collected, tmp_path):
    out, *_ = collected
    model_dir, eval_dir, assets = tmp_path / "model", tmp_path / "eval", tmp_path / "assets"
    # Split seed 2 puts one of the three states in each part.
    cli = [
        "--data",
        str(out),
        "--out",
        str(model_dir),
        "--epochs",
        "4",
        "--split",
        "0.34",
        "0.33",
        "0.33",
        "--split-seed",
        "2",
    ]
    td2td.main(tyro.cli(td2td.Command, args=["train", *cli, "--device", "cpu", "--quiet"]))
    ckpt = model_dir / "td2td_model.pt"
    for name in ("td2td_model.pt", "td2td_model.json", "curves.json", "curves.png"):
        assert (model_dir / name).is_file(), name
    info = json.loads((model_dir / "td2td_model.json").read_text())
    assert sum(info["states"].values()) == NUM_STATES and info["epochs_run"] == 4
    assert info["stopped_by"] == "epochs"
    assert len(json.loads((model_dir / "curves.json").read_text())) == 4
    # A wall-clock budget of zero stops after the first epoch, its checkpoint kept.
    short = ["train", *cli[:3], str(tmp_path / "short"), *cli[4:], "--device", "cpu", "--quiet", "--max-minutes", "0"]
    td2td.main(tyro.cli(td2td.Command, args=short))
    info = json.loads((tmp_path / "short" / "td2td_model.json").read_text())
    assert info["epochs_run"] == 1 and info["stopped_by"] == "max_minutes" and info["best_epoch"] == 1

    args = ["evaluate", "--model", str(ckpt), "--data", str(out), "--out", str(eval_dir), "--split", "all"]
    metrics = td2td.main(tyro.cli(td2td.Command, args=args))
    for key in ("mse", "iou_mean", "iou_pooled", "reachable_area_true_m2", "reachable_area_pred_m2"):
        assert np.isfinite(metrics[key]) or key.startswith("iou"), key
    assert metrics["states"] == NUM_STATES and metrics["samples"] == NUM_STATES * len(CELLS)
    for name in ("metrics.json", "maps.png", "speed_box.png", "per_cell_error.png", "calibration.md"):
        assert (eval_dir / name).is_file(), name
    rows = metrics["landing_calibration"]
    assert rows and sum(r["branches"] for r in rows) <= metrics["samples"]
    assert all(0.0 <= r["within"]["0.15"] <= 1.0 for r in rows)

    td2td.main(
        tyro.cli(
            td2td.Command,
            args=[
                "package",
                "--model",
                str(ckpt),
                "--data",
                str(out),
                "--metrics",
                str(eval_dir / "metrics.json"),
                "--out",
                str(assets),
            ],
        )
    )
    sample = assets / "sample_shard.npz"
    assert sample.stat().st_size < 2_000_000
    record = json.loads((assets / "td2td_model.json").read_text())
    assert record["evaluation"]["states"] == NUM_STATES and record["collection"]["totals"]["shards"] == 3
    # What a fresh clone has: the packaged model, its sample, predict and evaluate.
    model = TD2TDModel.load(assets / "td2td_model.pt")
    states = load_data(sample)["obs"]
    pred = model.predict(states)
    assert pred.shape == (len(states), 30, 30) and np.isfinite(pred).all()
    assert torch.allclose(model.predict(torch.as_tensor(states)), torch.as_tensor(pred))
    metrics = td2td.main(
        tyro.cli(
            td2td.Command,
            args=[
                "evaluate",
                "--model",
                str(assets / "td2td_model.pt"),
                "--data",
                str(sample),
                "--out",
                str(tmp_path / "e2"),
                "--split",
                "all",
            ],
        )
    )
    assert metrics["states"] == len(states)


def test_manifest_lists_what_is_on_disk(collected):
    out, *_ = collected
    m = Manifest.load(out)
    assert m.totals()["states"] == NUM_STATES
    assert m.data["policy"]["sha256"] == m.data["config"]["policy_sha256"]
    for entry in m.shards.values():
        assert (out / entry["file"]).is_file()
