"""A TD2TD collection killed mid-run resumes without losing or repeating a shard: killed while a
shard is written, then killed between a shard's file and its manifest entry."""

import numpy as np
import pytest

from cassie_warp.td2td import collect as collect_module
from cassie_warp.td2td.collect import collect
from cassie_warp.td2td.dataset import Manifest, load_data, shard_name

# Two cells and one state per shard: two shards per round of walkers, three shards in two rounds.
CELLS = (4 * 30 + 15, 12 * 30 + 14)
NUM_STATES = 3


class Killed(BaseException):
    """What a Ctrl-C or a dying process looks like from inside: not an Exception."""


def test_killed_collection_resumes_without_loss_or_duplicates(small_collect, tmp_path, monkeypatch):
    out = tmp_path / "data"

    def cfg():
        return small_collect(out, num_states=NUM_STATES, states_per_batch=1, cells=CELLS)

    real_write = collect_module.write_shard

    def torn_write(path, arrays, meta):
        if path.name == shard_name(1):
            # Half a shard under a temporary name, then the process dies.
            (path.parent / (path.name + ".part.tmp")).write_bytes(b"PK\x03\x04half a shard")
            raise Killed
        real_write(path, arrays, meta)

    monkeypatch.setattr(collect_module, "write_shard", torn_write)
    with pytest.raises(Killed):
        collect(cfg())
    assert sorted(Manifest.load(out).shards) == ["0"] and not (out / shard_name(1)).exists()
    shard0 = (out / shard_name(0)).read_bytes()

    real_add = Manifest.add

    def add_then_die(self, index, arrays, seconds):
        if index == 2:
            raise Killed  # the shard's file is on disk, its manifest entry never written
        real_add(self, index, arrays, seconds)

    monkeypatch.setattr(collect_module, "write_shard", real_write)
    monkeypatch.setattr(Manifest, "add", add_then_die)
    with pytest.raises(Killed):
        collect(cfg())
    assert sorted(Manifest.load(out).shards) == ["0", "1"] and (out / shard_name(2)).is_file()
    shard2 = (out / shard_name(2)).stat().st_mtime_ns

    monkeypatch.setattr(Manifest, "add", real_add)
    manifest = collect(cfg())
    # The finished shards were kept as they were (shard 2 adopted, not collected again) ...
    assert sorted(manifest.shards, key=int) == ["0", "1", "2"]
    assert (out / shard_name(0)).read_bytes() == shard0 and (out / shard_name(2)).stat().st_mtime_ns == shard2
    assert manifest.totals()["states"] == NUM_STATES
    # ... and every reset state is there exactly once.
    data = load_data(out)
    assert list(data["state_id"]) == list(range(NUM_STATES))
    assert np.isfinite(data["obs"]).all()
    assert sorted(p.name for p in out.glob("shard_*.npz")) == [shard_name(s) for s in range(NUM_STATES)]
