"""Footstep planning over stepping stones with the TD2TD models.

    python tasks/plan.py once --data runs/td2td/data --error-model runs/td2td/model/td2td_model.pt \
        --walker-states runs/td2td/data
    python tasks/plan.py evaluate --policy assets/policies/base.pt --out docs/planning
    python tasks/plan.py train-state --data runs/td2td/data --out runs/td2td/state_model
    python tasks/plan.py train-miss --data runs/td2td/data --out runs/td2td/miss_model.npz
    python tasks/plan.py fit-aim --runs runs/planning/eval --out runs/planning/aim_correction.npz
    python tasks/plan.py merge --runs runs/planning/gap_0.05 runs/planning/gap_0.1 --out docs/planning

See docs/planning.md.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import tyro

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli, jsonio  # noqa: E402
from cassie_warp.planning.aim_correction import AimFitCfg
from cassie_warp.planning.evaluate import PlanEvalCfg
from cassie_warp.planning.merge import PlanMergeCfg
from cassie_warp.planning.once import PlanOnceCfg
from cassie_warp.td2td.miss_model import MissTrainCfg
from cassie_warp.td2td.state_model import StateTrainCfg

Command = (
    Annotated[
        StateTrainCfg, tyro.conf.subcommand("train-state", description="Train the next-touchdown state model.")
    ]
    | Annotated[
        MissTrainCfg, tyro.conf.subcommand("train-miss", description="Fit the landing-offset (miss) model.")
    ]
    | Annotated[PlanOnceCfg, tyro.conf.subcommand("once", description="Plan once from a recorded state; draw it.")]
    | Annotated[
        PlanEvalCfg,
        tyro.conf.subcommand("evaluate", description="Crossing success vs baselines, reachability IoU, figures."),
    ]
    | Annotated[
        AimFitCfg,
        tyro.conf.subcommand("fit-aim", description="Fit the landing bias of earlier crossings to aim off by."),
    ]
    | Annotated[
        PlanMergeCfg,
        tyro.conf.subcommand("merge", description="Join evaluation runs of one experiment (split with --gaps)."),
    ]
)


def check(cmd) -> None:
    """Missing or unusable files end in one line, before anything is built."""
    if isinstance(cmd, PlanOnceCfg):
        files = {"TD2TD data": cmd.data, "TD2TD error model": cmd.error_model}
    elif isinstance(cmd, PlanEvalCfg):
        cmd.policy = cli.policy_file(cmd.policy)
        files = {"policy": cmd.policy, "TD2TD error model": cmd.error_model}
        if cmd.torch_threads < 0:
            cli.fail(f"--torch-threads must be 0 or more, got {cmd.torch_threads}")
    else:
        files = {"TD2TD data": cmd.data}
        if isinstance(cmd, MissTrainCfg) and (cmd.ridge < 0 or cmd.min_landings < 1):
            cli.fail(f"--ridge must be >= 0 and --min-landings >= 1, got {cmd.ridge}, {cmd.min_landings}")
    if isinstance(cmd, (PlanOnceCfg, PlanEvalCfg)):
        try:
            cmd.planner.validate()
        except ValueError as e:
            cli.fail(f"planner: {e}")
        if cmd.walker_states is not None and cmd.state_model is not None:
            cli.fail("give --walker-states or --state-model, not both (--walker-states None for the state model)")
        if cmd.state_model is not None and cmd.planner.other_foot == "alternate":
            cli.fail(
                "the state model predicts the same foot's next touchdown only: with --state-model, "
                "pass --planner.other-foot same_command (or ignore), or plan with --walker-states"
            )
        if cmd.planner.aim_off and cmd.miss_model is None:
            cli.fail("--planner.aim-off needs --miss-model (tasks/plan.py train-miss makes it)")
        files["TD2TD walker states"] = cmd.walker_states
        files["TD2TD state model"] = cmd.state_model
        files["TD2TD miss model"] = cmd.miss_model
        if isinstance(cmd, PlanEvalCfg):
            files["aim correction"] = cmd.aim_correction
    for what, path in files.items():
        if path is not None and not Path(path).exists():
            cli.fail(f"{what} not found: {path} (tasks/td2td.py and tasks/plan.py train-state make them; docs/planning.md)")
    if isinstance(cmd, PlanEvalCfg):
        cli.load_policy(cmd.policy)


def main(cmd) -> object:
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    if isinstance(cmd, PlanMergeCfg):
        from cassie_warp.planning.merge import merge_evaluations

        metrics = merge_evaluations(cmd)
        result = {k: metrics[k] for k in ("moderate", "reachability_iou", "complete")}
        print(jsonio.dumps(result, indent=2))
        return result
    if isinstance(cmd, AimFitCfg):
        from cassie_warp.planning.aim_correction import fit_aim_correction

        if cmd.skip < 0 or cmd.ridge < 0:
            cli.fail(f"--skip and --ridge must be >= 0, got {cmd.skip}, {cmd.ridge}")
        with cli.checked():
            result = fit_aim_correction(cmd)
        print(jsonio.dumps(result, indent=2))
        return result
    check(cmd)
    if isinstance(cmd, MissTrainCfg):
        from cassie_warp.td2td.miss_model import train_miss_model

        result = train_miss_model(cmd)
    elif isinstance(cmd, StateTrainCfg):
        from cassie_warp.td2td.state_model import train_state_model

        result = {"checkpoint": str(train_state_model(cmd))}
    elif isinstance(cmd, PlanOnceCfg):
        from cassie_warp.planning.once import plan_once

        result = plan_once(cmd)
    else:
        from cassie_warp.planning.evaluate import evaluate

        metrics = evaluate(cmd)
        result = {k: metrics[k] for k in ("moderate", "reachability_iou", "seconds")}
    print(jsonio.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    cli.run(lambda: main(tyro.cli(Command)))
