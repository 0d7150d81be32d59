"""What an evaluation prints while it runs and what it writes when the policy falls at once:
a status line every few seconds unless asked for quiet, and null (not NaN) for the missing numbers."""

import contextlib
import io
import json
import math

import numpy as np
import pytest
import torch

from cassie_warp import jsonio
from cassie_warp.evaluation import experiments as ex
from cassie_warp.evaluation.context import Context
from cassie_warp.evaluation.runner import EvalSettings


class FallingPolicy:
    """Full-scale hip roll and knee setpoints: the robot falls in about a second, before its
    clock's first touchdowns at the ramp's command."""

    def reset(self, n):
        self.n = n

    def reset_done(self, dones):
        pass

    def act(self, obs):
        return torch.tensor([2.0, 0.0, 0.0, 2.0, 0.0] * 2).repeat(obs.shape[0], 1)


def strict_json(text: str):
    """``json.loads`` that refuses NaN and Infinity, which Python's json would otherwise accept."""

    def refuse(token):
        raise AssertionError(f"{token} in JSON output")

    return json.loads(text, parse_constant=refuse)


def falling_sweep(tmp_path, **ctx_kw) -> dict:
    policy_file = tmp_path / "falling.pt"
    policy_file.write_bytes(b"stands for the policy object below")
    settings = EvalSettings(device="cpu", backend="mujoco", sync_every=16)
    ctx = Context(settings, policy_file, tmp_path / "results", policy=FallingPolicy(), **ctx_kw)
    # Two cells, ramped over 3 steps, 20 recorded touchdowns: far more than a falling robot makes.
    return ex.run_sweep(ctx, ex.SweepCfg(spacing=0.8, y_max=0.0, ramp_steps=3, settle=2, steps=20))


@pytest.fixture(scope="module")
def loud(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("loud")
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        payload = falling_sweep(tmp, verbose=True, progress_every_s=0.0)
    return tmp, payload, text.getvalue()


def test_a_falling_policy_writes_null_with_the_count_beside_it(loud):
    tmp, payload, _ = loud
    assert payload["summary"]["cells_fell"] == 2
    text = (tmp / "results" / "sweep.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = strict_json(text)
    # No cell completed its touchdowns: its mean error is null, and its count says why.
    grid = data["grid"]
    assert all(c == 0 for row in grid["count"] for c in row), grid["count"]
    assert all(e is None for row in grid["mean_error"] for e in row)
    assert data["summary"]["mean_of_cell_means"] is None and data["summary"]["errors"]["mean"] is None


def test_a_running_experiment_prints_status_lines(loud):
    _, _, out = loud
    lines = [line for line in out.splitlines() if line.startswith("  sweep: step ")]
    # With no pause between lines, one per policy step until both worlds have fallen.
    assert len(lines) >= 10, out
    assert "of at most" in lines[0] and "steps/s" in lines[0] and "worlds done (30 touchdowns or a fall)" in lines[0]
    assert "2/2 worlds done" in lines[-1] and "2/2 fell" in lines[-1]
    falls = [int(line.split(" fell")[0].rsplit(", ", 1)[1].split("/")[0]) for line in lines]
    assert falls == sorted(falls) and falls[-1] >= 1  # counted as they happen, between host reads


def test_a_quiet_context_prints_nothing(tmp_path, capsys):
    falling_sweep(tmp_path)
    assert capsys.readouterr().out == ""


def test_jsonio_writes_null_for_every_kind_of_missing_number(tmp_path):
    value = {
        "python": math.nan,
        "numpy": np.float32("nan"),
        "array": np.array([1.0, np.inf, -np.inf]),
        "nested": [(np.float64("nan"), 2)],
        "path": tmp_path,
        3: "int key",
    }
    data = strict_json(jsonio.dumps(value))
    assert data == {
        "python": None, "numpy": None, "array": [1.0, None, None], "nested": [[None, 2]],
        "path": str(tmp_path), "3": "int key",
    }  # fmt: skip
    path = jsonio.write(tmp_path / "sub" / "x.json", value)
    assert strict_json(path.read_text()) == data and not list(path.parent.glob(".*tmp"))
