"""Evaluate a footstep policy with the paper's protocol, many worlds in parallel.

    python tasks/evaluate.py --policy assets/policies/base.pt --all --device cuda:0
    python tasks/evaluate.py --policy runs/x/model_1499.pt --experiments sweep random --out results/x
    python tasks/evaluate.py --policy p.pt --experiments sweep --sweep.spacing 0.1 --reference-physics
    python tasks/evaluate.py --policy p.pt --report-only          # rebuild report.md from the JSON files

Experiments: sweep (constant-command error map), random (random increments x three gamma modes),
constant (constant step length), sequence (the varying sequence), maneuvers (1-2 steps in eight
directions), push (velocity impulses), terrain (random tile heights). Each writes
<out>/<name>.json and <out>/<name>.png; every run rewrites <out>/report.md from the JSON there.
"""

from __future__ import annotations

import gc
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli  # noqa: E402
from cassie_warp.evaluation.experiments import RandomCfg, SweepCfg, check_experiment_cfg, run_random, run_sweep  # noqa: E402
from cassie_warp.evaluation.hardware import (  # noqa: E402
    ConstantCfg,
    ManeuverCfg,
    SequenceCfg,
    run_constant,
    run_maneuvers,
    run_sequence,
)
from cassie_warp.evaluation.report import write_report  # noqa: E402
from cassie_warp.evaluation.robustness import PushCfg, TerrainCfg, run_push, run_terrain  # noqa: E402

# Cheap experiments first: the random-command test (twelve long runs) comes last.
RUN_ORDER = ("sweep", "constant", "sequence", "maneuvers", "push", "terrain", "random")
Experiment = Literal["sweep", "random", "constant", "sequence", "maneuvers", "push", "terrain"]
RUNNERS = {
    "sweep": run_sweep,
    "random": run_random,
    "constant": run_constant,
    "sequence": run_sequence,
    "maneuvers": run_maneuvers,
    "push": run_push,
    "terrain": run_terrain,
}


@dataclass
class EvalArgs:
    policy: Path
    """Policy: a training checkpoint (model_*.pt), the TorchScript export (policy.pt), ONNX, or a run
    folder (its newest checkpoint)."""
    out: Path | None = None
    """Output folder (default: results/<policy file name without its suffix>)."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when a GPU is present; cpu with --backend mujoco)."""
    backend: Literal["newton", "mujoco"] | None = None
    """Simulator: newton (Newton's MuJoCo Warp, on --device) or mujoco (C MuJoCo on every CPU core,
    about ten times faster than Newton on Warp's CPU). Default: newton on a GPU, mujoco without one."""
    all: bool = False
    """Run every experiment."""
    experiments: tuple[Experiment, ...] = ()
    """Experiments to run (ignored with --all)."""
    report_only: bool = False
    """Only rebuild report.md from the JSON files in the output folder."""
    seed: int = 0
    """Seed of the environment (initial joint noise and heading, random increments, tile heights)."""
    reference_physics: bool = False
    """Simulate at the 2 kHz reference settings instead of the training physics (800 Hz)."""
    obs_noise: bool = False
    """Keep the training observation noise on."""
    randomize_dynamics: bool = False
    """Keep the training dynamics randomization on."""
    test_stand: bool = False
    """Weld the pelvis in the air (nothing can fall): checks the pipeline, not the policy."""
    cycle_steps: float | None = None
    """Policy steps per gait cycle (default: the environment's clock, which training uses)."""
    sync_every: int = 64
    """Policy steps between reads of the recorded touchdowns from the device."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings), not only progress."""
    sweep: SweepCfg = field(default_factory=SweepCfg)
    random: RandomCfg = field(default_factory=RandomCfg)
    constant: ConstantCfg = field(default_factory=ConstantCfg)
    sequence: SequenceCfg = field(default_factory=SequenceCfg)
    maneuvers: ManeuverCfg = field(default_factory=ManeuverCfg)
    push: PushCfg = field(default_factory=PushCfg)
    terrain: TerrainCfg = field(default_factory=TerrainCfg)


def main(args: EvalArgs) -> Path:
    import torch

    args.policy = cli.policy_file(args.policy)
    out = Path(args.out) if args.out is not None else REPO / "results" / Path(args.policy).stem
    if args.report_only:
        with cli.checked("--report-only"):
            path = write_report(out)
        print(path.read_text())
        return path
    names = list(RUN_ORDER) if args.all else [n for n in RUN_ORDER if n in args.experiments]
    if not names:
        raise SystemExit("nothing to run: pass --all or --experiments NAME [NAME ...]")
    if args.sync_every < 1:
        raise SystemExit(f"--sync-every must be at least 1, got {args.sync_every}")
    backend = args.backend or ("newton" if (args.device or "").startswith("cuda") or (args.device is None and torch.cuda.is_available()) else "mujoco")
    if backend == "mujoco" and (args.device or "cpu") != "cpu":
        raise SystemExit(f"--backend mujoco runs on the CPU: drop --device {args.device}, or use --backend newton")
    device = args.device or ("cuda:0" if backend == "newton" and torch.cuda.is_available() else "cpu")
    if backend == "mujoco" and "terrain" in names:
        # The C MuJoCo backend has a flat floor only.
        if not args.all:
            raise SystemExit("the terrain experiment needs --backend newton (C MuJoCo here has a flat floor only)")
        names.remove("terrain")
        print("--all on C MuJoCo: terrain left out (it needs --backend newton)")
    cli.check_device(device)

    from cassie_warp.evaluation.context import Context
    from cassie_warp.evaluation.runner import EvalSettings, make_env_cfg

    torch.manual_seed(args.seed)
    settings = EvalSettings(
        device=device,
        backend=backend,
        seed=args.seed,
        reference_physics=args.reference_physics,
        obs_noise=args.obs_noise,
        randomize_dynamics=args.randomize_dynamics,
        test_stand=args.test_stand,
        cycle_steps=args.cycle_steps,
        sync_every=args.sync_every,
    )
    # Bad values and files fail here, before any simulator is built.
    with cli.checked():
        make_env_cfg(settings, num_envs=1, max_steps=1).validate()
        for name in names:
            check_experiment_cfg(name, getattr(args, name))
    policy = cli.load_policy(args.policy, device)
    with cli.checked("--out"):
        ctx = Context(settings, Path(args.policy), out, policy=policy, verbose=True)
    t_all = time.perf_counter()
    gpu = torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "CPU"
    physics = "reference (2 kHz)" if args.reference_physics else "training"
    simulator = "C MuJoCo" if backend == "mujoco" else "Newton"
    print(f"policy {args.policy} on {device} ({gpu}, {simulator}), {physics} physics; writing {out}", flush=True)
    for name in names:
        t0 = time.perf_counter()
        RUNNERS[name](ctx, getattr(args, name))
        print(f"{name}: {time.perf_counter() - t0:.1f} s -> {ctx.written[name]['json']}", flush=True)
        # Environments hold device memory until the cycle collector frees them.
        gc.collect()
    path = write_report(out)
    print(f"all done in {time.perf_counter() - t_all:.1f} s; report: {path}\n")
    print(path.read_text())
    return path


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(EvalArgs)))
