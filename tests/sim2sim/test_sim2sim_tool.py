"""tools/sim2sim.py end to end on the CPU: short suites, the JSON and Markdown reports, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import load_script

REPO = Path(__file__).resolve().parents[2]


sim2sim = load_script("sim2sim_tool", REPO / "tools" / "sim2sim.py")
TOOL = REPO / "tools" / "sim2sim.py"
# MuJoCo alone, one test, two seconds: the cheapest run that exercises the whole tool.
QUICK = ["--no-newton", "--tests", "in_place", "--duration", "2", "--warmup", "0"]


class _Falling(torch.nn.Module):
    """The exported policy's interface, with constant full-scale hip-roll and knee actions."""

    def __init__(self):
        super().__init__()
        self.obs_normalizer = torch.nn.Identity()
        self.rnn = torch.nn.LSTM(42, 4)
        self.mlp = torch.nn.Linear(4, 10)
        self.deterministic_output = torch.nn.Identity()
        with torch.no_grad():
            self.mlp.weight.zero_()
            self.mlp.bias.copy_(torch.tensor([2.0, 0.0, 0.0, 2.0, 0.0] * 2))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        y, _ = self.rnn(obs.unsqueeze(0))
        return self.deterministic_output(self.mlp(y.squeeze(0)))


class _ZeroPolicy:
    """Neutral setpoints: the robot sags at the knees and falls within a few seconds."""

    def reset(self, n):
        self.n = n

    def reset_done(self, dones):
        pass

    def act(self, obs):
        return torch.zeros(obs.shape[0], 10)


def test_two_second_validation_writes_reports(tiny_checkpoint, tmp_path):
    out = tmp_path / "report"
    # A run folder stands for its newest checkpoint.
    argv = ["--policy", str(tiny_checkpoint.parent), "--out", str(out), "--duration", "2", "--warmup", "0"]
    argv += ["--tests", "constant,in_place", "--constant", "0.3:0"]
    argv += ["--newton-device", "cpu", "--newton-physics", "training"]
    argv += ["--max-fall-rate", "1", "--max-gap", "1", "--max-push-fall-gap", "1"]
    # Every check passes, but two seconds of two tests are not the gate.
    assert sim2sim.main(argv) == sim2sim.INCOMPLETE
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["checks_passed"] and report["checks"] and all(c["passed"] for c in report["checks"])
    assert not report["passed"] and not report["complete"]
    assert report["verdict"].startswith("INCOMPLETE (shortened run: ")
    # Both simulators' worlds ran the environment's nominal torque delay, in seconds, whatever
    # their timesteps (Newton's training physics at 1.25 ms, MuJoCo at 0.5 ms).
    assert report["settings"]["torque_delay_s"] == {"newton": [0.003], "mujoco": [0.003]}
    assert "torque delay 3 ms" in report["settings"]["newton"] and "torque delay 3 ms" in report["settings"]["mujoco"]
    assert set(report["newton"]) == set(report["mujoco"]) == {"constant", "in_place"}
    for sim in ("newton", "mujoco"):
        constant = report[sim]["constant"]
        assert constant["worlds"] == 1 and constant["per_world"][0]["label"] == "L=0.3 m, theta=0 deg"
        assert constant["touchdowns"] >= 1 and constant["step_error_mean"] > 0
    rows = {r["test"]: r for r in report["comparison"]}
    assert rows["constant"]["gap"] == pytest.approx(
        report["mujoco"]["constant"]["step_error_mean"] - report["newton"]["constant"]["step_error_mean"]
    )
    assert report["settings"]["mujoco_options"]["timestep"] == 0.0005
    assert report["policy"]["path"] == str(tiny_checkpoint) and report["policy"]["sha256"]
    assert report["timing"]["mujoco_s"] > 0
    md = out.with_suffix(".md").read_text()
    assert "| constant | yes |" in md and "Verdict: INCOMPLETE" in md and "PASS" not in md


def test_a_shortened_run_does_not_pass(capsys, tmp_path):
    """Six touchdowns of stepping in place are not the gate: every check passes, and the verdict
    says how much of the gate ran instead of PASS, with its own exit status."""
    out = tmp_path / "short"
    argv = ["--policy", "unused.pt", "--out", str(out), "--no-newton", "--tests", "in_place"]
    argv += ["--duration", "4", "--max-fall-rate", "1"]
    code = sim2sim.main(argv, make_policy=lambda env: _ZeroPolicy())
    stdout = capsys.readouterr().out
    report = json.loads(out.with_suffix(".json").read_text())
    assert code == sim2sim.INCOMPLETE == 3
    assert report["checks_passed"] and not report["passed"]
    assert report["incomplete_because"][0].startswith("shortened run: 6 of 567 touchdowns")
    assert report["incomplete_because"][1] == "no Newton run"
    assert "Verdict: INCOMPLETE (shortened run: 6 of 567 touchdowns" in stdout and "PASS" not in stdout


