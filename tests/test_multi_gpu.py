"""Multi-process training (rsl-rl's multi-GPU mechanism) with the gloo backend on CPU."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[1]

WORKER = r"""
import json, os, sys, torch
sys.path.insert(0, {repo!r})
import importlib.util
spec = importlib.util.spec_from_file_location("train_task", {train!r})
train = importlib.util.module_from_spec(spec); sys.modules["train_task"] = train; spec.loader.exec_module(train)
from cassie_warp import rl

snapshots = []
def recording_update(self, *a, **k):
    loss = type(self.alg).update(self.alg, *a, **k)
    flat = torch.cat([p.detach().flatten() for p in self.alg.actor.parameters()])
    snapshots.append(flat[:: max(1, flat.numel() // 500)].tolist())
    return loss

args = train.TrainArgs(device="cpu", num_envs=2, max_iterations=2, run_dir={run_dir!r})
args.ppo.num_steps_per_env = 4
args.ppo.num_mini_batches = 1
args.ppo.save_interval = 1
orig_init = rl.CassieRunner.__init__
def init(self, *a, **k):
    orig_init(self, *a, **k)
    self.alg.update = lambda *x, **y: recording_update(self, *x, **y)
rl.CassieRunner.__init__ = init
train.main(args)
assert not torch.distributed.is_initialized()  # closed before exit, where gloo could abort
rank = int(os.environ["RANK"])
with open({out!r} + f".{{rank}}.json", "w") as f:
    json.dump({{"params": snapshots, "seed": args.env.seed}}, f)
"""


@pytest.mark.slow
def test_two_gloo_processes_stay_in_sync(tmp_path):
    run_dir, out = tmp_path / "run", str(tmp_path / "params")
    script = tmp_path / "worker.py"
    script.write_text(WORKER.format(repo=str(REPO), train=str(REPO / "tasks" / "train.py"), run_dir=str(run_dir), out=out))
    procs = []
    for rank in range(2):
        env = dict(os.environ, RANK=str(rank), LOCAL_RANK=str(rank), WORLD_SIZE="2", MASTER_ADDR="127.0.0.1", MASTER_PORT="29531")
        procs.append(subprocess.Popen([sys.executable, str(script)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    logs = [p.communicate(timeout=600)[0] for p in procs]
    for p, log in zip(procs, logs):
        assert p.returncode == 0, log[-3000:]
    r0, r1 = (json.loads(Path(f"{out}.{r}.json").read_text()) for r in range(2))
    assert r0["seed"] != r1["seed"]  # each rank simulates its own worlds
    assert len(r0["params"]) == len(r1["params"]) == 2
    for a, b in zip(r0["params"], r1["params"]):
        assert torch.allclose(torch.tensor(a), torch.tensor(b), atol=1e-6)  # identical after every update
    assert r0["params"][0] != r0["params"][1]  # and they did change
    assert sorted(p.name for p in run_dir.glob("model_*.pt")) == ["model_1.pt", "model_2.pt"]
    assert (run_dir / "config.json").is_file() and json.loads((run_dir / "config.json").read_text())["world_size"] == 2
