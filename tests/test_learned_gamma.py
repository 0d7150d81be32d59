"""The learned-gamma variant: pinned to gamma = 1 it is the paper's task with fixed gamma; it trains,
exports and evaluates end to end; checkpoints of the other task are refused."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import load_script

from cassie_warp import cli
from cassie_warp.config import footstep_env_cfg
from cassie_warp.evaluation import experiments as ex
from cassie_warp.evaluation.context import Context
from cassie_warp.evaluation.report import write_report
from cassie_warp.evaluation.runner import EvalSettings
from cassie_warp.kernels.commands import unsquash
from cassie_warp.rl import read_checkpoint
from cassie_warp.env import CassieFootstepEnv

REPO = Path(__file__).resolve().parents[1]
train = load_script("train_task", REPO / "tasks" / "train.py")


def rollout(cfg, clock_actions: list[float], steps: int = 40) -> list[dict]:
    env = CassieFootstepEnv(cfg, backend="mujoco")
    g = torch.Generator().manual_seed(0)
    rows = []
    for _ in range(steps):
        a = 0.3 * torch.randn(cfg.num_envs, 10, generator=g)
        a = torch.cat([a, torch.tensor(clock_actions).expand(cfg.num_envs, -1)], dim=1)
        obs, reward, dones, _ = env.step(a)
        b = env.buf
        rows.append(
            {
                "obs": obs["policy"].numpy().copy(),
                "critic": obs["critic"].numpy().copy(),
                "reward": reward.numpy().copy(),
                "dones": dones.numpy().copy(),
                "qpos": env.sim.qpos.numpy().copy(),
                "phase": b.phase.numpy().copy(),
                "ratio": b.swing_ratio.numpy().copy(),
                "touchdown": b.touchdown.numpy().copy(),
                "step_error": b.step_error.numpy().copy(),
                "target": b.target.numpy().copy(),
            }
        )
    return rows


@pytest.mark.parametrize("learn_ratio, mode", [(False, "train"), (True, "random_increment")])
def test_pinned_to_gamma_one_reproduces_the_fixed_gamma_task(learn_ratio, mode):
    def cfg(learned: bool):
        c = footstep_env_cfg(play=True, num_envs=2, learned_gamma=learned)
        c.commands.gamma_mode = "learned" if learned else "fixed"
        c.commands.learn_swing_ratio = learned and learn_ratio
        c.commands.mode = mode
        c.clock.cycle_steps = 8.0  # many touchdowns in few steps
        return c

    lo, hi = cfg(True).commands.gamma
    # gamma = 1 inside the range; the fixed swing ratio 0.45 is the range's bottom, which a
    # saturated action reaches exactly.
    pinned = [unsquash(1.0, lo, hi)] + ([-20.0] if learn_ratio else [])
    base, variant = rollout(cfg(False), []), rollout(cfg(True), pinned)
    assert sum(r["touchdown"].sum() for r in base) >= 16
    for a, b in zip(base, variant):
        for k in ("touchdown", "dones", "qpos", "ratio"):
            assert np.array_equal(a[k], b[k]), k
        for k in ("obs", "critic", "reward", "phase", "step_error", "target"):
            assert np.allclose(a[k], b[k], atol=1e-5), k


def test_the_step_reward_is_paid_per_time_not_per_touchdown():
    """At gamma 1.25 touchdowns come 1.25 times as often; each pays 1/1.25 of the step reward, and
    every other term is untouched (the same rollout with the division switched off)."""

    def cfg(per_time: bool):
        c = footstep_env_cfg(play=True, num_envs=2, learned_gamma=True)
        c.rewards.step_per_time = per_time
        c.clock.cycle_steps = 8.0
        return c

    lo, hi = cfg(True).commands.gamma
    fast = [unsquash(1.25, lo, hi)]
    per_time, per_touchdown = rollout(cfg(True), fast), rollout(cfg(False), fast)
    assert sum(r["touchdown"].sum() for r in per_time) >= 16
    weight, scale = cfg(True).rewards.step, cfg(True).rewards.step_error_scale
    for a, b in zip(per_time, per_touchdown):
        assert np.array_equal(a["qpos"], b["qpos"]) and np.array_equal(a["touchdown"], b["touchdown"])
        step = weight * (a["touchdown"] * np.exp(-scale * a["step_error"])).sum(axis=1)
        assert np.allclose(b["reward"] - a["reward"], step * (1.0 - 1.0 / 1.25), atol=1e-5)
    # The paper's rules are not the policy's choice: the switch leaves their reward alone.
    rule = footstep_env_cfg(play=True, num_envs=2)
    assert rule.rewards.step_per_time and rule.commands.gamma_mode != "learned"
    from cassie_warp.params import reward_params

    assert reward_params(rule, 20).step_per_time == 0 and reward_params(cfg(True), 20).step_per_time == 1


def test_actions_and_rules_of_the_other_task_are_refused():
    base = CassieFootstepEnv(footstep_env_cfg(play=True, num_envs=2), backend="mujoco")
    variant = CassieFootstepEnv(footstep_env_cfg(play=True, num_envs=2, learned_gamma=True), backend="mujoco")
    assert (base.num_actions, variant.num_actions) == (10, 11)
    with pytest.raises(ValueError, match="takes 11"):
        variant.step(torch.zeros(2, 10))
    with pytest.raises(ValueError, match="gamma mode learned needs"):
        base.set_command_rules(["learned", "fixed"], [(0.3, 0.0)] * 2)
    cfg = footstep_env_cfg()
    cfg.commands.learn_swing_ratio = True
    with pytest.raises(ValueError, match="learn_swing_ratio"):
        cfg.validate()


def tiny_args(run_dir: Path, learned: bool = True, **kw) -> "train.TrainArgs":
    args = train.TrainArgs(device="cpu", num_envs=2, run_dir=run_dir, **{"max_iterations": 2, **kw})
    args.env = footstep_env_cfg(learned_gamma=learned)
    args.ppo.num_steps_per_env = 4
    args.ppo.num_mini_batches = 2
    args.ppo.save_interval = 1
    return args


@pytest.fixture(scope="module")
def learned_checkpoint(tmp_path_factory) -> Path:
    return train.main(tiny_args(tmp_path_factory.mktemp("learned_run")))


def test_the_cli_override_selects_the_variant():
    import tyro

    args = tyro.cli(train.TrainArgs, args=["--env.commands.gamma-mode", "learned"])
    assert args.env.commands.clock_actions == 1 and args.env.num_actions == 11
    args = tyro.cli(train.TrainArgs, args=["--env.commands.gamma-mode", "learned", "--env.commands.learn-swing-ratio"])
    assert args.env.num_actions == 12


def test_training_records_and_exports_the_extra_action(learned_checkpoint, tmp_path):
    data = read_checkpoint(learned_checkpoint)
    assert data["iter"] == 2 and data["infos"]["interface"]["num_actions"] == 11
    exported = learned_checkpoint.parent / "exported"
    obs = torch.randn(6, 3, 42)
    reference = None
    for path in (learned_checkpoint, exported / "policy.pt", exported / "policy.onnx"):
        policy = cli.load_policy(path)
        assert policy.num_actions == 11
        policy.reset(3)
        actions = torch.stack([policy.act(o) for o in obs])
        assert actions.shape == (6, 3, 11)
        reference = actions if reference is None else reference
        assert torch.allclose(actions, reference, atol=1e-5), path
    # A variant run resumes from its own checkpoint.
    resumed = train.main(tiny_args(tmp_path, resume=learned_checkpoint, max_iterations=1))
    assert read_checkpoint(resumed)["iter"] == 3


def test_checkpoints_of_the_other_task_are_refused(learned_checkpoint, tiny_checkpoint, tmp_path):
    with pytest.raises(SystemExit, match="num_actions: checkpoint 10 vs env/network 11"):
        train.main(tiny_args(tmp_path / "a", resume=tiny_checkpoint))
    with pytest.raises(SystemExit, match="num_actions: checkpoint 11 vs env/network 10"):
        train.main(tiny_args(tmp_path / "b", learned=False, resume=learned_checkpoint))


def test_a_base_policy_seeds_the_variant(tiny_checkpoint, tmp_path):
    """Seeded from a 10-action checkpoint, the variant acts as the base policy does, with gamma's
    action at 0; its counts carry on and every later checkpoint names the seed."""
    from cassie_warp.rl import CassieRunner, PPOCfg

    cfg = footstep_env_cfg(learned_gamma=True, num_envs=2)
    runner = CassieRunner(CassieFootstepEnv(cfg, backend="mujoco"), PPOCfg(), log_dir=None, device="cpu")
    runner.init_from(str(tiny_checkpoint))
    # The runner names it model_<iteration + 1>.pt, after the iteration a learn() would complete.
    runner.save(str(tmp_path / "model.pt"))
    base, variant = cli.load_policy(tiny_checkpoint), cli.load_policy(tmp_path / "model_2.pt")
    assert variant.num_actions == 11
    base.reset(3)
    variant.reset(3)
    for obs in torch.randn(4, 3, 42):
        a, b = base.act(obs), variant.act(obs)
        assert torch.allclose(b[:, :10], a, atol=1e-6) and not b[:, 10].any()
    infos = read_checkpoint(tmp_path / "model_2.pt")["infos"]
    assert infos["seeded_from"] == {"checkpoint": str(tiny_checkpoint), "iteration": 1, "num_actions": 10}
    assert infos["samples"] == read_checkpoint(tiny_checkpoint)["infos"]["samples"]


def test_one_command_seeds_a_run_then_continues_it(tiny_checkpoint, tmp_path, capsys):
    argv = ["--init-from", str(tiny_checkpoint), "--resume", "auto", "--run-dir", str(tmp_path)]
    argv += ["--device", "cpu", "--env.commands.gamma-mode", "learned", "--max-iterations", "1"]
    first = train.main(train.parse_args(argv))
    out = capsys.readouterr().out
    assert "optimizer fresh" in out and "gamma 1." in out
    # The chosen step frequencies are logged: within the variant's range, and spread by the noise.
    row = json.loads((tmp_path / "metrics.jsonl").read_text().splitlines()[-1])
    assert 0.9 <= row["gamma_mean"] <= 1.3 and 0.0 < row["gamma_std"] < 0.2
    assert first.name == "model_2.pt" and read_checkpoint(first)["infos"]["interface"]["num_actions"] == 11
    second = train.main(train.parse_args(argv))
    assert "not used: the run continues from" in capsys.readouterr().out
    data = read_checkpoint(second)
    assert data["iter"] == 3 and data["infos"]["seeded_from"]["checkpoint"] == str(tiny_checkpoint)


def test_seeds_that_cannot_start_the_run_are_refused(learned_checkpoint, tiny_checkpoint, tmp_path):
    with pytest.raises(SystemExit, match="has 11 actions, this environment 10"):
        train.main(tiny_args(tmp_path / "a", learned=False, init_from=learned_checkpoint))
    with pytest.raises(SystemExit, match="--init-from starts a new run and --resume continues one"):
        train.main(tiny_args(tmp_path / "b", init_from=tiny_checkpoint, resume=tiny_checkpoint))
    with pytest.raises(SystemExit, match="--init-from: checkpoint not found"):
        train.main(tiny_args(tmp_path / "c", init_from=tmp_path / "none.pt"))


def test_random_commands_add_the_learned_row_and_the_gamma_plot(learned_checkpoint, tmp_path):
    settings = EvalSettings(device="cpu", test_stand=True, cycle_steps=8.0, sync_every=16)
    ctx = Context(settings, learned_checkpoint, tmp_path)
    assert ctx.settings.clock_actions == 1
    cfg = ex.RandomCfg(gamma_modes=("fixed", "heuristic"), ranges=(3,), worlds=2, footsteps=4, settle=1)
    data = ex.run_random(ctx, cfg)
    assert [t["gamma_mode"] for t in data["tests"]] == ["fixed", "heuristic", "learned"]
    assert data["tests"][2]["worlds"] == [4, 5] and data["tests"][2]["stats"]["n"] == 8
    gamma = np.asarray(data["tests"][2]["touchdowns"]["gamma"])
    lo, hi = footstep_env_cfg().commands.gamma
    assert gamma.min() >= lo and gamma.max() <= hi
    assert np.allclose(data["tests"][0]["touchdowns"]["gamma"], 1.0)  # the rule overrides the policy
    assert (tmp_path / "random_gamma.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    choices = ex.chosen_gamma(ex.Touchdowns(**{k: np.asarray(v) for k, v in data["tests"][2]["touchdowns"].items()}))
    assert len(choices["gamma"]) == 2 * (4 - 1)  # consecutive touchdown pairs of each world
    text = write_report(tmp_path).read_text()
    assert "| Learned γ (ours) |" in text and "Learned γ vs Heuristic" in text and "(random_gamma.png)" in text


def test_sim2sim_walks_a_learned_gamma_policy_in_both_simulators(learned_checkpoint, tmp_path):
    sim2sim = load_script("sim2sim_tool", REPO / "tools" / "sim2sim.py")
    out = tmp_path / "report"
    argv = ["--policy", str(learned_checkpoint), "--out", str(out), "--duration", "1", "--warmup", "0"]
    argv += ["--tests", "constant", "--constant", "0.3:0", "--newton-device", "cpu", "--newton-physics", "training"]
    argv += ["--max-fall-rate", "1", "--max-gap", "1", "--max-push-fall-gap", "1"]
    # Every check passes; one second of one command is not the full gate.
    assert sim2sim.main(argv) == sim2sim.INCOMPLETE
    report = json.loads(out.with_suffix(".json").read_text())
    assert set(report["newton"]) == set(report["mujoco"]) == {"constant"}


LEARNED_POLICY = REPO / "assets" / "policies" / "learned_gamma.pt"


@pytest.mark.skipif(not LEARNED_POLICY.is_file(), reason="no committed learned-gamma policy")
def test_the_committed_learned_gamma_policy_resumes_in_the_variant_and_acts(tmp_path):
    args = train.parse_args(["--resume", str(LEARNED_POLICY), "--run-dir", str(tmp_path), "--device", "cpu"])
    assert args.env.commands.gamma_mode == "learned" and args.env.num_actions == 11
    assert args.env.rewards.step_per_time
    record = json.loads(LEARNED_POLICY.with_suffix(".json").read_text())
    data = read_checkpoint(LEARNED_POLICY)
    assert data["infos"]["seeded_from"]["num_actions"] == 10 and record["iteration"] == data["iter"]
    policy = cli.load_policy(LEARNED_POLICY)
    env = CassieFootstepEnv(footstep_env_cfg(play=True, num_envs=2, learned_gamma=True), backend="mujoco")
    policy.reset(2)
    obs = env.get_observations()["policy"]
    for _ in range(3):
        actions = policy.act(obs)
        assert actions.shape == (2, 11)
        obs = env.step(actions)[0]["policy"]
    assert torch.isfinite(obs).all()
    lo, hi = env.cfg.commands.gamma
    assert np.all((env.buf.gamma.numpy() >= lo) & (env.buf.gamma.numpy() <= hi))
