"""PPO set-up on rsl-rl: the training configuration, a runner with atomic checkpoints that refuses
checkpoints of another interface, per-iteration progress, and policy export."""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import onnx
import torch
from rsl_rl.models import RNNModel
from rsl_rl.runners import OnPolicyRunner

from cassie_warp import jsonio, robot, run_settings
from cassie_warp.learner import ProgressLogger, SyncFreeRNNModel
from cassie_warp.warm_start import check_seed_interface, widen_actor_state
from cassie_warp.kernels.observations import NUM_CRITIC_OBS, NUM_POLICY_OBS


@dataclass
class PPOCfg:
    """PPO hyper-parameters (the paper's lr, epochs and KL target; batch sizes for thousands of worlds)."""

    num_steps_per_env: int = 32
    """Policy steps per world per iteration (also the LSTM's truncated back-propagation window)."""
    learning_rate: float = 5e-4
    """Adam learning rate (the paper's), adapted to the KL target when ``schedule`` is adaptive."""
    schedule: str = "adaptive"
    """adaptive (lr follows the KL target) or fixed."""
    desired_kl: float = 0.02
    """KL divergence target between successive policies (the paper stops its epochs at 0.02)."""
    num_learning_epochs: int = 5
    """Passes over each iteration's samples."""
    num_mini_batches: int = 4
    """Mini-batches per epoch."""
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.002
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    rnn_hidden_dim: int = 128
    """LSTM units per layer (the paper: 128)."""
    rnn_num_layers: int = 2
    """LSTM layers (the paper: 2)."""
    head_hidden_dims: tuple[int, ...] = (128,)
    """MLP after the LSTM, before the output layer."""
    init_noise_std: float = 0.5
    """Initial standard deviation of the Gaussian policy (in action units)."""
    save_interval: int = 50
    """Write a checkpoint every this many iterations (and at the end)."""
    sync_free_collection: bool = True
    """Collect without waiting on the GPU each step (masked recurrent resets, episode records kept
    on the device); the same numbers as rsl-rl's own bookkeeping, which False selects."""

    def validate(self) -> None:
        for name in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches", "rnn_hidden_dim", "rnn_num_layers", "save_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"ppo.{name} must be at least 1, got {getattr(self, name)}")
        for name in ("learning_rate", "desired_kl", "clip_param", "init_noise_std", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ppo.{name} must be positive, got {getattr(self, name)}")
        if self.schedule not in ("adaptive", "fixed"):
            raise ValueError(f"ppo.schedule must be adaptive or fixed, got {self.schedule!r}")
        if not (0 < self.gamma <= 1 and 0 < self.lam <= 1):
            raise ValueError("ppo.gamma and ppo.lam must be in (0, 1]")


@dataclass
class CurriculumCfg:
    """Grow the longest training command as the policy masters the longest ones it has now.

    The paper trains without it (``--curriculum.enabled False``)."""

    enabled: bool = False
    """Start with short steps; without it (the paper's way, and the default) every length of the
    range is trained from the start. On the CPU the gate held the cap at 0.3 m for 1300
    iterations (the error near the cap stayed ~0.25 m), while the paper's tests ask for steps of
    up to 0.6 m (docs/RESULTS.md)."""
    start_length: float = 0.3
    """Initial cap on the command length L [m]."""
    increment: float = 0.05
    """Raise of the cap after an iteration that meets both criteria [m]."""
    band: float = 0.1
    """Touchdowns of commands within this of the cap [m] are the evidence: the mean over all lengths
    would be dominated by short steps and hide how the longest ones go."""
    min_touchdowns: int = 50
    """An iteration with fewer touchdowns near the cap leaves the cap where it is."""
    max_fall_rate: float = 0.2
    """Raise the cap only while episodes end in a fall less often than this."""
    max_step_error: float = 0.2
    """... and while the mean step error near the cap is below this [m]."""

    def validate(self) -> None:
        if self.start_length < 0 or self.increment <= 0 or self.band <= 0:
            raise ValueError("curriculum.start_length must be >= 0, curriculum.increment and band positive")
        if self.min_touchdowns < 1:
            raise ValueError("curriculum.min_touchdowns must be at least 1")


class CommandCurriculum:
    def __init__(self, cfg: CurriculumCfg, env, length_max: float, start: float | None = None):
        self.cfg, self.env, self.length_max = cfg, env, length_max
        self.length = length_max if not cfg.enabled else min(length_max, cfg.start_length if start is None else start)
        env.set_command_length_max(self.length, cfg.band)

    def update(self, stats: dict) -> None:
        """Raise the cap after an iteration that fell rarely and stepped accurately near the cap;
        an iteration without evidence (NaN: no touchdowns, or too few near the cap) changes nothing."""
        fall, err = stats["fall_rate"], stats["near_cap_step_error_mean"]
        enough = stats["near_cap_touchdowns"] >= self.cfg.min_touchdowns
        good = enough and math.isfinite(fall) and fall < self.cfg.max_fall_rate and math.isfinite(err)
        if self.cfg.enabled and good and err < self.cfg.max_step_error and self.length < self.length_max:
            self.length = min(self.length_max, self.length + self.cfg.increment)
            self.env.set_command_length_max(self.length)


def _model_cfg(cfg: PPOCfg, stochastic: bool) -> dict:
    model = {
        "class_name": SyncFreeRNNModel if cfg.sync_free_collection else RNNModel,
        "rnn_type": "lstm",
        "rnn_hidden_dim": cfg.rnn_hidden_dim,
        "rnn_num_layers": cfg.rnn_num_layers,
        "hidden_dims": list(cfg.head_hidden_dims),
        "activation": "elu",
        "obs_normalization": True,
    }
    if stochastic:
        model["distribution_cfg"] = {"class_name": "GaussianDistribution", "init_std": cfg.init_noise_std, "std_type": "log"}
    return model


def rsl_rl_cfg(cfg: PPOCfg) -> dict:
    """The rsl-rl runner configuration: separate recurrent actor and critic."""
    cfg.validate()
    return {
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        # The environment resets non-finite worlds itself; checking here would sync every step.
        "check_for_nan": False,
        "actor": _model_cfg(cfg, stochastic=True),
        "critic": _model_cfg(cfg, stochastic=False),
        "algorithm": {
            "class_name": "PPO",
            "learning_rate": cfg.learning_rate,
            "schedule": cfg.schedule,
            "desired_kl": cfg.desired_kl,
            "num_learning_epochs": cfg.num_learning_epochs,
            "num_mini_batches": cfg.num_mini_batches,
            "clip_param": cfg.clip_param,
            "gamma": cfg.gamma,
            "lam": cfg.lam,
            "entropy_coef": cfg.entropy_coef,
            "value_loss_coef": cfg.value_loss_coef,
            "max_grad_norm": cfg.max_grad_norm,
        },
    }


def interface_signature(cfg: PPOCfg, num_actions: int = robot.NU) -> dict:
    """What a checkpoint must agree on with the environment and network to be loaded;
    ``num_actions`` is the environment's (``EnvCfg.num_actions``: 10, or more with learned gamma)."""
    return {
        "num_policy_obs": int(NUM_POLICY_OBS),
        "num_critic_obs": int(NUM_CRITIC_OBS),
        "num_actions": int(num_actions),
        "rnn_hidden_dim": cfg.rnn_hidden_dim,
        "rnn_num_layers": cfg.rnn_num_layers,
        "head_hidden_dims": list(cfg.head_hidden_dims),
    }


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used: unreadable, or made for another interface."""


def read_checkpoint(path: str | os.PathLike) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        data = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as exc:  # torch raises several types for truncated or foreign files
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc
    if not isinstance(data, dict) or "actor_state_dict" not in data:
        raise CheckpointError(f"{path} is not a training checkpoint (no actor_state_dict)")
    return data


def check_compatible(data: dict, expected: dict, path: str | os.PathLike) -> None:
    found = (data.get("infos") or {}).get("interface")
    if found is None:
        raise CheckpointError(f"{path} records no interface; it was not written by this project's trainer")
    diffs = {k: (found.get(k), v) for k, v in expected.items() if found.get(k) != v}
    if diffs:
        detail = ", ".join(f"{k}: checkpoint {a} vs env/network {b}" for k, (a, b) in diffs.items())
        if "num_actions" in diffs:
            detail += (
                f"; {robot.NU} actions is the paper's task, more is the learned-gamma variant "
                "(--env.commands.gamma-mode learned, docs/learned_gamma.md)"
            )
        raise CheckpointError(f"checkpoint {path} does not match this environment/network ({detail})")


def newest_checkpoint(run_dir: str | os.PathLike) -> Path | None:
    """The ``model_<iteration>.pt`` of ``run_dir`` with the highest iteration, or None."""
    found = []
    for path in Path(run_dir).glob("model_*.pt"):
        stem = path.stem.removeprefix("model_")
        if stem.isdigit():
            found.append((int(stem), path))
    return max(found)[1] if found else None


def atomic_write_bytes(path: str | os.PathLike, write) -> None:
    """Write through a temporary file in the same folder, then rename: a crash leaves the old file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_savez(path: str | os.PathLike, **arrays) -> None:
    """``numpy.savez_compressed`` of ``arrays`` to ``path`` through ``atomic_write_bytes``."""
    import numpy as np

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    atomic_write_bytes(path, write)


def load_tagged_npz(path: str | os.PathLike, fmt: str, what: str, made_by: str) -> dict:
    """The arrays of an ``.npz`` whose ``format`` entry is ``fmt``, read into memory; a missing
    file or another format is a clear error naming ``what`` it should be and ``made_by``."""
    import numpy as np

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path} ({made_by})")
    with np.load(path) as z:
        if "format" not in z.files or str(z["format"]) != fmt:
            raise ValueError(f"{path} is not a {what} ({fmt})")
        return {k: z[k] for k in z.files}


