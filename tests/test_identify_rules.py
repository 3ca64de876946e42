"""Which peaks are reported and why one is missing: one selection rule with or without a
band, the coherence floor as an option, a peak below what the fit supports skipped with a
note, the leakage note, and the Python API's refusals and in-memory path.

References are independent of the identification code: the maxima of the continuous
system's |H| on a fine grid, scipy.signal.coherence, the closed loop's eigenvalues, and the
modal fit itself refusing (or not) a peak just below (above) the frequency it is said to
support.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import signal

from flexarm import default_parameters, simulate_experiment
from flexarm.cli import main
from flexarm.compare import compare_identification
from flexarm.errors import IdentificationError, ParameterError
from flexarm.identify import (
    Peak,
    fit_modes,
    frf_estimate,
    identify,
    identify_log,
    pick_peaks,
    record_spectrum,
)
from flexarm.identify.modalfit import lowest_fit_frequency_hz
from flexarm.identify.records import read_log
from flexarm.statespace import closed_loop

FS = 100.0
# (f_n [Hz], zeta, gain): a weak, well damped mode below two strong light ones
MODES = ((2.0, 0.2, 0.3), (6.0, 0.02, 1.0), (9.0, 0.02, 1.0))


def _modal_record(seed: int, n: int = 60_000, modes=MODES, noise: float = 1e-3):
    """Acceleration-like record of the modes of ``modes``, exact per mode (scipy.signal
    impulse-invariant second-order sections), with white output noise."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = np.zeros(n)
    for f_n, zeta, gain in modes:
        z = np.exp(2 * np.pi * f_n * (-zeta + 1j * math.sqrt(1 - zeta**2)) / FS)
        y += gain * signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    return u, y + noise * rng.standard_normal(n)


def _continuous_maxima(modes=MODES):
    f = np.linspace(0.5, 20.0, 195_001)
    s = 2j * np.pi * f
    h = sum(g * s**2 / (s**2 + 4 * np.pi * z * fn * s + (2 * np.pi * fn) ** 2)
            for fn, z, g in modes)
    return f[signal.find_peaks(np.abs(h))[0]]


@pytest.mark.parametrize("band", [None, (1.0, 20.0)], ids=["no-band", "band"])
def test_one_rule_with_or_without_a_band(band):
    """The N lowest qualifying maxima, a band or not; select="prominent" the N most
    prominent (the weak 2 Hz mode is the least prominent of the three)."""
    # the selection is what is tested: maxima of |H| alone (flank=False; the |H|/omega^2
    # curve of a Hann estimate has a maximum at bin 2 from the removed mean's main lobe,
    # which without a band would be the lowest)
    u, y = _modal_record(seed=11)
    est = frf_estimate(u, y, FS, resolution_hz=0.098, anti_alias_hz=40.0)
    h_max = _continuous_maxima()
    # a raw peak is a bin read off a leaking estimate: within 1.1 bins of the maximum
    tol = 1.1 * est.resolution_hz
    lowest = pick_peaks(est, 2, band=band, flank=False)
    assert [p.frequency_hz for p in lowest] == pytest.approx(h_max[:2], abs=tol)
    prominent = pick_peaks(est, 2, band=band, select="prominent", flank=False)
    assert [p.frequency_hz for p in prominent] == pytest.approx(h_max[1:3], abs=tol)


