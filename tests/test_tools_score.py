"""tools/score_snapshot.py: a tiny score of an untrained checkpoint lands in its progress.json."""

import json
import math
from pathlib import Path

from helpers import load_script

REPO = Path(__file__).resolve().parents[1]
score_snapshot = load_script("score_snapshot_tool", REPO / "tools" / "score_snapshot.py")


def test_score_is_written_into_progress(tiny_checkpoint, tmp_path):
    progress = tmp_path / "progress.json"
    progress.write_text(json.dumps({"name": "tiny", "iteration": 1}))
    args = score_snapshot.Args(
        policy=tiny_checkpoint, device="cpu", worlds=2, footsteps=2, stride_repeats=1, stride_steps=2, progress=progress
    )
    result = score_snapshot.main(args)
    saved = json.loads(progress.read_text())
    assert saved["name"] == "tiny" and saved["score"]["random_0.3m_0deg"]["worlds"] == 2
    for key in ("random_0.3m_0deg", "random_0.3m_20deg"):
        r = result[key]
        assert r["worlds"] == 2 and 0.0 <= r["survival_rate"] <= 1.0
        assert r["step_error_mean"] is None or math.isfinite(r["step_error_mean"])
    assert result["constant_strides"]["target_m"] == [0.3, 0.5, 0.8]
    assert len(result["constant_strides"]["falls"]) == 3