def atomic_write_json(path: str | os.PathLike, obj) -> None:
    text = jsonio.dumps(obj, indent=2)
    atomic_write_bytes(path, lambda tmp: Path(tmp).write_text(text))


class CassieRunner(OnPolicyRunner):
    """OnPolicyRunner with atomic checkpoints that record the interface and resume exactly."""

    def __init__(
        self,
        env,
        ppo_cfg: PPOCfg,
        log_dir: str | None,
        device: str,
        verbose: bool = False,
        curriculum: CurriculumCfg | None = None,
    ):
        self.ppo_cfg = ppo_cfg
        train_cfg = rsl_rl_cfg(ppo_cfg)
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        old = self.logger
        self.curriculum = CommandCurriculum(curriculum or CurriculumCfg(enabled=False), env, env.cfg.commands.step_length[1])
        self.logger = ProgressLogger(
            log_dir=log_dir,
            cfg=self.cfg,
            env_cfg=asdict(env.cfg),
            num_envs=env.num_envs,
            is_distributed=self.is_distributed,
            gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank,
            device=self.device,
            env=env,
            curriculum=self.curriculum,
            verbose=verbose,
            sync_free=ppo_cfg.sync_free_collection,
            learned_gamma=env.cfg.commands.gamma_mode == "learned",
        )
        self.logger.git_status_repos = old.git_status_repos
        self.run_settings = run_settings.record(env.num_envs, env.cfg, ppo_cfg, self.curriculum.cfg)
        # The checkpoint whose networks started this run (``init_from``), kept by every checkpoint.
        self.seeded_from: dict | None = None

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's multi-GPU set-up (torchrun's RANK/LOCAL_RANK/WORLD_SIZE), with gloo on CPU."""
        self.gpu_world_size = int(os.getenv("WORLD_SIZE", "1"))
        self.is_distributed = self.gpu_world_size > 1
        if not self.is_distributed or not str(self.device).startswith("cpu"):
            super()._configure_multi_gpu()
            return
        self.gpu_local_rank = int(os.getenv("LOCAL_RANK", "0"))
        self.gpu_global_rank = int(os.getenv("RANK", "0"))
        self.cfg["multi_gpu"] = {
            "global_rank": self.gpu_global_rank,
            "local_rank": self.gpu_local_rank,
            "world_size": self.gpu_world_size,
        }
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="gloo", rank=self.gpu_global_rank, world_size=self.gpu_world_size)

    def save(self, path: str, infos: dict | None = None) -> None:
        # rsl-rl names a checkpoint after its last iteration's index; the file here is named after
        # the iterations it completes, the number the progress line shows and a resume continues from.
        path = os.path.join(os.path.dirname(path), f"model_{self.current_learning_iteration + 1}.pt")
        saved = self.alg.save()
        # The number of completed iterations, so that a resumed run continues with the next one.
        saved["iter"] = self.current_learning_iteration + 1
        latest = self.logger.history[-1] if self.logger.history else None
        saved["infos"] = {
            **(infos or {}),
            "interface": interface_signature(self.ppo_cfg, self.env.num_actions),
            "env_step_counter": int(self.env.buf.step_counter.numpy()[0]),
            "ppo_cfg": asdict(self.ppo_cfg),
            "command_length_max": self.curriculum.length,
            "wall_clock_s": self.logger.wall_clock(),
            "samples": self.logger.samples(),
            "run_settings": self.run_settings,
            "latest_metrics": latest,
            "seeded_from": self.seeded_from,
        }
        atomic_write_bytes(path, lambda tmp: torch.save(saved, tmp))
        self.logger.save_model(path, self.current_learning_iteration)

    def load_checkpoint(self, path: str) -> dict:
        data = read_checkpoint(path)
        check_compatible(data, interface_signature(self.ppo_cfg, self.env.num_actions), path)
        self.alg.load(data, None, True)
        self._restore_counters(data)
        self.seeded_from = data["infos"].get("seeded_from")
        return data["infos"]

    def init_from(self, path: str) -> dict:
        """Start this run from a checkpoint's actor, critic and normalisers, with a fresh optimizer,
        also where the environment has more actions (``warm_start``). The iteration, sample and
        wall-clock counts carry on from the checkpoint's, so a lineage's totals stay whole."""
        data = read_checkpoint(path)
        expected = interface_signature(self.ppo_cfg, self.env.num_actions)
        found = check_seed_interface(data, expected, path)
        actor = self.alg.get_policy()
        try:
            state = widen_actor_state(
                data["actor_state_dict"], actor.state_dict(), int(found["num_actions"]), expected["num_actions"]
            )
        except ValueError as exc:
            raise CheckpointError(f"checkpoint {path}: {exc}") from None
        self.alg.load(
            {"actor_state_dict": state, "critic_state_dict": data["critic_state_dict"]},
            {"actor": True, "critic": True},
            True,
        )
        self._restore_counters(data)
        self.seeded_from = {
            "checkpoint": str(path),
            "iteration": int(data["iter"]),
            "num_actions": int(found["num_actions"]),
        }
        return data["infos"]

    def _restore_counters(self, data: dict) -> None:
        self.current_learning_iteration = int(data["iter"])
        counter = data["infos"].get("env_step_counter")
        if counter is not None:
            self.env.buf.step_counter.assign([counter])
        self.logger.wall_clock_offset = float(data["infos"].get("wall_clock_s", 0.0))
        self.logger.samples_offset = int(data["infos"].get("samples", 0))
        length = data["infos"].get("command_length_max")
        # Without a curriculum every length is trained, whatever cap the checkpoint's run had reached.
        if length is not None and self.curriculum.cfg.enabled:
            self.curriculum.length = length
            self.env.set_command_length_max(length)

    def export(self, out_dir: str | os.PathLike, stem: str = "policy") -> dict[str, Path]:
        """TorchScript and ONNX of the deterministic actor, its LSTM state carried inside/outside."""
        out_dir = Path(out_dir)
        jit_path, onnx_path = out_dir / f"{stem}.pt", out_dir / f"{stem}.onnx"
        with tempfile.TemporaryDirectory(dir=out_dir if out_dir.exists() else None) as tmp:
            self.export_policy_to_jit(tmp, "policy.pt")
            self.export_policy_to_onnx(tmp, "policy.onnx")
            out_dir.mkdir(parents=True, exist_ok=True)
            os.replace(os.path.join(tmp, "policy.pt"), jit_path)
            # The exporter may put the weights in a side file; keep one self-contained file.
            model = onnx.load(os.path.join(tmp, "policy.onnx"))
            atomic_write_bytes(onnx_path, lambda path: onnx.save_model(model, path, save_as_external_data=False))
        return {"torchscript": jit_path, "onnx": onnx_path}
