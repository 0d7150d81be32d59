"""A CPU training run shows its progress lines and summary, not the libraries' chatter (that is
behind --verbose)."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NOISE = ("load on device", "Warp 1.", "torchvision", "Warning", "Actor Model", "Resolved observation sets")


def test_training_prints_progress_and_summary_only(tmp_path):
    argv = ["--device", "cpu", "--num-envs", "2", "--max-iterations", "1", "--run-dir", str(tmp_path)]
    argv += ["--ppo.num-steps-per-env", "4", "--ppo.num-mini-batches", "1"]
    proc = subprocess.run(
        [sys.executable, str(REPO / "tasks" / "train.py"), *argv], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = proc.stdout + proc.stderr
    assert not [line for line in text.splitlines() if any(n in line for n in NOISE)], text[-3000:]
    assert any(line.startswith("it     1/1 ") for line in proc.stdout.splitlines()), proc.stdout
    summary = json.loads(proc.stdout[proc.stdout.index("{") :])
    assert summary["iterations"] == 1 and Path(summary["exported"]["onnx"]).is_file()
