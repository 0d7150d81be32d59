"""Train the TD2TD network: MSE over the grid, train/validation/test split by reset state.

Labels: a branch that fell gets ``fall_error`` (it reached nothing), and every label is clipped
at ``error_clip`` (a 3 m miss and a 1 m miss are equally unreachable, and the squared loss
would otherwise be dominated by them). Cells never collected are left out of the loss.
The checkpoint kept is the one with the best validation loss.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from cassie_warp.rl import atomic_write_json
from cassie_warp.td2td.dataset import TD2TDData, load_data, split_states
from cassie_warp.td2td.model import TD2TDModel, TD2TDNet


@dataclass
class TrainCfg:
    data: Path = Path("runs/td2td/data")
    """Collection folder (or one shard file)."""
    out: Path = Path("runs/td2td/model")
    """Where td2td_model.pt, td2td_model.json and the learning curves go."""
    epochs: int = 300
    """Passes over the training states."""
    batch_size: int = 64
    """Reset states (whole maps) per batch."""
    lr: float = 1e-3
    """Adam learning rate (cosine-decayed to 5 % over the epochs)."""
    weight_decay: float = 1e-5
    """Adam weight decay."""
    hidden: int = 256
    """Width of the fully connected layers."""
    channels: tuple[int, ...] = (128, 64, 32)
    """Channels of the transposed-convolution stages (each doubles the image)."""
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)
    """Train/validation/test fractions of the reset states."""
    split_seed: int = 0
    """Seed of the split (a state's part depends only on its id and this)."""
    fall_error: float = 1.0
    """Label of a branch that fell [m]."""
    error_clip: float = 1.0
    """Labels are clipped at this [m]."""
    patience: int | None = 60
    """Stop after this many epochs without a better validation loss (None: never)."""
    max_minutes: float | None = None
    """Stop after the epoch that passes this wall-clock budget, keeping the best checkpoint so far
    (the learning rate's cosine is then cut short)."""
    seed: int = 0
    """Seed of the initial weights and batch order."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when present)."""
    quiet: bool = False
    """No per-epoch lines."""


def labels(data: TD2TDData, fall_error: float, error_clip: float) -> tuple[np.ndarray, np.ndarray]:
    """Training targets (S, nx, ny) and the mask of cells that carry one."""
    y = data["error"].astype(np.float32).copy()
    y[data["fell"]] = fall_error
    mask = np.isfinite(y)
    y = np.where(mask, np.minimum(y, error_clip), 0.0).astype(np.float32)
    return y, mask


def masked_mse(pred: torch.Tensor, y: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return ((pred - y) ** 2 * mask).sum() / mask.sum().clamp_min(1)


@torch.no_grad()
def evaluate_loss(net: TD2TDNet, x, y, mask, batch_size: int = 4096) -> float:
    if len(x) == 0:
        return float("nan")
    net.eval()
    se, count = 0.0, 0.0
    for i in range(0, len(x), batch_size):
        p = net(x[i : i + batch_size])
        m = mask[i : i + batch_size]
        se += float((((p - y[i : i + batch_size]) ** 2) * m).sum())
        count += float(m.sum())
    return se / max(count, 1.0)


def plot_curves(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    epochs = [h["epoch"] for h in history]
    for key in ("train_mse", "val_mse"):
        ax.plot(epochs, [h[key] for h in history], label=key.replace("_", " "))
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE over the grid [m²]")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def train(cfg: TrainCfg) -> Path:
    """Train, keep the best-validation checkpoint, write curves; returns the checkpoint path."""
    if cfg.device is None:
        cfg.device = "cuda:0" if torch.cuda.is_available() else "cpu"
    torch.manual_seed(cfg.seed)
    data = load_data(cfg.data)
    parts = split_states(data["state_id"], cfg.split, cfg.split_seed)
    if len(parts["train"]) == 0:
        raise SystemExit(f"no training states in {cfg.data} ({len(data)} states, split {cfg.split})")
    y_all, m_all = labels(data, cfg.fall_error, cfg.error_clip)
    dev = torch.device(cfg.device)

    def tensors(rows):
        return (
            torch.as_tensor(data["obs"][rows], device=dev),
            torch.as_tensor(y_all[rows], device=dev),
            torch.as_tensor(m_all[rows].astype(np.float32), device=dev),
        )

    train_x, train_y, train_m = tensors(parts["train"])
    # Without validation states (a tiny collection) the checkpoint is chosen on training loss.
    val = tensors(parts["val"]) if len(parts["val"]) else tensors(parts["train"])
    test = tensors(parts["test"])
    g = data.grid
    net = TD2TDNet(g.nx, g.ny, data["obs"].shape[1], cfg.hidden, tuple(cfg.channels)).to(dev)
    obs = data["obs"][parts["train"]]
    net.set_normalisation(obs.mean(0), obs.std(0))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(cfg.epochs, 1), eta_min=0.05 * cfg.lr)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "td2td_model.pt"
    info = {
        "data": str(cfg.data),
        "collection": data.meta.get("collection"),
        "states": {k: len(v) for k, v in parts.items()},
        "train_cfg": json.loads(json.dumps(asdict(cfg), default=str)),
        "label": {"fall_error": cfg.fall_error, "error_clip": cfg.error_clip},
        "split": {"fractions": list(cfg.split), "seed": cfg.split_seed},
    }
    history, best, best_epoch = [], float("inf"), -1
    gen = torch.Generator(device="cpu").manual_seed(cfg.seed)
    stop = "epochs"
    t0 = time.time()
    for epoch in range(1, cfg.epochs + 1):
        net.train()
        order = torch.randperm(len(train_x), generator=gen).to(dev)
        se, count = 0.0, 0.0
        for i in range(0, len(order), cfg.batch_size):
            idx = order[i : i + cfg.batch_size]
            loss = masked_mse(net(train_x[idx]), train_y[idx], train_m[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            n = float(train_m[idx].sum())
            se, count = se + loss.item() * n, count + n
        sched.step()
        val_mse = evaluate_loss(net, *val)
        history.append(
            {"epoch": epoch, "train_mse": se / max(count, 1.0), "val_mse": val_mse, "seconds": time.time() - t0}
        )
        if val_mse < best:
            best, best_epoch = val_mse, epoch
            TD2TDModel(net, g, {**info, "best_epoch": epoch, "val_mse": val_mse}).save(ckpt)
        if not cfg.quiet and (epoch == 1 or epoch % 10 == 0 or epoch == cfg.epochs):
            print(
                f"epoch {epoch:4d}  train {history[-1]['train_mse']:.5f}  val {val_mse:.5f}  best {best:.5f} @ {best_epoch}"
            )
        if cfg.patience is not None and epoch - best_epoch >= cfg.patience:
            stop = "patience"
            break
        if cfg.max_minutes is not None and (time.time() - t0) / 60 > cfg.max_minutes:
            stop = "max_minutes"
            break
    model = TD2TDModel.load(ckpt, device=cfg.device)
    test_mse = evaluate_loss(model.net, *test)
    info.update(
        best_epoch=best_epoch,
        epochs_run=len(history),
        stopped_by=stop,
        val_mse=best,
        test_mse=test_mse,
        train_seconds=round(time.time() - t0, 2),
        device=cfg.device,
    )
    model.save(ckpt, info)
    atomic_write_json(out / "td2td_model.json", info)
    atomic_write_json(out / "curves.json", history)
    plot_curves(history, out / "curves.png")
    if not cfg.quiet:
        print(f"best val MSE {best:.5f} at epoch {best_epoch}; test MSE {test_mse:.5f}; saved {ckpt}")
    return ckpt
