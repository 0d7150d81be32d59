"""Roll a policy out in many worlds at once and collect one record per clock touchdown.

The loop never waits for the device between policy steps: every quantity a touchdown needs is
copied on the device into a chunk of history, and the chunk comes to the host every
``chunk`` steps (one synchronisation), where the touchdowns are picked out.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch

from cassie_warp.config import ClockCfg, CommandCfg, EnvCfg, footstep_env_cfg


@dataclass
class EvalSettings:
    """What every experiment shares: where it runs, the physics, and what is randomized."""

    device: str = "cpu"
    backend: str = "newton"
    """Simulator: newton (on ``device``) or mujoco (C MuJoCo on the CPU's cores, ~10x faster there)."""
    seed: int = 0
    """Seed of the environment's random draws (initial joint noise and heading, sampled increments)."""
    reference_physics: bool = False
    """Physics at the 2 kHz reference settings instead of the training settings (800 Hz)."""
    obs_noise: bool = False
    """Keep the training observation noise."""
    randomize_dynamics: bool = False
    """Keep the training dynamics randomization (masses, damping, friction, CoM, torque delay)."""
    test_stand: bool = False
    """Weld the pelvis in the air: the robot cannot fall, which only checks the pipeline."""
    cycle_steps: float | None = None
    """Policy steps per gait cycle (default: the training clock's). Shorter cycles are for quick
    pipeline checks only: the policy was trained on its own clock."""
    sync_every: int = 64
    """Policy steps between host reads of the recorded history (and checks for the end of a run)."""
    clock_actions: int = 0
    """The policy's actions beyond the motors' (``Context`` sets it from the policy): 1 (gamma) or
    2 (and the swing ratio) make every environment the learned-gamma variant, in which the policy
    chooses gamma wherever an experiment would fix it; the random-command test still runs the
    rules beside it."""

    @property
    def cycle(self) -> float:
        return self.cycle_steps if self.cycle_steps else ClockCfg().cycle_steps


def make_env_cfg(settings: EvalSettings, num_envs: int, max_steps: int, **commands) -> EnvCfg:
    """The play configuration (no observation noise, no dynamics randomization unless asked) with
    episodes longer than the run, so that only a fall ends one; ``commands`` sets CommandCfg fields."""
    cfg = footstep_env_cfg(play=True, num_envs=num_envs, fast_physics=not settings.reference_physics)
    cfg.seed = settings.seed
    cfg.observations.noise = settings.obs_noise
    cfg.randomization.enabled = settings.randomize_dynamics
    cfg.sim.test_stand = settings.test_stand
    cfg.termination.episode_steps = max_steps + 10
    cfg.clock.cycle_steps = settings.cycle
    for name, value in commands.items():
        if name.startswith("sim_"):
            setattr(cfg.sim, name[4:], value)
        else:
            setattr(cfg.commands, name, value)
    if settings.clock_actions:
        cfg.commands.gamma_mode = "learned"
        cfg.commands.learn_swing_ratio = settings.clock_actions == 2
    return cfg


def make_env(settings: EvalSettings, num_envs: int, max_steps: int, **commands):
    from cassie_warp.env import CassieFootstepEnv

    cfg = make_env_cfg(settings, num_envs, max_steps, **commands)
    return CassieFootstepEnv(cfg, device=settings.device, backend=settings.backend)


_FIELDS = ("world", "foot", "step", "index", "command", "target", "position", "error", "heading", "gamma")


@dataclass
class Touchdowns:
    """Columnar touchdown records, in time order.

    world, foot (0 left, 1 right), step (policy step, from 0, in which the touchdown happened),
    index (the foot's touchdown count before this one: 0 for its first), command (L, theta) the
    target was made from, target and position (world ground plane [m]), error [m], heading [rad],
    gamma (the clock's rate over the half cycle that ended with this touchdown, set at or one policy
    step after the previous touchdown).
    """

    world: np.ndarray
    foot: np.ndarray
    step: np.ndarray
    index: np.ndarray
    command: np.ndarray
    target: np.ndarray
    position: np.ndarray
    error: np.ndarray
    heading: np.ndarray
    gamma: np.ndarray

    @classmethod
    def empty(cls) -> Touchdowns:
        z = np.zeros(0)
        return cls(
            z.astype(int),
            z.astype(int),
            z.astype(int),
            z.astype(int),
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            z,
            z,
            z,
        )

    @classmethod
    def concat(cls, parts: list[Touchdowns]) -> Touchdowns:
        if not parts:
            return cls.empty()
        return cls(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS})

    def __len__(self) -> int:
        return len(self.error)

    def select(self, mask: np.ndarray) -> Touchdowns:
        return Touchdowns(**{f: getattr(self, f)[mask] for f in _FIELDS})

    def same_side_length(self) -> np.ndarray:
        """Distance from each touchdown to the previous touchdown of the same foot (NaN for a
        foot's first), within these records."""
        out = np.full(len(self), np.nan)
        for w in np.unique(self.world):
            for f in (0, 1):
                idx = np.flatnonzero((self.world == w) & (self.foot == f))
                if len(idx) > 1:
                    out[idx[1:]] = np.linalg.norm(np.diff(self.position[idx], axis=0), axis=1)
        return out

    def to_json(self) -> dict:
        return {
            "world": self.world.tolist(),
            "foot": self.foot.tolist(),
            "step": self.step.tolist(),
            "index": self.index.tolist(),
            "command": np.round(self.command, 5).tolist(),
            "target": np.round(self.target, 5).tolist(),
            "position": np.round(self.position, 5).tolist(),
            "error": np.round(self.error, 6).tolist(),
            "heading": np.round(self.heading, 5).tolist(),
            "gamma": np.round(self.gamma, 5).tolist(),
        }


