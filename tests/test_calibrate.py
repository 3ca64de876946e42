"""Calibration of the model to identified frequencies (flexarm.calibrate).

The truth is a perturbed arm: EI x 0.93 on both links, payload m_t2 x 1.15 and the inertia of
the elbow body about the elbow axis, I_t1, x 1.3. (With the locked elbow of the model, the
elbow hub inertia I_h2 of Table 2 does not enter any frequency (docs/model.md); the elbow body's
inertia I_t1 is the elbow inertia that does. A test below shows that freeing I_h2 with a
locked elbow is refused.) Expected values are those multipliers, never the code's output.

Fast tests: frequencies computed exactly from the perturbed arm plus Gaussian noise of
standard deviation SIGMA_REL x f (0.1 %, about what a rig's identification gives with ~1 %
damping); the slow test simulates and identifies 600 s logs (closed loop, K_P = 8.7 V/rad).
"""

from __future__ import annotations

import inspect
import math
import re
import tomllib

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from flexarm import calibrate as cal
from flexarm.calibrate import (
    calibrate,
    frequency_table_from_identifications,
    model_frequencies_hz,
    read_frequency_table,
    resolve_parameter,
    sensitivity,
)
from flexarm.errors import IdentificationError, LogFormatError, ParameterError
from flexarm.parameters import load_parameters

ANGLES_DEG = np.arange(0.0, 91.0, 15.0)  # 7 angles
SIGMA_REL = 1e-3
FREE = ("EI1", "EI2", "tip_mass2", "tip_inertia1")
MULTIPLIERS = {"link1.flexural_rigidity": 0.93, "link2.flexural_rigidity": 0.93,
               "link2.tip_mass": 1.15, "link1.tip_inertia": 1.3}
Z95 = stats.norm.ppf(0.975)


def _perturbed(base):
    changes = {}
    for name, factor in MULTIPLIERS.items():
        section, key = name.split(".")
        changes[f"{section}__{key}"] = factor * getattr(getattr(base, section), key)
    return base.replace(**changes)


def _truth_values(base, free=FREE):
    out = []
    for name in free:
        canonical = resolve_parameter(name)
        section, key = canonical.split(".")
        out.append(MULTIPLIERS.get(canonical, 1.0) * getattr(getattr(base, section), key))
    return np.array(out)


def _table(arm, seed=0, *, angles=ANGLES_DEG, n_modes=3, kp=None, model="exact",
           elbow_stiffness=math.inf, sigma_rel=SIGMA_REL, numbered=True):
    gains = None if kp is None else np.full(angles.shape, kp)
    freq = model_frequencies_hz(arm, np.radians(angles), gains, n_modes=n_modes, model=model,
                                elbow_stiffness=elbow_stiffness)
    sigma = sigma_rel * freq
    noise = np.random.default_rng(seed).standard_normal(freq.shape)
    return pd.DataFrame({
        "theta2_deg": np.repeat(angles, n_modes),
        "kp_v_per_rad": np.nan if kp is None else float(kp),
        "mode": np.tile(np.arange(1, n_modes + 1), angles.size) if numbered else None,
        "frequency_hz": (freq + sigma * noise).ravel(), "frequency_std_hz": sigma.ravel()})


@pytest.fixture(scope="module")
def truth(table2):
    return _perturbed(table2)


@pytest.fixture(scope="module")
def seeds_fits(table2, truth):
    """The 20-seed study on exact frequencies plus noise, calibrated from Table 2."""
    return [calibrate(_table(truth, seed), FREE, table2) for seed in range(20)]


# --- recovery ---------------------------------------------------------------------------------

def test_recovery_within_95_percent_interval(table2, truth, seeds_fits):
    result = seeds_fits[0]
    expected = _truth_values(table2)
    assert result.identifiable and result.fit_accepted
    inside = (result.ci95[:, 0] <= expected) & (expected <= result.ci95[:, 1])
    assert inside.all(), result.to_dataframe()
    # the interval is 1.96 sigma wide (normal in ln p), so the error is below ~2 sigma
    assert np.all(np.abs(result.estimate - expected) / result.std_error < Z95 * 1.05)


