"""End to end on CPU with the untrained policy: collect next-touchdown states, train the state
model, plan once, and run the whole planning evaluation on a tiny field."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import load_script

from cassie_warp.planning.execute import FIXED_STEP, NO_CHOICE, NO_SAFE_STEP, PLANNED, SAFE_STEP
from cassie_warp.td2td import GridSpec, TD2TDModel, TD2TDNet
from cassie_warp.td2td.collect import CollectCfg, collect
from cassie_warp.td2td.dataset import load_data
from cassie_warp.td2td.state_model import transitions

REPO = Path(__file__).resolve().parents[2]
CELLS = (4 * 30 + 15, 12 * 30 + 14, 12 * 30 + 27, 16 * 30 + 15)


def test_status_lines_go_to_stderr_unless_quiet(capsys):
    from cassie_warp.planning.execute import StatusLine, outcome_text

    line = StatusLine("planning: gap 0.1 m", every_s=0.0)
    assert line.due()
    line(outcome_text(np.array([1, 1, -1, 0])))
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err.startswith("planning: gap 0.1 m: 2 success, 1 fell, 0 off stone, 0 timed out, 1 still walking of 4")
    quiet = StatusLine("planning", quiet=True, every_s=0.0)
    quiet("anything")
    assert not quiet.due() and capsys.readouterr().err == ""
    assert not StatusLine("planning", every_s=60.0).due()


@pytest.mark.slow
def test_planning_pipeline(tiny_checkpoint, tmp_path, capsys):
    plan_task = load_script("plan_task", REPO / "tasks" / "plan.py")
    cfg = CollectCfg(
        policy=tiny_checkpoint, out=tmp_path / "data", device="cpu", quiet=True, num_states=2,
        states_per_batch=1, cells=CELLS, switch_touchdown=2,
    )  # fmt: skip
    # A short gait cycle: the untrained policy reaches its touchdowns before it falls.
    cfg.env.clock.cycle_steps = 8.0
    collect(cfg)
    data = load_data(tmp_path / "data")
    rows, cells, obs, nxt = transitions(data)
    # Every branch that reached its touchdown is kept (4 cells, 16 kept per state), and no other.
    reached = ~data["fell"].reshape(len(data), -1)[:, list(CELLS)] & np.isfinite(
        data["error"].reshape(len(data), -1)[:, list(CELLS)]
    )
    assert reached.any() and len(rows) == reached.sum() and set(cells) <= set(CELLS)
    # The next touchdown's observation: the cell's command is the one issued there (constant
    # mode), and the clock is back at the switching touchdown's phase.
    np.testing.assert_allclose(nxt[:, 40:42], data.grid.cell_commands()[cells], atol=1e-5)
    np.testing.assert_allclose(nxt[:, 35:37], obs[:, 35:37], atol=1e-4)

    state_model = plan_task.main(
        plan_task.StateTrainCfg(data=tmp_path / "data", out=tmp_path / "sm", epochs=2, device="cpu", quiet=True)
    )["checkpoint"]
    torch.manual_seed(0)
    TD2TDModel(TD2TDNet(30, 30), GridSpec()).save(tmp_path / "em.pt")

    # The collection's states all switch at one touchdown of one foot: the learned state model,
    # which chains the same foot, and not walker states, which need both feet.
    once = plan_task.PlanOnceCfg(
        data=tmp_path / "data", error_model=tmp_path / "em.pt", state_model=Path(state_model), walker_states=None,
        out=tmp_path / "p.png",
    )  # fmt: skip
    once.planner.max_steps = 3
    once.planner.other_foot = "same_command"
    result = plan_task.main(once)
    assert result["path"] is False or len(result["commands"]) <= 3
    # The landing-offset model from the same shards (fitted from a landing or two per cell), and
    # a plan that aims off with it.
    miss = plan_task.main(plan_task.MissTrainCfg(data=tmp_path / "data", out=tmp_path / "miss.npz", min_landings=1))
    assert Path(miss["model"]).is_file() and (tmp_path / "miss.json").is_file()
    once.miss_model, once.planner.aim_off = tmp_path / "miss.npz", True
    aimed = plan_task.main(once)
    assert aimed["path"] is False or len(aimed["commands"]) <= 3

    from cassie_warp.planning.evaluate import PlanEvalCfg
    from cassie_warp.planning.execute import CrossingCfg
    from cassie_warp.planning.stones import StoneFieldCfg

    ev = PlanEvalCfg(
        policy=tiny_checkpoint, error_model=tmp_path / "em.pt", state_model=Path(state_model), walker_states=None,
        out=tmp_path / "eval",
        densities=(0.8,), gaps=(0.1,), fields=2, stones=StoneFieldCfg(rows=2, cols=3),
        crossing=CrossingCfg(max_touchdowns=3, cycle_steps=8.0, device="cpu"),
        reach_states=1, reach_sequences=4, reach_switch_touchdown=2,
    )  # fmt: skip
    ev.planner.max_steps = 3
    ev.planner.other_foot = "same_command"
    capsys.readouterr()
    plan_task.main(ev)
    err = capsys.readouterr().err
    for controller in ("planner", "straight", "greedy"):
        assert f"planning: gap 0.1 m (1 of 1), {controller}: done: " in err, err
    assert "planning: reachability IoU: simulating 4 sequences of 3 steps from each of 1 states" in err, err
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert metrics["complete"] is True
    assert {r["controller"] for r in metrics["rows"]} == {"planner", "straight", "greedy"}
    assert all(r["fields"] == 2 for r in metrics["rows"])
    assert set(metrics["reachability_iou"]) == {"1_step", "2_step", "3_step"}
    for name in ("table.md", "success_vs_gap.png", "field_example.png"):
        assert (tmp_path / "eval" / name).is_file()
    # The touchdown log holds what the metrics summarise: the same count after each warm-up.
    logs = np.load(tmp_path / "eval" / "touchdowns.npz")
    for r in metrics["rows"]:
        key = f"{r['controller']}_d0.8_g0.1"
        rows, outcome = logs[key], logs[f"{key}_outcome"]
        assert rows.shape[1] == 6 and set(np.unique(rows[:, 0])) <= {0, 1} and outcome.shape == (2,)
        skip = ev.crossing.warmup_touchdowns + 2
        kept = sum(max(0, int((rows[:, 0] == w).sum()) - skip) for w in (0, 1))
        assert kept == r["landings"]["touchdowns"]
        np.testing.assert_allclose(np.mean(outcome == 1), r["success"])
        # How each target was chosen: none for the touchdowns before the first aimed one, then
        # only what the controller can choose.
        choice = logs[f"{key}_choice"]
        assert choice.shape == (len(rows),)
        for w in (0, 1):
            assert np.all(choice[rows[:, 0] == w][:skip] == NO_CHOICE)
        allowed = {"planner": {PLANNED, SAFE_STEP, NO_SAFE_STEP}, "greedy": {SAFE_STEP, NO_SAFE_STEP}}
        assert set(np.unique(choice)) <= {NO_CHOICE} | allowed.get(r["controller"], {FIXED_STEP})
        assert sum(b["touchdowns"] for b in r["landings"]["by_choice"]) <= kept
        # A prediction wherever the map chose the command, none for the fixed steps.
        predicted = logs[f"{key}_predicted"]
        assert predicted.shape == (len(rows),)
        assert np.array_equal(np.isfinite(predicted), ~np.isin(choice, [NO_CHOICE, FIXED_STEP]))
