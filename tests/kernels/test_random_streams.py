"""Random draws of one reset or one command stage are independent, and stages never share a stream."""

import numpy as np
import pytest
import warp as wp

from cassie_warp import robot
from cassie_warp.config import EnvCfg
from cassie_warp.kernels import events, rng
from cassie_warp.params import GAMMA_MODES, command_params, reset_params
from cassie_warp.state import EnvBuffers
from test_command_stage import run_stage

# (worlds, bound): with 4096 samples a correlation estimate has a standard deviation of about
# 0.016, so 0.05 is three of them; 65536 worlds check a five times tighter bound at five.
SIZES = [(4096, 0.05), (65536, 0.02)]
BODIES, DOFS, GEOMS = 4, 3, 3


def assert_uncorrelated(columns: dict[str, np.ndarray], bound: float) -> None:
    names = list(columns)
    data = np.stack([np.asarray(columns[k], dtype=np.float64) for k in names])
    assert np.all(data.std(axis=1) > 0), [k for k, row in zip(names, data) if row.std() == 0]
    corr = np.corrcoef(data)
    bad = [
        (names[i], names[j], round(float(corr[i, j]), 3))
        for i in range(len(names))
        for j in range(i + 1, len(names))
        if abs(corr[i, j]) >= bound
    ]
    assert not bad, bad


def run_reset(cfg: EnvCfg, step: int = 5):
    """One reset of every world of ``cfg`` (seed 2, policy step ``step``); the simulator's outputs."""
    N = cfg.num_envs
    cp, rp = command_params(cfg), reset_params(cfg, pelvis_body=1)
    b = EnvBuffers.allocate(N, 10)
    b.gamma_rule.fill_(GAMMA_MODES["sampled"])
    b.step_counter.assign([step])
    ones = lambda k, dtype=float: wp.array(np.ones((k, 3) if dtype is wp.vec3 else k, np.float32), dtype=dtype)  # noqa: E731
    qpos, qvel = wp.zeros((N, robot.NQ), dtype=float), wp.zeros((N, robot.NV), dtype=float)
    delay = wp.zeros(N, dtype=float)
    mass, damping = wp.zeros((N, BODIES), dtype=float), wp.zeros((N, DOFS), dtype=float)
    inertia, ipos = wp.zeros((N, BODIES), dtype=wp.vec3), wp.zeros((N, BODIES), dtype=wp.vec3)
    friction = wp.zeros((N, GEOMS), dtype=wp.vec3)
    wp.launch(
        events.reset_worlds,
        dim=N,
        inputs=[
            rp, cp, 2, b.step_counter, b.command_length_max, wp.array(robot.STANDING_QPOS, dtype=float),
            wp.array(robot.MOTOR_QPOS, dtype=int), b.constant_cmd, b.external_gamma, b.external_ratio, b.gamma_rule,
            ones(BODIES), ones(BODIES, wp.vec3), wp.zeros(BODIES, dtype=wp.vec3), ones(DOFS), ones(GEOMS, wp.vec3),
            wp.array(np.arange(GEOMS), dtype=int), wp.full(N, True, dtype=wp.bool),
        ],
        outputs=[
            qpos, qvel, delay, mass, inertia, ipos, damping, friction, b.phase, b.gamma, b.swing_ratio, b.heading,
            b.turn_rate, b.pending_cmd, b.foot_cmd, b.last_cmd, b.cmd_average, b.td_count, b.episode_step,
            b.episode_terms, b.prev_action, b.prev_torque,
        ],
    )  # fmt: skip
    return b, qpos, qvel, delay, mass, ipos, damping, friction


@pytest.mark.parametrize("N, bound", SIZES)
def test_draws_of_one_reset_are_independent(N, bound):
    cfg = EnvCfg(num_envs=N)
    cfg.commands.turn_rate = (-0.5, 0.5)
    b, qpos, qvel, delay, mass, ipos, damping, friction = run_reset(cfg)
    q, v, cmd, ip = qpos.numpy(), qvel.numpy(), b.pending_cmd.numpy(), ipos.numpy()
    columns = {
        "yaw": b.heading.numpy(),
        "hip_roll_noise": q[:, robot.MOTOR_QPOS[0]],
        "hip_pitch_noise": q[:, robot.MOTOR_QPOS[7]],
        "pelvis_vx": v[:, 0],
        "pelvis_vy": v[:, 1],
        "torque_delay": delay.numpy(),
        "com_x": ip[:, 1, 0],
        "com_z": ip[:, 1, 2],
        "swing_ratio": b.swing_ratio.numpy(),
        "gamma": b.gamma.numpy(),
        "length": cmd[:, 0],
        "angle": cmd[:, 1],
        "phase": b.phase.numpy(),
        "turn_rate": b.turn_rate.numpy(),
    }
    # One element of each per-element kind: all pairs of ~20 quantities keep the chance of a
    # 3-sigma estimate small; the elements among themselves are checked next.
    m, d, f = mass.numpy(), damping.numpy(), friction.numpy()[:, :, 0]
    assert_uncorrelated({**columns, "mass_0": m[:, 0], "damping_0": d[:, 0], "friction_0": f[:, 0]}, bound)
    assert_uncorrelated(
        {
            "mass_0": m[:, 0],
            "mass_last": m[:, -1],
            "damping_0": d[:, 0],
            "damping_last": d[:, -1],
            "friction_last": f[:, -1],
        },
        bound,
    )
    # Per element: the factors of one world's bodies differ, and stay within their range.
    assert (m.std(axis=1) > 0).all()
    assert m.min() >= cfg.randomization.mass_scale[0] and m.max() <= cfg.randomization.mass_scale[1]