def test_coverage_and_width_over_20_seeds(table2, seeds_fits):
    expected = _truth_values(table2)
    est = np.array([r.estimate for r in seeds_fits])
    low = np.array([r.ci95[:, 0] for r in seeds_fits])
    high = np.array([r.ci95[:, 1] for r in seeds_fits])
    covered = (low <= expected) & (expected <= high)
    assert covered.mean() >= 0.85  # the issue's target, over 80 intervals
    # width: the mean reported sigma against the scatter of the estimates over the seeds.
    # With 20 seeds the sample standard deviation has a relative error of ~16 % (1/sqrt(2n)),
    # so the ratio should lie within [0.6, 1.7] (about 3 of those errors each side).
    reported = np.array([r.std_error for r in seeds_fits]).mean(axis=0)
    ratio = reported / est.std(axis=0, ddof=1)
    assert np.all((ratio > 0.6) & (ratio < 1.7)), ratio
    # chi-square of a correct model is chi^2_dof: its mean over 20 seeds within 3 sigma
    chi = np.array([r.chi_square for r in seeds_fits])
    dof = seeds_fits[0].dof
    assert dof == 21 - 4
    assert abs(chi.mean() - dof) < 3 * math.sqrt(2 * dof / 20)


def test_a_right_model_is_rarely_rejected_or_widened(seeds_fits):
    # Each fit runs the chi-square test and the score test of the 12 parameters not freed
    # (Bonferroni), each at alpha = 0.01: a right model is rejected with probability at most
    # 0.02 per seed. Over 20 seeds the number rejected is then at most Binomial(20, 0.02):
    # P(>= 3) = 1 - binom.cdf(2, 20, 0.02) = 7.1e-3, so at most 2 (a false failure under
    # 1 % of runs); the first seed's numbers are in docs/calibration.md, section 7.
    rejected = [not r.fit_accepted for r in seeds_fits]
    assert 1 - stats.binom.cdf(2, 20, 0.02) < 0.01
    assert sum(rejected) <= 2, [r.verdict for r in seeds_fits if not r.fit_accepted]
    assert all(r.widened == (not r.fit_accepted) for r in seeds_fits)
    assert all(r.score_p_value is not None for r in seeds_fits)


@pytest.mark.parametrize("factor", [0.7, 1.3], ids=["30pc_low", "30pc_high"])
def test_starting_values_30_percent_off_converge(table2, truth, seeds_fits, factor):
    start = {n: factor * v for n, v in zip(FREE, _truth_values(table2))}
    result = calibrate(_table(truth, 0), FREE, table2, start=start)
    reference = seeds_fits[0]
    # the same minimum: the estimates agree to a small fraction of their standard errors
    assert np.all(np.abs(result.estimate - reference.estimate) < 0.01 * reference.std_error)
    assert result.chi_square == pytest.approx(reference.chi_square, rel=1e-4)


def test_unnumbered_frequencies_are_matched_like_numbered_ones(table2, truth, seeds_fits):
    result = calibrate(_table(truth, 0, numbered=False), FREE, table2)
    assert np.all(np.abs(result.estimate - seeds_fits[0].estimate)
                  < 1e-3 * seeds_fits[0].std_error)
    assert list(result.residuals["model_mode"]) == [1, 2, 3] * 7


def test_closed_loop_model_recovers_with_known_gain(table2, truth):
    # damped closed-loop poles at K_P = 8.7 V/rad, four angles, two free parameters
    angles = np.array([0.0, 30.0, 60.0, 90.0])
    arm = table2.replace(link1__flexural_rigidity=0.93 * table2.link1.flexural_rigidity,
                         link2__tip_mass=1.15 * table2.link2.tip_mass)
    data = _table(arm, 0, angles=angles, kp=8.7, model="closed_loop")
    result = calibrate(data, ("EI1", "tip_mass2"), table2, model="closed_loop")
    expected = _truth_values(table2, ("EI1", "tip_mass2"))
    assert np.all(np.abs(result.estimate - expected) < Z95 * result.std_error)
    # the truth is a point of the model, so the minimum is no higher than the noise's own
    # sum of squares (the same draws as _table's)
    noise = np.random.default_rng(0).standard_normal((angles.size, 3))
    assert result.chi_square <= np.sum(noise**2) * (1 + 1e-9)
    assert result.fit_accepted


# --- identifiability --------------------------------------------------------------------------

