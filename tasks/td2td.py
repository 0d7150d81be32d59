"""TD2TD transition model: collect branching data, train the network, evaluate it, package it.

    python tasks/td2td.py collect --policy runs/x/exported/policy.pt --out runs/td2td/data --num-states 1000
    python tasks/td2td.py train --data runs/td2td/data --out runs/td2td/model
    python tasks/td2td.py evaluate --model runs/td2td/model/td2td_model.pt --data runs/td2td/data --out runs/td2td/eval
    python tasks/td2td.py package --model runs/td2td/model/td2td_model.pt --data runs/td2td/data --out assets/td2td
    python tasks/td2td.py evaluate --model assets/td2td/td2td_model.pt --data assets/td2td/sample_shard.npz --split all

An interrupted ``collect`` resumes where it stopped when run again with the same --out.
See docs/td2td.md.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli, jsonio
from cassie_warp.td2td.assets import PackageCfg
from cassie_warp.td2td.collect import CollectCfg
from cassie_warp.td2td.evaluate import EvalCfg
from cassie_warp.td2td.train import TrainCfg

Command = (
    Annotated[CollectCfg, tyro.conf.subcommand("collect", description="Collect branching data with a walking policy.")]
    | Annotated[TrainCfg, tyro.conf.subcommand("train", description="Train the TD2TD network on collected data.")]
    | Annotated[
        EvalCfg, tyro.conf.subcommand("evaluate", description="Score a model: MSE, reachable-set IoU, figures.")
    ]
    | Annotated[
        PackageCfg, tyro.conf.subcommand("package", description="Copy a model and a sample shard into assets/.")
    ]
)


# Options such as --verbose may follow the subcommand's name.
CLI_CONFIG = (tyro.conf.OmitSubcommandPrefixes, tyro.conf.CascadeSubcommandArgs)


@dataclass
class Args:
    command: Annotated[Command, tyro.conf.arg(name="")]
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings), not only progress."""


def check(cmd) -> None:
    """Refuse bad values and unusable files before anything runs (collect: before any simulator)."""
    if isinstance(cmd, CollectCfg):
        from cassie_warp.td2td.collect import active_cells

        with cli.checked():
            cmd.env.validate()
            active_cells(cmd)
        if cmd.device is not None:
            cli.check_device(cmd.device)
        cmd.policy = cli.policy_file(cmd.policy)
        cli.load_policy(cmd.policy)
        return
    if isinstance(cmd, (EvalCfg, PackageCfg)):
        from cassie_warp.td2td import TD2TDModel

        with cli.loading(cmd.model, "TD2TD model"):
            TD2TDModel.load(cmd.model)
    from cassie_warp.td2td.dataset import load_data

    with cli.loading(cmd.data, "TD2TD data"):
        load_data(cmd.data)


def main(cmd) -> object:
    check(cmd)
    if isinstance(cmd, CollectCfg):
        from cassie_warp.td2td.collect import collect

        manifest = collect(cmd)
        result = {"out": str(cmd.out), **manifest.totals(), "last_run": (manifest.data.get("runs") or [None])[-1]}
    elif isinstance(cmd, TrainCfg):
        from cassie_warp.td2td.train import train

        result = {"checkpoint": str(train(cmd))}
    elif isinstance(cmd, EvalCfg):
        from cassie_warp.td2td.evaluate import evaluate

        metrics = evaluate(cmd)
        result = {k: v for k, v in metrics.items() if k not in ("speed_bins", "grid")}
    else:
        from cassie_warp.td2td.assets import package

        record = package(cmd)
        result = {"out": str(cmd.out), "sample_states": record["sample_states"], "walker_states": record["walker_states"]}
    print(jsonio.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args, config=CLI_CONFIG).command))
