"""Band-limited Gaussian white-noise voltage for the servo (the paper's section 4.2).

White Gaussian noise drawn at an internal sample rate is filtered by a Butterworth bandpass
(a lowpass when the band starts at 0 Hz, a highpass when it reaches the Nyquist frequency)
run as second-order sections whose state is carried from chunk to chunk, and scaled so that
the *expected* RMS of the output is the requested one. Between internal samples the voltage
is held (zero-order hold), which is what the exact ZOH discretisation of
:mod:`flexarm.simulate` assumes.

The scaling is statistical, not exact: it divides by the filter's noise gain
sqrt(sum h[k]^2) (h the impulse response), so a record of N samples has an RMS within a
relative standard error of about sqrt(f_s / (2 B N)) of the request (B the bandwidth). An
exact rescaling would need the whole record before the first sample is emitted, which the
chunked generation deliberately avoids.

The sequence depends only on the seed, the rate, the band, the RMS and the filter order:
drawing it in chunks of any lengths gives the same samples as drawing it at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm import validation
from flexarm._lazy import lazy_module
from flexarm.errors import ModelError, ParameterError

signal = lazy_module("scipy.signal")  # imported on first use: start-up time (issue 14)

__all__ = ["NoiseSource", "band_limited_noise", "make_rng"]

#: Length of the impulse response used for the noise gain [samples]; the Butterworth
#: filters used here decay far below 1e-12 of their peak well within it.
_GAIN_SAMPLES = 1 << 18


def make_rng(seed: int | np.random.Generator | np.random.SeedSequence) -> np.random.Generator:
    """A numpy Generator from an int seed, a SeedSequence or an existing Generator.

    Parameters
    ----------
    seed : int, SeedSequence or numpy.random.Generator
        A whole number >= 0, a SeedSequence, or a Generator (returned as it is).

    Returns
    -------
    numpy.random.Generator

    Raises
    ------
    ParameterError
        ``seed`` is a negative or non-whole number.

    Examples
    --------
    >>> from flexarm.excitation import make_rng
    >>> int(make_rng(7).integers(100)) == int(make_rng(7).integers(100))
    True
    >>> rng = make_rng(7)
    >>> make_rng(rng) is rng
    True
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, np.random.SeedSequence):
        return np.random.default_rng(seed)
    return np.random.default_rng(validation.count("seed", seed, lo=0))


@dataclass(frozen=True)
class _Design:
    sos: np.ndarray | None
    scale: float


def _design(sample_rate_hz: float, band_hz: tuple[float, float], rms_v: float,
            order: int) -> _Design:
    sample_rate_hz = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    rms_v = validation.nonnegative("rms_v", rms_v, "V")
    try:
        lo, hi = (float(f) for f in band_hz)
    except (TypeError, ValueError):
        raise ParameterError(f"band_hz = {band_hz!r}: expected (low, high) in Hz") from None
    nyquist = sample_rate_hz / 2
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise ParameterError(f"band_hz = {band_hz!r}: need 0 <= low < high [Hz]")
    if lo >= nyquist:
        raise ModelError(f"band_hz = {band_hz!r}: the band starts above the Nyquist frequency "
                         f"{nyquist:g} Hz of the {sample_rate_hz:g} Hz internal rate")
    order = validation.count("order", order)
    if lo == 0 and hi >= nyquist:
        return _Design(None, rms_v)
    if lo == 0:
        sos = signal.butter(order, hi, btype="lowpass", fs=sample_rate_hz, output="sos")
    elif hi >= nyquist:
        sos = signal.butter(order, lo, btype="highpass", fs=sample_rate_hz, output="sos")
    else:
        sos = signal.butter(order, (lo, hi), btype="bandpass", fs=sample_rate_hz,
                            output="sos")
    impulse = np.zeros(_GAIN_SAMPLES)
    impulse[0] = 1.0
    gain = math.sqrt(float(np.sum(signal.sosfilt(sos, impulse) ** 2)))
    return _Design(sos, rms_v / gain)