def test_scaling_stiffness_and_mass_together_leaves_frequencies_unchanged(table2):
    # closed form: every stiffness term of K(omega) is EI times a function of
    # (m omega^2 / EI)^(1/4) and every inertia term is a mass times omega^2, so multiplying
    # every EI and every mass and inertia by c multiplies K(omega) by c and keeps its roots
    c = 1.7
    changes = {}
    for section in ("link1", "link2"):
        for key in ("flexural_rigidity", "beam_mass", "tip_mass", "tip_inertia",
                    "hub_inertia"):
            changes[f"{section}__{key}"] = c * getattr(getattr(table2, section), key)
    th = np.radians(ANGLES_DEG)
    ratio = model_frequencies_hz(table2.replace(**changes), th) / model_frequencies_hz(table2,
                                                                                       th)
    assert np.abs(ratio - 1.0).max() < 1e-10  # the solver brackets each root to 1e-12


ISSUE_SET = ("EI1", "EI2", "beam_mass1", "beam_mass2", "tip_mass2")


def test_ei_beam_masses_and_payload_are_flagged(table2):
    # an arm whose only masses are the beams and the payload (the hub inertias do not enter
    # a clamped shoulder and locked elbow): the scaling above is a null direction of the
    # issue's five parameters, so they must be refused with the sentence
    arm = table2.replace(link1__tip_mass=0.0, link1__tip_inertia=0.0, link2__tip_inertia=0.0)
    data = _table(arm, 0)
    sentence = ("EI1, EI2, beam_mass1, beam_mass2 and tip_mass2 move in proportion: scaling "
                "them by one factor leaves the frequencies unchanged, so only their ratios are "
                "informative; fix one of them")
    with pytest.raises(IdentificationError, match=re.escape(sentence)):
        calibrate(data, ISSUE_SET, arm)
    report = calibrate(data, ISSUE_SET, arm, on_unidentifiable="report")
    assert not report.identifiable and np.all(np.isnan(report.estimate))
    assert report.identifiability == (sentence,)
    # an unidentified parameter has no variance (not a zero one): no band, said in the title
    assert np.all(np.isnan(report.covariance_log))
    _, after, half = report.band(np.radians([0.0, 45.0]))
    assert np.all(np.isfinite(after)) and np.all(np.isnan(half))
    assert "no band" in report.plot(n_angles=3).get_title()
    # relative units: the singular vector is the equal-weight direction (1,...,1)/sqrt(5)
    v = report.singular_vectors[:, -1]
    assert np.abs(np.abs(v) - 1 / math.sqrt(5)).max() < 1e-3
    # fixing one of them (the payload) makes the other four identifiable
    fixed = calibrate(data, ISSUE_SET[:-1], arm)
    assert fixed.identifiable and np.all(np.isfinite(fixed.estimate))


def test_all_masses_and_stiffnesses_of_table2_are_flagged(table2):
    free = ("EI1", "EI2", "beam_mass1", "beam_mass2", "tip_mass1", "tip_inertia1",
            "tip_mass2", "tip_inertia2")
    with pytest.raises(IdentificationError, match=r"EI1, EI2, beam_mass1, beam_mass2, "
                       r"tip_mass1, tip_inertia1, tip_mass2 and tip_inertia2 move in proportion"):
        calibrate(_table(table2, 1), free, table2)


def test_parameter_without_effect_is_flagged(table2):
    with pytest.raises(IdentificationError, match="do not depend on hub_inertia2"):
        calibrate(_table(table2, 0), ("EI1", "hub_inertia2"), table2)


def test_motor_constants_only_as_their_ratio(table2):
    # the servo enters the spring-hinged model only as k1 = N_g K_m K_P / R_a (eq. A3)
    data = _table(table2, 0, angles=np.array([0.0, 45.0, 90.0]), kp=8.7, n_modes=4)
    with pytest.raises(IdentificationError, match=r"move in proportion|cannot separate "
                       r"torque_constant1 from armature_resistance1"):
        calibrate(data, ("torque_constant1", "armature_resistance1"), table2, model="exact")


# --- misfit -----------------------------------------------------------------------------------

def test_spring_hinged_elbow_fitted_with_locked_elbow_is_rejected(table2):
    # the elbow as a servo spring (A3, elbow motor, K_P = 43.9 V/rad: k2 = 13.4 N m/rad)
    k2 = 66.0 * 0.0171 * 43.9 / 3.7
    data = _table(table2, 0, elbow_stiffness=k2)
    result = calibrate(data, ("EI1", "EI2", "tip_mass2"), table2)
    assert result.p_value < 1e-6
    assert not result.fit_accepted
    assert "the model cannot explain the data" in result.verdict
    # the same fit with the right elbow passes
    right = calibrate(data, ("EI1", "EI2", "tip_mass2"), table2, elbow_stiffness=k2)
    assert right.fit_accepted and "explains the data" in right.verdict


