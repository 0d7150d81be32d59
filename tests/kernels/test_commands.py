"""Command geometry and the step-frequency rules (fixed, linear, heuristic)."""

import math

import numpy as np
import pytest
import warp as wp

from cassie_warp.kernels import commands


def test_command_offset_polar_in_heading_frame():
    off = np.array(commands.command_offset(wp.vec2(0.5, 0.0), 0.0))
    assert np.allclose(off, [0.5, 0.0], atol=1e-6)
    off = np.array(commands.command_offset(wp.vec2(0.5, math.pi / 2), 0.0))  # theta > 0 is to the left
    assert np.allclose(off, [0.0, 0.5], atol=1e-6)
    off = np.array(commands.command_offset(wp.vec2(0.4, 0.3), 0.5))
    assert np.allclose(off, [0.4 * math.cos(0.8), 0.4 * math.sin(0.8)], atol=1e-6)


@pytest.mark.parametrize("length", [0.0, 0.4, 0.8, 1.2])
def test_gamma_linear(length):
    expected = (1 - min(length / 0.8, 1.0)) * (1.3 - 0.9) + 0.9
    assert commands.gamma_linear(length, 0.8, 0.9, 1.3) == pytest.approx(expected, abs=1e-6)


def test_gamma_heuristic_branches():
    # Delta < 0.2: unchanged frequency.
    assert commands.gamma_heuristic(wp.vec2(0.5, 0.0), wp.vec2(0.6, 0.05)) == pytest.approx(1.0)
    # Delta >= 0.2, shorter target in about the same direction: (L_avg / L_tar)^2.
    avg, tar = (0.6, 0.1), (0.3, 0.05)
    assert commands.gamma_heuristic(wp.vec2(*avg), wp.vec2(*tar)) == pytest.approx((0.6 / 0.3) ** 2, rel=1e-5)
    # Delta >= 0.2 otherwise (a longer step): 1 / (0.8 + Delta)^2.
    avg, tar = (0.2, 0.0), (0.7, 0.0)
    delta = math.hypot(0.5, 0.0)
    assert commands.gamma_heuristic(wp.vec2(*avg), wp.vec2(*tar)) == pytest.approx(1 / (0.8 + delta) ** 2, rel=1e-5)
    # Shorter but turning by more than pi/10: the third branch too.
    avg, tar = (0.6, 0.0), (0.3, 0.5)
    delta = math.hypot(0.3, 0.5)
    assert commands.gamma_heuristic(wp.vec2(*avg), wp.vec2(*tar)) == pytest.approx(1 / (0.8 + delta) ** 2, rel=1e-5)


@wp.kernel
def _draw_increments(
    p: commands.CommandParams,
    previous_in: wp.array[wp.vec2],
    size_in: wp.vec2,
    disc: int,
    command_out: wp.array[wp.vec2],
):
    i = wp.tid()
    rng = wp.rand_init(11, i)
    if disc != 0:
        command, rng = commands.disc_increment_command(previous_in[i], size_in[0], rng, p)
    else:
        command, rng = commands.increment_command(previous_in[i], size_in, rng, p)
    command_out[i] = command


def _draws(previous, size, disc, length=(0.0, 0.8), min_increment=0.01, angle=(-math.pi, math.pi)):
    from cassie_warp.config import EnvCfg
    from cassie_warp.params import command_params

    cfg = EnvCfg()
    cfg.commands.step_length, cfg.commands.min_increment = length, min_increment
    cfg.commands.step_angle = angle
    prev = wp.array(np.asarray(previous, dtype=np.float32), dtype=wp.vec2)
    out = wp.zeros(len(previous), dtype=wp.vec2)
    wp.launch(_draw_increments, dim=len(previous), inputs=[command_params(cfg), prev, wp.vec2(*size), int(disc)], outputs=[out])
    return out.numpy()


def _points(polar):
    return np.stack([polar[:, 0] * np.cos(polar[:, 1]), polar[:, 0] * np.sin(polar[:, 1])], -1)


def test_disc_increment_moves_the_point_uniformly_within_the_disc():
    n, radius = 4000, 0.3
    previous = np.tile([0.4, 0.2], (n, 1))
    new = _draws(previous, (radius, 0.0), disc=True)
    moved = _points(new) - _points(previous)
    dist = np.linalg.norm(moved, axis=1)
    assert dist.max() <= radius + 1e-5 and dist.min() >= 0.01 - 1e-6
    # Uniform in the disc: mean offset ~0, mean squared distance r^2 / 2, every direction drawn.
    assert np.abs(moved.mean(0)).max() < 0.01
    assert np.mean(dist**2) == pytest.approx(radius**2 / 2, rel=0.05)
    sideways = np.abs(moved[:, 1]) > 0.25
    assert sideways.mean() > 0.02  # a polar +-20 deg increment of a 0.4 m step never moves 0.25 m sideways


def test_disc_increment_clips_the_length_and_keeps_the_direction_of_a_zero_step():
    n = 2000
    new = _draws(np.tile([0.75, 0.0], (n, 1)), (0.3, 0.0), disc=True)
    assert new[:, 0].max() <= 0.8 + 1e-6 and (new[:, 0] > 0.79).any()
    assert np.all(np.abs(new[:, 1]) <= math.pi + 1e-6)
    # A command of length 0 keeps a direction when the draw lands on it.
    same = _draws(np.tile([0.0, 1.0], (4, 1)), (0.0, 0.0), disc=True, min_increment=0.0)
    assert np.allclose(same, [[0.0, 1.0]] * 4, atol=1e-6)


def test_disc_increment_keeps_commands_within_the_range_of_directions():
    n, sector = 4000, math.radians(60)
    # From straight ahead, from the sector's edge and from a sideways command outside it, where
    # a draw that finds no direction inside the sector in 16 tries has its direction clipped.
    for start, within in (([0.4, 0.0], 1.0), ([0.3, sector], 1.0), ([0.3, math.pi / 2], 0.95)):
        new = _draws(np.tile(start, (n, 1)), (0.3, 0.0), disc=True, angle=(-sector, sector))
        assert np.all(np.abs(new[:, 1]) <= sector + 1e-6)
        moved = np.linalg.norm(_points(new) - _points(np.tile(start, (n, 1))), axis=1)
        assert np.mean(moved <= 0.3 + 1e-5) >= within
    # Inside the sector the draws still spread over it: some turn by more than 30 degrees.
    new = _draws(np.tile([0.4, 0.0], (n, 1)), (0.3, 0.0), disc=True, angle=(-sector, sector))
    assert (np.abs(new[:, 1]) > math.radians(30)).mean() > 0.05
    # The full range draws backward steps from a short forward one; the sector never does.
    short = np.tile([0.1, 0.0], (n, 1))
    assert (np.abs(_draws(short, (0.3, 0.0), disc=True)[:, 1]) > math.pi / 2).mean() > 0.2
    assert np.all(np.abs(_draws(short, (0.3, 0.0), disc=True, angle=(-sector, sector))[:, 1]) <= sector + 1e-6)


def test_polar_increment_stays_within_its_half_widths():
    n = 2000
    previous = np.tile([0.4, 0.0], (n, 1))
    new = _draws(previous, (0.3, math.radians(20)), disc=False)
    assert np.all(np.abs(new[:, 0] - 0.4) <= 0.3 + 1e-6)
    assert np.all(np.abs(new[:, 1]) <= math.radians(20) + 1e-6)
    assert np.abs(_points(new)[:, 1]).max() < 0.7 * math.sin(math.radians(20)) + 1e-5
