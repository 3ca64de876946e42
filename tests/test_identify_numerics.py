"""Numerics of the identification that a review found wrong, each checked where it went wrong.

* the UFF 58 export wrote 0 where H is undefined (the 0 Hz bin), as if measured;
* the coherence weights gave a bin of coherence 1 (the most reliable one) weight 0;
* a modal fit that ended on the lower bound of its damping search was reported with a tight
  interval that excluded the true damping;
* ``lscf(weights="coherence")`` refused the coherence of an FRF matrix as it comes;
* the modal fit's start compared a peak's display label to decide which curve to use, so a
  misspelt label silently chose the other one;
* the arrays-in core defaulted to the paper's 0.049 Hz, so that ``identify_log`` failed on
  any record shorter than 30 s at any rate (the shipped 1 s hammer record at 25.6 kHz).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from flexarm.errors import IdentificationError, OutputError

IMPACT = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"
RATE_HZ = 100.0


def _one_mode(zeta: float, seed: int, n: int = 40_000) -> tuple[np.ndarray, np.ndarray]:
    """White noise through one acceleration-like mode at 5 Hz (exact z-plane pole), with
    output noise: a system written here, not the project's simulator."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    z = np.exp(2 * np.pi * 5.0 * (-zeta + 1j * math.sqrt(1 - zeta**2)) / RATE_HZ)
    y = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    return u, y + 0.1 * rng.standard_normal(n)


# --- UFF export: no value written that was not measured --------------------------------------

def test_uff_export_leaves_out_the_undefined_0hz_bin_instead_of_writing_zero(tmp_path):
    import pyuff

    from flexarm.identify import frf_estimate
    from flexarm.identify.exports import write_uff58

    u, y = _one_mode(0.02, seed=3, n=8192)
    est = frf_estimate(u, y, RATE_HZ, nperseg=512)
    # the 0 Hz bin undefined, as where no input power reaches it (a mean-free boxcar segment)
    frf, coherence = est.frf.copy(), est.coherence.copy()   # (n_freq, 1, 1), (n_freq, 1)
    frf[0], coherence[0] = np.nan, np.nan
    est = dataclasses.replace(est, frf=frf, coherence=coherence)
    frf_set, coherence_set = pyuff.UFF(str(write_uff58(est, tmp_path / "frf.uff"))).read_sets()
    for record, values in zip((frf_set, coherence_set), est.siso(), strict=True):
        assert record["abscissa_min"] == pytest.approx(est.frequency_hz[1], rel=1e-5)  # E13.5
        assert record["num_pts"] == est.frequency_hz.size - 1
        np.testing.assert_allclose(record["data"], values[1:], rtol=1e-10)  # 12 digits


def test_uff_export_refuses_a_non_finite_bin_inside_the_band(tmp_path):
    from flexarm.identify import frf_estimate
    from flexarm.identify.exports import write_uff58

    u, y = _one_mode(0.02, seed=3, n=8192)
    est = frf_estimate(u, y, RATE_HZ, nperseg=512)
    frf = est.frf.copy()
    frf[40] = np.nan
    with pytest.raises(OutputError, match=r"not a finite number at 7\.8125 Hz"):
        write_uff58(dataclasses.replace(est, frf=frf), tmp_path / "frf.uff")
    assert not (tmp_path / "frf.uff").exists()


# --- coherence weights -----------------------------------------------------------------------

def test_coherence_of_one_gets_the_largest_weight_not_zero():
    from flexarm.identify.lscf import coherence_weights

    w = coherence_weights(np.ones(4), np.array([0.5, 0.9, 0.999, 1.0]))[:, 0]
    # sqrt(g2 / (1 - g2)) for the first three (closed form); 1 - g2 floored at 1e-6 for the last
    np.testing.assert_allclose(w[:3], [1.0, 3.0, math.sqrt(999.0)], rtol=1e-12)
    assert w[3] == pytest.approx(1000.0, rel=1e-9)
    # one average: the coherence is 1 everywhere, so the weights are 1/|H| times one constant
    h = np.array([2.0, 0.5j, 4.0])
    np.testing.assert_allclose(coherence_weights(h, np.ones(3))[:, 0] * np.abs(h), 1000.0,
                               rtol=1e-9)


# --- a fit ending on a bound -----------------------------------------------------------------

