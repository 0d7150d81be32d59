"""The evaluation suite end to end on CPU, each experiment at a tiny size with an untrained policy.

Most runs weld the pelvis on a test stand: the untrained policy would fall before its first
touchdowns, and the clock still produces touchdowns whose errors can be checked. Pushes run free.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import load_script

from cassie_warp.evaluation import experiments as ex
from cassie_warp.evaluation import hardware as hw
from cassie_warp.evaluation import robustness as rb
from cassie_warp.evaluation.context import Context
from cassie_warp.evaluation.report import write_report
from cassie_warp.evaluation.runner import EvalSettings, make_env

REPO = Path(__file__).resolve().parents[1]


evaluate = load_script("evaluate_task", REPO / "tasks" / "evaluate.py")


@pytest.fixture(scope="module")
def policy(tiny_checkpoint) -> Path:
    return tiny_checkpoint


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("results")


# A touchdown every 8 policy steps instead of 15, and a host read every 16 steps, keep CPU runs short.
QUICK = {"cycle_steps": 8.0, "sync_every": 16}


def context(policy, out_dir, test_stand=True) -> Context:
    return Context(EvalSettings(device="cpu", test_stand=test_stand, **QUICK), policy, out_dir)


def load_outputs(out_dir: Path, name: str) -> dict:
    data = json.loads((out_dir / f"{name}.json").read_text())
    png = out_dir / f"{name}.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    assert data["plot"] == png.name
    meta = data["meta"]
    assert meta["experiment"] == name and meta["device"] == "cpu" and len(meta["policy"]["sha256"]) == 64
    assert meta["physics"].startswith("training") and meta["physics_settings"]["physics_dt"] == 0.00125
    assert meta["observation_noise"] is False and meta["dynamics_randomization"] is False
    assert meta["seeds"]["env"] == 0 and "FOOT_CENTER" in meta["touchdown_measurement"]
    return data


def check_touchdowns(td: dict) -> np.ndarray:
    """The raw records are consistent: each error is the distance from touchdown to target."""
    err = np.asarray(td["error"])
    assert len(err) == len(td["world"]) == len(td["target"]) == len(td["position"]) > 0
    gap = np.linalg.norm(np.asarray(td["position"]) - np.asarray(td["target"]), axis=1)
    assert np.allclose(err, gap, atol=1e-4)
    return err


def test_cli_sweep_json_heat_map_and_report(policy, tmp_path):
    args = evaluate.EvalArgs(
        policy=policy, out=tmp_path, device="cpu", experiments=("sweep",), test_stand=True, **QUICK
    )
    args.sweep = ex.SweepCfg(spacing=0.8, y_max=0.8, ramp_steps=1, settle=0, steps=2)
    report = evaluate.main(args)
    data = load_outputs(tmp_path, "sweep")
    grid = data["grid"]
    assert grid["x"] == [0.0, 0.8] and grid["y"] == [-0.8, 0.0, 0.8]
    assert np.array(grid["mean_error"]).shape == (2, 3) and np.array(grid["command"]).shape == (2, 3, 2)
    assert np.allclose(grid["command"][1][2], [math.hypot(0.8, 0.8), math.pi / 4], atol=1e-5)
    err = check_touchdowns(data["touchdowns"])
    assert len(err) == 6 * 2 and data["summary"]["cells"] == 6
    # On the stand the feet barely move: each error is about the commanded step.
    cmd = np.asarray(data["touchdowns"]["command"])
    assert np.allclose(err, cmd[:, 0], atol=0.1)
    assert data["summary"]["share_below_0.1m"] == pytest.approx(1 / 6)  # only stepping in place hits
    text = report.read_text()
    assert "Constant commands" in text and "(sweep.png)" in text and "sha256" in text


def test_random_commands_table_and_determinism(policy, out_dir, tmp_path):
    cfg = ex.RandomCfg(gamma_modes=("fixed", "heuristic"), ranges=(3,), worlds=2, footsteps=3, settle=1)
    data = ex.run_random(context(policy, out_dir), cfg)
    load_outputs(out_dir, "random")
    assert [(t["gamma_mode"], t["range"]) for t in data["tests"]] == [
        ("fixed", "±0.7 m, ±20°"),
        ("heuristic", "±0.7 m, ±20°"),
    ]
    for t in data["tests"]:
        assert t["stats"]["n"] == 6 and len(check_touchdowns(t["touchdowns"])) == 6
        assert t["increment_length"] == 0.7 and t["increment_angle_deg"] == 20.0
    assert list(data["summary"]["table"]["heuristic"]["±0.7 m, ±20°"]["paper"]) == [0.17, 0.10]
    # All conditions share one environment, a block of worlds each.
    assert data["tests"][0]["worlds"] == [0, 1] and data["tests"][1]["worlds"] == [2, 3]
    again = ex.run_random(context(policy, tmp_path), cfg)
    assert again["tests"][1]["touchdowns"] == data["tests"][1]["touchdowns"]  # same seed, same run


def test_constant_step_length(policy, out_dir):
    cfg = hw.ConstantCfg(lengths=(0.3, 0.5), repeats=1, steps=4, ramp_steps=1, settle=0)
    data = hw.run_constant(context(policy, out_dir), cfg)
    load_outputs(out_dir, "constant")
    rows = data["summary"]["rows"]
    assert [r["target"] for r in rows] == [0.3, 0.5] and rows[0]["paper_hardware"] == (0.32, 0.03)
    assert all(r["measured"]["n"] == 4 for r in rows)
    lengths = np.asarray(data["same_side_length"])
    assert len(lengths) == 8 and np.all(np.isfinite(lengths)) and np.all(lengths < 0.2)  # the stand holds the feet


def test_varying_sequence(policy, out_dir):
    cfg = hw.SequenceCfg(left=(0.1, 0.5), right=(0.3, 0.2), lead_in=1, tail=1, repeats=1)
    data = hw.run_sequence(context(policy, out_dir), cfg)
    load_outputs(out_dir, "sequence")
    rows = data["summary"]["rows"]
    assert [(r["foot"], r["commanded"]) for r in rows] == [("left", 0.1), ("right", 0.3), ("left", 0.5), ("right", 0.2)]
    assert all(r["worlds"] == 1 for r in rows) and data["schedule"]["slots"] == [3, 4, 5, 6]
    assert data["summary"]["travel"]["left"]["commanded"] == pytest.approx(0.6)
    check_touchdowns(data["touchdowns"])


def test_maneuvers(policy, out_dir):
    cfg = hw.ManeuverCfg(directions=2, step_counts=(1, 2), lead_in=1, tail=1)
    data = hw.run_maneuvers(context(policy, out_dir), cfg)
    load_outputs(out_dir, "maneuvers")
    rows = data["summary"]["rows"]
    assert [(r["direction_deg"], r["steps"]) for r in rows] == [(0.0, 1), (0.0, 2), (180.0, 1), (180.0, 2)]
    assert all(len(r["errors"]) == r["steps"] and None not in r["errors"] for r in rows)
    # A 0.4 m step of a foot held in place misses by about 0.4 m.
    assert np.allclose([r["errors"][0] for r in rows], 0.4, atol=0.1)


def test_push_recovery(policy, out_dir):
    cfg = rb.PushCfg(speeds=(0.0, 1.5), directions=2, walk_lengths=(0.0,), phases=1, lead_in=1, observe_s=0.5)
    data = rb.run_push(context(policy, out_dir, test_stand=False), cfg)
    load_outputs(out_dir, "push")
    rows = data["summary"]["rows"]
    assert [r["speed"] for r in rows] == [0.0, 1.5]
    assert all(r["survival"] is None or 0.0 <= r["survival"] <= 1.0 for r in rows)
    assert rows[1]["impulse_Ns"] == pytest.approx(1.5 * data["summary"]["robot_mass_kg"])
    trials = json.loads((out_dir / "push.json").read_text())["trials"]
    assert trials["push_step"] == [8] * 4 and len(trials["survived"]) == 4
    # The pelvis's velocity changed by the requested amount, in the requested direction.
    assert np.allclose(trials["dv_applied"], trials["dv_world"], atol=1e-4)
    assert np.allclose(np.linalg.norm(trials["dv_world"], axis=1), [0, 0, 1.5, 1.5], atol=1e-6)


def test_uneven_ground(policy, out_dir):
    cfg = rb.TerrainCfg(heights=(0.0, 0.05), repeats=1, tiles=4, steps=2, ramp_steps=1, settle=0)
    data = rb.run_terrain(context(policy, out_dir), cfg)
    load_outputs(out_dir, "terrain")
    heights = np.asarray(data["tiles"]["heights"])
    assert heights.shape == (2, data["summary"]["tiles_per_world"]) and np.all(heights[0] == 0)
    assert 0 < heights[1].max() <= 0.05
    assert len(data["ground_height"]) == len(check_touchdowns(data["touchdowns"]))
    assert [r["survival"] for r in data["summary"]["rows"]] == [1.0, 1.0]


def test_raised_tiles_carry_the_robot():
    """Tile heights reach the collision detector (the robot stands 10 cm higher on raised tiles)."""
    env = make_env(
        EvalSettings(device="cpu"),
        2,
        50,
        mode="constant",
        gamma_mode="fixed",
        sim_terrain_tiles=4,
        sim_terrain_keep_clear=0.0,
        sim_nconmax=48,
        sim_njmax=240,
    )
    heights = np.zeros((2, len(env.sim.tile_geoms)))
    heights[1] = 0.1
    env.sim.set_terrain_heights(heights)
    env.reset()
    for _ in range(6):
        env.step(torch.zeros(2, 10))
    feet = env.sim.foot_pos.numpy()[:, :, 2]
    assert np.all(feet[1] > feet[0] + 0.07)


def test_report_links_every_experiment(out_dir):
    path = write_report(out_dir)
    text = path.read_text()
    for name in ("random", "constant", "sequence", "maneuvers", "push", "terrain"):
        if (out_dir / f"{name}.json").is_file():
            assert f"({name}.png)" in text and f"({name}.json)" in text
    if (out_dir / "random.json").is_file():
        assert "| Heuristic (paper) | 0.09 ± 0.05 | 0.14 ± 0.10 | 0.17 ± 0.09 | 0.17 ± 0.10 |" in text
    if (out_dir / "constant.json").is_file():
        assert "| measured, paper hardware [m] | 0.32 ± 0.03 | 0.46 ± 0.04 |" in text
