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