def test_cli_help_states_the_rule(capsys):
    with pytest.raises(SystemExit):
        main(["identify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "then the N lowest in frequency (--select prominent: the N most prominent), with or " \
           "without --band" in text
    assert "--min-coherence LEVEL" in text


@pytest.fixture(scope="module")
def log_200s(tmp_path_factory):
    """A 200 s virtual log at 30 deg (K_P = 8.7 V/rad, 5 modes, seed 2)."""
    path = tmp_path_factory.mktemp("rules") / "s200.csv"
    simulate_experiment(default_parameters(), math.radians(30.0), kp=8.7, duration_s=200.0,
                        sample_rate_hz=FS, seed=2,
                        out=path)
    return path


def _loop_hz():
    a = np.asarray(closed_loop(default_parameters(), math.radians(30.0), 8.7, n_modes=5).A)
    lam = np.linalg.eigvals(a)
    lam = lam[(lam.imag > 0) & (-lam.real / np.abs(lam) < 0.1)]
    return np.sort(np.abs(lam) / (2 * np.pi))


def _json(capsys, *argv):
    assert main(["identify", *map(str, argv), "--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_coherence_floor_is_an_option_and_the_note_gives_the_real_reason(log_200s, capsys):
    payload = _json(capsys, log_200s, "--resolution", "0.02")
    floor = payload["notes"]
    loop = _loop_hz()
    fitted = [f["frequency_hz"] for f in payload["fit"]]
    assert min(abs(f / loop[0] - 1) for f in fitted) > 0.3   # mode 1 missing
    # its maximum was dropped by the coherence floor: scipy's coherence there is below the
    # floor zero coherence exceeds with 5 % probability over the estimate's segments
    n_d = payload["n_averages"]
    level = 1 - 0.05 ** (1 / (n_d - 1))
    log = read_log(log_200s)
    nperseg = round(FS / payload["resolution_hz"])
    f, coh = signal.coherence(log.voltage_v - log.voltage_v.mean(),
                              log.tip_accel_m_s2 - log.tip_accel_m_s2.mean(), fs=FS,
                              nperseg=nperseg, window="hann", detrend=False)
    near = (f > 0.8 * loop[0]) & (f < 1.2 * loop[0])
    assert coh[near].max() < level
    reason = next(n for n in payload["notes"] if n.startswith("model mode 1 "))
    assert "passed over" in reason and "below the floor" in reason, floor
    assert "--min-coherence lowers it" in reason and "min_coherence" not in reason.replace(
        "--min-coherence", "")
    assert "prominence" not in reason
    # with a lower floor mode 1 is reported, within one bin of the loop's eigenvalue
    lower = _json(capsys, log_200s, "--resolution", "0.02", "--min-coherence", "0.05")
    fitted = np.array([f["frequency_hz"] for f in lower["fit"]])
    for f_ref in loop[:3]:
        assert np.min(np.abs(fitted - f_ref)) <= lower["resolution_hz"], (f_ref, fitted)


def test_peak_below_what_the_fit_supports_is_skipped_with_a_note(log_200s, capsys):
    """0.0122 Hz bins on a 200 s log: a near-DC maximum at 0.049 Hz aborted the run; now it
    is skipped with a note and modes 1-3 are reported, each within one bin of the loop."""
    payload = _json(capsys, log_200s, "--resolution", "0.01")
    assert any(n.startswith("skipped 1 peak below") for n in payload["notes"])
    fitted = np.array([f["frequency_hz"] for f in payload["fit"]])
    assert fitted.size == 3
    for f_ref in _loop_hz()[:3]:
        assert np.min(np.abs(fitted - f_ref)) <= payload["resolution_hz"], (f_ref, fitted)


def test_lowest_fit_frequency_is_where_the_fit_starts_to_refuse(log_200s):
    """Just above the stated frequency a single-mode fit can be made, well below it the fit
    refuses for want of record bins."""
    log = read_log(log_200s)
    spectrum = record_spectrum(log.voltage_v, log.tip_accel_m_s2, FS)
    floor = lowest_fit_frequency_hz(spectrum.resolution_hz)
    assert 0.02 < floor < 0.1   # 10-11 record bins of 0.005 Hz

    def peak(f):
        return Peak(frequency_hz=f, magnitude=1.0, coherence=1.0, resolution_hz=0.0122,
                    index=0, prominence=1.0)

    fit_modes(spectrum, [peak(1.02 * floor)])   # no error
    with pytest.raises(IdentificationError, match="too few record bins"):
        fit_modes(spectrum, [peak(0.7 * floor)])


def test_leakage_note_when_the_modes_are_narrower_than_the_bin(log_200s, capsys):
    payload = _json(capsys, log_200s, "--resolution", "0.049")
    note = next(n for n in payload["notes"] if n.startswith("resonances narrower than the"))
    # the loop's modes (eigenvalues) are narrower than the bin: 2 zeta f_n < 0.049 Hz
    a = np.asarray(closed_loop(default_parameters(), math.radians(30.0), 8.7, n_modes=5).A)
    lam = np.linalg.eigvals(a)
    lam = lam[(lam.imag > 0) & (np.abs(lam) / (2 * np.pi) < 5)]
    assert np.all(-2 * lam.real / (2 * np.pi) < payload["resolution_hz"])
    assert "whole record" in note and "coherence" in note
    # a heavily damped mode (half-power width 2 Hz) gets no such note
    u, y = _modal_record(seed=12, modes=((5.0, 0.2, 1.0),))
    result = identify(u, y, FS, n_peaks=1, band=(1.0, 20.0), resolution_hz=0.098)
    assert not any("narrower than" in n for n in result.notes)


def test_lscf_comparison_does_not_count_peaks_asked_for():
    fake = SimpleNamespace(peaks=[SimpleNamespace(frequency_hz=0.9)],
                           fits=[], method="lscf", n_peaks_requested=None,
                           estimate=SimpleNamespace(resolution_hz=0.05, n_averages=57))
    out = compare_identification(fake, default_parameters(), 0.0)
    notes = " ".join(out.notes)
    assert "asked for" not in notes
    assert "the stabilisation diagram selected no pole near it" in notes


@pytest.mark.parametrize("argv", [["--min-coherence", "1.5"],
                                  ["--method", "lscf", "--select", "prominent"],
                                  ["--method", "lscf", "--min-coherence", "0.1"]],
                         ids=["coherence-above-1", "select-with-lscf", "floor-with-lscf"])
def test_cli_peak_options_misused_is_one_line(log_200s, capsys, argv):
    try:
        status = main(["identify", str(log_200s), *argv])
    except SystemExit as exc:
        status = exc.code
    assert status == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


# --- the Python API ---------------------------------------------------------------------------

def test_api_mistakes_are_flexarm_errors_of_one_line():
    params = default_parameters()
    with pytest.raises(ParameterError, match=r"theta2 = \[0\.1, 0\.2\]: not a number") as a:
        closed_loop(params, [0.1, 0.2], kp=8.7)
    with pytest.raises(IdentificationError, match=r"is a path: identify_log takes a Log") as b:
        identify_log("x.csv")
    with pytest.raises(IdentificationError, match=r"got int") as c:
        identify_log(3)
    with pytest.raises(ParameterError, match=r"math\.radians\(30\) = 0\.523599") as d:
        simulate_experiment(params, 30, duration_s=10.0, seed=1)
    for info in (a, b, c, d):
        assert "\n" not in str(info.value)


def test_an_experiment_is_identified_in_memory_as_its_log_file(tmp_path):
    experiment = simulate_experiment(default_parameters(), math.radians(30.0), kp=8.7,
                                     duration_s=120.0,
                                     seed=4, n_modes=5)
    in_memory = identify_log(experiment)
    from_file = identify_log(read_log(experiment.to_log(tmp_path / "e.csv")))
    # the CSV writes every sample with repr: the same numbers
    assert [f.frequency_hz for f in in_memory.fits] == pytest.approx(
        [f.frequency_hz for f in from_file.fits], rel=1e-12)
    assert len(in_memory.fits) == len(from_file.fits) >= 2
    assert in_memory.theta2_deg == 30.0


def test_a_two_input_experiment_takes_the_two_input_path():
    experiment = simulate_experiment(default_parameters(), math.radians(45.0), kp=8.7,
                                     duration_s=200.0,
                                     seed=3, kp2=43.9, excite="both")
    result = identify_log(experiment)
    assert result.frf_matrix is not None and result.frf_matrix.frf.shape[2] == 2
    a = np.asarray(closed_loop(default_parameters(), math.radians(45.0), (8.7, 43.9),
                               n_modes=5).A)
    lam = np.linalg.eigvals(a)
    lam = lam[(lam.imag > 0) & (-lam.real / np.abs(lam) < 0.1)]
    loop = np.sort(np.abs(lam) / (2 * np.pi))[:3]
    fitted = np.array([f.frequency_hz for f in result.fits])
    assert fitted == pytest.approx(loop, abs=result.estimate.resolution_hz)


def test_cli_simulate_refuses_an_angle_beyond_180_deg_in_degrees(tmp_path, capsys):
    """The command line speaks degrees: its refusal does too (no hint about radians)."""
    status = main(["simulate", "--theta2", "200", "--duration", "5", "--seed", "1",
                   "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert "elbow angle 200.0 deg is beyond +-180 deg" in err[0] and "radians" not in err[0]
    assert not (tmp_path / "x.csv").exists()
