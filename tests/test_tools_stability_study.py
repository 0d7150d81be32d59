"""tools/stability_study.py on C MuJoCo: a short policy run with a held torque delay, and bad ranges."""

from pathlib import Path

import pytest
from helpers import load_script

from cassie_warp import cli

REPO = Path(__file__).resolve().parents[1]
POLICY = REPO / "assets" / "policies" / "wip" / "base_gpu" / "model.pt"


@pytest.fixture(scope="module")
def study():
    return load_script("stability_study", REPO / "tools" / "stability_study.py")


def test_held_delay_reaches_the_environment(study, tmp_path):
    out = tmp_path / "rows.json"
    argv = ["--worlds", "2", "--steps", "3", "--physics-dt", "0.0025", "--action-noise", "0"]
    argv += ["--policy", str(POLICY), "--torque-delay", "0.003", "0.003", "--out", str(out)]
    rows = study.main(cli.parse(study.Args, args=argv))
    (row,) = rows
    assert row["torque_delay_s"] == [0.003, 0.003] and row["substeps"] == 10
    # 3 ms is 1.2 steps of 2.5 ms: every world got it, not a whole number of steps.
    assert row["drawn_delay_ms"] == pytest.approx([3.0, 3.0, 3.0], abs=1e-4)
    # Three policy steps of a walking policy: nobody falls or diverges, and no episode ends.
    assert row["falls"] == row["unstable_resets"] == row["episodes"] == 0
    assert out.is_file() and '"torque_delay_s"' in out.read_text()


@pytest.mark.parametrize("bounds", [("0.004", "0.002"), ("-0.001", "0.002")])
def test_bad_delay_range_is_refused(study, bounds, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.run(lambda: study.main(cli.parse(study.Args, args=["--torque-delay", *bounds])))
    assert exc.value.code == 2
    assert "--torque-delay needs 0 <= LO <= HI" in capsys.readouterr().err
