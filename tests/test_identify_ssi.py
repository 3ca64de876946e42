"""The SSI path (``--method ssi``) and the fit screen, on data the project did not make.

Two independent sources: the finite-element rig of tests/fe_rig.py (its own beam elements,
bodies, servo and discretisation; reference: the eigenvalues of its closed loop) and the five
real hammer hits of data/impact_test_*.tsv. The SSI defaults (40 block rows, orders 2-40, the
decimation rule) were chosen on rig seeds 0-5; these tests use seeds 100-103.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import fe_rig
import numpy as np
import pytest

from flexarm.cli import main
from flexarm.identify import LSCFOptions, SSIOptions, identify_log
from flexarm.identify.modalfit import ModalFitResult
from flexarm.identify.peaks import Peak
from flexarm.identify.records import read_log
from flexarm.identify.screen import diagram_estimate, screen_fits
from flexarm.identify.ssi import decimation_factor, ssi

DATA = Path(__file__).resolve().parents[1] / "data"
HITS = [DATA / f"impact_test_{i}.tsv" for i in range(1, 6)]
COLUMNS = {"time_s": "X_Value", "voltage_v": "Force (N)",
           "tip_accel_m_s2": "Acceleration (m/s^2)"}
# The hammer structure's three strong modes (the peaks of every hit; sdypy-EMA and pyOMA2
# agree within 0.3 Hz) and its six physical poles: the strong three and 722.7, 825.3 and
# 906 Hz, found by pyOMA2's SSI-IOcov in 5 of 5 hits and confirmed by the misfit of the
# 5-hit FRF rising by 778 to 2e6 in chi^2 when any one is removed.
STRONG_HZ = (810.4, 851.5, 900.0)
PHYSICAL_HZ = (722.7, 810.4, 825.3, 851.5, 900.0, 906.2)
# matched to one of the six within 2.5 Hz: under half their least gap (900 and 906.2 Hz)
PHYSICAL_TOL_HZ = 2.5
BAND = (0.1, 6.0)
TEST_SEEDS = {0.0: 100, 30.0: 101, 60.0: 102, 90.0: 103}   # disjoint from tuning seeds 0-5


@pytest.fixture(scope="module")
def rig_logs(tmp_path_factory):
    """One 600 s log of the rig per elbow angle, written and read in the log format."""
    folder = tmp_path_factory.mktemp("fe_rig")
    out = {}
    for angle, seed in TEST_SEEDS.items():
        rig = fe_rig.build_rig(angle)
        path = fe_rig.write_log(fe_rig.record(angle, seed, rig=rig),
                                folder / f"fe_{angle:g}.csv")
        out[angle] = (path, rig.frequencies_hz(3))
    return out


def test_rig_is_converged_and_symmetric():
    # Hermite elements converge like h^4: 12 against 24 elements per link changes modes 1-3 by
    # less than 2e-6 relative (measured 4e-9, 1e-8, 1.5e-6); theta2 -> -theta2 changes nothing.
    coarse = fe_rig.build_rig(45.0, beta_s=0.0).frequencies_hz(3)
    fine = fe_rig.build_rig(45.0, beta_s=0.0, n_elements=24).frequencies_hz(3)
    assert np.all(np.abs(coarse / fine - 1) < 2e-6)
    mirrored = fe_rig.build_rig(-45.0, beta_s=0.0).frequencies_hz(3)
    np.testing.assert_allclose(mirrored, coarse, rtol=1e-10)


def test_rig_log_has_no_gain_and_no_anti_alias_line(rig_logs):
    log = read_log(rig_logs[30.0][0])
    assert "kp_v_per_rad" not in log.metadata and "anti_alias" not in log.metadata
    assert log.theta2_deg == 30.0 and log.sample_rate_hz == pytest.approx(100.0)


AUTOMATIC = {"ssi": {"method": "ssi"},
             # the default diagram ("auto": the whole record with >= 10 Welch averages)
             "lscf": {"method": LSCFOptions(model_support=None)},
             "lscf-record": {"method": LSCFOptions(diagram="record", model_support=None)}}


@pytest.mark.parametrize("how", list(AUTOMATIC))
@pytest.mark.parametrize("resolution_hz", [0.049, 0.098], ids=["0.049Hz", "0.098Hz"])
def test_automatic_path_finds_exactly_modes_1_to_3_on_rig_logs(rig_logs, resolution_hz, how):
    # From the data alone (no model, no gain in the header): exactly three fits in
    # 0.1-6 Hz, each within 0.1 bin of the rig's closed loop (measured on the tuning seeds:
    # within 1.1e-5 bin); ssi, and lscf with its diagram on the whole-record ratio Y/U.
    # Interval: the 95 % intervals cover the rig's poles in at least 10 of the 12 (an exact
    # interval does so with probability 0.98), and none is wider than 0.02 bin (measured
    # widths about 1e-5 bin: the bound catches an interval that no longer says anything, the
    # coverage one that is too tight).
    covered, total = 0, 0
    for path, truth in rig_logs.values():
        result = identify_log(read_log(path), band=BAND, resolution_hz=resolution_hz,
                              **AUTOMATIC[how])
        bin_hz = result.estimate.resolution_hz
        got = np.array([f.frequency_hz for f in result.fits])
        assert got.size == 3, (path.name, got, result.notes)
        assert np.all(np.abs(got - truth) < 0.1 * bin_hz), (path.name, (got - truth) / bin_hz)
        for f, t in zip(result.fits, truth, strict=True):
            assert f.ci_method == "covariance"
            assert f.ci95_hz[1] - f.ci95_hz[0] < 0.02 * bin_hz
            covered += f.ci95_hz[0] <= t <= f.ci95_hz[1]
            total += 1
    assert covered >= 10, f"{covered} of {total} intervals cover the rig's poles"


HAMMER_METHODS = {"ssi": SSIOptions(orders=range(2, 81, 2)),
                  # the default diagram ("auto": the Welch estimate with 5 averages), fitted on
                  # 550-1050 Hz so that the edge poles of the out-of-band modes fall outside
                  "lscf": LSCFOptions(orders=range(2, 61, 2), model_support=None)}


@pytest.fixture(scope="module", params=list(HAMMER_METHODS))
def hits(request):
    out = []
    for path in HITS:
        log = read_log(path, columns=COLUMNS)
        out.append(identify_log(log, method=HAMMER_METHODS[request.param],
                                band=(600.0, 1000.0), resolution_hz=3.125, window="boxcar"))
    return out


def test_every_hammer_hit(hits):
    # Measured: ssi finds 6, 5, 6, 6, 5 of the six physical poles, lscf 5, 5, 3, 5, 5 (hit
    # 3: 810, 851, 900 Hz only); the strong modes within 0.16 Hz (ssi) and 0.11 Hz (lscf).
    found_counts = []
    for k, result in enumerate(hits, start=1):
        got = np.array([f.frequency_hz for f in result.fits])
        for strong in STRONG_HZ:         # the three strong modes, each within 0.3 Hz
            assert np.min(np.abs(got - strong)) < 0.3, (k, got)
        # no reported pole that is not one of the six physical ones
        distance = np.abs(got[:, None] - np.array(PHYSICAL_HZ)[None, :])
        assert np.all(distance.min(axis=1) < PHYSICAL_TOL_HZ), (k, got)
        found = int(np.sum(distance.min(axis=0) < PHYSICAL_TOL_HZ))
        found_counts.append(found)
        # every fit that the screen replaced by the diagram's estimate is noted
        replaced = [f for f in result.fits if f.ci_method == "diagram"]
        noted = [n for n in result.notes if "the diagram's estimate reported instead" in n]
        assert len(replaced) == len(noted), (k, result.notes)
        for f in result.fits:            # no interval wider than the band it came from
            assert f.ci95_hz[1] - f.ci95_hz[0] <= f.band_hz[1] - f.band_hz[0]
    assert sum(n >= 5 for n in found_counts) >= 4, found_counts


def _fit(f, lo, hi, band=(8.0, 12.0), zeta=0.01):
    return ModalFitResult(f, zeta, (lo, hi), (zeta / 2, zeta * 2), (hi - lo) / 3.92, zeta / 4,
                          1j, f, "covariance", band, 100, 0.04)


def _peak(f, bin_hz=0.1):
    return Peak(f, 1.0, 0.9, bin_hz, 0, math.nan)


def test_screen_drops_wandered_wide_and_captured_fits():
    peaks = [_peak(9.0), _peak(10.0), _peak(10.9), _peak(11.0)]
    fits = [_fit(9.0005, 8.999, 9.002),          # kept
            _fit(10.6, 10.5, 10.7),              # wandered by 0.6 Hz > 1.5 bins
            _fit(11.001, 10.9, 11.1),            # ended on the 11 Hz mode: captured
            _fit(11.0, 10.99, 11.01)]            # kept (its start is nearer)
    kept_peaks, kept, notes = screen_fits(peaks, fits, [0.001] * 4, 0.04)
    assert [p.frequency_hz for p in kept_peaks] == [9.0, 11.0]
    assert len(notes) == 2
    assert "wandered to 10.6 Hz" in notes[0] and "ended on the mode started at 11" in notes[1]
    wide = [_fit(9.0, 3.0, 15.0)]                # 12 Hz interval, 4 Hz band
    assert screen_fits([_peak(9.0)], wide, [0.001], 0.04)[1] == []
    estimate = diagram_estimate(9.01, 0.011, 0.002, 1e-3, (8.0, 12.0))
    _, kept, notes = screen_fits([_peak(9.0)], wide, [0.002], 0.04, [estimate])
    assert kept == [estimate] and "diagram's estimate reported instead" in notes[0]
    assert kept[0].ci95_hz == pytest.approx((9.01 - 1.96 * 0.002, 9.01 + 1.96 * 0.002))


def test_decimation_rule_and_one_mode():
    assert decimation_factor(100.0, 6.0) == 4 and decimation_factor(100.0, 40.0) == 1
    rng = np.random.default_rng(7)
    u = rng.standard_normal(30_000)
    z = np.exp(2 * np.pi * 3.0 * (-0.01 + 1j * math.sqrt(1 - 1e-4)) / 100.0)
    from scipy import signal
    y = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    poles = ssi(u, y + 1e-3 * rng.standard_normal(u.size), 100.0, band=(0.5, 10.0)).poles
    assert len(poles) == 1
    assert poles[0].frequency_hz == pytest.approx(3.0, rel=1e-4)
    assert poles[0].damping_ratio == pytest.approx(0.01, rel=1e-2)


def test_cli_ssi_json_and_diagram(rig_logs, tmp_path, capsys):
    path, truth = rig_logs[60.0]
    figure = tmp_path / "diagram.png"
    status = main(["identify", str(path), "--method", "ssi", "--band", "0.1:6",
                   "--resolution", "0.098", "--stabilisation", str(figure),
                   "--format", "json"])
    out = capsys.readouterr().out
    assert status == 0
    payload = json.loads(out)
    assert payload["method"] == "ssi" and len(payload["ssi"]["selected_poles"]) == 3
    got = np.array([f["frequency_hz"] for f in payload["fit"]])
    assert np.all(np.abs(got - truth) < 0.1 * payload["resolution_hz"])
    assert figure.stat().st_size > 10_000
    status = main(["identify", str(path), "--method", "ssi", "--no-model-support"])
    assert status == 2
    assert "--method lscf" in capsys.readouterr().err


def test_peaks_path_drops_a_fit_that_left_its_peak_on_a_real_hit():
    # The default rule (the 3 lowest qualifying peaks) on hit 1 picks 721.9 and 825 Hz, weak
    # poles whose whole-record fits end on a search bound (no interval) and on the strong
    # 900 Hz mode (899.94 Hz, nearer the 900 Hz maximum the rule passed over than its own
    # peak). Neither may be reported as the mode at its peak: both are dropped with a note,
    # and what is reported stays on its peak.
    log = read_log(HITS[0], columns=COLUMNS)
    result = identify_log(log, band=(600.0, 1000.0), resolution_hz=3.125, window="boxcar")
    dropped = [n for n in result.notes if "whole-record fit dropped" in n]
    assert any(n.startswith("peak 825 Hz") and "ended at 899.9" in n for n in dropped)
    assert any(n.startswith("start 721.875 Hz") and "no 95 % interval" in n for n in dropped)
    assert len(result.peaks) == len(result.fits) >= 1
    for peak, fit in zip(result.peaks, result.fits, strict=True):
        assert abs(fit.frequency_hz - peak.frequency_hz) <= 1.5 * peak.resolution_hz
    got = np.array([f.frequency_hz for f in result.fits])
    assert np.all(np.min(np.abs(got[:, None] - np.array(PHYSICAL_HZ)), axis=1)
                  < PHYSICAL_TOL_HZ), got