# --- spurious and missing ---------------------------------------------------------------------

def test_spurious_peak_and_missing_mode_do_not_derail_the_fit(table2, truth, seeds_fits):
    clean = _table(truth, 0)
    drop = (clean["theta2_deg"] == 45.0) & (clean["mode"] == 2)
    spurious = pd.DataFrame({"theta2_deg": [30.0, 75.0], "kp_v_per_rad": np.nan,
                             "mode": [None, None], "frequency_hz": [2.1, 0.95],
                             "frequency_std_hz": [2e-3, 1e-3]})
    data = pd.concat([clean[~drop], spurious], ignore_index=True)
    result = calibrate(data, FREE, table2)
    rejected = result.rejected
    assert sorted(rejected["frequency_hz"]) == [0.95, 2.1]
    assert (45.0, None, 2) in result.missing_modes
    # the fit equals the fit of the clean rows only (the spurious ones have no weight)
    reference = calibrate(clean[~drop], FREE, table2)
    assert np.allclose(result.estimate, reference.estimate, rtol=1e-9)
    assert result.dof == reference.dof == 20 - 4
    expected = _truth_values(table2)
    assert np.all(np.abs(result.estimate - expected) < Z95 * result.std_error)


def test_too_few_frequencies_are_refused(table2):
    data = _table(table2, 0, angles=np.array([30.0]))
    with pytest.raises(IdentificationError, match="3 matched frequencies for 4 free"):
        calibrate(data, FREE, table2)


def test_unknown_and_zero_start_parameters_are_refused(table2):
    data = _table(table2, 0)
    with pytest.raises(ParameterError, match=r"'EI3': unknown"):
        calibrate(data, ("EI3",), table2)
    with pytest.raises(ParameterError, match=r"rotor_inertia1 starts at 0\.0;"):
        calibrate(data, ("rotor_inertia1",), table2)
    with pytest.raises(ParameterError, match="damping_ratio enters only"):
        calibrate(data, ("damping_ratio",), table2)


# --- residuals, outputs -----------------------------------------------------------------------

def test_residuals_in_hz_percent_and_sigma(seeds_fits):
    res = seeds_fits[0].residuals
    assert np.allclose(res["residual_hz"], res["frequency_hz"] - res["model_hz"])
    assert np.allclose(res["residual_percent"], 100 * res["residual_hz"] / res["model_hz"])
    assert np.allclose(res["residual_sigma"], res["residual_hz"] / res["frequency_std_hz"])
    assert np.sum(res["residual_sigma"] ** 2) == pytest.approx(seeds_fits[0].chi_square)
    corr = seeds_fits[0].correlation
    assert np.allclose(np.diag(corr), 1.0) and np.allclose(corr, corr.T)


def test_scaled_covariance_is_scaled_by_reduced_chi_square(table2, truth, seeds_fits):
    scaled = calibrate(_table(truth, 0), FREE, table2, scale_covariance=True)
    ref = seeds_fits[0]
    factor = math.sqrt(ref.chi_square / ref.dof)
    assert np.allclose(scaled.std_error, factor * ref.std_error, rtol=1e-6)


def test_parameter_toml_has_only_changed_keys_and_loads(tmp_path, table2, seeds_fits):
    result = seeds_fits[0]
    path = result.write_parameters(tmp_path / "rig.toml", provenance=["from: test"])
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# flexarm calibration")
    assert "# from: test" in text and "chi^2" in text
    data = tomllib.loads(text)
    assert data == {"link1": {"flexural_rigidity": result.estimate[0],
                              "tip_inertia": result.estimate[3]},
                    "link2": {"flexural_rigidity": result.estimate[1],
                              "tip_mass": result.estimate[2]}}
    loaded = load_parameters(path)
    assert loaded.link2.tip_mass == result.estimate[2]
    assert loaded.link1.beam_mass == table2.link1.beam_mass


