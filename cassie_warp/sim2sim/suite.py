"""The validation suite: which worlds walk which commands, and how a run of them is scored.

Tests whose worlds share a command mode run as one batch of worlds (one environment per simulator)
for the longest of their durations; each test is scored over its own duration. Every world starts
at phase 0 from its initial command; touchdowns come from the clock, so both simulators issue the
same commands at the same policy steps (random increments included: the same seeded draws).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from cassie_warp import robot
from cassie_warp.config import EnvCfg
from cassie_warp.config import clean_start as clean_start_cfg

TEST_KINDS = ("constant", "random", "sequence", "in_place", "push")
# Push directions in the heading frame: forward, backward, left, right.
PUSH_DIRECTIONS = {"fwd": (1.0, 0.0), "back": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}


@dataclass
class SuiteCfg:
    tests: tuple[str, ...] = TEST_KINDS
    """Which tests to run."""
    constant_commands: tuple[tuple[float, float], ...] = ((0.3, 0.0), (0.5, 0.0), (0.8, 0.0), (0.4, 30.0), (0.4, -30.0))
    """Constant commands (L [m], theta [deg]): a subset of the sweep, one world each."""
    constant_duration: float = 17.0
    """Seconds per constant command: about 20 strides per foot after the warm-up at gamma = 1."""
    random_worlds: int = 4
    """Worlds of the random-increment test (4 x 20 s: about 200 footsteps)."""
    random_increment: tuple[float, float] = (0.3, 0.0)
    """Half-widths of the increment (dL [m], dtheta [deg]) of the random-command test."""
    random_start: tuple[float, float] = (0.3, 0.0)
    """First command (L [m], theta [deg]) of the random-command test."""
    random_duration: float = 20.0
    sequence_left: tuple[float, ...] = (0.1, 0.5, 0.7, 0.4)
    """Step lengths [m] of the left foot in the varying sequence (it moves first)."""
    sequence_right: tuple[float, ...] = (0.3, 0.7, 0.5, 0.2)
    sequence_lead_in: int = 2
    """Strides in place before the sequence (and after it, four)."""
    sequence_duration: float = 10.0
    in_place_duration: float = 30.0
    push_speed: float = 0.5
    """Pelvis velocity change of a push [m/s] (an impulse of speed x 33.3 kg)."""
    push_time: float = 3.0
    """When the push comes [s], while stepping in place."""
    push_duration: float = 8.0
    duration: float | None = None
    """Override every test's duration [s] (short smoke runs)."""
    warmup_touchdowns: int = 2
    """Touchdowns of each foot left out of the step error (the start's transient)."""
    clean_start: bool = True
    """Start from the standing pose at rest with yaw 0; else the environment's randomized reset
    (random yaw, hip-joint and pelvis-velocity noise; the same draws in both simulators)."""
    gamma: float = 1.0
    """Fixed step frequency of every test."""
    swing_ratio: float = 0.45


@dataclass
class WorldPlan:
    command: tuple[float, float]
    """Initial command (L [m], theta [rad]); in the constant mode, every command."""
    sequence: np.ndarray | None = None
    """(2, S, 2) per-foot commands of the sequence mode; the last entry repeats."""
    push: tuple[float, float, float] | None = None
    """(time [s], dv forward, dv left [m/s]) in the heading frame."""
    label: str = ""


@dataclass
class TestCase:
    name: str
    mode: str
    duration: float
    nominal: bool
    worlds: list[WorldPlan] = field(default_factory=list)


def _sequence_table(cfg: SuiteCfg) -> np.ndarray:
    # The right foot touches down first (half a cycle after the start), so its sequence begins one
    # touchdown later for the left foot to move first.
    lead, tail = cfg.sequence_lead_in, 4
    left = [0.0] * lead + list(cfg.sequence_left) + [0.0] * tail
    right = [0.0] * (lead + 1) + list(cfg.sequence_right) + [0.0] * tail
    n = max(len(left), len(right))
    left += [0.0] * (n - len(left))
    right += [0.0] * (n - len(right))
    table = np.zeros((2, n, 2), dtype=np.float32)
    table[0, :, 0], table[1, :, 0] = left, right
    return table