@pytest.mark.parametrize("N, bound", SIZES)
def test_draws_of_one_command_stage_are_independent(N, bound):
    cfg = EnvCfg(num_envs=N)
    cfg.commands.turn_rate = (-0.5, 0.5)
    cfg.commands.resample_prob = 1.0
    p = command_params(cfg)
    b = EnvBuffers.allocate(N, 10)
    b.gamma_rule.fill_(GAMMA_MODES["sampled"])
    b.command_length_max.fill_(0.5)
    run_stage(p, b, wp.zeros((N, 2), dtype=wp.vec3), 11)
    cmd = b.pending_cmd.numpy()
    assert_uncorrelated(
        {
            "swing_ratio": b.swing_ratio.numpy(),
            "gamma": b.gamma.numpy(),
            "length": cmd[:, 0],
            "angle": cmd[:, 1],
            "turn_rate": b.turn_rate.numpy(),
        },
        bound,
    )


@wp.kernel
def stream_states(seed: int, stages: int, out: wp.array3d[wp.uint32]):
    stage, step, world = wp.tid()
    out[stage, step, world] = rng.stream(seed, stage, step, world)


def test_streams_of_neighbouring_steps_never_coincide():
    steps, worlds = 64, 512
    out = wp.zeros((int(rng.NUM_STREAMS), steps, worlds), dtype=wp.uint32)
    wp.launch(stream_states, dim=out.shape, inputs=[7, int(rng.NUM_STREAMS)], outputs=[out])
    s = out.numpy().astype(np.int64)
    c, r, o = int(rng.STREAM_COMMANDS), int(rng.STREAM_RESET), int(rng.STREAM_OBSERVATIONS)
    for a, b in ((c, r), (c, o), (r, o)):
        for shift in (-1, 0, 1):
            lo, hi = max(0, shift), steps + min(0, shift)
            assert not np.any(s[a, lo:hi] == s[b, lo - shift : hi - shift]), (a, b, shift)
    # Neighbouring worlds and steps of one stage differ too.
    assert not np.any(s[:, :, 1:] == s[:, :, :-1]) and not np.any(s[:, 1:] == s[:, :-1])


def test_torque_delay_is_drawn_in_seconds():
    """The delay is drawn in seconds, continuously: the same seed draws the same delays at 1.25 and
    2.5 ms (fractional physics steps where they fall between steps), uniform over the range."""
    seconds = {}
    for dt in (0.00125, 0.0025):
        cfg = EnvCfg(num_envs=4096)
        cfg.sim.physics_dt = dt
        seconds[dt] = run_reset(cfg)[3].numpy().astype(np.float64) * dt
        cfg.randomization.enabled = False
        assert np.allclose(run_reset(cfg)[3].numpy() * dt, 0.003, rtol=1e-6)
    np.testing.assert_allclose(seconds[0.00125], seconds[0.0025], rtol=1e-6)
    s = seconds[0.0025]
    lo, hi = EnvCfg().randomization.torque_delay
    assert lo <= s.min() < lo + 1e-5 and hi - 1e-5 < s.max() <= hi
    # Uniform: mean 3 ms and standard deviation 2 ms / sqrt(12), each within 4 of its standard errors.
    assert abs(s.mean() - 0.003) < 4 * 0.000577 / 64 and abs(s.std() - 0.000577) < 4 * 0.000258 / 64
    # Continuous, not rounded: rounding drew only 1 or 2 steps (2.5 or 5 ms) at 2.5 ms; now almost
    # no draw is a whole number of steps.
    steps = s / 0.0025
    assert np.mean(np.abs(steps - np.round(steps)) < 1e-3) < 0.01