def test_to_dataframe_and_dict(seeds_fits):
    frame = seeds_fits[0].to_dataframe()
    assert list(frame["parameter"]) == list(FREE)
    assert {"estimate", "std_error", "ci95_low", "ci95_high"} <= set(frame.columns)
    summary = seeds_fits[0].to_dict()
    assert summary["dof"] == 17 and len(summary["residuals"]) == 21


def test_plot_draws_points_curves_and_band(seeds_fits):
    ax = seeds_fits[0].plot(n_angles=7)
    assert ax.figure is not None
    assert len(ax.collections) >= 3  # the bands (and error bars)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("95% band" in t for t in labels) and any("before" in t for t in labels)


def test_figure_shows_each_mode_relative_to_the_after_model(table2, truth):
    # with a spurious row (hollow on the top panel, absent below) and a missing mode
    clean = _table(truth, 0)
    drop = (clean["theta2_deg"] == 45.0) & (clean["mode"] == 2)
    spurious = pd.DataFrame({"theta2_deg": [30.0], "kp_v_per_rad": np.nan, "mode": [None],
                             "frequency_hz": [2.1], "frequency_std_hz": [2e-3]})
    result = calibrate(pd.concat([clean[~drop], spurious], ignore_index=True), FREE, table2)
    fig = result.plot_figure(n_angles=7)
    top, *modes = fig.axes
    assert len(modes) == 3
    for m, ax in enumerate(modes, start=1):
        # one error-bar container per mode panel, holding that mode's fitted rows
        (bars,) = ax.containers
        x, y = bars.lines[0].get_data()
        fitted = result.residuals[(result.residuals["status"] == "fitted")
                                  & (result.residuals["model_mode"] == m).fillna(False)]
        assert len(x) == len(fitted) == (6 if m == 2 else 7)
        assert np.allclose(y, fitted["residual_percent"])
        # the data are 0.1 % about the truth, Table 2 is 4-9 % away: off this scale
        assert "off scale" in ax.get_title()
    assert any("spurious" in t.get_text() for t in top.get_legend().get_texts())


def test_band_is_linearised_propagation(seeds_fits):
    result = seeds_fits[0]
    th = np.radians([0.0, 45.0, 90.0])
    _, after, half = result.band(th)
    # on the measured angles the band is narrower than the data's own +-1.96 sigma: the fit
    # pools 21 frequencies into 4 parameters
    assert np.all(half[:, :3] < Z95 * SIGMA_REL * after[:, :3])
    assert np.all(half[:, :3] > 0)


# --- inputs -----------------------------------------------------------------------------------

def test_read_frequency_table(tmp_path):
    path = tmp_path / "f.csv"
    path.write_text("# from a rig\ntheta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n"
                    "0,,1,0.179,0.001\n45,8.7,,0.79,0.002\n", encoding="utf-8")
    table = read_frequency_table(path)
    assert np.isnan(table["kp_v_per_rad"][0]) and table["kp_v_per_rad"][1] == 8.7
    assert table["mode"][0] == 1 and table["mode"].isna()[1]
    assert list(table["source"]) == ["f.csv:3", "f.csv:4"]


@pytest.mark.parametrize(("body", "message"), [
    ("theta2_deg,kp_v_per_rad,mode,frequency_hz\n",
     r"f.csv:1: missing column\(s\) frequency_std_hz"),
    # the column's old name is refused with the new one (no silent alias)
    ("theta2_deg,kp_v_per_rad,mode,frequency_hz,sigma_hz\n0,,1,0.2,0.1\n",
     r"^[^\n]*f.csv:1: column sigma_hz is now called frequency_std_hz[^\n]*$"),
    ("theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n0,,1,abc,0.1\n",
     r"f.csv:2: column frequency_hz: 'abc' is not a number"),
    ("theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n0,,1,0.2,0\n",
     r"f.csv:2: column frequency_std_hz: '0' must be positive"),
    ("theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n0,,1.5,0.2,0.1\n",
     r"f.csv:2: column mode: '1.5' must be a whole number"),
    ("theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n0,,1,0.2\n",
     r"f.csv:2: 4 cells, the header has 5"),
], ids=["missing_column", "renamed_column", "not_a_number", "zero_sigma", "fractional_mode",
        "short_row"])
def test_frequency_table_refusals(tmp_path, body, message):
    path = tmp_path / "f.csv"
    path.write_text(body, encoding="utf-8")
    with pytest.raises(LogFormatError, match=message):
        read_frequency_table(path)


