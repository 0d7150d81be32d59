"""Train the footstep-constrained walking policy with rsl-rl's recurrent PPO.

    python tasks/train.py                          # GPU: 4096 worlds; CPU: a small smoke-sized run
    python tasks/train.py --backend mujoco --num-envs 256 --max-iterations 1000   # C MuJoCo on every core
    python tasks/train.py --max-minutes 9          # stop cleanly (checkpoint + export) before 9 minutes
    python tasks/train.py --resume runs/x/model_100.pt --run-dir runs/x
    python tasks/train.py --video-interval 200     # a clip of the policy walking every 200 iterations
    python tasks/train.py --env.rewards.step 3.0 --ppo.learning-rate 3e-4   # any config field
    torchrun --nproc-per-node 2 tasks/train.py --num-envs 4096   # one process and its worlds per GPU
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cassie_warp import cli, jsonio, run_settings  # noqa: E402
from cassie_warp.clips import ClipCfg  # noqa: E402
from cassie_warp.config import EnvCfg, footstep_env_cfg  # noqa: E402
from cassie_warp.rl import CheckpointError, CurriculumCfg, PPOCfg, atomic_write_json, newest_checkpoint  # noqa: E402


@dataclass
class TrainArgs:
    backend: Literal["newton", "mujoco"] | None = None
    """Simulator: newton (Newton's MuJoCo Warp; a GPU, or Warp's CPU) or mujoco (C MuJoCo on a
    thread pool, CPU only). Default: newton on CUDA, mujoco on the CPU, where it is ~10x faster.
    Configuration, rewards, randomization and checkpoints are the same on both."""
    num_envs: int | None = None
    """Parallel worlds per process (default: a resumed run's own; else 4096 on CUDA, 64 with
    mujoco, 8 with newton on the CPU). The one option that sets the world count."""
    device: str | None = None
    """cuda:0 or cpu (default: cuda:0 when a GPU is present; mujoco: cpu)."""
    threads: int = 0
    """CPU training: threads of C MuJoCo's pool (0: this process's share of the cores)."""
    torch_threads: int = 0
    """CPU training: torch's threads for the policy and the PPO update (0: half of --threads)."""
    max_iterations: int | None = None
    """Iterations to run in this invocation (default: 1500 on CUDA, 3 on CPU)."""
    max_minutes: float | None = None
    """Stop after the first checkpoint past this wall-clock budget (for runs cut into pieces)."""
    seed: int = 0
    """Seed of the environment and of torch."""
    resume: Path | None = None
    """Checkpoint to continue from (optimizer, iteration counter, normaliser, sample count), or
    ``auto``: the newest ``model_<it>.pt`` in ``--run-dir`` (a fresh start when it holds none).
    The run keeps the checkpoint's settings (worlds, env, ppo, curriculum); options given on the
    command line change them, and the run says what changed."""
    init_from: Path | None = None
    """Checkpoint whose actor, critic and normalisers start a new run, with a fresh optimizer; its
    run settings are the defaults, as with ``--resume``, and its iteration and sample counts carry
    on. The environment may have more actions than the checkpoint: a base policy seeds the
    learned-gamma variant (``--env.commands.gamma-mode learned``), its new actions starting at 0.
    With ``--resume auto`` it applies only while ``--run-dir`` holds no checkpoint, so one command
    starts the run and continues it."""
    run_dir: Path | None = None
    """Where checkpoints, TensorBoard logs, metrics.jsonl and config.json go (default: runs/<time>)."""
    verbose: bool = False
    """Print rsl-rl's full per-iteration report as well as the one-line summary, and the libraries'
    messages (Warp's module loads, the model summary, warnings)."""
    video_interval: int = 0
    """Every this many iterations (at the run's first checkpoint, then at the first one on or after
    each multiple), a clip of the policy walking random increments in C MuJoCo, rendered
    beside the training in its own process: <run-dir>/videos/model_<it>.mp4, and in TensorBoard
    under Clips/walk. 0: no clips. Needs offscreen OpenGL (see tasks/play.py)."""
    video: ClipCfg = field(default_factory=ClipCfg)
    """What the clips show (--video.seconds, --video.width, ...)."""
    env: EnvCfg = field(default_factory=footstep_env_cfg)
    """Environment configuration (any field can be overridden, e.g. --env.rewards.step 3)."""
    ppo: PPOCfg = field(default_factory=PPOCfg)
    """PPO and network configuration."""
    curriculum: CurriculumCfg = field(default_factory=CurriculumCfg)
    """Command-length curriculum."""


