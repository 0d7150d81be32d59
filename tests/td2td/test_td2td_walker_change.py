"""Walkers whose command changes at every touchdown before the switch (CollectCfg.walker_change)."""

import json

import numpy as np

from cassie_warp.td2td.collect import collect
from cassie_warp.td2td.walkers import changed_commands
from cassie_warp.td2td.dataset import load_data
from cassie_warp.td2td.grid import polar_to_cartesian

CELLS = (4 * 30 + 15, 12 * 30 + 14)


def test_changed_commands_stay_in_the_disc_and_the_length_range():
    rng = np.random.default_rng(0)
    cmd = np.stack([rng.uniform(0.0, 0.8, 2000), rng.uniform(-np.pi, np.pi, 2000)], -1)
    new = changed_commands(np.random.default_rng(1), cmd, 0.3, (0.0, 0.8))
    assert new[:, 0].min() >= 0.0 and new[:, 0].max() <= 0.8
    moved = np.linalg.norm(polar_to_cartesian(new) - polar_to_cartesian(cmd), axis=1)
    unclipped = np.linalg.norm(polar_to_cartesian(cmd), axis=1) < 0.5
    assert moved[unclipped].max() <= 0.3 + 1e-9 and moved[unclipped].mean() > 0.15
    np.testing.assert_array_equal(new, changed_commands(np.random.default_rng(1), cmd, 0.3, (0.0, 0.8)))


def initial_commands(cfg, worlds):
    rng = np.random.default_rng([cfg.seed, 0])
    return np.stack([rng.uniform(*cfg.walker_length, worlds), rng.uniform(*cfg.walker_angle, worlds)], -1)


def test_changing_walkers_reach_the_switch_with_other_commands(small_collect, tmp_path):
    kw = dict(num_states=2, states_per_batch=1, cells=CELLS, switch_touchdown=3)
    const = small_collect(tmp_path / "const", **kw)
    changing = small_collect(tmp_path / "changing", walker_change=0.3, **kw)
    collect(const)
    collect(changing)
    first = initial_commands(const, len(CELLS))
    a, b = load_data(tmp_path / "const"), load_data(tmp_path / "changing")
    # Constant walkers still walk the command they were drawn; changing ones walked others.
    np.testing.assert_allclose(a["walker_command"], first[a["walker"]], atol=1e-6)
    assert not np.allclose(b["walker_command"], first[b["walker"]], atol=1e-3)
    assert "walker_change" not in json.loads((tmp_path / "const" / "manifest.json").read_text())["config"]
    assert json.loads((tmp_path / "changing" / "manifest.json").read_text())["config"]["walker_change"] == 0.3
