"""Training end to end on CPU: checkpoints, exact resume, export, and refusing bad checkpoints."""

import json
from pathlib import Path

import pytest
import torch
from helpers import load_script

from cassie_warp.policy import load_policy
from cassie_warp.rl import CheckpointError, PPOCfg, check_compatible, interface_signature, read_checkpoint

REPO = Path(__file__).resolve().parents[1]
train = load_script("train_task", REPO / "tasks" / "train.py")


def tiny_args(run_dir: Path, **kw) -> "train.TrainArgs":
    args = train.TrainArgs(device="cpu", num_envs=2, max_iterations=2, run_dir=run_dir, **kw)
    args.ppo.num_steps_per_env = 4
    args.ppo.num_mini_batches = 2
    args.ppo.save_interval = 1
    return args


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    checkpoint = train.main(tiny_args(run_dir))
    return run_dir, checkpoint


def test_training_writes_checkpoint_config_metrics(trained):
    run_dir, checkpoint = trained
    assert checkpoint.is_file() and checkpoint.name == "model_2.pt"
    data = read_checkpoint(checkpoint)
    assert data["iter"] == 2
    first = read_checkpoint(run_dir / "model_1.pt")
    changed = [k for k, v in data["actor_state_dict"].items() if not torch.equal(v, first["actor_state_dict"][k])]
    assert any("rnn" in k for k in changed)  # the second update moved the weights (finite losses)
    assert all(torch.isfinite(v).all() for v in data["actor_state_dict"].values())
    assert data["infos"]["interface"]["num_policy_obs"] == 42
    config = json.loads((run_dir / "config.json").read_text())
    assert config["env"]["num_envs"] == 2 and config["ppo"]["rnn_num_layers"] == 2
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2]
    assert all("step_error_m" in r and "fall_rate" in r for r in rows)
    assert (run_dir / "exported" / "policy.pt").is_file() and (run_dir / "exported" / "policy.onnx").is_file()


def test_resume_continues_the_iteration_count(trained, tmp_path):
    run_dir, checkpoint = trained
    before = read_checkpoint(checkpoint)
    new = train.main(tiny_args(tmp_path, resume=checkpoint))
    after = read_checkpoint(new)
    assert new.name == "model_4.pt" and after["iter"] == 4
    # The normaliser and optimizer state travelled with the checkpoint and kept evolving.
    key = next(k for k in before["actor_state_dict"] if "obs_normalizer" in k and "count" in k)
    assert after["actor_state_dict"][key] > before["actor_state_dict"][key]
    assert after["optimizer_state_dict"]["state"]


def test_exported_policies_match_the_checkpoint(trained):
    run_dir, checkpoint = trained
    obs = torch.randn(20, 2, 42) * 2.0
    reference = None
    for path in (checkpoint, run_dir / "exported" / "policy.pt", run_dir / "exported" / "policy.onnx"):
        policy = load_policy(path)
        policy.reset(2)
        actions = torch.stack([policy.act(o) for o in obs])
        if reference is None:
            reference = actions
        else:
            assert torch.allclose(actions, reference, atol=1e-5), path
    # The TorchScript module carries its own LSTM state for one robot.
    module = torch.jit.load(str(run_dir / "exported" / "policy.pt"))
    module.reset()
    single = torch.stack([module(o[:1]) for o in obs])[:, 0]
    assert torch.allclose(single, reference[:, 0], atol=1e-5)
    # The hidden state matters: the same observation twice gives different actions.
    assert not torch.allclose(reference[0], reference[1])


def test_bad_checkpoints_are_refused(trained, tmp_path):
    _, checkpoint = trained
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(checkpoint.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="cannot read"):
        read_checkpoint(corrupt)
    data = read_checkpoint(checkpoint)
    other = PPOCfg(rnn_hidden_dim=64)
    with pytest.raises(CheckpointError, match="rnn_hidden_dim"):
        check_compatible(data, interface_signature(other), checkpoint)
    with pytest.raises(SystemExit, match="does not match"):
        args = tiny_args(tmp_path, resume=checkpoint)
        args.ppo.rnn_hidden_dim = 64
        train.main(args)
    with pytest.raises(CheckpointError):
        load_policy(corrupt)