def _git_commit() -> str:
    try:
        return subprocess.check_output(["git", "rev-parse", "HEAD"], cwd=REPO, text=True).strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def distributed_rank() -> tuple[int, int, int]:
    """(global rank, local rank, world size) under torchrun; (0, 0, 1) otherwise."""
    return int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")), int(os.getenv("WORLD_SIZE", "1"))


def available_cores() -> int:
    """CPU cores this process may run on (a container's or taskset's limit, not the host's)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def resolve_backend(args: TrainArgs, cuda_available: bool, rank: int) -> None:
    """Pick the simulator and device, refusing combinations that cannot run."""
    asked_cuda = args.device is not None and args.device.startswith("cuda")
    if args.backend is None:
        if asked_cuda or (args.device is None and cuda_available):
            args.backend = "newton"
        else:
            args.backend = "mujoco"
            why = "no CUDA device" if not cuda_available else f"--device {args.device}"
            if rank == 0:
                print(f"{why}: training on C MuJoCo (--backend mujoco), ~10x faster on a CPU than Newton on Warp's")
    if args.backend == "mujoco" and asked_cuda:
        raise SystemExit(f"--backend mujoco runs on the CPU: drop --device {args.device}, or use --backend newton")
    if asked_cuda and not cuda_available:
        raise SystemExit(f"--device {args.device} asked for, but no CUDA device is available (CPU: --backend mujoco)")
    if args.threads < 0 or args.torch_threads < 0:
        raise SystemExit(
            f"--threads and --torch-threads must be >= 0 (0: the default), got {args.threads}, {args.torch_threads}"
        )


def resolve_resume(args: TrainArgs) -> None:
    """``--resume auto`` becomes the newest checkpoint of ``--run-dir``, or None (a fresh start);
    ``--init-from`` is dropped where a run continues."""
    if args.init_from is not None and args.resume is not None and str(args.resume) != "auto":
        raise SystemExit("--init-from starts a new run and --resume continues one: give one (or --resume auto)")
    if args.resume is not None and str(args.resume) == "auto":
        if args.run_dir is None:
            raise SystemExit("--resume auto needs --run-dir (the run to continue)")
        args.resume = newest_checkpoint(Path(args.run_dir))
        print(f"--resume auto: {args.resume or 'no checkpoint in ' + str(args.run_dir) + ', starting fresh'}")
    if args.init_from is not None and args.resume is not None:
        print(f"--init-from {args.init_from} not used: the run continues from {args.resume}")
        args.init_from = None


def saved_settings(checkpoint: Path, option: str = "--resume") -> dict | None:
    """The run settings recorded with a checkpoint (None for a file that records none)."""
    from cassie_warp.rl import read_checkpoint

    if not Path(checkpoint).is_file():
        raise SystemExit(f"{option}: checkpoint not found: {checkpoint}")
    with cli.checked(option):
        return run_settings.saved(read_checkpoint(checkpoint), checkpoint)


# Set by other options: one option for each setting.
_REFUSED = {"--env.num-envs": "--num-envs", "--env.num_envs": "--num-envs", "--env.seed": "--seed"}


def parse_args(argv: list[str] | None = None) -> TrainArgs:
    """The command line. With ``--resume``, the checkpoint's run settings are the defaults, so that
    only the options given change them."""
    argv = list(sys.argv[1:] if argv is None else argv)
    for arg in argv:
        name = arg.split("=", 1)[0]
        if name in _REFUSED:
            raise SystemExit(f"{name} is not an option: the world count and seed are set with {_REFUSED[name]}")
    args = cli.parse(TrainArgs, args=argv)
    resolve_resume(args)
    if args.resume is not None:
        settings = saved_settings(args.resume)
    elif args.init_from is not None:
        settings = saved_settings(args.init_from, "--init-from")
    else:
        settings = None
    if settings is None:
        return args
    default = TrainArgs(
        num_envs=settings.get("num_envs"),
        env=run_settings.dataclass_from_dict(EnvCfg, settings["env"], "env."),
        ppo=run_settings.dataclass_from_dict(PPOCfg, settings["ppo"], "ppo."),
        curriculum=run_settings.dataclass_from_dict(CurriculumCfg, settings["curriculum"], "curriculum."),
    )
    resumed = cli.parse(TrainArgs, default=default, args=argv)
    resumed.resume, resumed.init_from = args.resume, args.init_from
    return resumed


def report_resumed_settings(args: TrainArgs, checkpoint: Path) -> None:
    """Say which of the checkpoint's run settings this run changes."""
    settings = saved_settings(checkpoint)
    if settings is None:
        print(f"{checkpoint} records no run settings: the command line's are used")
        return
    now = run_settings.record(args.num_envs, args.env, args.ppo, args.curriculum)
    changed = run_settings.changes(settings, now)
    if changed:
        print("changed from the checkpoint's run settings: " + "; ".join(changed))
    else:
        print("the checkpoint's run settings are kept")


