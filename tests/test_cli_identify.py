"""Tests of ``flexarm identify``: outputs, JSON layout, refusals with exit 2 and no files."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import pyuff
from synthetic_system import MODES, simulate

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.identify.records import write_log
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
    assert {"frequency_hz", "coherence", "resolution_hz"} <= set(payload["peaks"][0])
    assert "uncertainty_hz" not in payload["peaks"][0]   # a bin width is resolution_hz
    assert [fit["mode"] for fit in payload["fit"]] == [1, 2, 3]   # 1-based, as users count
    truth = [m[0] for m in MODES]
    for fit, f_true in zip(payload["fit"], truth, strict=True):
        assert set(fit) >= {"frequency_hz", "damping_ratio", "ci95_hz"}
        # the target of the issue: 0.1 bin
        assert abs(fit["frequency_hz"] - f_true) < 0.1 * payload["resolution_hz"]
    assert "comparison" not in payload  # no elbow angle in this log
    assert outputs["--plot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = outputs["--csv"].read_text().splitlines()
    assert rows[0].startswith("kind,mode,frequency_hz") and len(rows) == 7
    table = [row.split(",") for row in rows]
    assert [row[1] for row in table[1:]] == ["1", "2", "3"] * 2   # peaks, then fits
    assert all(len(row) == len(table[0]) for row in table)
    std = table[0].index("frequency_std_hz")
    for row, fit in zip(table[4:], payload["fit"], strict=True):
        assert float(row[std]) == pytest.approx(fit["frequency_std_hz"], rel=1e-12)
    sets = pyuff.UFF(str(outputs["--uff"])).read_sets()
    assert [s["func_type"] for s in sets] == [4, 6]  # FRF, coherence
    assert not list(tmp_path.glob(".*.tmp*"))  # no temporary files left


def test_table_output(capsys, synthetic_log):
    status, out, _ = _run(capsys, ["identify", str(synthetic_log), "--resolution", "0.098",
                                   "--n-peaks", "2", "--band", "1:10"])
    assert status == 0
    lines = out.splitlines()
    assert "H1 at 0.097656 Hz (requested 0.098 Hz)" in lines[0]
    # title, column heads, two modes, then only notes (the test system's modes are
    # narrower than the 0.098 Hz bin: the leakage note)
    assert len(lines) >= 4 and all(line.startswith("note: ") for line in lines[4:])
    assert any("narrower than the 0.09766 Hz resolution" in line for line in lines[4:])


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
        "--select", "prominent", "--format", "json"])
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
    from flexarm.identify.records import read_log

    path = tmp_path / "frf.uff"
    status, _, err = _run(capsys, ["identify", str(synthetic_log), "--resolution", "0.098",
                                   "--uff", str(path)])
    assert status == 0, err
    log = read_log(synthetic_log)
    est = frf_estimate(log.voltage_v, log.tip_accel_m_s2, log.sample_rate_hz,
                       resolution_hz=0.098)
    frf, coherence = pyuff.UFF(str(path)).read_sets()
    for record, values in zip((frf, coherence), est.siso(), strict=True):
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

    log = simulate_experiment(default_parameters(), math.radians(30), kp=8.7, duration_s=300.0,
                              sample_rate_hz=100.0,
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
    assert list(comparison) == ["theta2_deg", "kp_v_per_rad", "kp2_v_per_rad", "resolution_hz",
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


# --- several records, impact tests, exports (issue 10) ---------------------------------------

IMPACT_COLUMNS = ["--column", "time_s=X_Value", "--column", "voltage_v=Force (N)",
                  "--column", "tip_accel_m_s2=Acceleration (m/s^2)"]
IMPACT_HEADER = "X_Value\tForce (N)\tAcceleration (m/s^2)"


def _impact_data():
    return np.loadtxt(IMPACT, skiprows=3)


def _write_impact(path, data):
    np.savetxt(path, data, delimiter="\t", header=IMPACT_HEADER, comments="", fmt="%.9g")
    return path


def _welch_h1(records, nperseg):
    """H1 averaged over records and segments, by scipy alone: sum of csd / sum of welch (each
    record's mean removed first, hann, half overlap; every record of one length, so every
    record weighs alike)."""
    from scipy import signal

    guu = guy = 0
    for u, y in records:
        u, y = u - u.mean(), y - y.mean()
        kw = dict(fs=100.0, nperseg=nperseg, noverlap=nperseg // 2, detrend=False)
        guu = guu + signal.welch(u, **kw)[1]
        guy = guy + signal.csd(u, y, **kw)[1]
    return guy / guu


def test_several_records_are_averaged(tmp_path, capsys):
    records, paths = [], []
    folder = tmp_path / "runs"
    folder.mkdir()
    for seed in (1, 2, 3):
        u, y, rate = simulate(seed=seed)
        records.append((u, y))
        paths.append(write_log(folder / f"run{seed}.csv", np.arange(u.size) / rate, u, y,
                               {"sample_rate_hz": rate}))
    frf_csv = tmp_path / "frf.csv"
    status, out, err = _run(capsys, ["identify", *map(str, paths), "--resolution", "0.098",
                                     "--frf-csv", str(frf_csv), "--format", "json"])
    assert status == 0, err
    payload = json.loads(out)
    n = records[0][0].size
    per_record = (n - 1024) // 512 + 1  # 1024-point segments (100 Hz / 0.098 Hz), half overlap
    assert payload["n_records"] == 3
    assert "n_segments" not in payload and payload["n_averages"] == 3 * per_record
    assert payload["records"] == [str(p) for p in paths]
    table = np.genfromtxt(frf_csv, delimiter=",", names=True)
    h = _welch_h1(records, 1024)
    np.testing.assert_allclose(table["frequency_hz"], np.arange(513) * 100 / 1024, rtol=1e-15)
    # repr in the file; the estimate normalises each channel before the spectra: 1e-9
    np.testing.assert_allclose(table["re"] + 1j * table["im"], h, rtol=1e-9, atol=1e-12)
    assert set(table["n_averages"]) == {3 * per_record}
    truth = [m[0] for m in MODES]
    for fit, f_true in zip(payload["fit"], truth, strict=True):
        assert abs(fit["frequency_hz"] - f_true) < 0.1 * payload["resolution_hz"]
    # a folder stands for its records, sorted by name: the same result
    status, out_folder, err = _run(capsys, ["identify", str(folder), "--resolution", "0.098",
                                            "--format", "json"])
    assert status == 0, err
    assert json.loads(out_folder)["n_averages"] == payload["n_averages"]
    status, out, _ = _run(capsys, ["identify", *map(str, paths), "--resolution", "0.098"])
    assert f"over 3 records, n_averages = {3 * per_record}" in out.splitlines()[0]


@pytest.mark.parametrize(("change", "pattern"), [
    ("rate", r"sample rate 50 Hz, .*a\.csv 100 Hz"),
    ("angle", r"header elbow angle 30\.0 deg, .*a\.csv 0\.0 deg"),
    ("channel", r"channels voltage_v -> accel_g, .*a\.csv voltage_v -> tip_accel_m_s2"),
], ids=["sample-rate", "elbow-angle", "channels"])
def test_records_of_another_configuration_are_refused(tmp_path, capsys, change, pattern):
    rng = np.random.default_rng(0)
    u, y = rng.standard_normal((2, 6000))
    t = np.arange(u.size) / 100.0
    write_log(tmp_path / "a.csv", t, u, y, {"elbow_angle_deg": 0.0})
    b = tmp_path / "b.csv"
    if change == "rate":
        write_log(b, 2 * t, u, y, {"elbow_angle_deg": 0.0})
    elif change == "angle":
        write_log(b, t, u, y, {"elbow_angle_deg": 30.0})
    else:
        b.write_text("# elbow_angle_deg: 0.0\ntime_s,voltage_v,accel_g\n"
                     + "".join(f"{a!r},{c!r},{d!r}\n" for a, c, d
                             in zip(t.tolist(), u.tolist(), y.tolist(), strict=True)))
    status, out, err = _run(capsys, ["identify", str(tmp_path / "a.csv"), str(b)])
    assert status == 2 and out == ""
    lines = [line for line in err.splitlines() if "error" in line]
    assert len(lines) == 1 and re.search(rf"error: {re.escape(str(b))}: not the configuration "
                                         rf"of .*a\.csv: {pattern}", lines[0]), err


def test_impact_windows_and_the_exponential_damping_correction(capsys):
    base = ["identify", str(IMPACT), *IMPACT_COLUMNS, "--resolution", "4", "--band",
            "700:1000", "--select", "prominent", "--format", "json"]
    results = {}
    for window in ("boxcar", "force", "exponential"):
        status, out, err = _run(capsys, [*base, "--window", window])
        assert status == 0, err
        results[window] = json.loads(out)
    exp = results["exponential"]
    tau = exp["exponential_window"]["tau_s"]
    # 25600 samples at 25.6 kHz to 1 %: tau = (n - 1) / rate / ln(100), by hand
    assert tau == pytest.approx(25599 / 25600.0 / math.log(100.0), rel=1e-6)
    for fit in exp["fit"]:
        zeta_w, zeta = fit["damping_ratio_windowed"], fit["damping_ratio"]
        wn = 2 * math.pi * fit["frequency_hz"]
        # the window adds 1/tau to the decay rate: zeta_w wn = zeta wn + 1/tau (first order
        # in zeta; exact form in corrected_damping): 1e-6 absolute
        assert zeta_w * wn - 1 / tau == pytest.approx(zeta * wn, abs=1e-6 * wn)
    assert sum("exponential window" in n for n in exp["notes"]) == len(exp["fit"])
    # Corrected damping agrees with the unwindowed record's (the response has died out by
    # the record's end: boxcar is fair). Measured: within 4 % of zeta; 10 % allowed.
    for fit_exp, fit_box in zip(exp["fit"], results["boxcar"]["fit"], strict=True):
        assert fit_exp["damping_ratio"] == pytest.approx(fit_box["damping_ratio"], rel=0.10)
        assert fit_exp["frequency_hz"] == pytest.approx(fit_box["frequency_hz"], abs=0.3)
    # no double hit, no clipping in the shipped record: no impact note
    for result in results.values():
        assert not [n for n in result["notes"] if "double hit" in n or "clipped" in n]


def test_double_hit_and_clipping_flagged_or_refused_by_name(tmp_path, capsys):
    data = _impact_data()
    peak = int(np.argmax(np.abs(data[:, 1])))
    bounce = data.copy()
    delay = round(0.3 * 25600)  # a second pulse 0.3 s later, half the first
    bounce[peak + delay - 20:peak + delay + 20, 1] += 0.5 * data[peak - 20:peak + 20, 1]
    clipped = data.copy()
    level = 0.3 * np.abs(data[:, 2]).max()
    clipped[:, 2] = np.clip(data[:, 2], -level, level)
    files = {"bounce": _write_impact(tmp_path / "bounce.tsv", bounce),
             "clipped": _write_impact(tmp_path / "clipped.tsv", clipped)}
    for kind, path in files.items():
        argv = ["identify", str(path), *IMPACT_COLUMNS, "--resolution", "4", "--band",
                "700:1000", "--select", "prominent", "--window", "force"]
        status, out, err = _run(capsys, [*argv, "--format", "json"])
        assert status == 0, err
        what = "double hit" if kind == "bounce" else "channel Acceleration (m/s^2) clipped"
        flagged = [n for n in json.loads(out)["notes"] if what in n]
        assert len(flagged) == 1 and flagged[0].startswith(f"{path.name}: "), out
        status, out, err = _run(capsys, [*argv, "--strict", "--uff", str(tmp_path / "x.uff")])
        assert status == 2 and out == ""
        lines = [line for line in err.splitlines() if "error" in line]
        assert len(lines) == 1 and lines[0].startswith(
            f"flexarm identify: error: {path.name}: {what}"), err
        assert not (tmp_path / "x.uff").exists()


def test_trigger_cuts_hits_into_averaged_records(tmp_path, capsys):
    data = _impact_data()
    two = np.vstack([data, data])
    two[:, 0] = np.arange(two.shape[0]) / 25600.0
    path = _write_impact(tmp_path / "two_hits.tsv", two)
    peak = float(np.abs(data[:, 1]).max())
    status, out, err = _run(capsys, [
        "identify", str(path), *IMPACT_COLUMNS, "--resolution", "4", "--band", "700:1000",
        "--select", "prominent", "--window", "exponential", "--trigger", str(0.2 * peak),
        "--pre-trigger", "16", "--format", "json"])
    assert status == 0, err
    payload = json.loads(out)
    assert payload["n_records"] == 2
    # the pulse crosses 20 % at sample 20: hit 1 is samples 4..25603, hit 2 25604..51199
    # (25596 samples), both cut to 25596; 8192-point segments, half overlap
    assert payload["n_averages"] == 2 * ((25596 - 8192) // 4096 + 1)
    assert "records cut to the shortest, 25596 samples, for the common fit" in payload["notes"]
    assert payload["exponential_window"]["start_sample"] == 16
    peaks = [p["frequency_hz"] for p in payload["peaks"]]
    assert peaks == pytest.approx([809.375, 850.0, 900.0], abs=1e-3)


def test_exports_of_the_impact_test_round_trip(tmp_path, capsys):
    paths = {"--frf-csv": tmp_path / "frf.csv", "--uff": tmp_path / "frf.uff",
             "--shapes-csv": tmp_path / "shapes.csv", "--plot": tmp_path / "frf.png"}
    argv = ["identify", str(IMPACT), *IMPACT_COLUMNS, "--resolution", "4", "--band",
            "700:1000", "--select", "prominent", "--window", "force", "--phase-unwrap",
            "--xscale", "log", "--yscale", "linear", "--format", "json"]
    for option, path in paths.items():
        argv += [option, str(path)]
    status, out, err = _run(capsys, argv)
    assert status == 0, err
    payload = json.loads(out)
    table = np.genfromtxt(paths["--frf-csv"], delimiter=",", names=True)
    frf_set, coherence_set = pyuff.UFF(str(paths["--uff"])).read_sets()
    # the two exports hold one FRF: UFF ASCII has 12 significant digits
    np.testing.assert_allclose(frf_set["data"], table["re"] + 1j * table["im"], rtol=1e-10,
                               atol=1e-9)
    np.testing.assert_allclose(coherence_set["data"], table["coherence"], rtol=1e-10)
    np.testing.assert_allclose(table["abs"], np.hypot(table["re"], table["im"]), rtol=1e-14)
    np.testing.assert_allclose(table["phase_deg"],
                               np.degrees(np.arctan2(table["im"], table["re"])), atol=1e-12)
    assert f"n_averages {payload['n_averages']}" in frf_set["id3"]
    assert frf_set["orddenom_axis_units_lab"] == "N"
    shapes = np.genfromtxt(paths["--shapes-csv"], delimiter=",", names=True, dtype=None,
                           encoding="utf-8")
    assert shapes.size == len(payload["fit"])
    np.testing.assert_allclose(shapes["frequency_hz"],
                               [f["frequency_hz"] for f in payload["fit"]], rtol=1e-12)
    assert set(shapes["channel"]) == {"Acceleration (m/s^2)"}
    assert paths["--plot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