def test_too_few_worlds_for_the_mini_batches_is_refused(tmp_path):
    args = tiny_args(tmp_path)
    args.ppo.num_mini_batches = 4
    with pytest.raises(SystemExit, match="num-mini-batches"):
        train.main(args)


def test_resume_auto_continues_the_newest_checkpoint(trained, tmp_path):
    import shutil

    run_dir, _ = trained
    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    new = train.main(tiny_args(copy, resume=Path("auto")))
    assert new.name == "model_4.pt" and read_checkpoint(new)["iter"] == 4
    fresh = train.main(tiny_args(tmp_path / "empty", resume=Path("auto")))
    assert fresh.name == "model_2.pt"
    with pytest.raises(SystemExit, match="needs --run-dir"):
        args = tiny_args(tmp_path)
        args.run_dir, args.resume = None, Path("auto")
        train.main(args)


def test_snapshot_keeps_one_resumable_checkpoint_with_progress(trained, tmp_path):
    snapshot_run = load_script("snapshot_run", REPO / "tools" / "snapshot_run.py")
    run_dir, checkpoint = trained
    dest = snapshot_run.snapshot(run_dir, "tiny", dest_root=tmp_path)
    dest = snapshot_run.snapshot(run_dir, "tiny", dest_root=tmp_path)  # replaces, never accumulates
    assert sorted(p.name for p in dest.iterdir()) == ["model.pt", "progress.json"]
    progress = json.loads((dest / "progress.json").read_text())
    assert progress["iteration"] == 2 and progress["samples"] == 2 * 4 * 2
    assert progress["wall_clock_s"] > 0 and progress["latest_metrics"]["iteration"] == 2
    resumed = train.main(tiny_args(tmp_path / "next", resume=dest / "model.pt"))
    assert read_checkpoint(resumed)["iter"] == 4
    assert read_checkpoint(resumed)["infos"]["wall_clock_s"] > progress["wall_clock_s"]
    # A chosen iteration instead of the newest; one the run never wrote is refused.
    first = snapshot_run.snapshot(run_dir, "first", dest_root=tmp_path, iteration=1)
    kept = json.loads((first / "progress.json").read_text())
    assert kept["iteration"] == read_checkpoint(first / "model.pt")["iter"] == 1 and kept["seeded_from"] is None
    with pytest.raises(CheckpointError, match="no model_7.pt"):
        snapshot_run.snapshot(run_dir, "x", dest_root=tmp_path, iteration=7)


class FakeEnv:
    def __init__(self):
        self.caps = []

    def set_command_length_max(self, length, band=None):
        self.caps.append(length)


@pytest.mark.parametrize(
    "near_error, near_count, fall_rate, raised",
    [
        (0.15, 100, 0.1, True),
        (0.25, 100, 0.1, False),
        (float("nan"), 0, 0.1, False),
        (0.15, 10, 0.1, False),
        (0.15, 100, 0.5, False),
    ],
)
def test_curriculum_gates_on_the_commands_near_the_cap(near_error, near_count, fall_rate, raised):
    from cassie_warp.rl import CommandCurriculum, CurriculumCfg

    env = FakeEnv()
    cur = CommandCurriculum(CurriculumCfg(enabled=True, start_length=0.3, increment=0.05), env, 0.8)
    # The mean over all lengths is good in every case: only the near-cap evidence decides.
    stats = {"fall_rate": fall_rate, "step_error_mean": 0.05}
    cur.update({**stats, "near_cap_step_error_mean": near_error, "near_cap_touchdowns": near_count})
    assert cur.length == pytest.approx(0.35 if raised else 0.3)


