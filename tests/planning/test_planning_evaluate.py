"""The planning evaluation's bookkeeping: field seeds per condition and the markdown table."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from helpers import load_script

from cassie_warp.planning.evaluate import PlanEvalCfg, condition_seed, table
from cassie_warp.planning.stones import StoneFieldCfg, field_layout

REACH = {"1_step": {"sequence_iou": 0.5, "target_set_iou": 0.4, "reachable_measured": 0.25, "reachable_predicted": 0.5}}


def test_condition_seeds_are_distinct_and_independent_of_order():
    densities, gaps = (0.6, 0.8, 1.0), (0.05, 0.1, 0.15, 0.2)
    seeds = {(d, g): condition_seed(0, d, g) for d, g in itertools.product(densities, gaps)}
    assert len(set(seeds.values())) == len(seeds)
    # A run over one gap draws the same fields as the run over all of them.
    cfg = StoneFieldCfg(density=0.6, gap=0.15)
    alone = field_layout(cfg, condition_seed(0, 0.6, 0.15), 3)
    together = field_layout(cfg, seeds[(0.6, 0.15)], 3)
    assert (alone.present == together.present).all()
    assert condition_seed(1, 0.6, 0.15) != seeds[(0.6, 0.15)]


def test_table_lists_finished_conditions_and_skips_an_empty_crossing_table():
    rows = [
        {"controller": "planner", "density": 0.8, "gap": 0.1, "success": 0.25},
        {"controller": "straight", "density": 0.8, "gap": 0.1, "success": 0.0},
    ]
    text = table(rows, ("planner", "straight", "greedy"), None)
    assert "| 0.8 | 0.1 | 25 % | 0 % | – |" in text and "progress" not in text
    rows[0]["progress"] = 0.4
    assert "| 0.8 | 0.1 | 0.40 | – | – |" in table(rows, ("planner", "straight", "greedy"), None)
    only_reach = table([], (), REACH)
    assert only_reach.startswith("| steps | sequence IoU")
    assert "| 1 | 0.50 | 0.40 | 25 % | 50 % |" in only_reach


def test_negative_torch_threads_are_refused_before_anything_is_built(tiny_checkpoint):
    plan_task = load_script("plan_task", Path(__file__).resolve().parents[2] / "tasks" / "plan.py")
    with pytest.raises(SystemExit, match="--torch-threads must be 0 or more"):
        plan_task.check(PlanEvalCfg(policy=tiny_checkpoint, torch_threads=-1))


def _run(folder: Path, gaps, controllers=("planner", "straight"), reach=None, **config) -> Path:
    from cassie_warp import jsonio

    cfg = {"policy": "p.pt", "error_model": "em.pt", "state_model": None, "walker_states": "w.npz", "planner": {"beam": 64},
           "seed": 0, "moderate": [0.8, 0.1], "fields": 4, "straight_length": None, "crossing": {"device": "cuda:0"},
           "stones": {"gap": gaps[0] if gaps else 0.1, "density": 0.7, "rows": 6}, **config}  # fmt: skip
    rows = [
        {"controller": c, "density": 0.8, "gap": g, "fields": 4, "success": 0.25 * (i + 1)}
        for g in gaps
        for i, c in enumerate(controllers)
    ]
    jsonio.write(folder / "metrics.json", {"rows": rows, "reachability_iou": reach, "seconds": 10.0, "config": cfg})
    return folder


def test_merge_joins_runs_split_by_gap_and_a_reachability_run(tmp_path):
    from cassie_warp.planning.merge import PlanMergeCfg, merge_evaluations

    a = _run(tmp_path / "a", [0.1], crossing={"device": "cuda:0"})
    b = _run(tmp_path / "b", [0.05, 0.15], crossing={"device": "cpu"})  # the device does not change the numbers
    r = _run(tmp_path / "r", [], controllers=(), reach=REACH, fields=1)  # fields only matter to crossings
    metrics = merge_evaluations(PlanMergeCfg(runs=(a, b, r), out=tmp_path / "out"))
    assert [row["gap"] for row in metrics["rows"] if row["controller"] == "planner"] == [0.05, 0.1, 0.15]
    assert metrics["moderate"] == {"planner": 0.25, "straight": 0.5}
    assert metrics["reachability_iou"] == REACH and metrics["seconds"] == 30.0 and metrics["complete"] is True
    text = (tmp_path / "out" / "table.md").read_text()
    assert "| 0.8 | 0.15 | 25 % | 50 % |" in text and "| 1 | 0.50 |" in text
    assert (tmp_path / "out" / "success_vs_gap.png").is_file()


def test_merge_refuses_other_settings_and_repeated_conditions(tmp_path):
    from cassie_warp.planning.merge import PlanMergeCfg, merge_evaluations

    a = _run(tmp_path / "a", [0.1])
    with pytest.raises(SystemExit, match=r"differs in \['policy'\]"):
        merge_evaluations(PlanMergeCfg(runs=(a, _run(tmp_path / "b", [0.05], policy="other.pt")), out=tmp_path / "o"))
    with pytest.raises(SystemExit, match=r"differs in \['fields'\]"):
        merge_evaluations(PlanMergeCfg(runs=(a, _run(tmp_path / "c", [0.05], fields=8)), out=tmp_path / "o"))
    with pytest.raises(SystemExit, match=r"\('planner', 0.8, 0.1\) is in both"):
        merge_evaluations(PlanMergeCfg(runs=(a, _run(tmp_path / "d", [0.1, 0.2])), out=tmp_path / "o"))
    with pytest.raises(SystemExit, match="no metrics.json"):
        merge_evaluations(PlanMergeCfg(runs=(a, tmp_path / "missing"), out=tmp_path / "o"))


def test_aiming_off_without_a_miss_model_is_refused_before_anything_is_built(tiny_checkpoint, tmp_path):
    from cassie_warp.td2td.miss_model import MissTrainCfg

    plan_task = load_script("plan_task", Path(__file__).resolve().parents[2] / "tasks" / "plan.py")
    cfg = PlanEvalCfg(policy=tiny_checkpoint)
    cfg.planner.aim_off = True
    with pytest.raises(SystemExit, match="--planner.aim-off needs --miss-model"):
        plan_task.check(cfg)
    cfg.miss_model = tmp_path / "none.npz"
    with pytest.raises(SystemExit, match="TD2TD miss model not found"):
        plan_task.check(cfg)
    with pytest.raises(SystemExit, match="--ridge must be >= 0"):
        plan_task.check(MissTrainCfg(data=tmp_path, ridge=-1.0))


def test_progress_counts_the_furthest_touchdown_on_a_foothold():
    import numpy as np

    from cassie_warp.planning.execute import FELL, OFF_STONE, SUCCESS, CrossingResult

    cfg = StoneFieldCfg(rows=2, cols=1, density=1.0)
    field = field_layout(cfg, 0, 0)
    first = field.boxes[2]  # the first grid stone (after the two platforms)
    gap_x = first[0] - first[2] - 0.5 * cfg.gap  # in the gap in front of it
    tds = [
        [],
        [(0, 0.0, 0.0, 0, 0), (1, first[0], first[1], 0, 0), (0, first[0] + first[2] + 0.5 * cfg.gap, 0.0, 0, 0)],
        [(0, 0.0, 0.0, 0, 0), (1, gap_x, 0.0, 0, 0)],
        [(0, 0.0, 0.0, 0, 0)],
    ]
    result = CrossingResult(np.array([SUCCESS, OFF_STONE, OFF_STONE, FELL]), tds)
    p = result.progress([field] * 4)
    expected = (first[0] - cfg.start_x) / (cfg.goal_x - cfg.start_x)
    np.testing.assert_allclose(p, [1.0, expected, 0.0, 0.0])


def test_landings_separate_the_controllers_touchdowns_and_the_one_that_ended_a_walk():
    import numpy as np

    from cassie_warp.planning.execute import OFF_STONE, SUCCESS, CrossingResult

    cfg = StoneFieldCfg(rows=2, cols=1, density=1.0)
    field = field_layout(cfg, 0, 0)
    x, y, hx, _ = field.boxes[2]  # the first grid stone
    edge = x - hx  # its near edge
    warm = (0, 0.0, 0.0, 0.0, 0.0)  # skipped: a warm-up touchdown far from any controller target
    tds = [
        # Lands 0.03 m beside the stone's centre, then on the goal platform.
        [warm, (1, x, y + 0.03, x, y), (0, cfg.goal_x + 0.2, 0.0, cfg.goal_x + 0.2, 0.0)],
        # Aims 0.02 m inside the near edge and lands 0.05 m short of it, in the gap.
        [warm, (1, edge - 0.03, y, edge + 0.02, y)],
    ]
    result = CrossingResult(np.array([SUCCESS, OFF_STONE]), tds)
    out = result.landings([field] * 2, skip=1)
    assert out["touchdowns"] == 3 and out["off_stone_walks"] == 1
    np.testing.assert_allclose(out["miss_m"]["mean"], (0.03 + 0.0 + 0.05) / 3, atol=1e-9)
    np.testing.assert_allclose(out["last_miss_m"]["mean"], 0.05, atol=1e-9)
    np.testing.assert_allclose(out["last_target_margin_m"]["mean"], 0.02, atol=1e-9)
    assert out["last_touchdown"]["mean"] == 1
    # The targets: the stone's centre and the goal platform (well inside), and 0.02 m inside an edge.
    bins = {tuple(b["target_margin_m"]): b for b in out["by_target_margin"]}
    assert (bins[(None, 0.03)]["touchdowns"], bins[(None, 0.03)]["ended_walk"]) == (1, 1)
    assert (bins[(0.12, None)]["touchdowns"], bins[(0.12, None)]["ended_walk"]) == (2, 0)
    # The first world alone: nothing ended off a stone; with nothing after the skip, no statistics.
    assert result.landings([field] * 2, skip=1, worlds=[0])["last_miss_m"] is None
    assert result.landings([field] * 2, skip=5)["miss_m"] is None


def test_landings_bin_touchdowns_by_the_stance_width_their_targets_ask_for():
    import numpy as np

    from cassie_warp.planning.execute import OFF_STONE, SUCCESS, CrossingResult, target_widths

    # Left (0) and right (1) alternate; the last right target lies 0.65 m right of the left one.
    tds = np.array([(0, 0, 0.2, 0, 0.2), (1, 0, -0.2, 0, -0.2), (0, 0, 0.25, 0, 0.25), (1, 0, -0.35, 0, -0.4)])
    np.testing.assert_allclose(target_widths(tds), [np.nan, 0.4, 0.45, 0.65], atol=1e-12)
    # A foot touching down twice in a row is measured against the other foot's latest target.
    np.testing.assert_allclose(target_widths(tds[[0, 1, 1]]), [np.nan, 0.4, 0.4], atol=1e-12)
    field = field_layout(StoneFieldCfg(rows=2, cols=1, density=1.0), 0, 0)
    result = CrossingResult(np.array([OFF_STONE, SUCCESS]), [tds.tolist(), tds[:3].tolist()])
    bins = {tuple(b["width_m"]): b for b in result.landings([field] * 2, skip=1)["by_width"]}
    assert sum(b["touchdowns"] for b in bins.values()) == 5
    assert bins[(0.4, 0.5)]["touchdowns"] == 4 and bins[(0.4, 0.5)]["ended_walk"] == 0
    wide = bins[(0.6, None)]
    assert (wide["touchdowns"], wide["ended_walk"]) == (1, 1)
    np.testing.assert_allclose(wide["miss_m"], 0.05, atol=1e-12)
    assert bins[(None, 0.3)]["miss_m"] is None and bins[(None, 0.3)]["over_large_miss"] is None


def test_landings_bin_touchdowns_by_their_stride_and_its_change():
    import numpy as np

    from cassie_warp.planning.execute import OFF_STONE, CrossingResult, command_changes, step_offsets

    # Left (0) and right (1) alternate; each target is measured from that foot's last landing,
    # which misses its own target (the right foot lands 0.05 m short at x = 0.35).
    tds = np.array(
        [
            (0, 0.0, 0.2, 0.0, 0.2),
            (1, 0.0, -0.2, 0.0, -0.2),
            (0, 0.4, 0.2, 0.4, 0.2),
            (1, 0.35, -0.2, 0.4, -0.2),
            (0, 1.2, 0.2, 1.2, 0.2),
        ]
    )
    off = step_offsets(tds)
    assert np.isnan(off[:2]).all()
    np.testing.assert_allclose(off[2:], [(0.4, 0.0), (0.4, 0.0), (0.8, 0.0)], atol=1e-12)
    ch = command_changes(tds)
    assert np.isnan(ch[:3]).all()
    np.testing.assert_allclose(ch[3:], [0.0, 0.4], atol=1e-12)
    field = field_layout(StoneFieldCfg(rows=2, cols=1, density=1.0), 0, 0)
    out = CrossingResult(np.array([OFF_STONE]), [tds.tolist()]).landings([field], skip=2)
    lengths = {tuple(b["length_m"]): b for b in out["by_length"]}
    assert lengths[(0.3, 0.5)]["touchdowns"] == 2 and lengths[(0.3, 0.5)]["ended_walk"] == 0
    np.testing.assert_allclose(lengths[(0.3, 0.5)]["miss_m"], 0.025, atol=1e-12)
    assert (lengths[(0.7, None)]["touchdowns"], lengths[(0.7, None)]["ended_walk"]) == (1, 1)
    changes = {tuple(b["change_m"]): b for b in out["by_change"]}
    # The first controller touchdown has no earlier stride to compare with: in no bin.
    assert sum(b["touchdowns"] for b in changes.values()) == 2
    assert changes[(None, 0.1)]["touchdowns"] == 1 and changes[(0.3, None)]["ended_walk"] == 1
    # Each touchdown after the skip is binned by the landing before it, whose margin the field sets.
    before = field.footholds().margin(tds[1:4, 1:3])
    prev = {tuple(b["previous_margin_m"]): b for b in out["by_previous_margin"]}
    assert sum(b["touchdowns"] for b in prev.values()) == 3
    last = next(b for (lo, hi), b in prev.items() if (lo is None or before[-1] >= lo) and (hi is None or before[-1] < hi))
    assert last["ended_walk"] == 1


def test_read_crossings_gives_back_the_walks_an_evaluation_logged(tmp_path):
    import json

    import numpy as np

    from cassie_warp.planning.evaluate import condition_fields, first_aimed, read_crossings, touchdown_rows
    from cassie_warp.planning.execute import OFF_STONE, SUCCESS, CrossingResult

    stones = StoneFieldCfg(rows=3, cols=2)
    fields = condition_fields(stones, 4, 0.8, 0.1, 2)
    tds = [
        [(0, 0.0, 0.1, 0.0, 0.1), (1, 0.0, -0.1, 0.0, -0.1), (0, 0.62, 0.2, 0.6, 0.2), (1, 0.6, -0.25, 0.6, -0.2)],
        [(0, 0.0, 0.1, 0.0, 0.1), (1, 0.5, -0.3, 0.6, -0.2)],
    ]
    walked = CrossingResult(np.array([SUCCESS, OFF_STONE]), tds)
    config = {"stones": vars(stones), "crossing": {"warmup_touchdowns": 0}, "seed": 4}
    (tmp_path / "metrics.json").write_text(json.dumps({"config": config}))
    key = "greedy_d0.8_g0.1"
    rows = touchdown_rows(walked, range(2))
    np.savez(tmp_path / "touchdowns.npz", **{key: rows, f"{key}_outcome": walked.outcome.astype(np.int8)})
    (c,) = read_crossings(tmp_path)
    assert (c.controller, c.density, c.gap, c.skip) == ("greedy", 0.8, 0.1, first_aimed(0))
    np.testing.assert_array_equal(c.result.outcome, walked.outcome)
    for got, want in zip(c.result.touchdowns, tds):
        np.testing.assert_allclose(got, want, atol=1e-6)
    assert [f.present.tolist() for f in c.fields] == [f.present.tolist() for f in fields]
    got, want = c.result.landings(c.fields, 1), walked.landings(fields, 1)
    np.testing.assert_allclose(got["miss_m"]["mean"], want["miss_m"]["mean"], atol=1e-6)
    counts = [[(b["touchdowns"], b["ended_walk"]) for b in out["by_target_margin"]] for out in (got, want)]
    assert counts[0] == counts[1]
    # A row naming a world beyond the outcomes is refused, as is a folder without a log.
    np.savez(tmp_path / "touchdowns.npz", **{key: rows, f"{key}_outcome": walked.outcome[:1].astype(np.int8)})
    with pytest.raises(ValueError, match="outside"):
        read_crossings(tmp_path)
    with pytest.raises(FileNotFoundError, match="touchdown log"):
        read_crossings(tmp_path / "missing")
