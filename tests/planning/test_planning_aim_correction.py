import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cassie_warp.planning.aim_correction import FEATURES, AimCorrection, AimedController, mirror, training_rows
from cassie_warp.planning.planner import TouchdownState

REPO = Path(__file__).resolve().parents[2]
# Mirrored-frame bias: the robot lands 2 cm short, 1 cm outward, short by a tenth of the stride
# and pulled in by a fifth of the stance width.
TRUE = np.zeros((len(FEATURES), 2))
TRUE[0] = (-0.02, 0.01)
TRUE[1, 0] = -0.1
TRUE[6, 1] = -0.2


def walks(worlds: int, steps: int, coef=TRUE, noise=0.005, seed=0) -> np.ndarray:
    """Touchdown rows (world, foot, x, y, tx, ty) of feet alternating over random strides, each
    landing at its target plus ``coef``'s mirrored miss and noise."""
    rng = np.random.default_rng(seed)
    rows = []
    for w in range(worlds):
        pos = {0: np.array([0.0, 0.1]), 1: np.array([0.0, -0.1])}
        target = dict(pos)
        for i in range(steps):
            foot = i % 2
            side = 1.0 if foot == 0 else -1.0
            t = pos[foot] + np.array([rng.uniform(0.0, 0.5), side * rng.uniform(-0.1, 0.1)])
            stride = mirror(t - pos[foot], foot)
            width = side * (t[1] - target[1 - foot][1])
            x = np.array([1, stride[0], stride[1], stride[0] ** 2, stride[1] ** 2, stride[0] * stride[1], width])
            land = t + mirror(x @ coef, foot) + rng.normal(0, noise, 2)
            rows.append((w, foot, *land, *t))
            pos[foot], target[foot] = land, t
    return np.array(rows)


def test_fit_recovers_the_bias_and_mirrors_it_per_foot():
    logs = {"a": walks(6, 30, seed=1), "b": walks(6, 30, seed=2)}
    aim = AimCorrection.fit(logs, skip=2, ridge=0.0)
    # Fresh walks: the fitted bias predicts the true one to within the landing noise.
    X, Y, _ = training_rows(walks(6, 30, noise=0.0, seed=3), 2)
    assert np.abs(X @ aim.coef - Y).max() < 0.005
    # The same stride and width, one foot each: the lateral miss flips sign, the forward one not.
    left, right = aim.miss([0, 1], np.array([[0.3, 0.05], [0.3, -0.05]]), np.array([0.2, 0.2]))
    assert left[0] == pytest.approx(right[0]) and left[1] == pytest.approx(-right[1])
    info = aim.info
    assert info["touchdowns"] == sum(len(training_rows(v, 2)[0]) for v in logs.values())
    for figures in [info["in_sample"], *info["held_out"].values()]:
        assert figures["mean_miss_corrected"] < 0.5 * figures["mean_miss"]


def test_training_rows_skip_each_walks_start():
    t = walks(2, 10)
    full, _, worlds = training_rows(t, skip=0)
    later, _, _ = training_rows(t, skip=4)
    # Each world's first two touchdowns lack a stride (no earlier touchdown of that foot).
    assert len(full) == 2 * 8 and len(later) == 2 * 6
    assert set(worlds) == {0.0, 1.0}


def test_fit_without_usable_touchdowns_fails():
    with pytest.raises(ValueError, match="no touchdown"):
        AimCorrection.fit({"a": walks(1, 2)}, skip=0)