def test_without_a_curriculum_a_resumed_run_trains_every_length(tmp_path):
    """A checkpoint of a curriculum run (cap 0.3 m) resumed without one samples the whole range."""
    from cassie_warp.rl import CurriculumCfg

    args = tiny_args(tmp_path / "capped")
    args.curriculum = CurriculumCfg(enabled=True)
    capped = train.main(args)
    assert read_checkpoint(capped)["infos"]["command_length_max"] == pytest.approx(0.3)
    free = train.main(tiny_args(tmp_path / "free", resume=capped))
    assert read_checkpoint(free)["infos"]["command_length_max"] == pytest.approx(0.8)


def test_a_resume_at_another_world_count_counts_the_samples_collected(trained, tmp_path):
    """2 iterations at 2 worlds, then 2 at 4: 2*4*2 + 2*4*4 samples, not iterations x today's worlds."""
    _, checkpoint = trained
    assert read_checkpoint(checkpoint)["infos"]["samples"] == 16
    args = tiny_args(tmp_path, resume=checkpoint)
    args.num_envs = 4
    new = train.main(args)
    assert read_checkpoint(new)["infos"]["samples"] == 16 + 32
    rows = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["samples"] for r in rows] == [32, 48]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["samples"] == 48 and summary["samples_this_invocation"] == 32
    assert read_checkpoint(new)["infos"]["run_settings"]["num_envs"] == 4


def test_a_resumed_run_keeps_its_settings_unless_told(trained, tmp_path, capsys):
    _, checkpoint = trained
    base = ["--resume", str(checkpoint), "--run-dir", str(tmp_path), "--device", "cpu", "--max-iterations", "1"]
    kept = train.parse_args(base)
    assert kept.num_envs == 2 and kept.ppo.num_steps_per_env == 4 and kept.ppo.num_mini_batches == 2
    assert kept.ppo.save_interval == 1 and kept.resume == checkpoint
    changed = train.parse_args([*base, "--num-envs", "4", "--ppo.learning-rate", "1e-4"])
    assert changed.num_envs == 4 and changed.ppo.learning_rate == 1e-4 and changed.ppo.num_steps_per_env == 4
    capsys.readouterr()
    train.main(changed)
    out = capsys.readouterr().out
    assert "num_envs: 2 -> 4" in out and "ppo.learning_rate: 0.0005 -> 0.0001" in out
    assert "num_steps_per_env" not in out


@pytest.mark.parametrize("flag, instead", [("--env.num-envs", "--num-envs"), ("--env.seed", "--seed")])
def test_one_option_per_setting(flag, instead):
    with pytest.raises(SystemExit, match=instead):
        train.parse_args([flag, "3"])


SNAPSHOT = REPO / "assets" / "policies" / "wip" / "base_gpu" / "model.pt"


@pytest.mark.skipif(not SNAPSHOT.is_file(), reason="no committed base snapshot")
def test_the_committed_snapshot_still_resumes_and_acts(tmp_path):
    """The committed snapshot: its settings, its sample count (the one its progress.json states)
    and its policy are usable as they are on both backends."""
    from cassie_warp.env import CassieFootstepEnv
    from cassie_warp.config import footstep_env_cfg

    args = train.parse_args(["--resume", str(SNAPSHOT), "--run-dir", str(tmp_path), "--device", "cpu"])
    assert args.num_envs == 4096 and args.env.sim.physics_dt == pytest.approx(0.00125)
    progress = json.loads((SNAPSHOT.parent / "progress.json").read_text())
    assert read_checkpoint(SNAPSHOT)["infos"]["samples"] == progress["samples"] > 75_000_000
    policy = load_policy(SNAPSHOT)
    for backend in ("newton", "mujoco"):
        env = CassieFootstepEnv(footstep_env_cfg(play=True, num_envs=2), device="cpu", backend=backend)
        policy.reset(2)
        obs = env.get_observations()["policy"]
        for _ in range(2):
            obs = env.step(policy.act(obs))[0]["policy"]
        assert torch.isfinite(obs).all(), backend
