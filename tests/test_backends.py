"""Training on either simulator: Newton (MuJoCo Warp) and C MuJoCo share configuration and checkpoints."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import load_script

from cassie_warp.config import footstep_env_cfg
from cassie_warp.env import CassieFootstepEnv
from cassie_warp.policy import load_policy
from cassie_warp.rl import read_checkpoint
from cassie_warp.sim import MujocoOptions

REPO = Path(__file__).resolve().parents[1]
train = load_script("train_task", REPO / "tasks" / "train.py")
BACKENDS = ("newton", "mujoco")


def tiny_args(run_dir: Path, backend: str, **kw) -> "train.TrainArgs":
    kw.setdefault("max_iterations", 2)
    args = train.TrainArgs(backend=backend, device="cpu", num_envs=2, run_dir=run_dir, **kw)
    args.ppo.num_steps_per_env = 4
    args.ppo.num_mini_batches = 1
    args.ppo.save_interval = 1
    return args


@pytest.fixture(autouse=True)
def keep_torch_threads():
    """Training sets torch's thread count for the process; give the next test the one it had."""
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> dict[str, Path]:
    """Two iterations on each backend from the same seed; the final checkpoint of each."""
    return {b: train.main(tiny_args(tmp_path_factory.mktemp(b), b)) for b in BACKENDS}


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_iterations_run_end_to_end(trained, backend):
    checkpoint = trained[backend]
    data = read_checkpoint(checkpoint)
    assert checkpoint.name == "model_2.pt" and data["iter"] == 2
    assert all(torch.isfinite(v).all() for v in data["actor_state_dict"].values())
    config = json.loads((checkpoint.parent / "config.json").read_text())
    assert config["args"]["backend"] == backend
    rows = [json.loads(line) for line in (checkpoint.parent / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2]


@pytest.mark.parametrize("written, resumed", [("newton", "mujoco"), ("mujoco", "newton")])
def test_checkpoint_resumes_on_the_other_backend(trained, tmp_path, written, resumed):
    before = read_checkpoint(trained[written])
    new = train.main(tiny_args(tmp_path, resumed, resume=trained[written]))
    after = read_checkpoint(new)
    assert new.name == "model_4.pt" and after["iter"] == 4
    assert after["infos"]["env_step_counter"] > before["infos"]["env_step_counter"]
    key = next(k for k in before["actor_state_dict"] if "obs_normalizer" in k and "count" in k)
    assert after["actor_state_dict"][key] > before["actor_state_dict"][key]


@pytest.mark.parametrize("written", BACKENDS)
def test_a_checkpoint_acts_on_either_backend(trained, written):
    policy = load_policy(trained[written])
    for backend in BACKENDS:
        env = CassieFootstepEnv(footstep_env_cfg(play=True, num_envs=2), device="cpu", backend=backend)
        policy.reset(2)
        obs = env.get_observations()["policy"]
        for _ in range(3):
            obs, reward, _, _ = env.step(policy.act(obs))
            obs = obs["policy"]
        assert torch.isfinite(obs).all() and torch.isfinite(reward).all(), backend


def test_thread_count_changes_speed_not_trajectories():
    # Each world is stepped whole by one thread, so the pool's size cannot change any result.
    runs = []
    for threads in (1, 2):
        env = CassieFootstepEnv(footstep_env_cfg(num_envs=3), backend="mujoco", options=MujocoOptions(threads=threads))
        assert env.sim.batch.nthread == threads
        gen = torch.Generator().manual_seed(0)
        obs = []
        for _ in range(5):
            obs.append(env.step(torch.randn(3, env.num_actions, generator=gen))[0]["critic"].numpy().copy())
        runs.append(np.stack(obs))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_thread_count_changes_speed_not_the_first_iteration(tmp_path):
    states = []
    for threads in (1, 2):
        args = tiny_args(tmp_path / str(threads), "mujoco", threads=threads, torch_threads=threads, max_iterations=1)
        checkpoint = train.main(args)
        states.append(read_checkpoint(checkpoint)["actor_state_dict"])
    # The rollout is bit-identical (test above); torch may split the update's sums per thread
    # count, which moves weights by a few float32 ulps on some CPUs and by nothing on others.
    for key, value in states[0].items():
        torch.testing.assert_close(states[1][key], value, rtol=1e-6, atol=1e-7, msg=key)


def test_without_cuda_the_cpu_backend_is_chosen_and_said(capsys):
    args = train.TrainArgs()
    train.resolve_backend(args, cuda_available=False, rank=0)
    assert args.backend == "mujoco"
    line = capsys.readouterr().out.strip()
    assert "no CUDA device" in line and "--backend mujoco" in line and "\n" not in line
    args = train.TrainArgs()
    train.resolve_backend(args, cuda_available=True, rank=0)
    assert args.backend == "newton"


@pytest.mark.parametrize(
    "kw, cuda, match",
    [
        ({"backend": "mujoco", "device": "cuda:0"}, True, "runs on the CPU"),
        ({"backend": "newton", "device": "cuda:0"}, False, "no CUDA device"),
        ({"device": "cuda:0"}, False, "no CUDA device"),
        ({"backend": "mujoco", "threads": -1}, False, "--threads"),
        ({"backend": "mujoco", "torch_threads": -1}, False, "--torch-threads"),
    ],
)
def test_combinations_that_cannot_run_are_refused(kw, cuda, match):
    with pytest.raises(SystemExit, match=match):
        train.resolve_backend(train.TrainArgs(**kw), cuda_available=cuda, rank=0)
