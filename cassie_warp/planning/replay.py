"""The commands a controller issued in logged crossings, and a controller that issues them again.

    seqs = logged_commands(result, first_call=2)        # per world, the (L, theta) of each call
    replayed = cross(env, policy, flat_fields, ReplayController(seqs), cfg, steps)

A crossing's touchdown log holds each touchdown and the target it aimed at, not the commands. A
command issued at a touchdown of one foot sets that foot's next target (``kernels.commands``), so
it is that target less the touchdown, in the heading frame. Replayed touchdown for touchdown on
other ground (``tools/replay_commands.py``), the same sequences tell whether the policy's misses
come from the commands or from the ground under them.
"""

from __future__ import annotations

import math

import numpy as np

from cassie_warp.planning.execute import NO_CHOICE


def logged_walks(result, first_call: int, heading: float = 0.0) -> list[tuple[int, list[tuple[float, float]]]]:
    """Per world of ``result`` (an ``execute.CrossingResult``), the foot of its first call (0 left,
    1 right; -1 for a world with none) and the commands (L [m], theta [rad]) its controller issued,
    in order: one per touchdown from index ``first_call`` (the first the controller saw:
    ``CrossingCfg.warmup_touchdowns``) up to the last whose foot touched down again. ``heading``
    [rad] is the walks' reference heading (the crossings face +x)."""
    c, s = math.cos(heading), math.sin(heading)
    out = []
    for tds in result.touchdowns:
        t = np.asarray(tds, dtype=np.float64).reshape(-1, 5)
        seq = []
        for k in range(first_call, len(t)):
            later = np.flatnonzero(t[k + 1 :, 0] == t[k, 0])
            if not len(later):
                break
            dx, dy = t[k + 1 + later[0], 3:5] - t[k, 1:3]
            x, y = c * dx + s * dy, -s * dx + c * dy
            seq.append((math.hypot(x, y), math.atan2(y, x)))
        out.append((int(t[first_call, 0]) if seq else -1, seq))
    return out


def logged_commands(result, first_call: int, heading: float = 0.0) -> list[list[tuple[float, float]]]:
    """The commands of ``logged_walks``, without the feet."""
    return [seq for _, seq in logged_walks(result, first_call, heading)]


class ReplayController:
    """Issues each world's logged commands in order, one per call; standing still (a zero
    command) once they run out."""

    name = "replay"
    # Replayed commands carry no choice of their own, nor a prediction.
    last_choice = NO_CHOICE
    last_error = float("nan")

    def __init__(self, commands: list[list[tuple[float, float]]]):
        self.commands = commands
        self.calls: dict[int, int] = {}

    def __call__(self, world: int, state, field) -> tuple[float, float]:
        i = self.calls.get(world, 0)
        self.calls[world] = i + 1
        seq = self.commands[world]
        return seq[i] if i < len(seq) else (0.0, 0.0)
