"""Tests of ``flexarm identify``: outputs, JSON layout, refusals with exit 2 and no files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import pyuff
from synthetic_system import MODES, simulate

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.logs import write_log
from flexarm.modes import eigenfrequencies

MALFORMED = Path(__file__).resolve().parent / "data" / "malformed"
IMPACT = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"


@pytest.fixture(scope="module")
def synthetic_log(tmp_path_factory):
    u, y, sample_rate_hz = simulate(seed=1)
    path = tmp_path_factory.mktemp("logs") / "synthetic.csv"
    return write_log(path, np.arange(u.size) / sample_rate_hz, u, y,
                     {"sample_rate_hz": sample_rate_hz, "seed": 1, "note": "3-mode test system"})


def _run(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


def test_json_layout_and_all_outputs(tmp_path, capsys, synthetic_log):
    outputs = {"--plot": tmp_path / "frf.png", "--csv": tmp_path / "modes.csv",
               "--uff": tmp_path / "frf.uff"}
    argv = ["identify", str(synthetic_log), "--format", "json", "--resolution", "0.049"]
    for option, path in outputs.items():
        argv += [option, str(path)]
    status, out, err = _run(capsys, argv)
    assert status == 0, err
    payload = json.loads(out)
    assert payload["resolution_hz"] == pytest.approx(100 / 2048, rel=1e-12)  # rate/nperseg
    assert len(payload["peaks"]) == 3 and len(payload["fit"]) == 3
    assert {"frequency_hz", "coherence"} <= set(payload["peaks"][0])
    truth = [m[0] for m in MODES]
    for fit, f_true in zip(payload["fit"], truth, strict=True):
        assert set(fit) >= {"frequency_hz", "damping_ratio", "ci95_hz"}
        # the target of the issue: 0.1 bin
        assert abs(fit["frequency_hz"] - f_true) < 0.1 * payload["resolution_hz"]
    assert "comparison" not in payload  # no elbow angle in this log
    assert outputs["--plot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = outputs["--csv"].read_text().splitlines()
    assert rows[0].startswith("kind,index,frequency_hz") and len(rows) == 7
    sets = pyuff.UFF(str(outputs["--uff"])).read_sets()
    assert [s["func_type"] for s in sets] == [4, 6]  # FRF, coherence
    assert not list(tmp_path.glob(".*.tmp*"))  # no temporary files left


def test_table_output(capsys, synthetic_log):
    status, out, _ = _run(capsys, ["identify", str(synthetic_log), "--resolution", "0.098",
                                   "--n-peaks", "2", "--band", "1:10"])
    assert status == 0
    lines = out.splitlines()
    assert "H1 at 0.097656 Hz (requested 0.098 Hz)" in lines[0]
    assert len(lines) == 4  # title, column heads, two modes


def test_comparison_hook_at_the_elbow_angle(capsys, synthetic_log):
    status, out, err = _run(capsys, ["identify", str(synthetic_log), "--format", "json",
                                     "--theta2", "45"])
    assert status == 0, err
    payload = json.loads(out)
    exact = eigenfrequencies(default_parameters(), math.radians(45), 3).frequency_hz[0]
    rows = payload["comparison"]["modes"]
    # Three model modes and more to reach the test system's 7.3 Hz mode.
    assert [r["exact_clamped_hz"] for r in rows[:3]] == pytest.approx(exact, rel=1e-12)
    assert payload["comparison"]["kp_v_per_rad"] is None  # no K_P in this log's header


def test_comparison_table_with_servo_gain_and_params(tmp_path, capsys, synthetic_log):
    own = tmp_path / "mine.toml"
    own.write_text("[link2]\ntip_mass = 0.5\n")
    status, out, err = _run(capsys, ["identify", str(synthetic_log), "--theta2", "30",
                                     "--kp", "8.7", "--params", str(own)])
    assert status == 0, err
    assert "model at theta2 = 30 deg, K_P = 8.7 V/rad" in out
    heavy = default_parameters().replace(link2__tip_mass=0.5)
    f1 = eigenfrequencies(heavy, math.radians(30), 3).frequency_hz[0, 0]
    assert f"{f1:.5f}" in out


@pytest.mark.parametrize("name", sorted(p.name for p in MALFORMED.glob("*.csv")),
                         ids=lambda n: n.removesuffix(".csv"))
def test_bad_log_exits_2_with_one_line_and_no_outputs(tmp_path, capsys, name):
    plot, table, uff = tmp_path / "a.png", tmp_path / "a.csv", tmp_path / "a.uff"
    status, out, err = _run(capsys, ["identify", str(MALFORMED / name), "--plot", str(plot),
                                     "--csv", str(table), "--uff", str(uff)])
    assert status == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexarm identify: error: ")
    assert str(MALFORMED / name) in lines[0]
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_record_too_short_exits_2(tmp_path, capsys):
    ramp = np.arange(100) / 100.0  # not constant: a constant channel is refused as silent
    path = write_log(tmp_path / "short.csv", ramp, ramp, ramp, {})
    status, _, err = _run(capsys, ["identify", str(path), "--plot", str(tmp_path / "p.png")])
    assert status == 2
    assert "too short for two segments of 2048 samples" in err
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("argv", [["--column", "tim=X"], ["--band", "3:1"],
                                  ["--exclude", "x"], ["--accel-unit", "furlong"]],
                         ids=["bad-mapping", "empty-band", "bad-exclude", "bad-unit"])
def test_bad_options_exit_2(capsys, synthetic_log, argv):
    with pytest.raises(SystemExit) as info:
        main(["identify", str(synthetic_log), *argv])
    assert info.value.code == 2
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_impact_test_through_the_cli(capsys):
    status, out, err = _run(capsys, [
        "identify", str(IMPACT), "--column", "time_s=X_Value",
        "--column", "voltage_v=Force (N)", "--column", "tip_accel_m_s2=Acceleration (m/s^2)",
        "--separator", "tab", "--resolution", "4", "--window", "boxcar", "--band", "700:1000",
        "--format", "json"])
    assert status == 0, err
    peaks = [p["frequency_hz"] for p in json.loads(out)["peaks"]]
    # 3.125 Hz bins; the resonances near 810, 850, 900 Hz (see test_identify).
    assert peaks == pytest.approx([809.375, 850.0, 900.0], abs=1e-3)


@pytest.mark.parametrize(("suffix", "magic"), [(".png", b"\x89PNG\r\n\x1a\n"), (".pdf", b"%PDF-"),
                                               (".svg", b"<?xml")], ids=["png", "pdf", "svg"])
def test_plot_format_follows_the_suffix(tmp_path, capsys, synthetic_log, suffix, magic):
    path = tmp_path / f"frf{suffix}"
    status, _, err = _run(capsys, ["identify", str(synthetic_log), "--plot", str(path)])
    assert status == 0, err
    assert path.read_bytes()[:len(magic)] == magic


@pytest.mark.parametrize("name", ["frf.jpg", "frf", "frf.png.txt"], ids=["jpg", "none", "txt"])
def test_plot_with_another_suffix_is_refused_by_name(tmp_path, capsys, synthetic_log, name):
    status, out, err = _run(capsys, ["identify", str(synthetic_log), "--plot",
                                     str(tmp_path / name)])
    assert status == 2 and out == ""
    assert err.startswith(f"flexarm identify: error: {tmp_path / name}: --plot writes png, "
                          "pdf, svg")
    assert list(tmp_path.iterdir()) == []


def test_uff58_round_trip_through_pyuff(tmp_path, capsys, synthetic_log):
    from flexarm.identify import frf_estimate
    from flexarm.logs import read_log

    path = tmp_path / "frf.uff"
    status, _, err = _run(capsys, ["identify", str(synthetic_log), "--resolution", "0.098",
                                   "--uff", str(path)])
    assert status == 0, err
    log = read_log(synthetic_log)
    est = frf_estimate(log.voltage_v, log.tip_accel_m_s2, log.sample_rate_hz,
                       resolution_hz=0.098)
    frf, coherence = pyuff.UFF(str(path)).read_sets()
    for record, values in ((frf, est.frf), (coherence, est.coherence)):
        assert record["abscissa_spacing"] == 1  # even
        assert record["abscissa_min"] == 0.0
        # pyuff writes the increment with 6 significant digits (%13.5e)
        assert record["abscissa_inc"] == pytest.approx(est.resolution_hz, rel=5e-6)
        np.testing.assert_allclose(record["x"], est.frequency_hz, rtol=5e-6, atol=1e-12)
        # ASCII with 12 significant digits (%20.11e)
        np.testing.assert_allclose(record["data"], values, rtol=1e-10, atol=1e-12)
    assert frf["func_type"] == 4 and coherence["func_type"] == 6
    assert frf["ordinate_axis_units_lab"] == "m/s^2"
    assert frf["orddenom_axis_units_lab"] == "V"
    assert frf["ordinate_spec_data_type"] == 12  # acceleration


def test_table_prints_every_note(capsys, synthetic_log):
    status, out, _ = _run(capsys, ["identify", str(synthetic_log), "--n-peaks", "6",
                                   "--format", "json"])
    notes = json.loads(out)["notes"]
    status, out, _ = _run(capsys, ["identify", str(synthetic_log), "--n-peaks", "6"])
    assert status == 0
    assert notes and notes[0].startswith("found 3 of 6 peaks")
    for note in notes:
        assert f"note: {note}" in out.splitlines()


def test_comparison_uses_the_model_of_the_log_header(tmp_path, capsys):
    from flexarm.simulate import simulate_experiment

    log = simulate_experiment(default_parameters(), math.radians(30), 8.7, 300.0, 100.0,
                              seed=0, n_modes=5).to_log(tmp_path / "five.csv")
    status, out, err = _run(capsys, ["identify", str(log)])
    assert status == 0, err
    assert "closed loop column: closed loop, 5 modes as in the log header" in out
    # The labels are model modes (or "unmatched"), never bare indices.
    table = out.splitlines()[2:5]
    assert all(line.split()[0] in ("mode", "unmatched") for line in table), table
    status, out, err = _run(capsys, ["identify", str(log), "--format", "json"])
    comparison = json.loads(out)["comparison"]
    assert comparison["closed_loop_model"].startswith("closed loop, 5 modes as in the log")
    assert comparison["closed_loop_converged_model"] == "closed loop, converged 12 modes"
    # The JSON layout of the comparison (Comparison.to_dict), key for key and in order.
    assert list(comparison) == ["theta2_deg", "kp_v_per_rad", "resolution_hz",
                                "closed_loop_model", "closed_loop_converged_model", "modes",
                                "resonances", "notes"]
    assert comparison["theta2_deg"] == pytest.approx(30.0, rel=1e-12)  # the header's angle
    assert all(list(m)[-2:] == ["closed_loop_converged_hz", "fit_vs_closed_loop_converged"]
               for m in comparison["modes"])


def test_intervals_printed_to_their_width(capsys, synthetic_log):
    from flexarm.formatting import format_interval

    _, out, _ = _run(capsys, ["identify", str(synthetic_log), "--format", "json"])
    fits = json.loads(out)["fit"]
    status, out, _ = _run(capsys, ["identify", str(synthetic_log)])
    assert status == 0

    for fit in fits:
        shown = format_interval(*fit["ci95_hz"])
        assert shown in out
        low, high = (float(x) for x in shown.strip("[]").split(", "))
        assert low != high  # the two ends differ in the digits shown


@pytest.mark.parametrize(("channel", "argv", "message"), [
    ("voltage", [], r"'voltage_v' is constant .*silent channel"),  # the reader refuses first
    ("accel", [], r"'tip_accel_m_s2' is constant .*silent channel"),
    (None, ["--band", "60:80"], r"band 60:80 Hz lies above the Nyquist frequency 50 Hz"),
    (None, ["--resolution", "5e-324"], r"resolution 5e-324 Hz at 100 Hz sampling needs"),
], ids=["zero-voltage", "zero-accel", "band-above-nyquist", "denormal-resolution"])
def test_silent_channels_and_impossible_options_exit_2(tmp_path, capsys, channel, argv,
                                                       message):
    import re
    import warnings

    u, y, sample_rate_hz = simulate(seed=2, duration_s=120.0)
    if channel == "voltage":
        u = np.zeros_like(u)
    elif channel == "accel":
        y = np.zeros_like(y)
    path = write_log(tmp_path / "log.csv", np.arange(u.size) / sample_rate_hz, u, y,
                     {"sample_rate_hz": sample_rate_hz})
    plot = tmp_path / "p.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning leaks
        status, out, err = _run(capsys, ["identify", str(path), "--plot", str(plot), *argv])
    assert status == 2 and out == ""
    assert len(err.splitlines()) == 1 and re.search(message, err), err
    assert not plot.exists()
