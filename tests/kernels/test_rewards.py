"""Every reward term's @wp.func against a NumPy reference, edge cases included."""

import math

import numpy as np
import pytest
import warp as wp

from cassie_warp.config import REWARD_TERMS, RewardCfg
from cassie_warp.kernels import rewards


def test_reward_columns_match_config():
    assert tuple(f for f in RewardCfg.__dataclass_fields__ if f in REWARD_TERMS) == REWARD_TERMS
    assert len(REWARD_TERMS) == rewards.NUM_TERMS


@pytest.mark.parametrize("force,e_swing", [(0.0, 1.0), (125.0, 0.5), (400.0, 1.0), (400.0, 0.0)])
def test_foot_force(force, e_swing):
    expected = 1.0 - e_swing * min(force / 250.0, 1.0)
    assert rewards.foot_force_term(force, e_swing, 250.0) == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("speed,e_stance", [(0.0, 1.0), (1.0, 0.3), (5.0, 1.0)])
def test_foot_speed(speed, e_stance):
    expected = 1.0 - e_stance * min(speed / 2.0, 1.0)
    assert rewards.foot_speed_term(speed, e_stance, 2.0) == pytest.approx(expected, abs=1e-6)


def quat_xyzw_from_yaw_pitch(yaw, pitch):
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    # q = Rz(yaw) * Ry(pitch), as (x, y, z, w)
    w = cy * cp
    x = -sy * sp
    y = cy * sp
    z = sy * cp
    return np.array([x, y, z, w])


@pytest.mark.parametrize("yaw,pitch,heading", [(0.0, 0.0, 0.0), (0.3, 0.0, 0.3), (0.3, 0.0, 0.0), (1.0, 0.2, 0.5)])
def test_orientation(yaw, pitch, heading):
    q = quat_xyzw_from_yaw_pitch(yaw, pitch)
    q_ref = np.array([0, 0, math.sin(heading / 2), math.cos(heading / 2)])
    expected = math.exp(-30.0 * (1.0 - float(q @ q_ref) ** 2))
    assert rewards.orientation_term(wp.quat(*q), heading) == pytest.approx(expected, abs=1e-5)
    if yaw == heading and pitch == 0.0:
        assert expected == pytest.approx(1.0)


def test_pelvis_stability():
    w, a = np.array([0.1, -0.2, 0.3]), np.array([1.0, -2.0, 0.5])
    expected = math.exp(-(0.25 * np.abs(w).sum() + 0.05 * np.abs(a).sum()))
    assert rewards.pelvis_stability_term(wp.vec3(*w), wp.vec3(*a)) == pytest.approx(expected, abs=1e-6)
    assert rewards.pelvis_stability_term(wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 0.0)) == pytest.approx(1.0)


@pytest.mark.parametrize("change,gain", [(0.0, 0.5), (0.4, 0.5), (80.0, 0.025)])
def test_smoothness(change, gain):
    assert rewards.smoothness_term(change, gain) == pytest.approx(math.exp(-gain * change), abs=1e-6)


def progress_reference(prev, now, target, vel, small, gain=100.0):
    if small:
        return 0.5 * (math.exp(-3 * abs(vel[0])) + math.exp(-3 * abs(vel[1])))
    gained = np.linalg.norm(np.subtract(prev, target)) - np.linalg.norm(np.subtract(now, target))
    return float(np.clip(gain * gained, -2.0, 4.0))


@pytest.mark.parametrize(
    "prev,now,target,vel,small",
    [
        ((0.0, 0.0), (0.01, 0.0), (1.0, 0.0), (0.4, 0.0), False),  # moving toward the target
        ((0.0, 0.0), (-0.01, 0.0), (1.0, 0.0), (-0.4, 0.0), False),  # moving away
        ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), False),  # zero step: at the target, still
        ((0.0, 0.0), (0.1, 0.0), (1.0, 0.0), (4.0, 0.0), False),  # clipped
        ((0.0, 0.0), (0.005, 0.0), (0.05, 0.0), (0.2, -0.1), True),  # step < 0.1 m: velocity form
        ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), True),  # in place and still: maximal
    ],
)
def test_pelvis_progress(prev, now, target, vel, small):
    t = wp.vec2(*target)
    got = rewards.pelvis_progress_term(wp.vec2(*prev), wp.vec2(*now), t, t, wp.vec2(*vel), small, 100.0, 0)
    assert got == pytest.approx(progress_reference(prev, now, target, vel, small), abs=1e-4)


def test_progress_charges_the_target_jump():
    # The target jumps 0.2 m ahead while the pelvis gains 0.01 m: the paper's form pays the 0.01 m
    # (measured to the new target), the potential form charges the jump back, unclamped.
    prev, now, old, new = wp.vec2(0.0, 0.0), wp.vec2(0.01, 0.0), wp.vec2(0.5, 0.0), wp.vec2(0.7, 0.0)
    paper = rewards.pelvis_progress_term(prev, now, old, new, wp.vec2(0.4, 0.0), False, 100.0, 0)
    potential = rewards.pelvis_progress_term(prev, now, old, new, wp.vec2(0.4, 0.0), False, 100.0, 1)
    assert paper == pytest.approx(1.0, abs=1e-4)
    assert potential == pytest.approx(100.0 * (0.5 - 0.69), abs=1e-4)
    # Without a jump the two forms agree.
    same = rewards.pelvis_progress_term(prev, now, new, new, wp.vec2(0.4, 0.0), False, 100.0, 1)
    assert same == pytest.approx(paper, abs=1e-4)


