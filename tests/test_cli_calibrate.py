"""``flexarm calibrate`` and the calibration section of ``flexarm reproduce --logs``.

The truth is a perturbed arm: EI x 0.93 on both links and the payload m_t2 x 1.15, calibrated
from Table 2. Expected values are those multipliers (never the code's output); the model
frequencies the calibrated file must give are the exact eigenfrequencies of the truth.
Frequencies for the CSV path are the truth's exact ones plus Gaussian noise of 0.1 %; the log
path simulates 120 s logs of the truth through the closed loop and identifies them.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import tomllib

import numpy as np
import pytest
from scipy import stats

from flexarm import default_parameters, tools
from flexarm.cli import main
from flexarm.modes import eigenfrequencies
from flexarm.parameters import load_parameters

FREE = ("EI1", "EI2", "tip_mass2")
KEYS = (("link1", "flexural_rigidity"), ("link2", "flexural_rigidity"), ("link2", "tip_mass"))
FACTORS = (0.93, 0.93, 1.15)
ANGLES_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
SIGMA_REL = 1e-3
PNG = b"\x89PNG\r\n\x1a\n"
Z95 = stats.norm.ppf(0.975)


@pytest.fixture(autouse=True)
def _independent_inputs():
    yield
    tools.forget_inputs()  # main() records what it reads; each test starts afresh


def _truth():
    base = default_parameters()
    return base.replace(**{f"{s}__{k}": f * getattr(getattr(base, s), k)
                           for (s, k), f in zip(KEYS, FACTORS)})


def _expected():
    base = default_parameters()
    return np.array([f * getattr(getattr(base, s), k) for (s, k), f in zip(KEYS, FACTORS)])


def _write_csv(path, rows):
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["theta2_deg", "kp_v_per_rad", "mode", "frequency_hz", "frequency_std_hz"])
        writer.writerows(rows)
    return path


def _noisy_rows(seed=0, skip=()):
    freq = eigenfrequencies(_truth(), np.radians(ANGLES_DEG), 3).frequency_hz
    noise = np.random.default_rng(seed).standard_normal(freq.shape)
    rows = []
    for i, deg in enumerate(ANGLES_DEG):
        for m in range(3):
            if (deg, m + 1) in skip:
                continue
            sigma = SIGMA_REL * freq[i, m]
            rows.append([f"{deg:g}", "", m + 1, repr(float(freq[i, m] + sigma * noise[i, m])),
                         repr(float(sigma))])
    return rows


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def csv_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("calibrate-csv")
    table = _write_csv(base / "frequencies.csv", _noisy_rows())
    code, out, err = _run(["calibrate", str(table), "--free", ",".join(FREE), "--out",
                           str(base / "cal"), "--format", "json"])
    tools.forget_inputs()
    assert code == 0, err
    return base, json.loads(out), err


def test_csv_calibration_recovers_the_perturbed_arm(csv_run):
    _, payload, _ = csv_run
    params = {p["parameter"]: p for p in payload["parameters"]}
    expected = _expected()
    for name, value in zip(FREE, expected):
        p = params[name]
        assert p["ci95_low"] <= value <= p["ci95_high"], p
        # 0.1 % noise on 21 frequencies: each parameter to well under 1 % (docs: 0.2-0.7 %)
        assert p["std_error"] / p["estimate"] < 0.01
    assert payload["model"] == "exact" and payload["dof"] == 21 - 3
    assert payload["fit_accepted"] and "explains the data" in payload["verdict"]


def test_outputs_are_written_and_agree_with_stdout(csv_run):
    base, payload, _ = csv_run
    out = base / "cal"
    names = {"calibrated.toml", "calibration.png", "calibration.json", "parameters.csv",
             "residuals.csv", "correlation.csv"}
    assert {p.name for p in out.iterdir()} == names  # no temporaries left
    assert (out / "calibration.png").read_bytes().startswith(PNG)
    stored = json.loads((out / "calibration.json").read_text())
    assert stored["parameters"] == payload["parameters"]
    assert stored["verdict"] == payload["verdict"]
    with open(out / "parameters.csv", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["parameter"] for r in rows] == list(FREE)
    assert [float(r["estimate"]) for r in rows] == [p["estimate"]
                                                   for p in payload["parameters"]]
    with open(out / "residuals.csv", encoding="utf-8") as handle:
        res = list(csv.DictReader(handle))
    assert len(res) == 21
    for r in res:  # the residual in Hz, %, sigma: one number three ways
        hz = float(r["frequency_hz"]) - float(r["model_hz"])
        assert float(r["residual_hz"]) == pytest.approx(hz, rel=1e-9, abs=1e-15)
        assert float(r["residual_percent"]) == pytest.approx(100 * hz / float(r["model_hz"]),
                                                            rel=1e-9, abs=1e-12)
        assert float(r["residual_sigma"]) == pytest.approx(hz / float(r["frequency_std_hz"]),
                                                          rel=1e-9, abs=1e-12)
    with open(out / "correlation.csv", encoding="utf-8") as handle:
        corr = np.array([[float(v) for v in row[1:]] for row in list(csv.reader(handle))[1:]])
    assert np.allclose(np.diag(corr), 1.0) and np.allclose(corr, corr.T)


def test_modes_takes_the_calibrated_parameter_file(csv_run):
    base, payload, _ = csv_run
    toml = base / "cal" / "calibrated.toml"
    data = tomllib.loads(toml.read_text(encoding="utf-8"))
    assert data == {"link1": {"flexural_rigidity": payload["parameters"][0]["estimate"]},
                    "link2": {"flexural_rigidity": payload["parameters"][1]["estimate"],
                              "tip_mass": payload["parameters"][2]["estimate"]}}
    code, out, err = _run(["modes", "--params", str(toml), "--theta2", "0,45,90",
                           "--format", "json"])
    assert code == 0, err
    shown = np.array(json.loads(out)["frequency_hz"])
    truth = eigenfrequencies(_truth(), np.radians([0.0, 45.0, 90.0]), 3).frequency_hz
    table2 = eigenfrequencies(default_parameters(), np.radians([0.0, 45.0, 90.0]),
                              3).frequency_hz
    # the fitted model reproduces the truth to its band (0.1 % noise, 21 frequencies: the
    # model is known to < 0.1 %), while Table 2 is 4-9 % away
    assert np.all(np.abs(shown / truth - 1) < 1e-3)
    assert np.all(np.abs(table2 / truth - 1) > 0.03)


def test_table_prints_the_verdict_and_every_note(tmp_path):
    rows = _noisy_rows(skip={(45.0, 2)})
    rows.append(["30", "", "", "2.1", "0.002"])  # a spurious peak between modes 2 and 3
    table = _write_csv(tmp_path / "f.csv", rows)
    code, out, err = _run(["calibrate", str(table), "--free", "EI1,EI2,payload"])
    assert code == 0, err
    assert "verdict: chi^2 = " in out and "explains the data" in out
    assert "note: rejected as spurious (matches no model mode): 2.1 Hz at theta2 = 30 deg" in out
    assert "note: no measured frequency for model mode 2 at theta2 = 45 deg" in out
    assert "note: standard errors: frequency_std_hz taken as the true standard errors" in out
    assert "note: no files written" in out
    assert "round 1:" in err  # progress on stderr, nothing else there
    assert list(tmp_path.iterdir()) == [table]


def test_calibration_from_a_start_file_keeps_its_other_overrides(tmp_path):
    # the calibrated file is read on top of Table 2: the start file's own overrides must
    # survive in it, or --params OUT/calibrated.toml would silently drop them. (The data's
    # arm has Table 2's beam_mass1, so this start model is wrong and the fit is rejected: the
    # file is written on request, and says so.)
    start = tmp_path / "rig.toml"
    start.write_text("[link1]\nbeam_mass = 0.8\n", encoding="utf-8")
    table = _write_csv(tmp_path / "f.csv", _noisy_rows())
    code, _, err = _run(["calibrate", str(table), "--params", str(start), "--out",
                         str(tmp_path / "cal"), "--quiet", "--accept-rejected"])
    assert code == 0, err
    loaded = load_parameters(tmp_path / "cal" / "calibrated.toml")
    assert loaded.link1.beam_mass == 0.8
    assert "# REJECTED" in (tmp_path / "cal" / "calibrated.toml").read_text(encoding="utf-8")


# --- logs: identified on the way, closed-loop model from their headers ------------------------

LOG_ANGLES = (0.0, 45.0, 90.0)


@pytest.fixture(scope="module")
def truth_logs(tmp_path_factory):
    from flexarm.simulate import simulate_experiment

    folder = tmp_path_factory.mktemp("calibrate-logs") / "rig"
    folder.mkdir()
    for k, deg in enumerate(LOG_ANGLES):
        simulate_experiment(_truth(), math.radians(deg), kp=8.7, duration_s=120.0,
                            sample_rate_hz=100.0,
                            seed=30 + k).to_log(folder / f"rig_{deg:02.0f}.csv")
    tools.forget_inputs()
    return folder


def _within(parameters, sigmas):
    for p, value in zip(parameters, _expected()):
        assert abs(p["estimate"] - value) < sigmas * p["std_error"], p


def test_folder_of_logs_is_identified_and_calibrated(truth_logs, tmp_path):
    code, out, err = _run(["calibrate", str(truth_logs), "--format", "json"])
    assert code == 0, err
    payload = json.loads(out)
    for deg in LOG_ANGLES:
        assert f"identified {truth_logs / f'rig_{deg:02.0f}.csv'}" in err
    assert payload["model"] == "closed_loop" and payload["free"] == list(FREE)
    assert any("auto" in n for n in payload["notes"])
    # a single fixed seed: 3 sigma (a 0.3 % chance each of a false failure) rather than the
    # 95 % interval, whose coverage the slow 20-seed study in test_calibrate.py measures
    _within(payload["parameters"], 3.0)
    assert payload["p_value"] > 1e-3


def test_reproduce_report_calibrates_the_user_logs(truth_logs, tmp_path):
    out = tmp_path / "results"
    code, stdout, err = _run(["reproduce", "--quick", "--quiet", "--logs", str(truth_logs),
                              "--out", str(out), "--format", "json"])
    assert code == 0, err
    summary = json.loads(stdout)
    cal = summary["calibration"]
    assert cal["calibrated"] and cal["free"] == list(FREE) and cal["model"] == "closed_loop"
    assert sorted(cal["logs"]) == [f"rig_{d:02.0f}.csv" for d in LOG_ANGLES]
    _within(cal["parameters"], 3.0)  # as above: one seed, 3 sigma
    assert json.loads((out / "summary.json").read_text())["calibration"] == cal
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Calibration on your logs" in report
    assert f"**Verdict:** {cal['verdict']}." in report
    assert "![Calibration](calibration.png)" in report
    assert (out / "calibration.png").read_bytes().startswith(PNG)
    loaded = load_parameters(out / "calibrated.toml")
    assert loaded.link2.tip_mass == cal["parameters"][2]["estimate"]


def test_reproduce_says_why_it_could_not_calibrate(truth_logs, tmp_path):
    # one log (3 frequencies) cannot fix 3 parameters: the section says so, the run succeeds
    one = tmp_path / "one"
    one.mkdir()
    (one / "rig.csv").write_bytes((truth_logs / "rig_45.csv").read_bytes())
    from flexarm.experiments import calibration, figure3

    settings = figure3.QUICK
    users = figure3.read_user_logs(one, settings)
    result = calibration.run(default_parameters(), settings, users, tmp_path)
    assert not result["calibrated"]
    assert "need more frequencies than unknowns" in result["reason"]
    lines = calibration.report_lines({"calibration": result})
    assert any(line.startswith("Not calibrated: ") for line in lines)
    assert not (tmp_path / "calibration.png").exists()