def test_a_frame_with_the_old_column_name_is_refused_naming_the_new_one():
    table = pd.DataFrame({"theta2_deg": [0.0], "kp_v_per_rad": [np.nan], "mode": [1],
                          "frequency_hz": [0.18], "sigma_hz": [1e-4]})
    with pytest.raises(ParameterError, match="sigma_hz is now called frequency_std_hz"):
        calibrate(table, ["EI1"], load_parameters())


def test_table_from_identifications():
    from types import SimpleNamespace

    fit = SimpleNamespace(frequency_hz=0.8, frequency_std_hz=1e-3)
    ident = SimpleNamespace(source="a.csv", theta2_deg=30.0, fits=[fit])
    table = frequency_table_from_identifications([ident], kp=[8.7])
    assert table.iloc[0]["theta2_deg"] == 30.0 and table.iloc[0]["kp_v_per_rad"] == 8.7
    assert table["mode"].isna().all()
    with pytest.raises(IdentificationError, match=r"b\.csv: no elbow_angle_deg"):
        frequency_table_from_identifications(
            [SimpleNamespace(source="b.csv", theta2_deg=None, fits=[fit])])


# --- sensitivity ------------------------------------------------------------------------------

def test_sensitivities_sum_to_plus_and_minus_one_half(table2):
    # f ~ sqrt(EI / m) (the scaling argument above): d ln f / d ln EI summed over both links
    # is +1/2, summed over every mass and inertia that enters is -1/2
    th = np.radians([0.0, 45.0, 90.0])
    stiff = sensitivity(table2, th, ("EI1", "EI2")).sum(axis=2)
    mass = sensitivity(table2, th, ("beam_mass1", "beam_mass2", "tip_mass1", "tip_inertia1",
                                    "tip_mass2", "tip_inertia2")).sum(axis=2)
    assert np.allclose(stiff, 0.5, atol=1e-7) and np.allclose(mass, -0.5, atol=1e-7)