def test_step_reward_only_at_touchdown():
    assert rewards.step_term(0, 0.0, 2.0) == 0.0
    assert rewards.step_term(0, 0.3, 2.0) == 0.0
    assert rewards.step_term(1, 0.0, 2.0) == pytest.approx(1.0)
    assert rewards.step_term(1, 0.25, 2.0) == pytest.approx(math.exp(-0.5), abs=1e-6)


def straight_walk_return(
    stride_error: float, step_error_scale: float, stride: float = 0.3, steps_per_td: int = 16, charges_jump: int = 0
):
    """Weighted progress + step reward per touchdown of a straight walk whose every same-side step
    lands ``stride_error`` past its target (target = the foot's touchdown + ``stride``), the
    pelvis moving evenly between the feet."""
    cfg = RewardCfg()
    actual = stride + stride_error
    touchdowns = 12
    # Touchdown k of the walk: foot k % 2 lands at k * actual / 2; its target was set by its
    # previous touchdown, two before.
    feet = [k * actual / 2 for k in range(touchdowns)]
    targets = [feet[k] + stride for k in range(touchdowns)]
    total = 0.0
    for k in range(2, touchdowns - 1):
        error = abs(feet[k] - targets[k - 2])
        total += cfg.step * rewards.step_term(1, error, step_error_scale)
        mid = 0.5 * (targets[k] + targets[k - 1])
        prev_mid = 0.5 * (targets[k - 1] + targets[k - 2])
        for i in range(steps_per_td):
            prev = feet[k] - actual / 4 + actual / 2 * i / steps_per_td
            now = prev + actual / 2 / steps_per_td
            total += cfg.pelvis_progress * rewards.pelvis_progress_term(
                wp.vec2(prev, 0.0),
                wp.vec2(now, 0.0),
                wp.vec2(prev_mid if i == 0 else mid, 0.0),
                wp.vec2(mid, 0.0),
                wp.vec2(0.0, 0.0),
                False,
                cfg.progress_gain,
                charges_jump,
            )
    return total / (touchdowns - 3)


@pytest.mark.parametrize("overshoot", [0.03, 0.1, 0.2])
def test_overshooting_the_target_does_not_pay(overshoot):
    # The progress term pays for every metre the pelvis covers, so a longer step earns progress; the
    # default step reward must take back more than that, or training drifts to ever longer steps.
    on_target = straight_walk_return(0.0, RewardCfg().step_error_scale)
    assert straight_walk_return(overshoot, RewardCfg().step_error_scale) < on_target - 0.05
    # With the paper's decay of 2 per metre the same overshoot earns more than stepping on target.
    assert straight_walk_return(overshoot, 2.0) > straight_walk_return(0.0, 2.0)


@pytest.mark.parametrize("stride", [0.3, 0.8])
def test_charged_jumps_make_overshoot_earn_no_progress(stride):
    # With the jump charged back, the progress over a touchdown does not grow with the overshoot,
    # so overshooting loses exactly the step reward, even far past where exp(-10 f) flattens.
    cfg = RewardCfg()
    for overshoot in (0.1, 0.3, 0.6):
        with_progress = straight_walk_return(overshoot, cfg.step_error_scale, stride, charges_jump=1)
        step_only = cfg.step * math.exp(-cfg.step_error_scale * overshoot)
        on_target = straight_walk_return(0.0, cfg.step_error_scale, stride, charges_jump=1)
        assert on_target - with_progress == pytest.approx(cfg.step - step_only, abs=1e-3)
    # In the paper's form, past about 0.15 m the step reward flattens faster than progress grows:
    # a policy already that far long gains by stepping longer still.
    assert straight_walk_return(0.3, cfg.step_error_scale, stride) > straight_walk_return(0.15, cfg.step_error_scale, stride)


@pytest.mark.parametrize("error,start,slope", [(0.0, 0.05, 10.0), (0.05, 0.05, 10.0), (0.2, 0.05, 10.0), (0.3, 0.1, 4.0)])
def test_step_tail(error, start, slope):
    expected = -slope * max(error - start, 0.0)
    assert rewards.step_tail_term(1, error, start, slope) == pytest.approx(expected, abs=1e-6)
    assert rewards.step_tail_term(0, error, start, slope) == 0.0


def test_step_tail_makes_the_large_misses_count():
    def step(error, slope):
        return rewards.step_term(1, error, 10.0) + rewards.step_tail_term(1, error, 0.05, slope)

    # exp(-10 f) alone pays more for removing a 5 cm miss than for halving a 20 cm one.
    assert step(0.1, 0.0) - step(0.2, 0.0) < step(0.0, 0.0) - step(0.05, 0.0)
    assert step(0.1, 10.0) - step(0.2, 10.0) > step(0.0, 10.0) - step(0.05, 10.0)
    assert step(0.04, 10.0) == pytest.approx(step(0.04, 0.0), abs=1e-6)