def test_fit_ending_on_the_damping_bound_is_marked_and_has_no_interval():
    """A mode of damping 1e-5 in a 400 s record (1/(zeta omega) = 3200 s: it barely decays)
    ends on the damping search's lower bound 1.23e-4; before, the interval reported there,
    about (0.9, 1.5)e-4, excluded the true 1e-5."""
    from flexarm.identify import Peak, fit_modes, record_spectrum

    u, y = _one_mode(1e-5, seed=1)
    fit, = fit_modes(record_spectrum(u, y, RATE_HZ), [Peak(5.0, 1.0, 1.0, 0.05, 100, 1.0)])
    assert fit.at_bound is not None and "damping ratio at the lower bound" in fit.at_bound
    assert all(math.isnan(x) for x in (*fit.ci95_damping, *fit.ci95_hz, fit.damping_ratio_std))
    assert fit.ci_method.startswith("none")


def test_fit_inside_its_bounds_keeps_its_interval():
    from flexarm.identify import Peak, fit_modes, record_spectrum

    u, y = _one_mode(0.02, seed=5)
    fit, = fit_modes(record_spectrum(u, y, RATE_HZ), [Peak(5.0, 1.0, 1.0, 0.05, 100, 1.0)])
    assert fit.at_bound is None and fit.ci_method == "covariance"
    lo, hi = fit.ci95_damping
    # truth inside, and the interval is narrow: a 400 s record resolves 2 % to a few per cent
    assert lo < 0.02 < hi and hi - lo < 0.1 * 0.02


def test_json_of_a_fit_on_a_bound_gives_null_and_says_why():
    from flexarm.identify import Identification, Peak, fit_modes, frf_estimate, record_spectrum

    u, y = _one_mode(1e-5, seed=1)
    peak = Peak(5.0, 1.0, 1.0, 0.05, 100, 1.0)
    result = Identification(estimate=frf_estimate(u, y, RATE_HZ, nperseg=1024), peaks=[peak],
                            fits=fit_modes(record_spectrum(u, y, RATE_HZ), [peak]))
    payload = result.to_dict()
    fit = payload["fit"][0]
    assert fit["ci95_damping"] == [None, None] and fit["at_bound"] is not None
    assert any("found no minimum inside its search" in n for n in payload["notes"])


# --- lscf with the coherence of an FRF matrix ------------------------------------------------

def test_lscf_takes_the_coherence_of_an_frf_matrix_as_it_is():
    from flexarm.identify import frf_matrix
    from flexarm.identify.lscf import coherence_weights, lscf

    u, y = _one_mode(0.02, seed=7, n=16_384)
    rng = np.random.default_rng(8)
    outputs = np.stack([y, -0.5 * y + 0.05 * rng.standard_normal(y.size)], axis=1)
    est = frf_matrix(u, outputs, RATE_HZ, nperseg=512)
    assert est.coherence.shape == est.frf.shape[:2]
    result = lscf(est.frequency_hz, est.frf, range(2, 13, 2), band=(2.0, 10.0),
                  coherence=est.coherence, weights="coherence")
    np.testing.assert_allclose(result.diagram.weights,
                               coherence_weights(est.frf, est.coherence[:, :, None]))
    assert [round(p.frequency_hz, 1) for p in result.poles] == [5.0]


# --- the peak label ----------------------------------------------------------------------------

def test_peak_label_is_checked_and_the_curve_is_a_number():
    from flexarm.identify import Peak

    assert Peak(2.0, 1.0, 0.9, 0.05, 41, 0.3).omega_power == 0
    assert Peak(2.0, 1.0, 0.9, 0.05, 41, 0.3, picked_on="|H|/omega^2").omega_power == 2
    with pytest.raises(IdentificationError, match=r"picked_on '\|H\|/ω²' is not one of"):
        Peak(2.0, 1.0, 0.9, 0.05, 41, 0.3, picked_on="|H|/ω²")


# --- defaults of the arrays-in core ----------------------------------------------------------

def test_default_segment_length_comes_from_the_record():
    from flexarm.identify import default_nperseg, nperseg_for_resolution

    # the paper's 600 s at 100 Hz: the paper's own 0.049 Hz segment length
    assert default_nperseg(60_000) == nperseg_for_resolution(100.0, 0.049) == 2048
    for n in (1_000, 25_600, 60_000, 10**7):
        nperseg = default_nperseg(n)
        segments = (n - nperseg) // (nperseg // 2) + 1
        assert 32 <= segments < 66  # the longest power of two giving >= 32 half-overlapped


def test_identify_log_runs_by_default_on_the_shipped_hammer_record():
    from flexarm.identify import identify_log
    from flexarm.identify.records import read_log

    log = read_log(IMPACT, columns={"time_s": "X_Value", "voltage_v": "Force (N)",
                                    "tip_accel_m_s2": "Acceleration (m/s^2)"})
    result = identify_log(log, fit=False)
    assert result.estimate.nperseg == 1024  # 25 600 samples: 1024 gives 49 segments
    assert result.estimate.resolution_hz == pytest.approx(25.0, rel=1e-6)