class NoiseSource:
    """A stream of band-limited Gaussian noise voltage, drawn chunk by chunk.

    Parameters
    ----------
    sample_rate_hz : float
        Internal rate at which the samples are drawn and then held [Hz].
    rms_v : float
        Expected RMS of the voltage [V] (statistical scaling, see the module notes).
    band_hz : tuple of float
        (low, high) edges of the band [Hz]; low = 0 gives a lowpass, high >= the Nyquist
        frequency a highpass, both a plain white sequence.
    seed : int, SeedSequence or numpy.random.Generator
        Source of the white noise; the same seed gives the same voltage.
    order : int
        Butterworth order (of each edge) [-].

    Examples
    --------
    >>> src = NoiseSource(1000.0, rms_v=1.0, band_hz=(0.0, 20.0), seed=1)
    >>> v = np.concatenate([src.draw(1000), src.draw(500)])
    """

    def __init__(self, sample_rate_hz: float, *, rms_v: float, band_hz: tuple[float, float],
                 seed: int | np.random.Generator | np.random.SeedSequence,
                 order: int = 8) -> None:
        self._design = _design(sample_rate_hz, band_hz, rms_v, order)
        self.sample_rate_hz = float(sample_rate_hz)
        self.rms_v = float(rms_v)
        self.band_hz = (float(band_hz[0]), float(band_hz[1]))
        self.order = order
        self._rng = make_rng(seed)
        self._zi = None if self._design.sos is None else \
            np.zeros((self._design.sos.shape[0], 2))

    def draw(self, n_samples: int) -> np.ndarray:
        """The next ``n_samples`` voltage samples [V]."""
        white = self._rng.standard_normal(validation.count("n_samples", n_samples, lo=0))
        if self._design.sos is None:
            return self._design.scale * white
        out, self._zi = signal.sosfilt(self._design.sos, white, zi=self._zi)
        return self._design.scale * out


def band_limited_noise(n_samples: int, sample_rate_hz: float, *, rms_v: float,
                       band_hz: tuple[float, float],
                       seed: int | np.random.Generator | np.random.SeedSequence,
                       order: int = 8) -> np.ndarray:
    """``n_samples`` of band-limited Gaussian noise voltage at once [V].

    The same as ``NoiseSource(...).draw(n_samples)``; see :class:`NoiseSource`.

    Parameters
    ----------
    n_samples : int
        Number of samples.
    sample_rate_hz : float
        Rate of the samples (the internal rate of the simulation) [Hz].
    rms_v : float
        Expected RMS of the voltage [V].
    band_hz : tuple of float
        (low, high) band edges [Hz]; low = 0 gives a lowpass.
    seed : int, Generator or SeedSequence
        Source of randomness; the same seed gives the same samples.
    order : int
        Butterworth filter order.

    Returns
    -------
    ndarray, shape (n_samples,)
        The voltage [V].

    Examples
    --------
    >>> import numpy as np

    20 s at 1 kHz in the 1-50 Hz band: the RMS is within the statistical error
    sqrt(f_s / (2 B N)) = 2.3 % of the 0.5 V asked for, and the seed fixes the samples:

    >>> from flexarm.excitation import band_limited_noise
    >>> v = band_limited_noise(20000, 1000.0, rms_v=0.5, band_hz=(1.0, 50.0), seed=3)
    >>> v.shape
    (20000,)
    >>> bool(abs(np.sqrt(np.mean(v**2)) / 0.5 - 1) < 0.05)
    True
    >>> again = band_limited_noise(20000, 1000.0, rms_v=0.5, band_hz=(1.0, 50.0), seed=3)
    >>> bool(np.array_equal(v, again))
    True
    """
    return NoiseSource(sample_rate_hz, rms_v=rms_v, band_hz=band_hz, seed=seed,
                       order=order).draw(n_samples)
