"""Smoke run of tools/bench_sim.py on the CPU: it runs end to end and reports what a benchmark needs."""

import json
import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[1] / "tools" / "bench_sim.py"


def test_bench_sim_cpu(tmp_path):
    out = tmp_path / "bench.json"
    cmd = [sys.executable, str(TOOL), "--device", "cpu", "--worlds", "2", "--policy-steps", "2", "--warmup", "1"]
    cmd += ["--repeats", "1", "--mujoco-worlds", "4", "--mujoco-threads", "2", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "| newton | cpu | 2 |" in proc.stdout
    report = json.loads(out.read_text())
    settings = report["settings"]
    assert settings["substeps"] == 50 and settings["integrator"] == "euler" and settings["iterations"] == 100
    env = report["environment"]
    assert env["cpu_count"] >= 1 and env["gpu"] is None
    assert all(env["versions"][p] for p in ("warp-lang", "newton", "mujoco", "mujoco-warp"))
    newton, mujoco = report["results"]
    assert newton["engine"] == "newton" and newton["worlds"] == 2
    assert newton["physics_steps"] == 2 * 50 * 2
    assert mujoco["engine"] == "mujoco" and mujoco["threads"] == 2 and "open loop" in mujoco["control"]
    assert mujoco["physics_steps"] == 4 * 50 * 2
    for r in (newton, mujoco):
        assert r["finite"] and r["steps_per_s"] > 0 and len(r["times_s"]) == 1