def build_suite(cfg: SuiteCfg) -> list[TestCase]:
    unknown = set(cfg.tests) - set(TEST_KINDS)
    if unknown:
        raise ValueError(f"unknown tests {sorted(unknown)}; choose from {TEST_KINDS}")
    d = lambda s: cfg.duration or s
    in_place = (0.0, 0.0)
    tests = []
    if "constant" in cfg.tests:
        worlds = [
            WorldPlan((float(length), math.radians(angle)), label=f"L={length:g} m, theta={angle:g} deg")
            for length, angle in cfg.constant_commands
        ]
        tests.append(TestCase("constant", "constant", d(cfg.constant_duration), True, worlds))
    if "random" in cfg.tests:
        start = (cfg.random_start[0], math.radians(cfg.random_start[1]))
        worlds = [WorldPlan(start, label=f"world {i}") for i in range(cfg.random_worlds)]
        dl, da = cfg.random_increment
        name = f"random +-{dl:g} m, +-{da:g} deg"
        tests.append(TestCase(name, "random_increment", d(cfg.random_duration), True, worlds))
    if "sequence" in cfg.tests:
        plan = WorldPlan(in_place, _sequence_table(cfg), label="L/R sequence")
        tests.append(TestCase("sequence", "sequence", d(cfg.sequence_duration), True, [plan]))
    if "in_place" in cfg.tests:
        plan = WorldPlan(in_place, label="in place")
        tests.append(TestCase("in_place", "constant", d(cfg.in_place_duration), True, [plan]))
    if "push" in cfg.tests:
        worlds = [
            WorldPlan(in_place, push=(cfg.push_time, cfg.push_speed * fx, cfg.push_speed * fy), label=name)
            for name, (fx, fy) in PUSH_DIRECTIONS.items()
        ]
        tests.append(TestCase(f"push {cfg.push_speed:g} m/s", "constant", d(cfg.push_duration), False, worlds))
    return tests


def planned_touchdowns(cfg: SuiteCfg, cycle_s: float) -> dict[str, int]:
    """Scored touchdowns of each test if no world falls: the clock's touchdowns within the test's
    duration (one every half cycle at the suite's gamma) less each foot's warm-up, times its worlds.
    A learned-gamma policy sets its own clock rate, which makes these approximate."""
    period = 0.5 * cycle_s / cfg.gamma
    return {
        t.name: len(t.worlds) * max(0, math.floor(t.duration / period + 1e-9) - 2 * cfg.warmup_touchdowns)
        for t in build_suite(cfg)
    }


def shortfall(cfg: SuiteCfg, cycle_s: float) -> str | None:
    """How ``cfg`` falls short of the full gate (every test, each with its worlds for its whole
    duration), or None when it does not; the warm-up and step frequency are ``cfg``'s in both."""
    full = SuiteCfg(warmup_touchdowns=cfg.warmup_touchdowns, gamma=cfg.gamma)
    mine = {_kind(t.name): t for t in build_suite(cfg)}
    short = [
        t
        for t in build_suite(full)
        if _kind(t.name) not in mine
        or len(mine[_kind(t.name)].worlds) < len(t.worlds)
        or mine[_kind(t.name)].duration < t.duration
    ]
    if not short:
        return None
    planned = sum(planned_touchdowns(cfg, cycle_s).values())
    gate = sum(planned_touchdowns(full, cycle_s).values())
    names = ", ".join(_kind(t.name) for t in short)
    return f"shortened run: {planned} of {gate} touchdowns; short or left out: {names}"


def _kind(name: str) -> str:
    # Test names carry their parameters ("random +-0.3 m, +-0 deg", "push 0.5 m/s").
    return name.split(" ")[0]


def group_by_mode(tests: list[TestCase]) -> dict[str, list[TestCase]]:
    groups: dict[str, list[TestCase]] = {}
    for t in tests:
        groups.setdefault(t.mode, []).append(t)
    return groups


def group_env_cfg(base: EnvCfg, suite: SuiteCfg, mode: str, num_worlds: int, policy_steps: int) -> EnvCfg:
    """The environment configuration of one group: the base's, driven by ``mode`` at a fixed gamma."""
    cfg = copy.deepcopy(base)
    cfg.num_envs = num_worlds
    c = cfg.commands
    c.mode = mode
    # A learned-gamma policy keeps choosing its step frequency; every other runs at a fixed gamma.
    c.gamma_mode = "learned" if base.commands.gamma_mode == "learned" else "fixed"
    c.fixed_gamma, c.fixed_swing_ratio = suite.gamma, suite.swing_ratio
    c.increment_length, c.increment_angle = suite.random_increment[0], math.radians(suite.random_increment[1])
    # Episodes outlast the run: a world's episode ends only when it falls.
    cfg.termination.episode_steps = policy_steps + 1
    return clean_start_cfg(cfg) if suite.clean_start else cfg


@dataclass
class WorldRecord:
    touchdowns: list[tuple[int, int, float]] = field(default_factory=list)
    """(policy step, foot, step error [m]) of each touchdown before a fall."""
    fall_step: int | None = None


