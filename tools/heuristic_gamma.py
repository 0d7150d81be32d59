"""How the step-frequency heuristic behaves under a command distribution, through the environment's
own clock-and-command kernel (no physics: the feet stay where they are).

For the training commands and each of the paper's random-increment tests, it reports where the
heuristic's gamma falls at touchdowns: exactly 1 (small command changes), at either bound, or
strictly between, for the configured bounds and for the training range [0.9, 1.3].

    python tools/heuristic_gamma.py --worlds 4096 --steps 600
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cassie_warp import cli


@dataclass
class Args:
    worlds: int = 4096
    """Worlds per command distribution."""
    steps: int = 600
    """Policy steps per command distribution."""
    out: Path | None = None
    """Write the shares as JSON here."""
    verbose: bool = False
    """Also print the libraries' messages (Warp's module loads, warnings)."""


def touchdown_gammas(commands: dict, bounds: tuple[float, float], worlds: int, steps: int, seed: int = 0) -> np.ndarray:
    """The gamma issued at every touchdown of ``worlds`` worlds over ``steps`` policy steps."""
    import warp as wp

    from cassie_warp.config import EnvCfg
    from cassie_warp.kernels import commands as command_kernels
    from cassie_warp.params import GAMMA_MODES, command_params
    from cassie_warp.state import EnvBuffers

    cfg = EnvCfg(num_envs=worlds)
    for name, value in commands.items():
        setattr(cfg.commands, name, value)
    cfg.commands.gamma_mode, cfg.commands.heuristic_gamma = "heuristic", bounds
    cfg.validate()
    p = command_params(cfg)
    b = EnvBuffers.allocate(worlds, 10)
    b.gamma_rule.fill_(GAMMA_MODES["heuristic"])
    b.gamma.fill_(1.0)
    b.increment.fill_(wp.vec2(cfg.commands.increment_length, cfg.commands.increment_angle))
    b.phase.assign(np.random.default_rng(seed).uniform(0, 1, worlds).astype(np.float32))
    foot_pos = wp.zeros((worlds, 2), dtype=wp.vec3)
    args = command_kernels.clock_and_commands_inputs(p, seed, b, foot_pos)
    out = []
    for step in range(steps):
        b.step_counter.assign([step])
        wp.launch(command_kernels.clock_and_commands, dim=worlds, inputs=args)
        td = b.touchdown.numpy().any(axis=1)
        out.append(b.gamma.numpy()[td])
    return np.concatenate(out)


def shares(g: np.ndarray, bounds: tuple[float, float]) -> dict:
    lo, hi = bounds
    at_one = np.isclose(g, 1.0, atol=1e-6)
    return {
        "touchdowns": len(g),
        "at_1": float(at_one.mean()),
        "at_low_bound": float(np.isclose(g, lo, atol=1e-6).mean()),
        "at_high_bound": float(np.isclose(g, hi, atol=1e-6).mean()),
        "strictly_between_not_1": float(((g > lo + 1e-6) & (g < hi - 1e-6) & ~at_one).mean()),
        "percentiles_5_50_95": np.percentile(g, [5, 50, 95]).round(3).tolist(),
    }


def main(args: Args) -> dict:
    if args.worlds < 1 or args.steps < 1:
        cli.fail("--worlds and --steps must be positive")
    import warp as wp

    from cassie_warp.config import CommandCfg
    from cassie_warp.evaluation.protocol import RANDOM_RANGES

    wp.set_device("cpu")
    distributions = {"training": {}}
    for label, d_length, d_angle in RANDOM_RANGES:
        distributions[f"random {label}"] = {
            "mode": "random_increment",
            "increment_length": d_length,
            "increment_angle": math.radians(d_angle),
        }
    result = {}
    for bounds in ((0.9, 1.3), tuple(CommandCfg().heuristic_gamma)):
        for name, commands in distributions.items():
            row = shares(touchdown_gammas(commands, bounds, args.worlds, args.steps), bounds)
            result[f"{name} bounds {bounds}"] = row
            print(
                f"{name:22s} bounds {bounds}: at 1 {row['at_1']:.2f}  at low {row['at_low_bound']:.2f}  "
                f"at high {row['at_high_bound']:.2f}  between {row['strictly_between_not_1']:.2f}  "
                f"p5/50/95 {row['percentiles_5_50_95']}"
            )
    if args.out is not None:
        from cassie_warp import jsonio

        args.out.write_text(jsonio.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    cli.run(lambda: main(cli.parse(Args, description=__doc__)))
