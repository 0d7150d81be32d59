"""Load a trained policy for any consumer (evaluation, sim-to-sim, TD2TD), batched, LSTM state kept.

Accepted files: a training checkpoint (``model_*.pt`` from ``tasks/train.py``), the exported
TorchScript (``policy.pt``) or ONNX (``policy.onnx``). All three give the same actions.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch

from cassie_warp import robot
from cassie_warp.kernels.observations import NUM_POLICY_OBS
from cassie_warp.rl import CheckpointError, PPOCfg, read_checkpoint


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class _TorchPolicy:
    """Normaliser -> LSTM -> MLP head -> deterministic output, with per-world hidden states."""

    def __init__(self, normalizer, rnn, mlp, output, device):
        self.normalizer, self.mlp, self.output = normalizer, mlp, output
        # A scripted nn.LSTM keeps its (input, (h, c)) overload under this name.
        self.rnn_step = getattr(rnn, "forward__0", rnn)
        # The head's last bias: one entry per action (10, or more for a learned-gamma policy).
        self.num_actions = int(list(mlp.parameters())[-1].shape[0])
        self.device = torch.device(device)
        self.num_layers, self.hidden_size = int(rnn.num_layers), int(rnn.hidden_size)
        self.h = self.c = None

    def reset(self, num_envs: int) -> None:
        shape = (self.num_layers, num_envs, self.hidden_size)
        self.h = torch.zeros(shape, device=self.device)
        self.c = torch.zeros(shape, device=self.device)

    def reset_done(self, dones: torch.Tensor) -> None:
        # A multiplicative mask: boolean indexing would wait for the device every step.
        keep = (dones.to(self.device) <= 0).to(self.h.dtype)[None, :, None]
        self.h = self.h * keep
        self.c = self.c * keep

    @torch.no_grad()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        if self.h is None or self.h.shape[1] != obs.shape[0]:
            self.reset(obs.shape[0])
        x = self.normalizer(obs.to(self.device))
        x, (self.h, self.c) = self.rnn_step(x.unsqueeze(0), (self.h, self.c))
        return self.output(self.mlp(x.squeeze(0)))


class _OnnxPolicy:
    """The ONNX export run by onnxruntime; its graph takes one world at a time."""

    def __init__(self, path: Path):
        import onnxruntime as ort

        self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        shapes = {i.name: i.shape for i in self.session.get_inputs()}
        self.num_layers, _, self.hidden_size = shapes["h_in"]
        self.num_actions = int(self.session.get_outputs()[0].shape[-1])
        self.device = torch.device("cpu")
        self.h = self.c = None

    def reset(self, num_envs: int) -> None:
        self.h = np.zeros((self.num_layers, num_envs, self.hidden_size), np.float32)
        self.c = np.zeros_like(self.h)

    def reset_done(self, dones: torch.Tensor) -> None:
        mask = dones.cpu().numpy() > 0
        self.h[:, mask] = 0.0
        self.c[:, mask] = 0.0

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        obs_np = obs.detach().cpu().numpy().astype(np.float32)
        if self.h is None or self.h.shape[1] != obs_np.shape[0]:
            self.reset(obs_np.shape[0])
        out = np.zeros((obs_np.shape[0], self.num_actions), np.float32)
        for w in range(obs_np.shape[0]):
            a, h, c = self.session.run(
                None, {"obs": obs_np[w : w + 1], "h_in": self.h[:, w : w + 1], "c_in": self.c[:, w : w + 1]}
            )
            out[w], self.h[:, w : w + 1], self.c[:, w : w + 1] = a[0], h, c
        return torch.from_numpy(out)


def _from_checkpoint(data: dict, device: str) -> _TorchPolicy:
    from rsl_rl.models import RNNModel
    from tensordict import TensorDict

    from cassie_warp.rl import _model_cfg

    ppo = PPOCfg(**{k: tuple(v) if k == "head_hidden_dims" else v for k, v in data["infos"]["ppo_cfg"].items()})
    cfg = _model_cfg(ppo, stochastic=True)
    cfg.pop("class_name")
    obs = TensorDict({"policy": torch.zeros(1, int(NUM_POLICY_OBS))}, batch_size=[1])
    num_actions = int(data["infos"].get("interface", {}).get("num_actions", robot.NU))
    model = RNNModel(obs, {"actor": ["policy"]}, "actor", num_actions, **cfg)
    model.load_state_dict(data["actor_state_dict"])
    model.eval().to(device)
    return _TorchPolicy(model.obs_normalizer, model.rnn.rnn, model.mlp, model.distribution.as_deterministic_output_module(), device)


def load_policy(path: str | Path, device: str = "cpu"):
    """A policy object with ``act(obs (N, 42)) -> actions (N, num_actions)``, ``reset(N)``,
    ``reset_done(dones)`` and ``num_actions`` (10; 11 or 12 for a learned-gamma policy)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy file not found: {path}")
    if path.suffix == ".onnx":
        return _OnnxPolicy(path)
    try:
        module = torch.jit.load(str(path), map_location=device)
    except RuntimeError:
        module = None
    if module is not None:
        return _TorchPolicy(module.obs_normalizer, module.rnn, module.mlp, module.deterministic_output, device)
    try:
        data = read_checkpoint(path)
    except CheckpointError as exc:
        raise CheckpointError(f"{path} is neither a TorchScript policy nor a training checkpoint: {exc}") from None
    if "ppo_cfg" not in (data.get("infos") or {}):
        raise CheckpointError(f"{path} records no network configuration; it was not written by tasks/train.py")
    return _from_checkpoint(data, device)
