"""What the command-line entry points share: bad input ends in one line, library chatter only with --verbose.

An entry point refuses bad input by raising ``SystemExit("message")``, directly or by running its
checks inside ``checked()``. It runs those checks before building any simulator, so a refusal
costs seconds, and ``run`` prints the message as one line on stderr and exits with status 2.
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NoReturn

USAGE_ERROR = 2
_verbose = False  # set by configure_output; run prints the error behind a refusal when set


def fail(message: str) -> NoReturn:
    raise SystemExit(message)


def _is_input_error(exc: BaseException) -> bool:
    # CheckpointError is looked up rather than imported: importing cassie_warp.rl costs seconds
    # (torch, rsl-rl), and when one was raised that module is loaded already.
    rl = sys.modules.get("cassie_warp.rl")
    return isinstance(exc, (ValueError, OSError)) or (rl is not None and isinstance(exc, rl.CheckpointError))


def _one_line(exc: BaseException) -> str:
    # The first two lines name the problem (a state-dict mismatch puts its detail on the second);
    # torch follows a damaged archive's diagnosis with sentences of advice.
    text = " ".join(line.strip() for line in str(exc).strip().splitlines()[:2]) or type(exc).__name__
    return text.split(". ")[0] if len(text) > 200 else text


@contextlib.contextmanager
def checked(what: str | None = None) -> Iterator[None]:
    """Inside, a ValueError, OSError or CheckpointError is the input's fault: a refusal."""
    try:
        yield
    except Exception as exc:
        if not _is_input_error(exc):
            raise
        raise SystemExit(f"{what}: {_one_line(exc)}" if what else _one_line(exc)) from exc


def run(main: Callable[[], object]):
    """``main()``, with a refusal printed as one line (with --verbose, the error behind it too)."""
    try:
        return main()
    except SystemExit as exc:
        if not isinstance(exc.code, str):
            raise
        if _verbose and exc.__cause__ is not None:
            traceback.print_exception(exc.__cause__)
        print(f"{Path(sys.argv[0]).name}: error: {exc.code}", file=sys.stderr, flush=True)
        raise SystemExit(USAGE_ERROR) from None


def parse(cls, **tyro_kwargs):
    """``tyro.cli(cls)``, refusing a value that the dataclasses reject, and the output set by its --verbose."""
    import tyro

    with checked():
        args = tyro.cli(cls, **tyro_kwargs)
    configure_output(args.verbose)
    return args


def configure_output(verbose: bool) -> None:
    """Warp's greeting and per-module load times, Python warnings and the ONNX exporter's log
    appear only when verbose. Call before the first use of Warp: its greeting prints at init."""
    global _verbose
    import warp as wp

    _verbose = verbose
    wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_WARNING
    if not verbose:
        warnings.simplefilter("ignore")
        logging.getLogger("torch.onnx").setLevel(logging.ERROR)


@contextlib.contextmanager
def library_prints(verbose: bool) -> Iterator[None]:
    """Swallow what libraries print to stdout (rsl-rl's model summary) unless verbose."""
    with contextlib.redirect_stdout(io.StringIO()) if not verbose else contextlib.nullcontext():
        yield


def check_device(device: str) -> None:
    import warp as wp

    try:
        wp.get_device(device)
    except ValueError:
        fail(f"device {device!r} is not available here (available: {', '.join(str(d) for d in wp.get_devices())})")


@contextlib.contextmanager
def loading(path: str | Path, what: str = "file") -> Iterator[None]:
    """Inside, any failure is the file's: a refusal naming it. (A damaged or foreign file fails
    deep in torch, TorchScript, onnxruntime or numpy, each with exception types of its own.)"""
    if not Path(path).exists():
        fail(f"{what} not found: {path}")
    try:
        yield
    except SystemExit:
        raise
    except Exception as exc:
        text = _one_line(exc)
        raise SystemExit(text if str(path) in text else f"cannot use {what} {path}: {text}") from exc


def policy_file(path: str | Path) -> Path:
    """The policy a ``--policy`` names: the file itself, or for a run folder its newest training
    checkpoint (``model_<it>.pt``), else its TorchScript export (``exported/policy.pt``)."""
    path = Path(path)
    if not path.is_dir():
        return path
    from cassie_warp.rl import newest_checkpoint

    found = newest_checkpoint(path)
    for candidate in (found, path / "exported" / "policy.pt", path / "policy.pt", path / "model.pt"):
        if candidate is not None and candidate.is_file():
            return candidate
    fail(f"{path} is a folder without a policy (no model_<iteration>.pt, exported/policy.pt or model.pt)")


def load_policy(path: str | Path, device: str = "cpu"):
    """``cassie_warp.policy.load_policy``, refusing a file that is missing, unreadable, or not a
    policy of this robot's 42 observations and 10 actions (11 or 12 with learned gamma; it is
    asked for one action)."""
    import torch

    from cassie_warp.kernels.observations import NUM_POLICY_OBS
    from cassie_warp.policy import load_policy as load

    with loading(path, "policy file"):
        policy = load(path, device=device)
        action = policy.act(torch.zeros(1, int(NUM_POLICY_OBS), device=policy.device))
    if action.shape[0] != 1 or action.shape[-1] not in (10, 11, 12):
        fail(f"policy {path} maps {int(NUM_POLICY_OBS)} observations to {tuple(action.shape)}, not 10 to 12 actions")
    policy.reset(1)
    return policy
