"""Identification.plot: |H|, the fitted modes' curve and each mode's 95 % interval, on the
axes given or on a new Figure (never pyplot's global state)."""

import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy import signal

from flexarm.identify import identify

RATE_HZ = 100.0


@pytest.fixture(scope="module")
def result():
    rng = np.random.default_rng(11)
    u = rng.standard_normal(30_000)
    y = np.zeros_like(u)
    for f0, zeta in ((5.0, 0.02), (12.0, 0.01)):
        z = np.exp(2 * np.pi * f0 * (-zeta + 1j * np.sqrt(1 - zeta**2)) / RATE_HZ)
        y += signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    return identify(u, y + 0.1 * rng.standard_normal(u.size), RATE_HZ, n_peaks=2,
                    band=(2.0, 30.0))


def test_plot_draws_the_estimate_the_fit_and_each_interval(result):
    assert len(result.fits) == 2
    ax = Figure().add_subplot()
    assert result.plot(ax) is ax
    lines = {line.get_label(): line for line in ax.get_lines()}
    estimate = next(v for k, v in lines.items() if k.startswith("H1"))
    shown = estimate.get_xdata()
    np.testing.assert_allclose(estimate.get_ydata(),
                               np.abs(result.estimate.siso().frf[1:][:shown.size]))
    fitted = lines["fitted modes (poles and residues, no residual terms)"].get_ydata()
    # the fitted curve is the system's own |H| at each resonance: the two filters' response
    # (scipy.signal.freqz, closed form), to 5 % (the other mode's residual terms, left out
    # of the curve); the Welch |H1| there is biased low by leakage
    truth = 0
    for f0, zeta in ((5.0, 0.02), (12.0, 0.01)):
        z = np.exp(2 * np.pi * f0 * (-zeta + 1j * np.sqrt(1 - zeta**2)) / RATE_HZ)
        truth = truth + signal.freqz([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2],
                                     worN=shown, fs=RATE_HZ)[1]
    for fit in result.fits:
        k = int(np.argmin(np.abs(shown - fit.frequency_hz)))
        assert fitted[k] == pytest.approx(abs(truth[k]), rel=0.05)
    # one band per interval, as wide as the interval (not a fixed marker)
    bands = sorted((p.get_x(), p.get_x() + p.get_width()) for p in ax.patches
                   if p.get_width() < 1.0)
    assert len(bands) == 2
    for (lo, hi), fit in zip(bands, sorted(result.fits, key=lambda f: f.frequency_hz),
                             strict=True):
        assert (lo, hi) == pytest.approx(fit.ci95_hz, rel=1e-12)
        assert 0 < hi - lo < 0.01 * fit.frequency_hz


def test_plot_makes_its_own_figure():
    from flexarm.identify import identify

    u = np.random.default_rng(0).standard_normal(8192)
    y = np.convolve(u, [1.0, -1.8, 0.95], "same")
    ax = identify(u, y, RATE_HZ, n_peaks=1, fit=False, band=(1.0, 40.0)).plot()
    assert isinstance(ax.figure, Figure) and ax.get_yscale() == "log"