def test_public_functions_document_every_parameter():
    for name in cal.__all__:
        obj = getattr(cal, name)
        if not inspect.isfunction(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        for param in inspect.signature(obj).parameters:
            assert re.search(rf"(^|[\s,(`]){re.escape(param)}([\s,:`)]|$)", doc, re.M), \
                f"{name}: {param} not documented"


# --- the issue's recovery on simulated and identified logs (slow) -----------------------------

@pytest.mark.slow
def test_recovery_from_identified_600s_logs_20_seeds(table2, truth):
    from flexarm.identify import identify_log
    from flexarm.identify.records import Log
    from flexarm.simulate import simulate_experiment

    expected = _truth_values(table2)
    estimates, sigmas, covered, chi = [], [], [], []
    for seed in range(20):
        idents, gains = [], []
        for k, deg in enumerate(ANGLES_DEG):
            exp = simulate_experiment(truth, math.radians(deg), kp=8.7, duration_s=600.0,
                                      sample_rate_hz=100.0,
                                      seed=100 * seed + k, n_modes=8)
            log = Log(data=exp.data, sample_rate_hz=100.0, metadata=exp.metadata)
            idents.append(identify_log(log))
            gains.append(log.metadata["kp_v_per_rad"])
        table = frequency_table_from_identifications(idents, gains)
        result = calibrate(table, FREE, table2, model="closed_loop", closed_loop_modes=8)
        estimates.append(result.estimate)
        sigmas.append(result.std_error)
        covered.append((result.ci95[:, 0] <= expected) & (expected <= result.ci95[:, 1]))
        chi.append((result.chi_square, result.dof))
    estimates, sigmas, covered = map(np.array, (estimates, sigmas, covered))
    print("errors [sigma]:", ((estimates - expected) / sigmas).round(2).tolist())
    print("coverage:", covered.mean(axis=0), "chi2:", chi)
    ratio = sigmas.mean(axis=0) / estimates.std(axis=0, ddof=1)
    print("width ratio:", ratio)
    # per parameter, the issue's target: the 95 % interval covers the truth in >= 85 % of seeds
    assert np.all(covered.mean(axis=0) >= 0.85)
    # all four at once in one seed: for four correlated 95 % intervals between 0.95^4 = 0.81
    # and 0.95; 20 seeds scatter that by ~0.09, so >= 0.7 (measured: 17 of 20; seed 0 has
    # tip_mass2 at -2.30 and tip_inertia1 at -2.10 sigma)
    assert covered.all(axis=1).mean() >= 0.7
    assert np.all((ratio > 0.6) & (ratio < 1.7))


def test_table_from_logs_takes_angle_and_gain_from_each_header(tmp_path, table2):
    from flexarm.calibrate import frequency_table_from_logs
    from flexarm.simulate import simulate_experiment

    paths = []
    for deg in (0.0, 90.0):
        exp = simulate_experiment(table2, math.radians(deg), kp=8.7, duration_s=120.0,
                                  sample_rate_hz=100.0, seed=1,
                                  n_modes=8)
        paths.append(exp.to_log(tmp_path / f"log_{deg:g}.csv"))
    lines = []
    table = frequency_table_from_logs(paths, progress=lines.append)
    assert sorted(set(table["theta2_deg"])) == [0.0, 90.0]
    assert set(table["kp_v_per_rad"]) == {8.7}
    assert len(lines) == 2 and table["mode"].isna().all()
    # the identified frequencies are the closed-loop poles of the simulated model
    model = model_frequencies_hz(table2, np.radians([0.0, 90.0]), [8.7, 8.7], n_modes=3,
                                 model="closed_loop")
    first = table[table["theta2_deg"] == 0.0]["frequency_hz"].to_numpy()
    assert np.allclose(first, model[0, :first.size], rtol=1e-3)


def test_a_resonance_without_a_standard_error_is_left_out_with_a_note():
    # A fit that ended on a bound of its search has no interval (frequency_std_hz NaN): a chi-square
    # term needs a standard error, so the row is dropped and said, not given sigma 0 or
    # refused as a table error; with no usable row at all the reason is the refusal.
    from types import SimpleNamespace

    from flexarm.calibrate import frequency_table_from_identifications
    from flexarm.errors import IdentificationError

    fit = SimpleNamespace
    ident = SimpleNamespace(source="rig.csv", theta2_deg=30.0,
                            fits=[fit(frequency_hz=0.855, frequency_std_hz=2e-6),
                                  fit(frequency_hz=1.93, frequency_std_hz=math.nan),
                                  fit(frequency_hz=4.48, frequency_std_hz=5e-6)])
    table = frequency_table_from_identifications([ident], kp=[8.7])
    assert list(table["frequency_hz"]) == [0.855, 4.48]
    assert len(table.attrs["notes"]) == 1 and "1.93 Hz has no standard error" in \
        table.attrs["notes"][0]
    alone = SimpleNamespace(source="rig.csv", theta2_deg=30.0,
                            fits=[fit(frequency_hz=1.93, frequency_std_hz=math.nan)])
    with pytest.raises(IdentificationError, match=r"1\.93 Hz has no standard error"):
        frequency_table_from_identifications([alone])


# --- the choice of model: one place decides, for the library and the command line ------------

def test_auto_model_is_decided_by_choose_model(table2, truth):
    from flexarm.calibrate import choose_model

    assert choose_model("auto", True)[0] == "closed_loop"
    assert choose_model("auto", False)[0] == "exact"
    assert choose_model("closed_loop", False) == ("closed_loop", None)  # given: no note
    with pytest.raises(ParameterError, match=r"model = 'fem': must be 'auto', 'exact' or"):
        choose_model("fem", True)
    result = calibrate(_table(truth, 3, angles=np.array([0.0, 45.0, 90.0])), ("EI1",), table2)
    assert result.model == "exact"
    assert result.notes[0] == choose_model("auto", False)[1]  # the library says the same


def test_closed_loop_model_from_the_logs_headers():
    from flexarm.calibrate import closed_loop_from_headers

    six = {"kp_v_per_rad": 8.7, "n_modes": 6, "damping_ratio": 0.01}
    assert closed_loop_from_headers([six, six, {"n_modes": 9}]) == (6, 0.01, [])  # clamped left out
    n, zeta, notes = closed_loop_from_headers([six, {**six, "n_modes": 8}])
    assert (n, zeta) == (None, 0.0) and "different closed-loop models" in notes[0]
    n, _, notes = closed_loop_from_headers([{**six, "servo_rate_hz": 500.0}])
    assert n == 6 and "sampled at 500 Hz" in notes[0]
    assert closed_loop_from_headers([]) == (None, 0.0, [])