@dataclass
class Rollout:
    touchdowns: Touchdowns
    """Every touchdown before its world's first fall."""
    fall_step: np.ndarray
    """(N,) policy step of each world's first fall, -1 if it never fell."""
    start_feet: np.ndarray
    """(N, 2, 2) ground-plane foot positions after the reset."""
    start_heading: np.ndarray
    """(N,) heading after the reset [rad]."""
    steps: int
    policy_dt: float
    wall_s: float

    @property
    def fell(self) -> np.ndarray:
        return self.fall_step >= 0


class _Recorder:
    """Device-side history of the last ``chunk`` policy steps; flushed into touchdown records."""

    def __init__(self, env, chunk: int):
        import warp as wp

        b, n, dev = env.buf, env.num_envs, env.device
        self.views = {
            "touchdown": wp.to_torch(b.touchdown),
            "error": wp.to_torch(b.step_error),
            "target": wp.to_torch(b.target),
            "command": wp.to_torch(b.foot_cmd),
            "index": wp.to_torch(b.td_count),
            "heading": wp.to_torch(b.heading),
            "gamma": wp.to_torch(b.gamma),
            # Where the stage kernel measured each touchdown (the simulator's foot positions move
            # on when a world is reset in the same step).
            "position": wp.to_torch(b.touchdown_pos),
        }
        v = self.views
        self.hist = {k: torch.zeros((chunk, *t.shape), dtype=t.dtype, device=dev) for k, t in v.items()}
        self.hist["fall"] = torch.zeros((chunk, n), dtype=torch.float32, device=dev)
        self.chunk, self.fill, self.base = chunk, 0, 0
        self.parts: list[Touchdowns] = []
        self.fall_step = np.full(n, -1, dtype=np.int64)

    def before_step(self) -> None:
        # The kernel measures a touchdown against the target as it was before the step, and then
        # replaces it; the command and count likewise.
        i = self.fill
        for k in ("target", "command", "index", "heading", "gamma"):
            self.hist[k][i].copy_(self.views[k])

    def after_step(self, falls: torch.Tensor) -> bool:
        """Record the step; when the chunk is full, flush it and return True."""
        i = self.fill
        for k in ("touchdown", "error", "position"):
            self.hist[k][i].copy_(self.views[k])
        self.hist["fall"][i].copy_(falls)
        self.fill += 1
        if self.fill < self.chunk:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        if self.fill == 0:
            return
        h = {k: t[: self.fill].cpu().numpy() for k, t in self.hist.items()}
        t_idx, w_idx, f_idx = np.nonzero(h["touchdown"])
        self.parts.append(
            Touchdowns(
                world=w_idx.astype(np.int64),
                foot=f_idx.astype(np.int64),
                step=(self.base + t_idx).astype(np.int64),
                index=h["index"][t_idx, w_idx, f_idx].astype(np.int64),
                command=h["command"][t_idx, w_idx, f_idx].astype(np.float64),
                target=h["target"][t_idx, w_idx, f_idx].astype(np.float64),
                position=h["position"][t_idx, w_idx, f_idx, :2].astype(np.float64),
                error=h["error"][t_idx, w_idx, f_idx].astype(np.float64),
                heading=h["heading"][t_idx, w_idx].astype(np.float64),
                gamma=h["gamma"][t_idx, w_idx].astype(np.float64),
            )
        )
        t_fall, w_fall = np.nonzero(h["fall"] > 0)
        for t, w in zip(t_fall, w_fall):
            if self.fall_step[w] < 0:
                self.fall_step[w] = self.base + t
        self.base += self.fill
        self.fill = 0

    def touchdowns(self) -> Touchdowns:
        td = Touchdowns.concat(self.parts)
        # A fall resets the world into a new episode; what follows belongs to no test.
        limit = np.where(self.fall_step >= 0, self.fall_step, np.iinfo(np.int64).max)
        return td.select(td.step < limit[td.world])


