"""Every entry point refuses a bad path, a damaged or foreign policy/checkpoint, or a bad configuration
value with one line on stderr and exit status 2, before any simulator is built."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import load_script

from cassie_warp import cli
from cassie_warp.sim import CassieSim
from cassie_warp.sim import MujocoCassieSim

REPO = Path(__file__).resolve().parents[1]
train = load_script("train_task", REPO / "tasks" / "train.py")
evaluate = load_script("evaluate_task", REPO / "tasks" / "evaluate.py")
td2td = load_script("td2td_task", REPO / "tasks" / "td2td.py")
sim2sim = load_script("sim2sim_tool", REPO / "tools" / "sim2sim.py")
export_usd = load_script("export_usd_tool", REPO / "tools" / "export_usd.py")
bench_sim = load_script("bench_sim_tool", REPO / "tools" / "bench_sim.py")
bench_env = load_script("bench_env_tool", REPO / "tools" / "bench_env.py")


@pytest.fixture(autouse=True)
def no_simulator(monkeypatch):
    """A refusal that comes after building a simulator fails the test instead."""

    def built(*args, **kwargs):
        raise AssertionError("a simulator was built before the input was checked")

    monkeypatch.setattr(CassieSim, "__init__", built)
    monkeypatch.setattr(MujocoCassieSim, "__init__", built)


@pytest.fixture(scope="module")
def files(tiny_checkpoint, tmp_path_factory) -> dict[str, Path]:
    """A good checkpoint and the bad files a user might pass instead."""
    root = tmp_path_factory.mktemp("bad_inputs")
    truncated = root / "truncated.pt"
    truncated.write_bytes(tiny_checkpoint.read_bytes()[:1000])
    # A valid TorchScript file that is no walking policy.
    foreign = root / "foreign.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(42, 3)), str(foreign))
    return {"good": tiny_checkpoint, "truncated": truncated, "foreign": foreign, "missing": root / "missing.pt"}


def refused(capsys, call, expected: str) -> None:
    """``call`` ends with exit status 2 and exactly one stderr line, containing ``expected``."""
    with pytest.raises(SystemExit) as exc:
        cli.run(call)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2, err
    assert "Traceback" not in err and len(err.splitlines()) == 1 and "error: " in err, err
    assert expected in err, err


def tyro_main(module, cls, argv: list[str], **kw):
    return lambda: module.main(cli.parse(cls, args=argv, **kw))


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--env.commands.step-length", "0.8", "0.1"], "commands.step_length is reversed"),
        (["--ppo.learning-rate", "-1"], "ppo.learning_rate must be positive"),
        (["--resume", "{missing}"], "checkpoint not found"),
        (["--resume", "{truncated}"], "cannot read checkpoint"),
        (["--resume", "{good}", "--ppo.rnn-hidden-dim", "64"], "does not match"),
        (["--video-interval", "-1"], "--video-interval must be >= 0"),
        (["--video-interval", "10", "--video.fps", "7"], "video.fps must divide the 40 Hz policy rate"),
    ],
)
def test_train(capsys, files, tmp_path, argv, expected):
    argv = [a.format(**files) for a in argv] + ["--device", "cpu", "--run-dir", str(tmp_path / "run")]
    refused(capsys, lambda: train.main(train.parse_args(argv)), expected)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--policy", "{missing}"], "policy file not found"),
        (["--policy", "{truncated}"], "cannot read checkpoint"),
        (["--policy", "{foreign}"], "cannot use policy file"),
        (["--policy", "{good}", "--cycle-steps", "0.5"], "clock.cycle_steps must exceed 1"),
        (["--policy", "{good}", "--device", "cuda:7"], "device 'cuda:7' is not available"),
        (["--policy", "{good}", "--random.ranges", "0", "7"], "random.ranges: [7] are not indices"),
        (["--policy", "{good}", "--random.worlds", "0"], "random.worlds must be positive"),
    ],
)
def test_evaluate(capsys, files, tmp_path, argv, expected):
    argv = [a.format(**files) for a in argv] + ["--all", "--out", str(tmp_path / "results")]
    refused(capsys, tyro_main(evaluate, evaluate.EvalArgs, argv), expected)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["collect", "--policy", "{truncated}"], "cannot read checkpoint"),
        (["collect", "--policy", "{good}", "--env.commands.step-length", "0.8", "0.1"], "is reversed"),
        (["collect", "--policy", "{good}", "--cells", "900"], "cells must be flat indices"),
        (["train", "--data", "{missing}"], "TD2TD data not found"),
        (["evaluate", "--model", "{truncated}", "--data", "{missing}"], "cannot use TD2TD model"),
    ],
)
def test_td2td(capsys, files, tmp_path, argv, expected):
    argv = [a.format(**files) for a in argv] + ["--out", str(tmp_path / "out")]
    parse = lambda: td2td.main(cli.parse(td2td.Args, args=argv, config=td2td.CLI_CONFIG).command)
    refused(capsys, parse, expected)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--policy", "{missing}"], "policy file not found"),
        (["--policy", "{foreign}"], "cannot use policy file"),
        (["--policy", "{good}", "--timestep", "-1"], "timestep must be positive"),
        (["--policy", "{empty}"], "is a folder without a policy"),
        (["--policy", "{good}", "--tests", "constant,walk"], "--tests expects a subset of"),
        (["--policy", "{good}", "--constant", "0.3"], "--constant expects L:theta_deg items"),
        (["--policy", "{good}", "--sweep", "gravity=1"], "--sweep expects PARAM=v1,v2,..."),
        (["--policy", "{good}", "--sweep", "iterations=many"], "'many' is no value of iterations"),
        (["--policy", "{good}", "--duration", "0"], "--duration must be positive"),
    ],
)
def test_sim2sim(capsys, files, tmp_path, argv, expected):
    argv = [a.format(**files, empty=tmp_path) for a in argv]
    argv += ["--out", str(tmp_path / "report"), "--newton-device", "cpu"]
    # sim2sim hands its exit status back as a value; cli.run is inside.
    assert sim2sim.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--policy", "{truncated}"], "cannot read checkpoint"),
        (["--out", "clip.txt"], "--out must end in .usda"),
        (["--commands", "0.1"], "--commands takes (L, theta) pairs"),
        (["--device", "cuda:7"], "device 'cuda:7' is not available"),
    ],
)
def test_export_usd(capsys, files, tmp_path, argv, expected):
    argv = ["--out", str(tmp_path / "clip.usda")] + [a.format(**files) for a in argv]
    refused(capsys, tyro_main(export_usd, export_usd.Args, argv), expected)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--physics-dt", "-1"], "physics_dt and policy_dt must be positive"),
        (["--worlds", "0"], "--worlds must be at least 1"),
        (["--iterations", "0"], "iterations"),
    ],
)
def test_bench_sim(capsys, argv, expected):
    refused(capsys, tyro_main(bench_sim, bench_sim.Args, ["--device", "cpu", *argv]), expected)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--physics-dt", "-1"], "physics_dt and policy_dt must be positive"),
        (["--worlds", "0"], "num_envs must be at least 1"),
        (["--device", "cuda:7"], "device 'cuda:7' is not available"),
    ],
)
def test_bench_env(capsys, argv, expected):
    # A later --device overrides the first.
    refused(capsys, tyro_main(bench_env, bench_env.Args, ["--device", "cpu", *argv]), expected)


def test_from_the_shell(files, tmp_path):
    """The issue's examples as a user runs them: status 2, one line, no traceback. (Both at once:
    each spends its seconds importing.)"""
    runs = {
        "evaluate.py": (["--policy", str(files["truncated"]), "--all", "--out", str(tmp_path)], "cannot read"),
        "train.py": (["--env.commands.step-length", "0.8", "0.1", "--run-dir", str(tmp_path)], "is reversed"),
    }
    procs = {
        name: subprocess.Popen(
            [sys.executable, str(REPO / "tasks" / name), *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for name, (argv, _) in runs.items()
    }
    for name, proc in procs.items():
        stderr = proc.communicate(timeout=120)[1].decode()
        assert proc.returncode == 2, stderr[-2000:]
        lines = [line for line in stderr.splitlines() if not line.startswith("Warp CUDA warning")]
        assert len(lines) == 1 and lines[0].startswith(f"{name}: error: ") and runs[name][1] in lines[0], lines


def test_a_run_folder_names_its_newest_checkpoint(tiny_checkpoint, tmp_path):
    assert cli.policy_file(tiny_checkpoint.parent) == tiny_checkpoint
    assert cli.policy_file(tiny_checkpoint) == tiny_checkpoint
    exported = tmp_path / "exported"
    exported.mkdir()
    (exported / "policy.pt").write_bytes(b"")
    assert cli.policy_file(tmp_path) == exported / "policy.pt"
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit, match="folder without a policy"):
        cli.policy_file(empty)