def test_only_the_full_suite_is_the_gate():
    from cassie_warp.sim2sim.suite import SuiteCfg, planned_touchdowns, shortfall

    cycle = 0.75  # the training clock: 30 policy steps of 25 ms
    assert shortfall(SuiteCfg(), cycle) is None
    assert shortfall(SuiteCfg(duration=60.0), cycle) is None  # longer than every test
    assert sum(planned_touchdowns(SuiteCfg(), cycle).values()) == 567
    # A touchdown every 0.375 s: 10 in 4 s, less two per foot.
    assert planned_touchdowns(SuiteCfg(tests=("in_place",), duration=4.0), cycle) == {"in_place": 6}
    assert "random" in shortfall(SuiteCfg(random_worlds=2), cycle)
    assert "push" in shortfall(SuiteCfg(tests=("constant", "random", "sequence", "in_place")), cycle)
    # 12 s shortens the 17 s constant test and not the 10 s sequence.
    assert "constant" in shortfall(SuiteCfg(duration=12.0), cycle)
    assert "sequence" not in shortfall(SuiteCfg(duration=12.0), cycle)


def test_a_falling_policy_fails_the_gate(tmp_path):
    policy = tmp_path / "falling.pt"
    torch.jit.script(_Falling()).save(str(policy))
    out = tmp_path / "falls"
    # Three touchdowns of each foot unscored: the five of two seconds are all warm-up.
    cmd = [sys.executable, str(TOOL), "--policy", str(policy), "--out", str(out), *QUICK, "--warmup", "3"]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr[-3000:]
    text = out.with_suffix(".json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    report = json.loads(text)
    assert not report["passed"] and report["newton"] is None
    in_place = report["mujoco"]["in_place"]
    assert in_place["falls"] == 1 and in_place["per_world"][0]["fall_time_s"] < 2.0
    # No scored touchdown: no step error, and the reason beside it.
    assert in_place["step_error_mean"] is None and in_place["step_error_note"].startswith("no scored touchdown")
    assert "FAIL" in proc.stdout and "in_place: mujoco fall rate" in proc.stdout


def test_sweep_and_stress_flags(tmp_path):
    out = tmp_path / "sweep"
    argv = ["--policy", str(tmp_path / "unused.pt"), "--out", str(out), *QUICK, "--duration", "1"]
    argv += ["--tests", "in_place,push", "--push-time", "0.2"]
    argv += [
        "--solver",
        "pgs",
        "--torque-delay",
        "0.002",
        "--torque-speed-limit",
        "--sweep",
        "torque_delay=0",
        "--sweep",
        "friction=0.5,1.0",
    ]
    code = sim2sim.main(argv, make_policy=lambda env: _ZeroPolicy())
    report = json.loads(out.with_suffix(".json").read_text())
    assert code == (sim2sim.INCOMPLETE if report["checks_passed"] else 1)
    opts = report["settings"]["mujoco_options"]
    assert (
        opts["solver"] == "pgs"
        and opts["iterations"] == 50
        and opts["torque_delay"] == 0.002
        and opts["torque_speed_limit"]
    )
    assert [(r["param"], r["value"]) for r in report["sweep"]] == [
        ("torque_delay", 0),
        ("friction", 0.5),
        ("friction", 1.0),
    ]
    assert all(r["nominal_worlds"] == 1 and r["push_worlds"] == 4 for r in report["sweep"])
    assert report["mujoco"]["push 0.5 m/s"]["worlds"] == 4
    md = out.with_suffix(".md").read_text()
    assert "## Stress sweep: friction" in md and "## Stress sweep: torque_delay" in md
    assert sim2sim.main([*argv[:-2], "--sweep", "timestep=0.0007"], make_policy=lambda env: _ZeroPolicy()) == 2


@pytest.mark.slow
def test_video_is_written_or_explained(tmp_path, monkeypatch):
    """An MP4 where offscreen GL and an encoder exist; otherwise a clear message, and the run goes on."""
    from cassie_warp.sim2sim import render

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    can_render = render.pick_gl_backend() is not None and render.ffmpeg_executable() is not None
    video, out = tmp_path / "run.mp4", tmp_path / "video"
    policy = tmp_path / "falling.pt"
    torch.jit.script(_Falling()).save(str(policy))
    cmd = [sys.executable, str(TOOL), "--policy", str(policy), "--out", str(out), *QUICK, "--duration", "0.5"]
    proc = subprocess.run([*cmd, "--video", str(video)], check=False, capture_output=True, text=True, timeout=300)
    assert proc.returncode in (1, 3), proc.stderr[-3000:]
    report = json.loads(out.with_suffix(".json").read_text())
    if can_render:
        assert video.stat().st_size > 1000 and report["render"]["video"]["frames"] == 20, proc.stderr[-2000:]
    else:
        assert not video.exists() and "--video" in proc.stderr, proc.stderr[-2000:]