def test_aimed_controller_lands_the_predicted_touchdown_on_the_target():
    aim = AimCorrection(TRUE)

    class Fixed:
        name, plans, no_path = "fixed", {}, {}

        def __call__(self, world, state, field):
            return 0.35, 0.1

    ctl = AimedController(Fixed(), aim)
    assert ctl.name == "fixed" and ctl.plans is Fixed.plans
    for foot, stance, other in [(0, (1.0, 0.1), (1.2, -0.1)), (1, (1.0, -0.1), (1.2, 0.12))]:
        state = TouchdownState(np.zeros(42), np.array(stance), 0.0, np.array(other), np.array(other), foot)
        L, theta = ctl(0, state, None)
        want = np.array(stance) + 0.35 * np.array([np.cos(0.1), np.sin(0.1)])
        aimed = np.array(stance) + L * np.array([np.cos(theta), np.sin(theta)])
        side = 1.0 if foot == 0 else -1.0
        miss = aim.miss(foot, (aimed - stance)[None], np.array([side * (aimed[1] - other[1])]))[0]
        assert np.linalg.norm(aimed - want) > 0.02
        np.testing.assert_allclose(aimed + miss, want, atol=2e-3)
    # Without the foot the command passes unchanged, and no aim moves further than max_shift.
    assert ctl(0, TouchdownState(np.zeros(42), np.zeros(2)), None) == (0.35, 0.1)
    big = AimCorrection(np.vstack([[0.5, 0.0], np.zeros((len(FEATURES) - 1, 2))]))
    state = TouchdownState(np.zeros(42), np.zeros(2), 0.0, np.array([0.0, -0.2]), np.array([0.0, -0.2]), 0)
    L, theta = AimedController(Fixed(), big, max_shift=0.05)(0, state, None)
    shift = L * np.array([np.cos(theta), np.sin(theta)]) - 0.35 * np.array([np.cos(0.1), np.sin(0.1)])
    assert np.linalg.norm(shift) == pytest.approx(0.05)


def test_save_load_round_trip_and_bad_files(tmp_path):
    aim = AimCorrection.fit({"a": walks(4, 20)}, skip=2)
    aim.save(tmp_path / "aim.npz")
    back = AimCorrection.load(tmp_path / "aim.npz")
    np.testing.assert_allclose(back.coef, aim.coef)
    assert back.info == aim.info
    np.savez(tmp_path / "other.npz", coef=aim.coef)
    with pytest.raises(ValueError, match="is not a landing-bias aim correction"):
        AimCorrection.load(tmp_path / "other.npz")
    with pytest.raises(FileNotFoundError, match="fit-aim"):
        AimCorrection.load(tmp_path / "missing.npz")


def test_fit_aim_command(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    np.savez(
        run / "touchdowns.npz", planner_d0_8_g0_1=walks(4, 20), planner_d0_8_g0_1_outcome=np.zeros(4, np.int8),
        straight_d0_8_g0_1=walks(4, 20, coef=np.zeros_like(TRUE)),
    )  # fmt: skip
    cmd = [sys.executable, str(REPO / "tasks/plan.py"), "fit-aim", "--out", str(tmp_path / "aim.npz"), "--ridge", "0"]
    done = subprocess.run([*cmd, "--runs", str(run)], capture_output=True, text=True, cwd=REPO)
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "aim.json").read_text())
    assert record["sources"] == [f"{run}:planner_d0_8_g0_1"]
    X, Y, _ = training_rows(walks(4, 20, noise=0.0, seed=3), 4)
    assert np.abs(X @ AimCorrection.load(tmp_path / "aim.npz").coef - Y).max() < 0.01
    bad = subprocess.run([*cmd, "--runs", str(tmp_path / "none")], capture_output=True, text=True, cwd=REPO)
    assert bad.returncode != 0 and "no touchdowns.npz" in bad.stderr


def test_evaluation_aims_off_the_map_controllers_only():
    from cassie_warp.planning.evaluate import PlanEvalCfg, controller
    from cassie_warp.planning.execute import StraightController
    from cassie_warp.planning.stones import StoneFieldCfg

    cfg, stones, aim = PlanEvalCfg(policy=Path("policy.pt")), StoneFieldCfg(), AimCorrection(TRUE)
    for name in ("planner", "greedy"):
        assert isinstance(controller(name, None, cfg, stones, aim), AimedController)
        assert not isinstance(controller(name, None, cfg, stones), AimedController)
    assert isinstance(controller("straight", None, cfg, stones, aim), StraightController)