def check_clips_can_render() -> None:
    """--video-interval fails here, before any simulator exists, where no clip could be written."""
    from cassie_warp.render import why_no_mp4

    problem = why_no_mp4()
    if problem is not None:
        raise SystemExit(f"--video-interval: {problem}")


def resolve_defaults(args: TrainArgs) -> TrainArgs:
    import torch

    rank, local_rank, world_size = distributed_rank()
    resolve_resume(args)
    resolve_backend(args, torch.cuda.is_available(), rank)
    if args.device is None:
        args.device = f"cuda:{local_rank}" if args.backend == "newton" and torch.cuda.is_available() else "cpu"
    cuda = args.device.startswith("cuda")
    if not cuda and args.threads == 0:
        # Processes of a multi-process CPU run share the cores.
        args.threads = max(1, available_cores() // world_size)
    source = args.resume if args.resume is not None else args.init_from
    if args.num_envs is None and source is not None:
        settings = saved_settings(source, "--init-from" if args.resume is None else "--resume")
        args.num_envs = settings.get("num_envs") if settings else None
    if args.num_envs is None:
        args.num_envs = 4096 if cuda else 64 if args.backend == "mujoco" else 8
    if args.max_iterations is None:
        args.max_iterations = 1500 if cuda else 3
    if args.max_iterations < 1:
        raise SystemExit("--max-iterations must be at least 1")
    if args.num_envs < args.ppo.num_mini_batches:
        # Recurrent mini-batches split the worlds; an empty one has a NaN loss.
        raise SystemExit(
            f"--num-envs {args.num_envs} is smaller than --ppo.num-mini-batches {args.ppo.num_mini_batches}"
        )
    args.env.num_envs = args.num_envs
    # Each process of a multi-GPU run simulates its own worlds, with its own random streams.
    args.env.seed = args.seed + rank
    if args.run_dir is None:
        args.run_dir = REPO / "runs" / time.strftime("%Y%m%d-%H%M%S")
    return args


def close_process_group() -> None:
    """Destroy a multi-process run's group while the interpreter is whole: gloo threads still
    holding tensors at interpreter exit abort the process (SIGABRT) after a finished run."""
    dist = sys.modules.get("torch.distributed")
    if dist is not None and dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def main(args: TrainArgs) -> Path:
    """Train and return the last checkpoint's path."""
    checkpoint = run_training(args)
    # Only after a finished run: on an error a peer may still wait in a collective, and tearing
    # the group down under it can hang where exiting does not.
    close_process_group()
    return checkpoint


def run_training(args: TrainArgs) -> Path:
    args = resolve_defaults(args)
    # Bad values and checkpoints fail here, before any simulator or GPU memory exists.
    with cli.checked():
        args.env.validate()
        args.ppo.validate()
        args.curriculum.validate()
        args.video.validate()
    if args.video_interval < 0:
        raise SystemExit(f"--video-interval must be >= 0 (0: no clips), got {args.video_interval}")
    if args.video_interval and distributed_rank()[0] == 0:
        check_clips_can_render()
    if args.resume is not None:
        from cassie_warp.rl import check_compatible, interface_signature, read_checkpoint

        if not Path(args.resume).is_file():
            raise SystemExit(f"--resume: checkpoint not found: {args.resume}")
        with cli.checked("--resume"):
            expected = interface_signature(args.ppo, args.env.num_actions)
            check_compatible(read_checkpoint(args.resume), expected, args.resume)
    if args.init_from is not None:
        from cassie_warp.rl import interface_signature, read_checkpoint
        from cassie_warp.warm_start import check_seed_interface

        with cli.checked("--init-from"):
            expected = interface_signature(args.ppo, args.env.num_actions)
            check_seed_interface(read_checkpoint(args.init_from), expected, args.init_from)

    import torch

    from cassie_warp.rl import CassieRunner
    from cassie_warp.env import CassieFootstepEnv
    from cassie_warp.sim import MujocoOptions, torch_threads_beside

    rank, _, world_size = distributed_rank()
    torch.manual_seed(args.seed + rank)
    run_dir = Path(args.run_dir)
    if rank == 0:
        run_dir.mkdir(parents=True, exist_ok=True)
    if not args.device.startswith("cuda"):
        torch.set_num_threads(args.torch_threads or torch_threads_beside(args.threads))
    env = CassieFootstepEnv(args.env, device=args.device, backend=args.backend, options=MujocoOptions(threads=args.threads))
    with cli.library_prints(args.verbose):
        runner = CassieRunner(
            env, args.ppo, log_dir=str(run_dir), device=args.device, verbose=args.verbose, curriculum=args.curriculum
        )
    runner.add_git_repo_to_log(str(REPO))
    start_iteration = 0
    if args.resume is not None:
        try:
            runner.load_checkpoint(str(args.resume))
        except CheckpointError as exc:
            raise SystemExit(str(exc)) from None
        start_iteration = runner.current_learning_iteration
        print(f"resumed from {args.resume} at iteration {start_iteration}, {runner.logger.samples():,} samples")
        report_resumed_settings(args, args.resume)
    elif args.init_from is not None:
        try:
            runner.init_from(str(args.init_from))
        except CheckpointError as exc:
            raise SystemExit(f"--init-from: {exc}") from None
        start_iteration = runner.current_learning_iteration
        seeded = runner.seeded_from
        print(
            f"networks from {args.init_from} (iteration {start_iteration}, {seeded['num_actions']} actions; "
            f"this run {args.env.num_actions}), optimizer fresh"
        )
        report_resumed_settings(args, args.init_from)

    config = {
        "git_commit": _git_commit(),
        "world_size": world_size,
        "device": args.device,
        "gpu": torch.cuda.get_device_name(args.device) if args.device.startswith("cuda") else None,
        "args": {k: str(v) for k, v in asdict(args).items() if k not in ("env", "ppo", "curriculum")},
        "env": asdict(args.env),
        "ppo": asdict(args.ppo),
        "curriculum": asdict(args.curriculum),
    }
    if rank == 0:
        atomic_write_json(run_dir / "config.json", config)

    from cassie_warp.clips import TrainingClips

    clips = TrainingClips(args.video_interval if rank == 0 else 0, args.video, run_dir, REPO / "tasks" / "play.py")
    t0 = time.time()
    target = start_iteration + args.max_iterations
    runner.logger.target_iteration = target
    chunk = args.ppo.save_interval
    first = True
    while runner.current_learning_iteration < target:
        n = min(chunk, target - runner.current_learning_iteration)
        runner.learn(n, init_at_random_ep_len=first and args.resume is None)
        # learn() leaves the counter at the last iteration run; the checkpoint it wrote counts it.
        runner.current_learning_iteration += 1
        first = False
        clips.after_checkpoint(
            runner.current_learning_iteration, run_dir / f"model_{runner.current_learning_iteration}.pt", runner.logger.writer
        )
        if args.max_minutes is not None and (time.time() - t0) / 60.0 > args.max_minutes:
            print(f"stopping after {(time.time() - t0) / 60:.1f} min (budget {args.max_minutes} min)")
            break
    # The last checkpoint is named after the iterations completed; only rank 0 writes files.
    checkpoint = run_dir / f"model_{runner.current_learning_iteration}.pt"
    if rank != 0:
        return checkpoint
    with cli.library_prints(args.verbose):
        paths = runner.export(run_dir / "exported")
    clips.finish(runner.current_learning_iteration, checkpoint, runner.logger.writer)
    summary = {
        "iterations": runner.current_learning_iteration,
        "samples": runner.logger.samples(),
        "samples_this_invocation": runner.logger.tot_timesteps,
        "wall_clock_s_this_invocation": time.time() - t0,
        "checkpoint": str(checkpoint),
        "exported": {k: str(v) for k, v in paths.items()},
        "clips": [str(p) for p in clips.recorded],
    }
    atomic_write_json(run_dir / "summary.json", summary)
    print(jsonio.dumps(summary, indent=2))
    return checkpoint


if __name__ == "__main__":
    cli.run(lambda: main(parse_args()))
