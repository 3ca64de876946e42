"""``flexarm shape``, ``flexarm simulate --move`` and the input-shaping study of ``reproduce``.

The expected impulses are the published ZVD closed form (Singer & Seering 1990) evaluated here
on the closed loop's poles, not the module's output; the guaranteed residual of ``--from-log``
is checked against V evaluated here over the interval.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math

import numpy as np
import pytest
from scipy import stats

from flexarm import default_parameters, tools
from flexarm.cli import main
from flexarm.statespace import closed_loop, closed_loop_poles

Z95 = stats.norm.ppf(0.975)


@pytest.fixture(autouse=True)
def _independent_inputs():
    yield
    tools.forget_inputs()


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:       # argparse's refusals
            status = exc.code
    return status, out.getvalue(), err.getvalue()


def _zvd(f, zeta):
    k = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    half = 1 / (2 * f * math.sqrt(1 - zeta**2))
    return np.array([0.0, half, 2 * half]), np.array([1, 2 * k, k * k]) / (1 + k) ** 2


def test_shape_json_is_the_zvd_of_the_closed_loop_poles():
    status, out, _ = _run(["shape", "--theta2", "0,90", "--modes", "2", "--shaper", "zvd",
                           "--format", "json"])
    assert status == 0
    payload = json.loads(out)
    params = default_parameters()
    for entry, deg in zip(payload["shapers"], (0.0, 90.0), strict=True):
        poles = closed_loop_poles(closed_loop(params, math.radians(deg), 8.7, n_modes=8))
        times, amps = _zvd(poles.frequency_hz[1], poles.damping_ratio[1])
        np.testing.assert_allclose(entry["times_s"], times, rtol=1e-9)
        np.testing.assert_allclose(entry["amplitudes"], amps, rtol=1e-9)
        assert entry["duration_s"] == pytest.approx(times[-1], rel=1e-9)
        # sensitivity: zero at the design point, rising to either side
        residual = np.array(entry["sensitivity"]["residual"][0])
        errors = entry["sensitivity"]["frequency_error"]
        assert errors == [-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3]
        assert residual[3] < 1e-12 and residual[2] > 1e-3 and residual[4] > 1e-3
    # mode 2 falls ~31 % from 0 to 90 deg: the 90-deg shaper is longer
    assert payload["shapers"][1]["duration_s"] > 1.4 * payload["shapers"][0]["duration_s"]


def test_shape_csv_lookup_table_and_refusal_of_an_existing_file(tmp_path):
    target = tmp_path / "lookup.csv"
    status, out, _ = _run(["shape", "--theta2", "0:90:45", "--shaper", "ei", "--csv",
                           str(target)])
    assert status == 0 and "EI shaper" in out
    with open(target, encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert sorted({r["theta2_deg"] for r in rows}, key=float) == ["0", "45", "90"]
    for deg in ("0", "45", "90"):
        amps = [float(r["amplitude"]) for r in rows if r["theta2_deg"] == deg]
        assert len(amps) == 27 and sum(amps) == pytest.approx(1.0, abs=1e-12)
    before = target.read_bytes()
    status, _, err = _run(["shape", "--theta2", "0", "--csv", str(target)])
    assert status == 2 and "exists" in err and target.read_bytes() == before


def test_shape_from_a_log_propagates_the_interval(tmp_path):
    from flexarm.shaping import design, residual_vibration
    from flexarm.simulate import simulate_experiment

    log = simulate_experiment(default_parameters(), math.radians(45), kp=8.7, duration_s=60.0,
                              seed=4,
                              n_modes=8).to_log(tmp_path / "rig45.csv")
    status, out, _ = _run(["shape", "--from-log", str(log), "--modes", "1,2",
                           "--resolution", "0.098", "--format", "json"])
    assert status == 0
    entry = json.loads(out)["shapers"][0]
    assert entry["theta2_deg"] == 45
    ident = entry["identified"]
    poles = closed_loop_poles(closed_loop(default_parameters(), math.radians(45), 8.7,
                                          n_modes=8))
    # the identified frequencies are the rig's poles (to 0.2 %: a 60 s record at 0.098 Hz)
    np.testing.assert_allclose(ident["frequency_hz"], poles.frequency_hz[:2], rtol=2e-3)
    shaper = design("zvd", ident["frequency_hz"], ident["damping_ratio"])
    for k in range(2):
        f, sf = ident["frequency_hz"][k], ident["frequency_std_hz"][k]
        z, sz = ident["damping_ratio"][k], ident["damping_ratio_std"][k]
        corners = [residual_vibration(shaper.times_s, shaper.amplitudes, 2 * math.pi * ff, zz)
                   for ff in (f - Z95 * sf, f + Z95 * sf)
                   for zz in (max(z - Z95 * sz, 0.0), z + Z95 * sz)]
        bound = ident["residual_bound"][k]
        assert bound >= max(float(c) for c in corners) * (1 - 1e-9)
        assert bound < 0.01     # a tight interval guarantees a small residual


@pytest.mark.parametrize("argv, message", [
    (["shape", "--theta2", "0", "--modes", "0"], "mode numbers"),
    (["shape", "--theta2", "0", "--modes", "9", "--n-modes", "4"], "vibration modes"),
    (["shape", "--theta2", "0", "--shaper", "ei", "--tolerance", "0.5"],
     "vibration_tolerance"),
])
def test_shape_refusals_are_one_line(argv, message):
    status, _, err = _run(argv)
    assert status == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_shape_help_ends_with_examples():
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        main(["shape", "--help"])
    text = out.getvalue()
    examples = text.split("\nexamples:\n", 1)[1].split("\n\nDocumentation:", 1)[0]
    lines = [line.strip() for line in examples.strip().splitlines()]
    assert len(lines) >= 2 and all(line.startswith("flexarm shape") for line in lines)
    assert "docs/shaping.md" in text


def test_simulate_move_log_and_residual(tmp_path):
    out_path = tmp_path / "move.csv"
    status, out, _ = _run(["simulate", "--theta2", "60", "--move", "10", "--shaper", "zvd",
                           "--duration", "35", "--seed", "1", "--n-modes", "8",
                           "--out", str(out_path), "--format", "json"])
    assert status == 0
    summary = json.loads(out)
    assert summary["ratio"]["tip_deflection_m"]["peak"] < 0.01
    assert summary["shaper"]["kind"] == "zvd"
    with open(out_path, encoding="utf-8") as handle:
        lines = [line for line in handle if not line.startswith("#")]
    assert lines[0].strip() == "time_s,reference_rad,hub_angle_rad,tip_accel_m_s2," \
                               "tip_deflection_m"
    last = [float(v) for v in lines[-1].split(",")]
    assert last[1] == pytest.approx(math.radians(10), rel=1e-12)
    # unshaped: ratio 1 by definition; a noise option is refused with a move
    status, out, _ = _run(["simulate", "--theta2", "60", "--move", "10", "--duration", "35",
                           "--seed", "1", "--out", str(tmp_path / "step.csv"), "--format",
                           "json"])
    assert status == 0 and json.loads(out)["ratio"]["tip_deflection_m"]["peak"] == 1.0
    status, _, err = _run(["simulate", "--theta2", "60", "--move", "10", "--duration", "35",
                           "--seed", "1", "--band", "0:5", "--out", str(tmp_path / "x.csv")])
    assert status == 2 and "--band" in err and not (tmp_path / "x.csv").exists()


def test_shaping_study_files_and_report_numbers(tmp_path):
    from flexarm.experiments import shaping_study

    settings = shaping_study.ShapingSettings(theta2_deg=(0.0, 90.0))
    result = shaping_study.run(default_parameters(), settings, tmp_path)
    assert (tmp_path / "shaping.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(tmp_path / "shaping.csv", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [float(r["theta2_deg"]) for r in rows] == [0.0, 90.0]
    text = "\n".join(shaping_study.report_lines(shaping_study.summary(result)))
    worst = 100 * result.scheduled_ratio.max()
    assert f"at most {worst:.2g} %" in text
    assert f"fixed at 0° leaves up to {100 * result.fixed_ratio[0].max():.2g} %" in text
    assert result.fixed_ratio[0, 1] > 10 * result.scheduled_ratio[1]
