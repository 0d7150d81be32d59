"""Score a training snapshot quickly, the same way every time, and keep the score with it.

Two short tests of the paper's protocol, enough to rank snapshots of one run:

- the random-command test at ±0.3 m / 0° and at ±0.3 m / ±20° (fixed gamma for the base policy,
  the heuristic rule for the heuristic one): survival and mean step error over ``--worlds`` worlds
  x ``--footsteps`` per range. The ±20° range is there because a fine-tune on length
  increments alone can sharpen the first range while it loses steps whose direction changes;
- constant 0.3 / 0.5 / 0.8 m commands in plain C MuJoCo at 2 kHz (100 solver iterations): the
  same-side stride, measured from the foot sites at each clock touchdown.

With ``--progress`` (default: the ``progress.json`` beside the policy, when there is one) the
score is written into it under ``score``.

    python tools/score_snapshot.py --policy assets/policies/wip/base_gpu/model.pt
    python tools/score_snapshot.py --policy runs/base/model_3000.pt --worlds 64 --footsteps 50 --device cuda:0
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402

RANGES = {0: ("random_0.3m_0deg", "±0.3 m / 0°"), 1: ("random_0.3m_20deg", "±0.3 m / ±20°")}
"""Random-command ranges scored (indices of the paper's ranges): their keys in the score, and labels."""


@dataclass
class Args:
    policy: Path
    """Checkpoint, TorchScript or ONNX export of the policy."""
    gamma_mode: Literal["fixed", "heuristic"] = "fixed"
    """Step-frequency rule of the random-command test: fixed for base, heuristic for heuristic."""
    worlds: int = 16
    """Worlds of the random-command test."""
    footsteps: int = 50
    """Footsteps recorded per world in the random-command test."""
    stride_repeats: int = 4
    """Worlds per commanded length in the constant-command test."""
    stride_steps: int = 16
    """Touchdowns measured per world in the constant-command test."""
    device: str | None = None
    """Where the random-command test runs: cuda:0 (Newton) or cpu (C MuJoCo). Default: cuda:0 if present."""
    progress: Path | None = None
    """progress.json to write the score into (default: the one beside the policy, if any)."""
    verbose: bool = False


def score(args: Args) -> dict:
    import torch

    from cassie_warp.evaluation.context import Context
    from cassie_warp.evaluation.experiments import RandomCfg, run_random
    from cassie_warp.evaluation.hardware import ConstantCfg, run_constant
    from cassie_warp.evaluation.runner import EvalSettings

    device = args.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    cli.check_device(device)
    backend = "newton" if device.startswith("cuda") else "mujoco"
    policy = cli.load_policy(args.policy, device)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        random_ctx = Context(EvalSettings(device=device, backend=backend), args.policy, out, policy=policy)
        random_cfg = RandomCfg(gamma_modes=(args.gamma_mode,), ranges=tuple(RANGES), worlds=args.worlds, footsteps=args.footsteps)
        random = run_random(random_ctx, random_cfg)
        cpu_policy = policy if device == "cpu" else cli.load_policy(args.policy, "cpu")
        stride_ctx = Context(
            EvalSettings(device="cpu", backend="mujoco", reference_physics=True), args.policy, out, policy=cpu_policy
        )
        constant = run_constant(stride_ctx, ConstantCfg(repeats=args.stride_repeats, steps=args.stride_steps))
    rows = constant["summary"]["rows"]
    gpu = torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else None
    scores = {
        key: {
            "gamma_mode": args.gamma_mode,
            "survival_rate": test["survival"],
            "step_error_mean": test["stats"]["mean"],
            "step_error_std": test["stats"]["std"],
            "hit_rate_of_planned": test["hit_rate_of_planned"],
            "worlds": args.worlds,
            "footsteps": args.footsteps,
            "simulator": f"{'Newton' if backend == 'newton' else 'C MuJoCo'}, training physics",
            "device": gpu or "cpu",
        }
        for (key, _), test in zip(RANGES.values(), random["tests"], strict=True)
    }
    return {
        **scores,
        "constant_strides": {
            "target_m": [r["target"] for r in rows],
            "stride_m": [r["measured"]["mean"] for r in rows],
            "falls": [r["falls"] for r in rows],
            "worlds_per_length": args.stride_repeats,
            "touchdowns_per_world": args.stride_steps,
            "simulator": "C MuJoCo, 2 kHz, 100 solver iterations",
        },
        "wall_s": time.perf_counter() - t0,
    }


def _m(x) -> str:
    """A length in metres, or "-" where no touchdown gave one."""
    return "-" if x is None or not math.isfinite(x) else f"{x:.3f}"


def main(args: Args) -> dict:
    if min(args.worlds, args.footsteps, args.stride_repeats, args.stride_steps) < 1:
        cli.fail("--worlds, --footsteps, --stride-repeats and --stride-steps must be at least 1")
    progress = args.progress
    if progress is None and (args.policy.parent / "progress.json").is_file():
        progress = args.policy.parent / "progress.json"
    if progress is not None and not progress.is_file():
        cli.fail(f"--progress not found: {progress}")
    result = score(args)
    c = result["constant_strides"]
    strides = " / ".join(_m(s) for s in c["stride_m"])
    ranges = "; ".join(
        f"{label}: survival {result[key]['survival_rate']:.3f}, "
        f"step error {_m(result[key]['step_error_mean'])} ± {_m(result[key]['step_error_std'])} m"
        for key, label in RANGES.values()
    )
    print(
        f"{args.policy} ({args.gamma_mode} gamma): {ranges}; strides for 0.3 / 0.5 / 0.8 m: "
        f"{strides} m, falls {sum(c['falls'])}  ({result['wall_s']:.0f} s)"
    )
    if progress is not None:
        from cassie_warp.rl import atomic_write_json

        data = json.loads(progress.read_text())
        data["score"] = result
        atomic_write_json(progress, data)
        print(f"score written to {progress}")
    return result


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args)))
