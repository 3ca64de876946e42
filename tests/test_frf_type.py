"""The one FRF type: the single-channel Welch estimate is the 1x1 case of the FRF matrix.

Checked against scipy's own H1 of the same record (the estimate), python-control's
``control.frd`` of the same data (``to_frd``), and a two-input FIR system whose responses are
known in closed form (``scipy.signal.freqz``)."""

import numpy as np
import pytest
from scipy import signal

from flexarm.errors import IdentificationError
from flexarm.identify import FRF, frf_estimate, frf_estimate_records, frf_matrix

RATE_HZ = 100.0


def _record(seed=0, n=8192):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = signal.lfilter([0.2, 0.1], [1.0, -1.6, 0.8], u) + 0.05 * rng.standard_normal(n)
    return u, y


def test_the_single_channel_estimate_is_the_1x1_matrix():
    u, y = _record()
    est = frf_estimate(u, y, RATE_HZ, nperseg=256)
    matrix = frf_matrix(u, y, RATE_HZ, nperseg=256)
    assert isinstance(est, FRF) and isinstance(matrix, FRF)
    assert est.frf.shape == matrix.frf.shape == (129, 1, 1)
    assert est.coherence.shape == matrix.coherence.shape == (129, 1)
    assert est.n_averages == matrix.n_averages == (8192 - 256) // 128 + 1
    # one record-mean detrend, one set of scipy calls: equal to rounding
    np.testing.assert_allclose(est.frf[1:], matrix.frf[1:], rtol=1e-12)
    np.testing.assert_allclose(est.coherence[1:], matrix.coherence[1:], rtol=1e-12)
    np.testing.assert_allclose(est.h2[1:], matrix.h2[1:], rtol=1e-12)
    for name in ("guu", "guy", "gyy"):   # spectra of the normalised channels
        np.testing.assert_allclose(getattr(est, name)[1:], getattr(matrix, name)[1:],
                                   rtol=1e-12)
    np.testing.assert_allclose(est.input_scale, matrix.input_scale, rtol=1e-12)
    np.testing.assert_allclose(est.output_scale, matrix.output_scale, rtol=1e-12)


def test_siso_is_the_one_channel_and_refuses_a_matrix():
    u, y = _record()
    est = frf_estimate(u, y, RATE_HZ, nperseg=256)
    h, coherence = est.siso()
    assert h.shape == coherence.shape == (129,)
    # scipy directly: H1 = csd(u, y) / welch(u) of the mean-free record
    kw = dict(fs=RATE_HZ, nperseg=256, detrend=False)
    _, puu = signal.welch(u - u.mean(), **kw)
    _, puy = signal.csd(u - u.mean(), y - y.mean(), **kw)
    np.testing.assert_allclose(h[1:], (puy / puu)[1:], rtol=1e-12)
    two = frf_matrix(np.column_stack([u, _record(1)[0]]), y, RATE_HZ, nperseg=256)
    with pytest.raises(IdentificationError, match=r"1 outputs and 2 inputs has no single"):
        two.siso()


def test_records_average_to_one_1x1_estimate():
    records = [_record(seed) for seed in (3, 4, 5)]
    est = frf_estimate_records(records, RATE_HZ, nperseg=256)
    assert est.n_records == 3 and est.n_averages == 3 * 63
    assert est.frf.shape == (129, 1, 1)
    # the pooled H1 from scipy's spectra of the concatenated segments (equal weights)
    kw = dict(fs=RATE_HZ, nperseg=256, detrend=False)
    puu = np.mean([signal.welch(u - u.mean(), **kw)[1] for u, _ in records], axis=0)
    puy = np.mean([signal.csd(u - u.mean(), y - y.mean(), **kw)[1] for u, y in records],
                  axis=0)
    np.testing.assert_allclose(est.siso().frf[1:], (puy / puu)[1:], rtol=1e-10)


def test_to_frd_matches_control_frd_of_the_same_data():
    import control

    rng = np.random.default_rng(6)
    u = rng.standard_normal((16_384, 2))
    y = np.column_stack([signal.lfilter([1.0, 0.5], 1, u[:, 0])
                         + signal.lfilter([0.2, -0.7, 0.1], 1, u[:, 1]),
                         signal.lfilter([0.3], [1.0, -0.5], u[:, 1])])
    est = frf_matrix(u, y, RATE_HZ, nperseg=256)
    frd = est.to_frd()
    keep = est.frequency_hz > 0
    omega = 2 * np.pi * est.frequency_hz[keep]
    reference = control.frd(np.moveaxis(est.frf[keep], 0, -1), omega)
    assert (frd.noutputs, frd.ninputs) == (2, 2)
    np.testing.assert_array_equal(frd.omega, reference.omega)
    for k in (0, 17, 60):
        np.testing.assert_allclose(frd.eval(omega[k]), reference.eval(omega[k]), rtol=1e-15)
    # and both are the FIR systems' responses (closed form), to the estimate's leakage
    _, h00 = signal.freqz([1.0, 0.5], worN=est.frequency_hz[keep], fs=RATE_HZ)
    _, h11 = signal.freqz([0.3], [1.0, -0.5], worN=est.frequency_hz[keep], fs=RATE_HZ)
    response = frd.frequency_response(omega)
    np.testing.assert_allclose(response.complex[0, 0], h00, atol=3e-2)  # segment-edge leakage
    np.testing.assert_allclose(response.complex[1, 1], h11, atol=3e-2)


def test_to_frd_leaves_out_bins_that_are_not_known():
    u, y = _record()
    est = frf_estimate(u, y, RATE_HZ, nperseg=256)
    frf = est.frf.copy()
    frf[5] = np.nan
    import dataclasses

    frd = dataclasses.replace(est, frf=frf).to_frd()
    assert frd.omega.size == est.frequency_hz.size - 2   # 0 Hz and the unknown bin
    assert 2 * np.pi * est.frequency_hz[5] not in frd.omega


def test_to_dataframe_has_one_row_per_bin_and_a_column_per_channel():
    rng = np.random.default_rng(7)
    u = rng.standard_normal((4096, 1))
    est = frf_matrix(u, np.hstack([2 * u, -u]), RATE_HZ, nperseg=256)
    frame = est.to_dataframe()
    assert len(frame) == est.frequency_hz.size
    np.testing.assert_allclose(frame["frf_abs[y2/u1]"].to_numpy()[1:], 1.0, rtol=1e-12)
    np.testing.assert_allclose(frame["coherence[y1]"].to_numpy()[1:], 1.0, rtol=1e-12)
    single = frf_estimate(u[:, 0], 2 * u[:, 0], RATE_HZ, nperseg=256).to_dataframe()
    assert single.columns.tolist() == ["frequency_hz", "frf_re", "frf_im", "frf_abs",
                                       "phase_rad", "coherence"]


def test_plot_draws_on_the_axes_it_is_given_and_returns_them():
    from matplotlib.figure import Figure

    u, y = _record()
    est = frf_estimate(u, y, RATE_HZ, nperseg=256)
    ax = Figure().add_subplot()
    assert est.plot(ax) is ax
    (line,) = ax.get_lines()
    np.testing.assert_allclose(line.get_ydata(), np.abs(est.siso().frf[1:]))
    assert ax.get_yscale() == "log"
    twin = [a for a in ax.figure.axes if a is not ax]
    assert len(twin) == 1 and twin[0].get_ylabel() == "coherence [-]"
    np.testing.assert_allclose(twin[0].get_lines()[0].get_ydata(), est.siso().coherence[1:])
    own = est.plot()
    assert own is not ax and own.figure is not ax.figure
