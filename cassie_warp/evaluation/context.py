"""What one evaluation run shares across experiments: settings, the policy, and the output folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path


from cassie_warp import robot
from cassie_warp.jsonio import finite
from cassie_warp.evaluation.protocol import TOUCHDOWN_MEASUREMENT
from cassie_warp.evaluation.runner import EvalSettings, Progress, device_info, physics_info

_REPO = Path(__file__).resolve().parents[2]


def _git_commit() -> str | None:
    try:
        out = subprocess.check_output(["git", "rev-parse", "HEAD"], cwd=_REPO, text=True, stderr=subprocess.DEVNULL)
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.strip()


def _versions() -> dict:
    import mujoco_warp
    import newton
    import torch
    import warp as wp

    return {
        "warp": wp.__version__,
        "newton": newton.__version__,
        "mujoco_warp": mujoco_warp.__version__,
        "torch": torch.__version__,
        "python": sys.version.split()[0],
    }


def _is_flat(x) -> bool:
    return isinstance(x, list) and all(not isinstance(v, (dict, list)) or _is_flat(v) for v in x)


def dumps(obj, indent: int = 0) -> str:
    """JSON with dicts indented and lists of numbers on one line (the raw records stay compact)."""
    if isinstance(obj, dict) and obj:
        pad = " " * (indent + 2)
        items = [f"{pad}{json.dumps(str(k))}: {dumps(v, indent + 2)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    if isinstance(obj, list) and obj and not _is_flat(obj):
        pad = " " * (indent + 2)
        return "[\n" + ",\n".join(pad + dumps(v, indent + 2) for v in obj) + "\n" + " " * indent + "]"
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def _write_readable(path: str, text: str) -> None:
    Path(path).write_text(text)
    # The temporary file is private to its creator; the result is not.
    os.chmod(path, 0o644)


@dataclass
class Context:
    settings: EvalSettings
    policy_path: Path
    out_dir: Path
    policy: object = None
    verbose: bool = False
    """Print progress lines: each experiment's result, and a status line every few seconds while
    it runs (off: quiet)."""
    progress_every_s: float = 5.0
    """Seconds between the status lines of a running experiment."""
    sha256: str = ""
    written: dict = field(default_factory=dict)

    def __post_init__(self):
        from cassie_warp.policy import file_sha256, load_policy

        self.policy_path = Path(self.policy_path)
        self.out_dir = Path(self.out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.sha256 = file_sha256(self.policy_path)
        if self.policy is None:
            self.policy = load_policy(self.policy_path, self.settings.device)
        # A learned-gamma policy walks in the learned-gamma environment, whatever the experiment.
        self.settings.clock_actions = int(getattr(self.policy, "num_actions", robot.NU)) - robot.NU

    def log(self, message: str) -> None:
        if self.verbose:
            print(message, flush=True)

    def progress(self, label: str) -> Progress | None:
        """What ``rollout`` reports through while ``label`` runs; None when quiet."""
        return Progress(f"  {label}", self.log, self.progress_every_s) if self.verbose else None

    def meta(self, name: str, env, wall_s: float, **extra) -> dict:
        """Provenance of one experiment's result."""
        cfg = env.cfg
        return {
            "experiment": name,
            "policy": {"path": str(self.policy_path), "name": self.policy_path.stem, "sha256": self.sha256},
            **device_info(self.settings.device),
            "settings": asdict(self.settings),
            "physics": "reference (2 kHz)" if self.settings.reference_physics else "training (config.TRAINING_PHYSICS)",
            "physics_settings": physics_info(env),
            "clock": asdict(cfg.clock),
            "observation_noise": cfg.observations.noise,
            "dynamics_randomization": cfg.randomization.enabled,
            "seeds": {"env": cfg.seed, **extra.pop("seeds", {})},
            "touchdown_measurement": TOUCHDOWN_MEASUREMENT,
            "git_commit": _git_commit(),
            "versions": _versions(),
            "written": time.strftime("%Y-%m-%d %H:%M:%S"),
            "wall_s": wall_s,
            **extra,
        }

    def write(self, name: str, payload: dict, figure=None) -> dict:
        """``<out>/<name>.json`` and, given a figure, ``<out>/<name>.png``."""
        from cassie_warp.rl import atomic_write_bytes

        paths = {"json": self.out_dir / f"{name}.json"}
        if figure is not None:
            import matplotlib.pyplot as plt

            paths["png"] = self.out_dir / f"{name}.png"
            payload.setdefault("plot", paths["png"].name)
            figure.savefig(paths["png"], dpi=150, bbox_inches="tight")
            plt.close(figure)
        text = dumps(finite(payload)) + "\n"
        atomic_write_bytes(paths["json"], lambda tmp: _write_readable(tmp, text))
        self.written[name] = paths
        return paths
