"""Training killed while it writes a checkpoint: the previous checkpoint survives whole and is the one
a resumed run picks up."""

import io
from pathlib import Path

import pytest
import torch
from helpers import load_script

from cassie_warp.policy import load_policy
from cassie_warp.rl import atomic_write_bytes, check_compatible, interface_signature, newest_checkpoint, read_checkpoint

REPO = Path(__file__).resolve().parents[1]
train = load_script("train_task", REPO / "tasks" / "train.py")


class Killed(BaseException):
    """What a Ctrl-C or a dying process looks like from inside: not an Exception."""


def test_training_killed_while_writing_a_checkpoint(tmp_path, monkeypatch):
    real_save = torch.save

    def torn_save(obj, f, *args, **kwargs):
        # The second checkpoint gets half its bytes on disk, then the process dies.
        if not Path(f).name.startswith("model_2.pt"):
            return real_save(obj, f, *args, **kwargs)
        buffer = io.BytesIO()
        real_save(obj, buffer)
        Path(f).write_bytes(buffer.getvalue()[: len(buffer.getvalue()) // 2])
        raise Killed

    monkeypatch.setattr(torch, "save", torn_save)
    args = train.TrainArgs(device="cpu", num_envs=2, max_iterations=2, run_dir=tmp_path)
    args.ppo.num_steps_per_env, args.ppo.num_mini_batches, args.ppo.save_interval = 4, 1, 1
    with pytest.raises(Killed):
        train.main(args)

    # Nothing torn is left under a checkpoint's name, and the previous one loads as before.
    assert sorted(p.name for p in tmp_path.glob("model_*")) == ["model_1.pt"]
    assert not list(tmp_path.glob("*.tmp"))
    previous = tmp_path / "model_1.pt"
    data = read_checkpoint(previous)
    check_compatible(data, interface_signature(args.ppo), previous)
    assert data["iter"] == 1
    policy = load_policy(previous)
    assert torch.isfinite(policy.act(torch.zeros(2, 42))).all()
    # --resume auto continues from it.
    assert newest_checkpoint(tmp_path) == previous


def test_a_torn_overwrite_keeps_the_old_file(tmp_path):
    path = tmp_path / "model_3.pt"
    atomic_write_bytes(path, lambda tmp: Path(tmp).write_bytes(b"old, whole"))

    def torn(tmp):
        Path(tmp).write_bytes(b"new, ha")
        raise Killed

    with pytest.raises(Killed):
        atomic_write_bytes(path, torn)
    assert path.read_bytes() == b"old, whole"
    assert [p.name for p in tmp_path.iterdir()] == ["model_3.pt"]
    # A kill that skips the clean-up leaves a temporary file, which is never taken for a checkpoint.
    (tmp_path / "model_9.pt.x1y2.tmp").write_bytes(b"new, ha")
    assert newest_checkpoint(tmp_path) == path
