"""Smoke run of tools/timestep_study.py (C MuJoCo part only)."""

import json
import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[1] / "tools" / "timestep_study.py"


def test_timestep_study_quick(tmp_path):
    out = tmp_path / "study.json"
    cmd = [sys.executable, str(TOOL), "--quick", "--no-newton", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "| setting |" in proc.stdout
    rows = {r["label"]: r for r in json.loads(out.read_text())["sweep"]}
    reference = rows["euler 0.5 ms it 100/50"]["cases"]
    assert all(c["pelvis_mm"] == 0 and c["joint_rad"] == 0 and c["finite"] for c in reference.values())
    # The motions are predictable: a 1e-6 m/s nudge moves nothing measurably.
    nudged = rows["reference, initial velocity +1e-6 m/s"]["cases"]
    assert all(c["pelvis_mm"] < 0.01 and c["joint_rad"] < 1e-4 for c in nudged.values())
    assert rows["euler 2.5 ms it 4/4"]["ok"]