@dataclass
class Progress:
    """How a rollout reports how far it is: one line through ``write`` every ``every_s`` seconds."""

    label: str
    """What runs (the experiment's name), at the start of each line."""
    write: Callable[[str], None] = print
    every_s: float = 5.0


def _status(rec: _Recorder, count: torch.Tensor, steps: int, max_steps: int, min_touchdowns: int, wall: float) -> str:
    fell = rec.fall_step >= 0
    if rec.fill:
        # Falls since the last flush are still in the device-side history.
        fell = fell | (rec.hist["fall"][: rec.fill] > 0).any(dim=0).cpu().numpy()
    n = len(fell)
    text = f"step {steps} of {'at most ' if min_touchdowns else ''}{max_steps}, {steps / max(wall, 1e-9):.1f} steps/s"
    if min_touchdowns:
        done = (count.sum(dim=1).cpu().numpy() >= min_touchdowns) | fell
        text += f", {int(done.sum())}/{n} worlds done ({min_touchdowns} touchdowns or a fall)"
    return text + f", {int(fell.sum())}/{n} fell, {wall:.0f} s"


def rollout(
    env,
    policy,
    *,
    min_touchdowns: int = 0,
    min_steps: int = 0,
    max_steps: int,
    before_step: Callable[[int], None] | None = None,
    chunk: int = 64,
    progress: Progress | None = None,
) -> Rollout:
    """Run ``policy`` from the environment's current (freshly reset) state until every world has
    ``min_touchdowns`` touchdowns (both feet together) or has fallen, and at least ``min_steps``
    policy steps have run; never more than ``max_steps``. ``before_step(t)`` runs on the host before
    step ``t`` (pushes). With ``progress``, a status line every ``progress.every_s`` seconds."""
    import warp as wp

    t0 = last_line = time.perf_counter()
    n = env.num_envs
    rec = _Recorder(env, chunk)
    count = rec.views["index"]
    start_feet = env.sim.foot_pos.numpy()[:, :, :2].astype(np.float64)
    start_heading = rec.views["heading"].cpu().numpy().astype(np.float64)
    policy.reset(n)
    obs = env.get_observations()["policy"]
    steps = 0
    with torch.no_grad():
        for t in range(max_steps):
            if before_step is not None:
                before_step(t)
            actions = policy.act(obs)
            rec.before_step()
            out, _, dones, extras = env.step(actions.to(env.device))
            obs = out["policy"]
            flushed = rec.after_step(dones * (1.0 - extras["time_outs"]))
            policy.reset_done(dones)
            steps = t + 1
            # The clock is read every step, the device only when a line is due.
            if progress is not None and time.perf_counter() - last_line >= progress.every_s:
                last_line = time.perf_counter()
                status = _status(rec, count, steps, max_steps, min_touchdowns, last_line - t0)
                progress.write(f"{progress.label}: {status}")
            if flushed or steps == max_steps:
                rec.flush()
                if steps >= min_steps:
                    done = (count.sum(dim=1).cpu().numpy() >= min_touchdowns) | (rec.fall_step >= 0)
                    if done.all():
                        break
    rec.flush()
    wp.synchronize_device(env.wp_device)
    return Rollout(
        touchdowns=rec.touchdowns(),
        fall_step=rec.fall_step.copy(),
        start_feet=start_feet,
        start_heading=start_heading,
        steps=steps,
        policy_dt=env.cfg.sim.policy_dt,
        wall_s=time.perf_counter() - t0,
    )


def steps_for(settings: EvalSettings, touchdowns: int, gamma_min: float = 1.0) -> int:
    """A safe step budget for ``touchdowns`` touchdowns (both feet) at the slowest clock."""
    if settings.clock_actions:
        gamma_min = min(gamma_min, CommandCfg().gamma[0])
    return int(np.ceil(0.5 * touchdowns * settings.cycle / gamma_min)) + 2 * settings.sync_every


def device_info(device: str) -> dict:
    info = {"device": device, "host": platform.node(), "cpu": platform.processor() or platform.machine()}
    if device.startswith("cuda") and torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(torch.device(device))
    else:
        info["gpu"] = None
    return info


def physics_info(env) -> dict:
    sim = asdict(env.cfg.sim)
    sim["model_xml"] = str(sim["model_xml"])
    return {"substeps": env.sim.substeps, **sim}


def summary_stats(x: np.ndarray) -> dict:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return {"n": 0, "mean": None, "std": None, "median": None, "p90": None}
    return {
        "n": int(len(x)),
        "mean": float(x.mean()),
        "std": float(x.std()),
        "median": float(np.median(x)),
        "p90": float(np.percentile(x, 90)),
    }