def run_group(env, policy, worlds: list[WorldPlan], policy_steps: int, on_step=None) -> list[WorldRecord]:
    """Walk ``worlds`` for ``policy_steps`` policy steps; ``on_step(env, step)`` sees every step."""
    n = len(worlds)
    env.set_constant_commands(np.array([w.command for w in worlds], dtype=np.float32))
    if env.cfg.commands.mode == "sequence":
        length = max(w.sequence.shape[1] for w in worlds)
        table = np.stack(
            [
                np.concatenate(
                    [w.sequence, np.repeat(w.sequence[:, -1:], length - w.sequence.shape[1], axis=1)], axis=1
                )
                for w in worlds
            ]
        )
        env.set_sequence_commands(table)
    obs = env.reset()
    policy.reset(n)
    dt = env.cfg.sim.policy_dt
    pushes = {}
    for w, plan in enumerate(worlds):
        if plan.push is not None:
            pushes.setdefault(round(plan.push[0] / dt), []).append((w, plan.push[1:]))
    records = [WorldRecord() for _ in range(n)]
    alive = np.ones(n, dtype=bool)
    for step in range(policy_steps):
        if step in pushes:
            heading = env.buf.heading.numpy()
            dq = np.zeros((n, robot.NV), dtype=np.float32)
            for w, (fwd, left) in pushes[step]:
                c, s = math.cos(heading[w]), math.sin(heading[w])
                dq[w, 0], dq[w, 1] = c * fwd - s * left, s * fwd + c * left
            env.sim.perturb_velocity(dq)
        actions = policy.act(obs["policy"])
        obs, _, dones, _ = env.step(actions)
        fell = env.terminated.cpu().numpy() > 0
        touchdown, error = env.buf.touchdown.numpy(), env.buf.step_error.numpy()
        for w in np.flatnonzero(alive):
            if fell[w]:
                records[w].fall_step = step
                alive[w] = False
                continue
            for foot in (0, 1):
                if touchdown[w, foot]:
                    records[w].touchdowns.append((step, foot, float(error[w, foot])))
        policy.reset_done(dones)
        if on_step is not None:
            on_step(env, step)
    return records


def score(test: TestCase, records: list[WorldRecord], policy_dt: float, warmup: int) -> dict:
    """Fall rate and step error of one test over its own duration."""
    steps = round(test.duration / policy_dt)
    errors, per_world, falls = [], [], 0
    for plan, rec in zip(test.worlds, records):
        fell = rec.fall_step is not None and rec.fall_step < steps
        falls += fell
        seen = [0, 0]
        mine = []
        for step, foot, err in rec.touchdowns:
            if step >= steps:
                break
            seen[foot] += 1
            if seen[foot] > warmup:
                mine.append(err)
        errors += mine
        per_world.append({
            "label": plan.label,
            "fell": bool(fell),
            "fall_time_s": (rec.fall_step + 1) * policy_dt if fell else None,
            "touchdowns": len(mine),
            "step_error_mean": float(np.mean(mine)) if mine else None,
        })  # fmt: skip
    return {
        "test": test.name,
        "nominal": test.nominal,
        "duration_s": test.duration,
        "worlds": len(test.worlds),
        "falls": falls,
        "fall_rate": falls / len(test.worlds),
        "touchdowns": len(errors),
        "step_error_mean": float(np.mean(errors)) if errors else None,
        "step_error_std": float(np.std(errors)) if errors else None,
        **({} if errors else {"step_error_note": "no scored touchdown (after the warm-up, before a fall)"}),
        "per_world": per_world,
    }


def run_suite(make_env, make_policy, base_cfg: EnvCfg, suite: SuiteCfg, on_step=None) -> dict[str, dict]:
    """Every test on one simulator: ``make_env(cfg)`` builds an environment, ``make_policy(env)`` a
    policy for it. ``on_step(env, step, layout)`` sees every policy step, ``layout[w]`` being
    (test name, index within the test) of the environment's world ``w``."""
    tests = build_suite(suite)
    results = {}
    dt = base_cfg.sim.policy_dt
    for mode, group in group_by_mode(tests).items():
        worlds = [w for t in group for w in t.worlds]
        layout = [(t.name, i) for t in group for i in range(len(t.worlds))]
        steps = round(max(t.duration for t in group) / dt)
        env = make_env(group_env_cfg(base_cfg, suite, mode, len(worlds), steps))
        hook = None if on_step is None else (lambda e, s, layout=layout: on_step(e, s, layout))
        records = run_group(env, make_policy(env), worlds, steps, hook)
        k = 0
        for t in group:
            results[t.name] = score(t, records[k : k + len(t.worlds)], dt, suite.warmup_touchdowns)
            k += len(t.worlds)
    return {t.name: results[t.name] for t in tests}
