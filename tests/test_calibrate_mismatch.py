"""Calibration on data from a model other than the one fitted (flexarm.calibrate).

The data come from the independent finite-element rig (flexarm.fem, Hermite beams, its own
assembly and eigensolver; 16 elements per link, within 5e-7 of the exact solver's frequencies,
a twentieth of the standard errors used here) of an arm that differs from the fitted model in
a parameter that is *not* freed:

* inertia error: EI x 0.93 on both links and the elbow body's rotary inertia I_t1
  (``tip_inertia1``) x 1.3, clamped shoulder, calibrated with EI1, EI2 free from Table 2;
* unmodelled damping: EI x 0.93, shoulder servo at K_P = 8.7 V/rad as the FE rig's
  spring-damper hub (eqs. A1-A3) with Kelvin-Voigt structural damping of 0.5 % at 0.9 Hz
  (beta = 2 zeta / omega), calibrated on the closed-loop model without structural damping.

Frequencies carry Gaussian noise of SIGMA_REL = 1e-5 of each frequency with that sigma (a
600 s log's identifier reports 1e-6 to 1e-5: docs/calibration.md). Expected values are the
truth's multipliers, never the code's output. The test seeds (here 101-104) are not those the
rules were tried on (seed 7, and the documented runs).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import tomllib

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from flexarm import default_parameters, servo, tools
from flexarm.calibrate import calibrate
from flexarm.calibrate.diagnosis import score_test
from flexarm.cli import main
from flexarm.errors import IdentificationError
from flexarm.fem import fe_damped_poles, fe_eigenfrequencies
from flexarm.parameters import load_parameters

SIGMA_REL = 1e-5
N_ELEMENTS = 16
INERTIA_ANGLES = np.array([0.0, 22.5, 45.0, 67.5, 90.0])
DAMPED_ANGLES = np.array([0.0, 45.0, 90.0])
KP = 8.7


def _arm(inertia=1.0):
    base = default_parameters()
    return base.replace(link1__flexural_rigidity=0.93 * base.link1.flexural_rigidity,
                        link2__flexural_rigidity=0.93 * base.link2.flexural_rigidity,
                        link1__tip_inertia=inertia * base.link1.tip_inertia)


def _truth_ei():
    arm = _arm()
    return np.array([arm.link1.flexural_rigidity, arm.link2.flexural_rigidity])


def _table(freq, angles, seed, kp=math.nan, numbered=True):
    sigma = SIGMA_REL * freq
    noise = np.random.default_rng(seed).standard_normal(freq.shape)
    n = freq.shape[1]
    return pd.DataFrame({
        "theta2_deg": np.repeat(angles, n), "kp_v_per_rad": kp,
        "mode": np.tile(np.arange(1, n + 1), angles.size) if numbered else None,
        "frequency_hz": (freq + sigma * noise).ravel(), "frequency_std_hz": sigma.ravel()})


@pytest.fixture(scope="module")
def inertia_freq():
    return fe_eigenfrequencies(_arm(1.3), np.radians(INERTIA_ANGLES), 3,
                               n_elements=N_ELEMENTS).frequency_hz


@pytest.fixture(scope="module")
def inertia_fit(inertia_freq):
    return calibrate(_table(inertia_freq, INERTIA_ANGLES, 101), ["EI1", "EI2"],
                     default_parameters())


# --- the score test against its closed form ---------------------------------------------------

def test_score_test_is_the_exact_drop_of_a_linear_refit():
    # y = A x + c z + noise fitted without z: the score statistic equals the drop of chi^2 of
    # the ordinary least-squares refit with z's column added (exact for a linear model)
    rng = np.random.default_rng(3)
    a = rng.standard_normal((30, 3))
    c = rng.standard_normal((30, 2))
    y = a @ [1.0, -2.0, 0.5] + 0.8 * c[:, 0] + rng.standard_normal(30)
    x, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = a @ x - y
    drop, step, _ = score_test(a, r, c)
    for j in range(2):
        full = np.column_stack([a, c[:, j]])
        xf, *_ = np.linalg.lstsq(full, y, rcond=None)
        assert drop[j] == pytest.approx(np.sum(r**2) - np.sum((full @ xf - y) ** 2), rel=1e-10)
        assert step[j] == pytest.approx(xf[-1], rel=1e-10)
    # a column the fitted ones already span has no score (not a zero one)
    assert np.isnan(score_test(a, r, a[:, :1] * 2.0)[0][0])


# --- inertia error: rejected, widened, diagnosed ----------------------------------------------

def test_unfreed_inertia_error_is_rejected_and_the_intervals_hold_the_truth(inertia_fit):
    result = inertia_fit
    truth = _truth_ei()
    assert not result.fit_accepted and result.widened
    # the statistical intervals (the identifier's sigma taken as the whole error) miss the
    # truth for EI2 by far: what the issue showed
    low0, high0 = result.ci95_unwidened.T
    assert not np.all((low0 <= truth) & (truth <= high0))
    # the widened ones hold it
    low, high = result.ci95.T
    assert np.all((low <= truth) & (truth <= high)), result.to_dataframe()
    # and stay informative: each relative half-width under 10 % (the estimates are 0-7 %
    # off; an interval of a factor 2 would hold anything)
    assert np.all((high - low) / 2 / result.estimate < 0.10)
    assert result.widening == pytest.approx(math.sqrt(result.chi_square / result.dof))
    assert result.widening > 100
    assert list(result.to_dataframe()["interval"]) == ["widened", "widened"]


def test_the_diagnosis_names_the_missing_inertia_first(inertia_fit):
    result = inertia_fit
    first = result.diagnosis[0]
    assert first.parameter == "tip_inertia1"
    assert "best explained by tip_inertia1" in result.verdict
    # refitted with it free: a right model, chi^2 within its 99.9 % range for 12 dof, and
    # I_t1 within 0.1 % of the truth's +30 % (the noise is 1e-5)
    assert first.dof_refit == 12
    assert first.chi_square_refit < stats.chi2.ppf(0.999, 12)
    assert first.value_refit / first.model_value == pytest.approx(1.3, rel=1e-3)
    # every other parameter explains far less, by the score test's own prediction
    assert all(d.chi_square_if_freed > 1e3 * first.chi_square_if_freed
               for d in result.diagnosis[1:])
    payload = result.to_dict()
    assert payload["diagnosis"][0]["parameter"] == "tip_inertia1"
    assert payload["intervals"]["widened"] is True


def test_a_rejected_fit_writes_no_parameter_file_unless_asked(inertia_fit, tmp_path):
    path = tmp_path / "calibrated.toml"
    with pytest.raises(IdentificationError, match="not written: the chi-square test rejects"):
        inertia_fit.write_parameters(path)
    assert not path.exists()
    inertia_fit.write_parameters(path, accept_rejected=True)
    text = path.read_text(encoding="utf-8")
    assert text.splitlines()[1].startswith("# REJECTED by the chi-square test")
    assert "# intervals WIDENED:" in text and "widened), 95 % interval" in text
    loaded = load_parameters(path)
    assert loaded.link1.flexural_rigidity == inertia_fit.estimate[0]
    assert set(tomllib.loads(text)) == {"link1", "link2"}


def test_the_default_run_on_the_right_model_is_accepted_and_not_widened():
    # negative control: the same FE data with I_t1 freed (the rig's model) pass both tests
    freq = fe_eigenfrequencies(_arm(1.3), np.radians(INERTIA_ANGLES), 3,
                               n_elements=N_ELEMENTS).frequency_hz
    result = calibrate(_table(freq, INERTIA_ANGLES, 102), ["EI1", "EI2", "tip_inertia1"],
                       default_parameters())
    assert result.fit_accepted and not result.widened and result.widening == 1.0
    assert result.score_p_value is not None and result.score_p_value >= result.alpha
    np.testing.assert_array_equal(result.ci95, result.ci95_unwidened)
    truth = np.append(_truth_ei(), 1.3 * default_parameters().link1.tip_inertia)
    assert np.all((result.ci95[:, 0] <= truth) & (truth <= result.ci95[:, 1]))


# --- unmodelled damping, through the closed loop ----------------------------------------------

@pytest.fixture(scope="module")
def damped_table():
    base = _arm()
    k = servo.servo_stiffness(base.motor1, KP)
    c = servo.servo_damping(base.motor1)
    beta = 2 * 0.005 / (2 * math.pi * 0.9)  # Kelvin-Voigt: zeta = beta omega / 2
    freq = np.array([np.asarray(fe_damped_poles(
        base, math.radians(d), hub_stiffness=k, hub_damping=c, n_modes=3,
        structural_damping=beta, n_elements=N_ELEMENTS).frequency_hz)[:3]
        for d in DAMPED_ANGLES])
    return _table(freq, DAMPED_ANGLES, 103, kp=KP, numbered=False)


def test_unmodelled_damping_gives_no_tight_wrong_interval(damped_table):
    truth = _truth_ei()
    # The library's default model (auto: the closed loop, as the command line) without the
    # structural damping. The damping moves the natural frequencies |s| by ~1e-5 relative
    # (Kelvin-Voigt damping alone would leave |s| = omega; the hub damper couples it), which
    # the free EIs absorb: measured EI1 -0.006 %, EI2 -0.045 % off (5-15 of their sigma),
    # chi^2 12.3 for 7 dof (p = 0.09): no test on these data can see it. The bound: 0.1 %,
    # against the 19 % the exact model gave.
    result = calibrate(damped_table, ["EI1", "EI2"], default_parameters())
    assert result.model == "closed_loop" and result.notes[0].startswith("model: closed_loop")
    assert np.all(np.abs(result.estimate / truth - 1) < 1e-3), result.to_dataframe()
    # the model's accuracy stated as a sigma floor of 0.1 % (--sigma-floor 0.1%): the
    # intervals hold the truth and stay narrow (relative half-width under 0.5 %)
    floored = calibrate(damped_table, ["EI1", "EI2"], default_parameters(), sigma_floor=1e-3)
    low, high = floored.ci95.T
    assert np.all((low <= truth) & (truth <= high)), floored.to_dataframe()
    assert np.all((high - low) / 2 / floored.estimate < 5e-3)


def test_the_exact_model_on_damped_closed_loop_data_is_widened_not_tight(damped_table):
    # the exact model (the shoulder a spring, no servo damping): what the issue found 19 %
    # off with +-0.0005 %. Now rejected, widened, and the truth inside
    truth = _truth_ei()
    result = calibrate(damped_table, ["EI1", "EI2"], default_parameters(), model="exact")
    assert not result.fit_accepted and result.widened
    low, high = result.ci95.T
    assert np.all((low <= truth) & (truth <= high)), (result.verdict, result.to_dataframe())
    assert np.all((high - low) / 2 / result.estimate < 0.15)


# --- the sigma floor ----------------------------------------------------------------------------

def test_sigma_floor_raises_small_standard_errors(inertia_freq):
    table = _table(inertia_freq, INERTIA_ANGLES, 104)
    result = calibrate(table, ["EI1", "EI2", "tip_inertia1"], default_parameters(),
                       sigma_floor=1e-3)
    res = result.residuals
    np.testing.assert_allclose(res["frequency_std_hz"], 1e-3 * table["frequency_hz"], rtol=1e-12)
    assert np.sum(res["residual_sigma"] ** 2) == pytest.approx(result.chi_square)
    assert any(n.startswith("sigma floor 0.1 %: 15 of 15 standard errors raised") for n in
               result.notes)
    # sigma 100 times larger: the standard errors 100 times those of the same fit without
    # the floor (a linearised covariance scales with sigma)
    plain = calibrate(table, ["EI1", "EI2", "tip_inertia1"], default_parameters())
    np.testing.assert_allclose(result.std_error / plain.std_error, 100.0, rtol=0.02)


# --- the command line ---------------------------------------------------------------------------

def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's refusals exit
            code = exc.code
    tools.forget_inputs()
    return code, out.getvalue(), err.getvalue()


def _write_csv(path, table):
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["theta2_deg", "kp_v_per_rad", "mode", "frequency_hz", "frequency_std_hz"])
        for row in table.itertuples():
            writer.writerow([f"{row.theta2_deg:g}", "", row.mode, repr(row.frequency_hz),
                             repr(row.frequency_std_hz)])
    return path


@pytest.fixture(scope="module")
def inertia_csv(inertia_freq, tmp_path_factory):
    return _write_csv(tmp_path_factory.mktemp("mismatch") / "rig.csv",
                      _table(inertia_freq, INERTIA_ANGLES, 101))


def test_cli_rejected_fit_writes_everything_but_the_parameter_file(inertia_csv, tmp_path):
    out = tmp_path / "cal"
    code, stdout, err = _run(["calibrate", str(inertia_csv), "--free", "EI1,EI2", "--out",
                              str(out), "--quiet"])
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {"calibration.png", "calibration.json",
                                               "parameters.csv", "residuals.csv",
                                               "correlation.csv"}
    assert "95% interval (WIDENED)" in stdout
    assert "best explained by tip_inertia1" in stdout
    assert "note: calibrated.toml not written: the chi-square test rejects" in stdout
    assert "use it:" not in stdout
    payload = json.loads((out / "calibration.json").read_text())
    assert payload["diagnosis"][0]["parameter"] == "tip_inertia1"
    assert payload["intervals"]["widened"] and not payload["fit_accepted"]
    assert not any(f.endswith("calibrated.toml") for f in payload["files"])
    with open(out / "parameters.csv", encoding="utf-8") as handle:
        assert {r["interval"] for r in csv.DictReader(handle)} == {"widened"}
    # with --accept-rejected the file is written, its header says so, and it loads
    code, stdout, err = _run(["calibrate", str(inertia_csv), "--free", "EI1,EI2", "--out",
                              str(out), "--quiet", "--accept-rejected", "--overwrite",
                              "--format", "json"])
    assert code == 0, err
    text = (out / "calibrated.toml").read_text(encoding="utf-8")
    assert "# REJECTED by the chi-square test" in text
    params = json.loads(stdout)["parameters"]
    assert load_parameters(out / "calibrated.toml").link2.flexural_rigidity == \
        params[1]["estimate"]


@pytest.mark.parametrize(("text", "fraction"), [("0.1%", 1e-3), ("0.002", 2e-3)],
                         ids=["percent", "fraction"])
def test_cli_sigma_floor(inertia_csv, text, fraction):
    code, stdout, err = _run(["calibrate", str(inertia_csv), "--free",
                              "EI1,EI2,tip_inertia1", "--sigma-floor", text, "--quiet",
                              "--format", "json"])
    assert code == 0, err
    payload = json.loads(stdout)
    assert payload["sigma_floor"] == pytest.approx(fraction)
    rows = payload["residuals"]
    assert all(r["frequency_std_hz"] == pytest.approx(fraction * r["frequency_hz"]) for r in rows)
    assert any(n.startswith("sigma floor") for n in payload["notes"])


@pytest.mark.parametrize("text", ["150%", "-1%", "abc"])
def test_cli_refuses_a_bad_sigma_floor(inertia_csv, text):
    code, stdout, err = _run(["calibrate", str(inertia_csv), f"--sigma-floor={text}"])
    assert code == 2 and stdout == ""
    assert len(err.strip().splitlines()) == 1 and "--sigma-floor" in err
