"""Spectra of records: the Welch FRF estimate (H1, H2, Hv), coherence, the whole-record DFT.

The core of :mod:`flexarm.identify`: functions of numpy arrays (input ``u``, output ``y``,
``sample_rate_hz``) that know nothing of the arm or of the simulator.

Notes
-----
H1 and H2 are built on ``scipy.signal.csd`` / ``welch`` with the convention
``csd(x, y) = E[conj(X) Y]``:

.. math:: H_1 = S_{uy} / S_{uu}, \\qquad H_2 = S_{yy} / S_{yu} = S_{yy} / \\overline{S_{uy}}.

References
----------
.. [1] J. S. Bendat and A. G. Piersol, Random Data: Analysis and Measurement Procedures,
   4th ed., Wiley, 2010, ch. 9 (H1, H2, coherence and their random errors).
   https://doi.org/10.1002/9781118032428
.. [2] G. C. Carter, C. H. Knapp and A. H. Nuttall, "Estimation of the magnitude-squared
   coherence function via overlapped fast Fourier transform processing", IEEE Transactions
   on Audio and Electroacoustics 21(4), 337-344, 1973 (the distribution of the estimate for
   unrelated signals). https://doi.org/10.1109/TAU.1973.1162496
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError

if TYPE_CHECKING:
    import control
    from matplotlib.axes import Axes

# imported on first use: start-up time (issue 14)
signal = lazy_module("scipy.signal")
pd = lazy_module("pandas")

__all__ = [
    "FRF",
    "SISO",
    "RecordSpectrum",
    "default_band",
    "default_nperseg",
    "frf_estimate",
    "frf_estimate_records",
    "frf_matrix",
    "frf_matrix_records",
    "nperseg_for_resolution",
    "record_spectra",
    "record_spectrum",
    "zero_coherence_level",
]

_ESTIMATORS = ("H1", "H2")
_INPUT_FLOOR = 0.1  # default band: input spectrum within 10 dB of its maximum
# A channel whose RMS variation is below 1e-12 of its largest magnitude is constant: rounding
# of the mean of a constant leaves about 1e-16; any measured signal is far above 1e-12.
_CONSTANT_LEVEL = 1e-12
# Segments longer than this cannot be indexed by numpy on any machine (2**62 samples).
_MAX_SEGMENT = 2**62
# Fewer samples per segment give fewer than 8 bins above DC: not a spectrum to read modes from
# (a time column in ms read as seconds gives 2-sample segments at 0.049 Hz).
_MIN_SEGMENT = 16
# Default segment length: the longest power of two of which a record holds this many Welch
# segments at half overlap. The paper's 2048 samples of a 600 s, 100 Hz record are 57 such
# segments; 32 keeps the random error of |H1| at coherence 0.5 near 12 % (Bendat and Piersol
# eq. 9.90: sqrt((1 - g2) / (2 n_d g2))), and gives that same 2048 on the paper's record.
_DEFAULT_SEGMENTS = 32


def _normalised(x: np.ndarray, name: str) -> tuple[np.ndarray, float]:
    """``x`` with its mean removed, divided by its RMS, and that RMS [unit].

    The identification works on the normalised channels, so that nothing in it (tolerances of
    the optimiser, the floor of a least-squares solve, squares that overflow or underflow)
    depends on the unit or the absolute level of a channel. The scale is taken in two steps
    (the largest magnitude, then the RMS of the data divided by it), so that neither a level
    of 1e300 nor one of 1e-300 overflows or underflows when squared.

    Raises
    ------
    IdentificationError
        A non-finite sample, or a constant (silent) channel.
    """
    if not np.all(np.isfinite(x)):
        raise IdentificationError(f"{name}: the samples must be finite numbers")
    peak = float(np.max(np.abs(x))) if x.size else 0.0
    if peak == 0.0:
        raise IdentificationError(f"{name} is zero throughout: a silent channel carries no "
                                  "frequency response")
    x = x / peak
    x = x - x.mean()
    rms = float(np.sqrt(np.mean(x * x)))
    # A constant channel leaves only the rounding of its mean (1e-16 of its level).
    if rms <= _CONSTANT_LEVEL:
        raise IdentificationError(f"{name} is constant ({peak:.6g} in magnitude, variation "
                                  f"{rms:.2g} of it): a silent channel carries no frequency "
                                  "response")
    return x / rms, peak * rms


class SISO(NamedTuple):
    """The one channel of a 1x1 :class:`FRF` (:meth:`FRF.siso`), as 1-D arrays.

    Attributes
    ----------
    frf : ndarray of complex, shape (n_freq,)
        The estimate [output unit / input unit].
    coherence : ndarray, shape (n_freq,)
        Its coherence [-].
    """

    frf: np.ndarray
    coherence: np.ndarray


@dataclass(frozen=True, eq=False)
class FRF:
    """A frequency response function estimate: any number of outputs, one or two inputs.

    The Welch estimate of one input and one output (:func:`frf_estimate`) is the 1x1 case
    (:meth:`siso` gives its channel as 1-D arrays); :func:`frf_matrix` estimates several
    outputs and inputs; :func:`flexarm.identify.records.read_frf` reads measured FRFs.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_freq,)
        Frequencies [Hz], 0 to Nyquist, spacing ``resolution_hz``.
    frf : ndarray of complex, shape (n_freq, n_outputs, n_inputs)
        H1 = G_yu G_uu^-1 (or H2, ``estimator``) [output unit / input unit].
    coherence : ndarray, shape (n_freq, n_outputs)
        Multiple coherence of each output with all inputs [-] (the ordinary coherence with
        one input); NaN where not known (a file that gives none).
    n_averages : int or None
        Welch segments averaged (over all records); None: not known.
    resolution_hz : float
        Bin width ``sample_rate_hz / nperseg`` [Hz].
    nperseg, noverlap : int or None
        Segment length and overlap [samples].
    sample_rate_hz : float or None
        Sample rate [Hz].
    window : str or None
        Segment window name.
    guu : ndarray of complex, shape (n_freq, n_inputs, n_inputs), or None
        Input cross-spectral matrix of the normalised channels,
        ``guu[:, i, j] = csd(u_i, u_j)`` [1/Hz]; times ``input_scale[i] * input_scale[j]``
        in input unit²/Hz.
    guy : ndarray of complex, shape (n_freq, n_inputs, n_outputs), or None
        ``guy[:, i, o] = csd(u_i, y_o)`` of the normalised channels [1/Hz]; times
        ``input_scale[i] * output_scale[o]`` in input unit · output unit/Hz.
    gyy : ndarray, shape (n_freq, n_outputs), or None
        Output auto spectra of the normalised channels [1/Hz]; times ``output_scale**2`` in
        output unit²/Hz.
    input_scale, output_scale : ndarray, shapes (n_inputs,), (n_outputs,), or None
        RMS of each channel about its mean, by which it was divided [input unit], [output
        unit]. The spectra are formed on the normalised channels so that nothing depends on
        their level (a level of 1e154 would overflow the squares); ``frf`` is scaled back.
    h2, hv : ndarray of complex, shape (n_freq, n_outputs, 1), or None
        With one input: H2 = G_yy / G_yu and Hv (|Hv| = sqrt(|H1| |H2|), the phase of H1);
        None with two inputs or without spectra.
    output_names, input_names : tuple of str
        Channel names, when known (a measured FRF file names them; empty otherwise).
    unit : str or None
        Unit of the FRF (``"m/s^2/N"``), when known.
    source : str or None
        The file the FRFs were read from (:func:`flexarm.identify.records.read_frf`).
    estimator : {"H1", "H2"} or None
        What ``frf`` holds; None: not known (a file).
    requested_resolution_hz : float or None
        The resolution asked for [Hz]; None: none was asked for.
    detrend : str, bool or None
        The detrending (see :func:`frf_estimate`); None: not known.
    anti_alias_hz : float or None
        Corner of the recording's anti-alias filter [Hz], when known (it bounds
        :func:`default_band`).
    n_records : int or None
        Records averaged (:func:`frf_estimate_records`, :func:`frf_matrix_records`);
        ``n_averages`` counts the segments of all of them. None: not known.

    Notes
    -----
    An FRF read from a file of measured FRFs has no spectra and no segments: ``nperseg``,
    ``noverlap``, ``sample_rate_hz``, ``window``, the spectra and the scales are None,
    ``n_averages`` is what the file states (None if it states nothing), and ``coherence`` is
    NaN where the file gives none.
    """

    frequency_hz: np.ndarray
    frf: np.ndarray
    coherence: np.ndarray
    n_averages: int | None
    resolution_hz: float
    nperseg: int | None = None
    noverlap: int | None = None
    sample_rate_hz: float | None = None
    window: str | None = None
    guu: np.ndarray | None = None
    guy: np.ndarray | None = None
    gyy: np.ndarray | None = None
    input_scale: np.ndarray | None = None
    output_scale: np.ndarray | None = None
    h2: np.ndarray | None = None
    hv: np.ndarray | None = None
    output_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    unit: str | None = None
    source: str | None = None
    estimator: str | None = None
    requested_resolution_hz: float | None = None
    detrend: str | bool | None = None
    anti_alias_hz: float | None = None
    n_records: int | None = None

    @property
    def n_outputs(self) -> int:
        """Number of outputs."""
        return int(self.frf.shape[1])

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return int(self.frf.shape[2])

    def siso(self) -> SISO:
        """The FRF and coherence of a 1x1 estimate as 1-D arrays.

        Returns
        -------
        SISO
            ``frf`` [output unit / input unit] and ``coherence`` [-], shape (n_freq,).

        Raises
        ------
        IdentificationError
            More than one output or input.

        Examples
        --------
        >>> import numpy as np
        >>> u = np.random.default_rng(0).standard_normal(4096)
        >>> h, coherence = frf_estimate(u, 2 * u, 100.0, nperseg=256).siso()
        >>> h.shape, float(h[10].real), float(coherence[10])
        ((129,), 2.0, 1.0)
        """
        if self.frf.shape[1:] != (1, 1):
            raise IdentificationError(f"an FRF of {self.n_outputs} outputs and "
                                      f"{self.n_inputs} inputs has no single channel: index "
                                      "frf[:, output, input]")
        return SISO(self.frf[:, 0, 0], self.coherence[:, 0])

    def _labels(self) -> tuple[list[str], list[str]]:
        outs = list(self.output_names) or [f"y{o + 1}" for o in range(self.n_outputs)]
        ins = list(self.input_names) or [f"u{i + 1}" for i in range(self.n_inputs)]
        return outs, ins

    def to_dataframe(self) -> pd.DataFrame:
        """One row per bin, the channels as columns.

        ``frequency_hz``, then per output and input ``frf_re``, ``frf_im``, ``frf_abs``,
        ``phase_rad`` and per output ``coherence``; the 1x1 estimate has these plain names,
        an FRF of several channels suffixes them with ``[output/input]`` (``[output]`` for
        the coherence), by channel name (``y1``, ``u1``... when not known).

        Examples
        --------
        >>> import numpy as np
        >>> u = np.random.default_rng(0).standard_normal(4096)
        >>> frf_estimate(u, 2 * u, 100.0, nperseg=256).to_dataframe().columns.tolist()
        ['frequency_hz', 'frf_re', 'frf_im', 'frf_abs', 'phase_rad', 'coherence']
        >>> u = u[:, None]
        >>> frame = frf_matrix(u, np.hstack([2 * u, -u]), 100.0, nperseg=256).to_dataframe()
        >>> frame.shape, frame.columns[1]
        ((129, 11), 'frf_re[y1/u1]')
        """
        outs, ins = self._labels()
        one = self.frf.shape[1:] == (1, 1)
        columns: dict[str, np.ndarray] = {"frequency_hz": self.frequency_hz}
        for o, out in enumerate(outs):
            for i, inp in enumerate(ins):
                h = self.frf[:, o, i]
                tag = "" if one else f"[{out}/{inp}]"
                columns.update({f"frf_re{tag}": h.real, f"frf_im{tag}": h.imag,
                                f"frf_abs{tag}": np.abs(h), f"phase_rad{tag}": np.angle(h)})
            columns["coherence" if one else f"coherence[{out}]"] = self.coherence[:, o]
        return pd.DataFrame(columns)

    def plot(self, ax: Axes | None = None) -> Axes:
        """|FRF| of every channel on a log scale, the coherence on a twin axis.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; default a new ``matplotlib.figure.Figure``'s.

        Returns
        -------
        matplotlib.axes.Axes
            The axes of the magnitude (the coherence is on its ``twinx``).

        Examples
        --------
        >>> import numpy as np
        >>> u = np.random.default_rng(0).standard_normal(4096)
        >>> ax = frf_estimate(u, np.convolve(u, [1.0, 0.5], "same"), 100.0).plot()
        >>> ax.get_ylabel()
        '|H| [output unit / input unit]'
        """
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(7.0, 3.6), layout="constrained").add_subplot()
        outs, ins = self._labels()
        shown = self.frequency_hz > 0
        f = self.frequency_hz[shown]
        for o, out in enumerate(outs):
            for i, inp in enumerate(ins):
                ax.semilogy(f, np.abs(self.frf[shown, o, i]), lw=1,
                            label=f"|H| {out}/{inp}")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(f"|H| [{self.unit or 'output unit / input unit'}]")
        ax.set_xlim(f[0] if f.size else 0.0, self.frequency_hz[-1])
        ax.grid(True, which="both", alpha=0.3)
        twin = ax.twinx()
        if np.any(np.isfinite(self.coherence)):
            for o, out in enumerate(outs):
                twin.plot(f, self.coherence[shown, o], lw=0.8, ls="--", alpha=0.7,
                          color=f"C{(self.n_inputs * self.n_outputs + o) % 10}",
                          label=f"coherence {out}")
        twin.set_ylim(0.0, 1.05)
        twin.set_ylabel("coherence [-]")
        handles = [h for a in (ax, twin) for h in a.get_legend_handles_labels()[0]]
        if len(handles) > 1:
            ax.legend(handles=handles, fontsize=8, loc="lower right")
        return ax

    def to_frd(self) -> control.FrequencyResponseData:
        """The estimate as python-control's ``FrequencyResponseData``.

        Bins at 0 Hz and bins where any channel is not finite are left out (no value is
        made up for them); the frequencies become ``omega = 2 pi f`` [rad/s]. The FRD is
        not smoothed: it is evaluated at its own frequencies, as the estimate is known
        only there.

        Returns
        -------
        control.FrequencyResponseData
            ``n_outputs`` outputs, ``n_inputs`` inputs, named by the channels.

        Raises
        ------
        IdentificationError
            No finite bin above 0 Hz.

        Examples
        --------
        >>> import numpy as np
        >>> u = np.random.default_rng(0).standard_normal(4096)
        >>> frd = frf_estimate(u, 2 * u, 100.0, nperseg=256).to_frd()
        >>> frd.ninputs, frd.noutputs, round(abs(complex(frd.eval(frd.omega[9]))), 6)
        (1, 1, 2.0)
        """
        import control

        keep = (self.frequency_hz > 0) & np.all(np.isfinite(self.frf), axis=(1, 2))
        if not keep.any():
            raise IdentificationError("the FRF has no finite bin above 0 Hz")
        outs, ins = self._labels()
        return control.FrequencyResponseData(
            np.moveaxis(self.frf[keep], 0, -1), 2 * np.pi * self.frequency_hz[keep],
            outputs=outs, inputs=ins)


@dataclass(frozen=True, eq=False)
class RecordSpectrum:
    """DFTs of a whole record, the data of :func:`fit_modes`.

    Attributes
    ----------
    frequency_hz : ndarray
        Frequencies [Hz], 0 to Nyquist, spacing ``resolution_hz``.
    input_dft, output_dft : ndarray of complex
        ``numpy.fft.rfft`` of the input and the output, record means removed, each divided
        by its RMS ``input_scale`` / ``output_scale`` [-] (times the scale: the DFT in the
        channel's unit). A record of two inputs (:func:`flexarm.identify.identify_two_inputs`)
        has ``input_dft`` of shape (n_bins, 2), each input on its own scale, and
        ``input_scale`` the first input's.
    resolution_hz : float
        Bin width ``1/T = sample_rate_hz/n`` [Hz].
    sample_rate_hz : float
        Sample rate [Hz].
    input_scale, output_scale : float
        RMS of each channel about its mean [input unit], [output unit]. The fit works on
        the normalised DFTs, so that its result does not depend on the channels' levels
        (the optimiser's gradient tolerance is absolute; see :func:`fit_modes`).
    """

    frequency_hz: np.ndarray
    input_dft: np.ndarray
    output_dft: np.ndarray
    resolution_hz: float
    sample_rate_hz: float
    input_scale: float = 1.0
    output_scale: float = 1.0

    def to_dataframe(self) -> pd.DataFrame:
        """One row per bin: ``frequency_hz``, the DFTs in the channels' units
        (``input_re``, ``input_im``, ``output_re``, ``output_im``).

        Examples
        --------
        >>> import numpy as np
        >>> u = np.random.default_rng(0).standard_normal(128)
        >>> record_spectrum(u, 3 * u, 100.0).to_dataframe().shape
        (65, 5)
        """
        u = (self.input_dft if self.input_dft.ndim == 1 else self.input_dft[:, 0]) * (
            self.input_scale)
        y = self.output_dft * self.output_scale
        return pd.DataFrame({"frequency_hz": self.frequency_hz, "input_re": u.real,
                             "input_im": u.imag, "output_re": y.real, "output_im": y.imag})



def nperseg_for_resolution(sample_rate_hz: float, resolution_hz: float, *,
                           power_of_two: bool = True) -> int:
    """Segment length for a requested bin width.

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz : float
        Requested bin width [Hz].
    power_of_two : bool, optional
        True (default, the paper's convention): the power of two nearest
        ``sample_rate_hz / df`` on a log scale, so 100 Hz with 0.049 Hz gives 2048 points
        (0.0488 Hz) and 0.098 Hz gives 1024 (0.0977 Hz). False: ``round(sample_rate_hz / df)``
        (2041 points, 0.04900 Hz).

    Returns
    -------
    int
        ``nperseg``; the resolution used is ``sample_rate_hz / nperseg`` [Hz].

    Examples
    --------
    >>> nperseg_for_resolution(100.0, 0.049), nperseg_for_resolution(100.0, 0.049,
    ...                                                               power_of_two=False)
    (2048, 2041)
    """
    if not (math.isfinite(resolution_hz) and resolution_hz > 0):
        raise IdentificationError(f"resolution {resolution_hz!r} Hz is not a positive number")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise IdentificationError(f"sample rate {sample_rate_hz!r} Hz is not a positive number")
    points = sample_rate_hz / resolution_hz
    if not (math.isfinite(points) and points <= _MAX_SEGMENT):
        raise IdentificationError(
            f"resolution {resolution_hz!r} Hz at {sample_rate_hz:.6g} Hz sampling needs "
            f"segments of {points:.3g} samples, more than any record can hold "
            f"({_MAX_SEGMENT:.3g})")
    if power_of_two:
        return 2 ** max(1, round(math.log2(points)))
    return max(2, round(points))


def default_nperseg(n_samples: int) -> int:
    """The segment length used when neither a resolution nor a length is given [samples].

    The longest power of two of which ``n_samples`` hold at least 32 Welch segments at half
    overlap, ``nperseg (32 + 1) / 2 <= n_samples``, and at least 16 samples (8 bins): derived
    from the record, so that any record long enough for an estimate gets one (a 1 s hammer
    record at 25.6 kHz as well as a 600 s log at 100 Hz, for which it is the paper's 2048).

    Parameters
    ----------
    n_samples : int
        Samples in the (shortest) record.

    Returns
    -------
    int
        ``nperseg`` [samples].

    Examples
    --------
    >>> default_nperseg(60_000), default_nperseg(25_600), default_nperseg(100)
    (2048, 1024, 16)
    """
    longest = 2 * int(n_samples) / (_DEFAULT_SEGMENTS + 1)
    if longest < _MIN_SEGMENT:
        return _MIN_SEGMENT
    return 2 ** math.floor(math.log2(longest))


def frf_estimate(u: ArrayLike, y: ArrayLike, sample_rate_hz: float, *,
                 resolution_hz: float | None = None, nperseg: int | None = None,
                 window: str = "hann", overlap: float = 0.5,
                 estimator: str = "H1", detrend: str | bool = "record",
                 anti_alias_hz: float | None = None) -> FRF:
    """Welch estimate of the FRF from input ``u`` to output ``y``.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input [V] and output [m/s²] samples.
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz : float, optional
        Requested bin width [Hz]; ``nperseg`` is the nearest power of two to
        ``sample_rate_hz / resolution_hz`` (see :func:`nperseg_for_resolution`); pass
        ``nperseg`` for any other length.
    nperseg : int, optional
        Segment length [samples]; give this or ``resolution_hz``. Default: derived from the
        record (:func:`default_nperseg`: the longest power of two giving 32 segments).
    window : str, optional
        Window name for ``scipy.signal.get_window``.
    overlap : float, optional
        Fraction of a segment shared with the next, 0 <= overlap < 1.
    estimator : {"H1", "H2"}
        H1 = S_uy / S_uu (noise on the output), H2 = S_yy / S_yu (noise on the input).
    detrend : {"record", "constant", False}
        ``"record"`` (default) subtracts the mean of the whole record and then calls scipy with
        ``detrend=False``; ``"constant"`` is scipy's per-segment mean removal, which with a
        Hann window also biases bin 1 (bad for a mode near 0.2 Hz at 0.098 Hz bins); False
        leaves the data alone.
    anti_alias_hz : float, optional
        Corner of the recording's anti-alias lowpass [Hz], kept on the estimate for
        :func:`default_band`; None (default): not known.

    Returns
    -------
    FRF
        The 1x1 estimate (:meth:`FRF.siso` gives its channel as 1-D arrays).

    Raises
    ------
    IdentificationError
        Record shorter than two segments, bad options.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(40_000)          # 400 s of white noise at 100 Hz
    >>> wn, zeta = 2 * np.pi * 5.0, 0.02         # one mode: 5 Hz, 2 % damping
    >>> z = np.exp(wn * (-zeta + 1j * np.sqrt(1 - zeta**2)) / 100.0)   # its z-plane pole
    >>> b, a = [1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2]      # acceleration-like
    >>> y = signal.lfilter(b, a, u) + 0.1 * rng.standard_normal(u.size)   # output noise
    >>> est = frf_estimate(u, y, 100.0, resolution_hz=0.098)
    >>> est.nperseg, est.n_averages, round(est.resolution_hz, 4)
    (1024, 77, 0.0977)
    >>> k = np.argmax(np.abs(est.frf)); round(float(est.frequency_hz[k]), 1)
    5.0
    """
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if estimator not in _ESTIMATORS:
        raise IdentificationError(f"estimator {estimator!r} is not one of H1, H2")
    if u.size != y.size:
        raise IdentificationError(f"input has {u.size} samples, output {y.size}")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise IdentificationError(f"sample rate {sample_rate_hz!r} Hz is not a positive number")
    if not 0 <= overlap < 1:
        raise IdentificationError(f"overlap {overlap!r} is not in [0, 1)")
    if resolution_hz is not None and nperseg is not None:
        raise IdentificationError("give resolution_hz or nperseg, not both")
    if nperseg is None:
        nperseg = (default_nperseg(u.size) if resolution_hz is None
                   else nperseg_for_resolution(sample_rate_hz, resolution_hz))
    if nperseg < _MIN_SEGMENT:
        raise IdentificationError(
            f"segments of {nperseg} samples (resolution "
            f"{'-' if resolution_hz is None else format(resolution_hz, 'g')} Hz at "
            f"{sample_rate_hz:.6g} Hz sampling) hold fewer than {_MIN_SEGMENT // 2} frequency "
            "bins: check the sample rate, or refine the resolution")
    noverlap = round(overlap * nperseg)
    step = nperseg - noverlap
    n_averages = 0 if u.size < nperseg else (u.size - nperseg) // step + 1
    if n_averages < 2:
        raise IdentificationError(
            f"record of {u.size} samples ({u.size / sample_rate_hz:.6g} s) is too short for two "
            f"segments of {nperseg} samples ({nperseg / sample_rate_hz:.6g} s, "
            f"resolution {sample_rate_hz / nperseg:.6g} Hz, "
            f"overlap {noverlap}); need at least {nperseg + step} samples")
    try:
        signal.get_window(window, 8)
    except ValueError as exc:
        raise IdentificationError(f"window {window!r}: {exc}") from None
    if anti_alias_hz is not None and not (math.isfinite(anti_alias_hz) and anti_alias_hz > 0):
        raise IdentificationError(f"anti-alias corner {anti_alias_hz!r} Hz is not a positive "
                                  "number")
    if detrend not in ("record", "constant", False):
        raise IdentificationError(f"detrend {detrend!r} is not one of 'record', 'constant', "
                                  "False")
    # Normalised channels (see _normalised): H and the coherence are computed on them and
    # H is scaled back by the ratio of the scales, so no square of a sample is ever formed
    # at the channel's own level. Without the record-mean detrend the mean is put back.
    u_n, u_scale = _normalised(u, "input (voltage)")
    y_n, y_scale = _normalised(y, "output (acceleration)")
    if detrend != "record":
        u_n = u_n + u.mean() / u_scale
        y_n = y_n + y.mean() / y_scale
    scipy_detrend = "constant" if detrend == "constant" else False
    kwargs = dict(fs=sample_rate_hz, window=window, nperseg=nperseg, noverlap=noverlap,
                  detrend=scipy_detrend)
    frequency_hz, guu = signal.welch(u_n, **kwargs)
    _, gyy = signal.welch(y_n, **kwargs)
    _, guy = signal.csd(u_n, y_n, **kwargs)
    return _siso(frequency_hz, guu, guy, gyy, estimator=estimator,
                 input_scale=np.array([u_scale]), output_scale=np.array([y_scale]),
                 n_averages=n_averages, resolution_hz=sample_rate_hz / nperseg,
                 requested_resolution_hz=resolution_hz, nperseg=nperseg, noverlap=noverlap,
                 sample_rate_hz=float(sample_rate_hz), window=window, detrend=detrend,
                 anti_alias_hz=None if anti_alias_hz is None else float(anti_alias_hz),
                 n_records=1)


def _siso(frequency_hz: np.ndarray, guu: np.ndarray, guy: np.ndarray, gyy: np.ndarray, *,
          estimator: str, input_scale: np.ndarray, output_scale: np.ndarray,
          **fields) -> FRF:
    """The 1x1 :class:`FRF` of the auto spectra ``guu``, ``gyy`` and the cross spectrum
    ``guy`` of normalised channels, each of shape (n_freq,): H1 = G_uy / G_uu or
    H2 = G_yy / conj(G_uy), the coherence |G_uy|^2 / (G_uu G_yy), Hv; scaled back."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = output_scale[0] / input_scale[0]   # may be beyond the float range
        h1 = guy / guu * ratio
        h2 = gyy / np.conj(guy) * ratio
        coherence = np.abs(guy) ** 2 / (guu * gyy)
        hv = h1 * np.sqrt(np.abs(h2) / np.abs(h1))
    frf = h1 if estimator == "H1" else h2
    return FRF(frequency_hz=frequency_hz, frf=frf[:, None, None],
               coherence=coherence[:, None], guu=guu[:, None, None], guy=guy[:, None, None],
               gyy=gyy[:, None], input_scale=input_scale, output_scale=output_scale,
               h2=h2[:, None, None], hv=hv[:, None, None], estimator=estimator, **fields)


# the fields of an FRF formed from its spectra (the rest describe how they were taken)
_SPECTRA = ("frf", "coherence", "guu", "guy", "gyy", "h2", "hv")


def _pooled(estimates: Sequence[FRF]) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The spectra of several records' estimates, each put on the first's channel scales,
    averaged with the weight of each one's number of averages; and that total."""
    first = estimates[0]
    total = sum(e.n_averages for e in estimates)
    guu = guy = gyy = 0.0
    for e in estimates:
        ri = e.input_scale / first.input_scale
        ro = e.output_scale / first.output_scale
        guu = guu + e.n_averages * e.guu * (ri[:, None] * ri[None, :])
        guy = guy + e.n_averages * e.guy * (ri[:, None] * ro[None, :])
        gyy = gyy + e.n_averages * e.gyy * ro**2
    return guu / total, guy / total, gyy / total, total


def frf_estimate_records(records: Sequence[tuple[ArrayLike, ArrayLike]],
                         sample_rate_hz: float, *, resolution_hz: float | None = None,
                         nperseg: int | None = None, window: str = "hann",
                         overlap: float = 0.5, estimator: str = "H1",
                         detrend: str | bool = "record",
                         anti_alias_hz: float | None = None) -> FRF:
    """Welch estimate averaged over several records of one configuration.

    The auto and cross spectra of each record (its own segments averaged, as in
    :func:`frf_estimate`) are averaged over the records, each weighted by its number of
    segments, so that every segment of every record counts once; H1 or H2 and the coherence
    are formed from the averaged spectra ([1]_, section 9.1). ``n_averages`` of the result is
    the total number of averages.

    Parameters
    ----------
    records : sequence of (u, y)
        Input and output samples of each record (lengths may differ).
    sample_rate_hz, resolution_hz, nperseg, window, overlap, estimator, detrend, anti_alias_hz
        As for :func:`frf_estimate`.

    Returns
    -------
    FRF
        On the first record's channel scales; ``n_records`` records.

    Raises
    ------
    IdentificationError
        No record, and what :func:`frf_estimate` refuses for any record (named by number).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> records = [(u, np.convolve(u, [1.0, 0.5], "same")) for u in rng.standard_normal((3, 4096))]
    >>> est = frf_estimate_records(records, 100.0, nperseg=256)
    >>> est.n_records, est.n_averages
    (3, 93)
    """
    if not records:
        raise IdentificationError("no record given")
    if resolution_hz is None and nperseg is None:  # one length for all: the shortest's
        nperseg = default_nperseg(min(np.asarray(u).size for u, _ in records))
    estimates = []
    for k, (u, y) in enumerate(records, start=1):
        try:
            estimates.append(frf_estimate(u, y, sample_rate_hz, resolution_hz=resolution_hz,
                                          nperseg=nperseg, window=window, overlap=overlap,
                                          estimator=estimator, detrend=detrend,
                                          anti_alias_hz=anti_alias_hz))
        except IdentificationError as exc:
            raise IdentificationError(f"record {k}: {exc}") from None
    first = estimates[0]
    if len(estimates) == 1:
        return first
    guu, guy, gyy, total = _pooled(estimates)
    pooled = _siso(first.frequency_hz, guu[:, 0, 0], guy[:, 0, 0], gyy[:, 0],
                   estimator=estimator, input_scale=first.input_scale,
                   output_scale=first.output_scale, n_averages=total,
                   resolution_hz=first.resolution_hz)
    return dataclasses.replace(first, **{name: getattr(pooled, name) for name in _SPECTRA},
                               n_averages=total, n_records=len(estimates))


def _in_intervals(frequency_hz: np.ndarray, intervals: Sequence[tuple[float, float]]) -> np.ndarray:
    mask = np.zeros(frequency_hz.shape, dtype=bool)
    for lo, hi in intervals:
        mask |= (frequency_hz >= lo) & (frequency_hz <= hi)
    return mask


def _check_intervals(band, exclude):
    """Refuse a band or exclusion interval that is not 0 <= low < high [Hz]."""
    named = [("exclude", interval) for interval in exclude]
    if band is not None:
        named.insert(0, ("band", band))
    for name, (lo, hi) in named:
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise IdentificationError(f"{name} interval {lo!r}:{hi!r} Hz must have "
                                      "0 <= low < high")




def _check_band_has_bins(band: tuple[float, float], bins: np.ndarray, sample_rate_hz: float,
                         what: str) -> None:
    """Refuse a band above the Nyquist frequency or one that holds none of ``bins`` [Hz]."""
    lo, hi = band
    nyquist = 0.5 * sample_rate_hz
    if lo >= nyquist:
        raise IdentificationError(f"band {lo:g}:{hi:g} Hz lies above the Nyquist frequency "
                                  f"{nyquist:.6g} Hz of the {sample_rate_hz:.6g} Hz record")
    if not np.any((bins >= lo) & (bins <= hi)):
        raise IdentificationError(f"band {lo:g}:{hi:g} Hz holds no frequency bin of {what} "
                                  f"(bins {bins[1] - bins[0] if bins.size > 1 else 0:.4g} Hz "
                                  "apart): widen it or refine the resolution")


def record_spectrum(u: ArrayLike, y: ArrayLike, sample_rate_hz: float) -> RecordSpectrum:
    """DFTs of the whole record of input ``u`` and output ``y``, means removed.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input [V] and output [m/s²] samples.
    sample_rate_hz : float
        Sample rate [Hz].

    Returns
    -------
    RecordSpectrum
        Bin width ``sample_rate_hz / n`` [Hz].

    Raises
    ------
    IdentificationError
        Different lengths, a bad sample rate, fewer than 64 samples, a constant channel.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1000) / 100.0
    >>> spectrum = record_spectrum(np.sin(2 * np.pi * 5 * t), np.cos(2 * np.pi * 5 * t), 100.0)
    >>> spectrum.resolution_hz, float(spectrum.frequency_hz[np.argmax(abs(spectrum.input_dft))])
    (0.1, 5.0)
    """
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if u.size != y.size:
        raise IdentificationError(f"input has {u.size} samples, output {y.size}")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise IdentificationError(f"sample rate {sample_rate_hz!r} Hz is not a positive number")
    if u.size < 64:
        raise IdentificationError(f"record of {u.size} samples is too short for a modal fit")
    u_n, u_scale = _normalised(u, "input (voltage)")
    y_n, y_scale = _normalised(y, "output (acceleration)")
    return RecordSpectrum(frequency_hz=np.arange(u.size // 2 + 1) * (sample_rate_hz / u.size),
                          input_dft=np.fft.rfft(u_n), output_dft=np.fft.rfft(y_n),
                          resolution_hz=sample_rate_hz / u.size,
                          sample_rate_hz=float(sample_rate_hz),
                          input_scale=u_scale, output_scale=y_scale)


def record_spectra(records: Sequence[tuple[ArrayLike, ArrayLike]],
                   sample_rate_hz: float) -> list[RecordSpectrum]:
    """DFTs of several records of one configuration, on common channel scales.

    Each record's mean is removed; every record is divided by the first record's RMS (input
    and output), so that the spectra can share one frequency response in
    :func:`flexarm.identify.fit_modes`.

    Parameters
    ----------
    records : sequence of (u, y)
        Input and output samples of each record, all of the same length.
    sample_rate_hz : float
        Sample rate [Hz].

    Returns
    -------
    list of RecordSpectrum

    Raises
    ------
    IdentificationError
        No record, records of different lengths, and what :func:`record_spectrum` refuses.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> records = [(u, 2 * u) for u in rng.standard_normal((3, 256))]
    >>> spectra = record_spectra(records, 100.0)
    >>> len(spectra), {sp.input_scale for sp in spectra} == {spectra[0].input_scale}
    (3, True)
    """
    if not records:
        raise IdentificationError("no record given")
    first = record_spectrum(*records[0], sample_rate_hz)
    spectra = [first]
    n_first = np.asarray(records[0][0]).size
    for k, (u, y) in enumerate(records[1:], start=2):
        own = record_spectrum(u, y, sample_rate_hz)
        if np.asarray(u).size != n_first:
            raise IdentificationError(f"record {k} has {np.asarray(u).size} samples, record 1 "
                                      f"{n_first}: records fitted together must have one "
                                      "length")
        spectra.append(RecordSpectrum(
            frequency_hz=first.frequency_hz,
            input_dft=own.input_dft * (own.input_scale / first.input_scale),
            output_dft=own.output_dft * (own.output_scale / first.output_scale),
            resolution_hz=first.resolution_hz, sample_rate_hz=first.sample_rate_hz,
            input_scale=first.input_scale, output_scale=first.output_scale))
    return spectra


def default_band(estimate: FRF) -> tuple[float, float]:
    """The band searched for peaks when none is given [Hz].

    From the first bin up to the highest frequency at which the input auto spectrum is
    within 10 dB of its maximum: above that the FRF is noise over noise (the peaks near
    48 Hz of an unrestricted search of a 100 Hz log). When the recording's anti-alias corner
    is known (``estimate.anti_alias_hz``, from a log header's ``anti_alias`` line or the
    user), only bins up to it count: above it, the filter's own roll-off shapes both channels.

    Parameters
    ----------
    estimate : FRF
        The FRF estimate.

    Returns
    -------
    (float, float)
        Lowest and highest frequency [Hz].

    Raises
    ------
    IdentificationError
        No bin of the estimate at or below the anti-alias corner.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(8192)
    >>> y = np.convolve(u, [1.0, 0.5], "same")
    >>> default_band(frf_estimate(u, y, 100.0, nperseg=256, anti_alias_hz=40.0))
    (0.390625, 39.84375)
    """
    frequency_hz = estimate.frequency_hz
    below = frequency_hz > 0
    if estimate.anti_alias_hz is not None:
        below &= frequency_hz <= estimate.anti_alias_hz
    if not below.any():
        raise IdentificationError(f"no frequency bin below the anti-alias corner "
                                  f"{estimate.anti_alias_hz:.6g} Hz")
    if estimate.guu is None:
        raise IdentificationError("the FRF carries no input spectrum (read from a file?): "
                                  "give the band")
    # the input spectrum: the trace of the input matrix (the one auto spectrum of one input)
    level_of = np.real(np.trace(estimate.guu, axis1=1, axis2=2))
    level = np.max(level_of[below])
    fed = below & (level_of >= _INPUT_FLOOR * level)
    return float(frequency_hz[1]), float(frequency_hz[fed].max())


def zero_coherence_level(n_averages: int, alpha: float = 0.05) -> float:
    """Coherence that an estimate over ``n_averages`` segments of unrelated signals exceeds
    with probability ``alpha``: :math:`1 - \\alpha^{1/(n_d - 1)}` [2]_ [-].

    Parameters
    ----------
    n_averages : int
        Number of segments averaged :math:`n_d`.
    alpha : float, optional
        Probability of exceeding the level [-].

    Returns
    -------
    float
        The coherence level [-].

    Examples
    --------
    >>> round(zero_coherence_level(57), 3)
    0.052
    """
    return 1.0 - alpha ** (1.0 / max(1, n_averages - 1))


def _channels(x: ArrayLike, name: str, n_max: int | None) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, np.newaxis]
    if x.ndim != 2 or x.shape[1] < 1:
        raise IdentificationError(f"{name}: expected shape (n_samples, n_channels), got "
                                  f"{x.shape}")
    if n_max is not None and x.shape[1] > n_max:
        raise IdentificationError(f"{name}: {x.shape[1]} channels, at most {n_max} inputs "
                                  "are supported")
    return x


def _from_spectra(guu: np.ndarray, guy: np.ndarray, gyy: np.ndarray, ratio: ArrayLike = 1.0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(H1, multiple coherence, H2, Hv) of the spectra of an :class:`FRF`, H1, H2 and Hv
    multiplied by ``ratio`` (output unit / input unit of spectra of normalised channels)."""
    # the DC bin of mean-free channels has G_uu = 0: solve only where it is regular
    regular = np.abs(np.linalg.det(guu)) > 1e-12 * np.prod(
        np.real(np.diagonal(guu, axis1=1, axis2=2)), axis=1).clip(min=1e-300)
    ht = np.full(guy.shape, np.nan + 0j)
    ht[regular] = np.linalg.solve(guu[regular], guy[regular])
    with np.errstate(divide="ignore", invalid="ignore"):
        coherence = np.real(np.sum(np.conj(guy) * ht, axis=1)) / gyy
    frf = np.swapaxes(ht, 1, 2) * ratio               # (n_f, n_out, n_in)
    h2 = hv = None
    if guu.shape[1] == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            h2 = (gyy / np.conj(guy[:, 0, :]))[:, :, None] * ratio
            hv = frf * np.sqrt(np.abs(h2) / np.abs(frf))
    return frf, coherence, h2, hv


def frf_matrix_records(estimates: Sequence[FRF]) -> FRF:
    """The FRF matrix of several records of one configuration: their spectra averaged.

    The input, cross and output spectra of each record's :class:`FRF` are averaged,
    each weighted by its number of segments (as :func:`frf_estimate_records` does for one
    channel), and H1, the multiple coherence, H2 and Hv are formed from the averages.

    Parameters
    ----------
    estimates : sequence of FRF
        One per record, all with the same bins, inputs and outputs.

    Returns
    -------
    FRF
        ``n_averages`` is the total number of segments.

    Raises
    ------
    IdentificationError
        No estimate, or estimates whose bins or channels differ.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(2)
    >>> records = [rng.standard_normal((4096, 1)) for _ in range(3)]
    >>> each = [frf_matrix(u, np.hstack([2 * u, -u]), 100.0, nperseg=256) for u in records]
    >>> both = frf_matrix_records(each)
    >>> both.n_averages, both.frf[10, :, 0].real.round(6).tolist()
    (93, [2.0, -1.0])
    """
    if not estimates:
        raise IdentificationError("no FRF matrix to average")
    first = estimates[0]
    for k, est in enumerate(estimates[1:], start=2):
        if est.frf.shape != first.frf.shape or not np.array_equal(est.frequency_hz,
                                                                  first.frequency_hz):
            raise IdentificationError(f"record {k}: FRF matrix {est.frf.shape} on other bins "
                                      f"than record 1's {first.frf.shape}")
    if len(estimates) == 1:
        return first
    guu, guy, gyy, total = _pooled(estimates)
    frf, coherence, h2, hv = _from_spectra(
        guu, guy, gyy, first.output_scale[:, None] / first.input_scale[None, :])
    return dataclasses.replace(first, frf=frf, coherence=coherence, n_averages=total,
                               guu=guu, guy=guy, gyy=gyy, h2=h2, hv=hv,
                               n_records=len(estimates))


def frf_matrix(u: ArrayLike, y: ArrayLike, sample_rate_hz: float, *,
               resolution_hz: float | None = None, nperseg: int | None = None,
               window: str = "hann", overlap: float = 0.5) -> FRF:
    """Welch H1 FRF matrix of one or two inputs and several outputs, multiple coherence.

    Parameters
    ----------
    u : array_like, shape (n,) or (n, n_inputs)
        Input samples, one or two channels [input unit].
    y : array_like, shape (n,) or (n, n_outputs)
        Output samples [output unit].
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz : float, optional
        Requested bin width [Hz] (:func:`nperseg_for_resolution`); or give ``nperseg``.
        Default: derived from the record (:func:`default_nperseg`).
    nperseg : int, optional
        Segment length [samples].
    window : str, optional
        Segment window (``scipy.signal.get_window`` name).
    overlap : float, optional
        Fraction of a segment shared with the next, in [0, 1).

    Returns
    -------
    FRF
        ``frf`` of shape (n_freq, n_outputs, n_inputs), the multiple coherence per output.

    Raises
    ------
    IdentificationError
        Channels of different lengths, more than two inputs, a silent or non-finite channel,
        fewer than two segments, a bad window or overlap.

    Notes
    -----
    With ``G_uu[i, j] = csd(u_i, u_j) = E[conj(U_i) U_j]`` and
    ``G_uy[i, o] = csd(u_i, y_o)``, the model Y = H U gives G_uy = G_uu H^T, so per bin

    .. math:: H_1^T = G_{uu}^{-1} G_{uy}, \\qquad
              \\gamma^2_o = \\frac{G_{uy,o}^H G_{uu}^{-1} G_{uy,o}}{G_{yy,o}},

    solved with ``numpy.linalg.solve`` (never an inverse); :math:`\\gamma^2_o` is the multiple
    coherence of output o ([1]_, sections 7.3 and 9.2). Each channel is normalised by its RMS
    before the spectra are formed (as in :func:`frf_estimate`), then scaled back. With two
    inputs they must not be fully correlated (G_uu singular): independent excitations.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal((8192, 2))
    >>> y = np.stack([2 * u[:, 0] - u[:, 1], 0.5 * u[:, 1]], axis=1)
    >>> est = frf_matrix(u, y, 100.0, nperseg=256)
    >>> est.frf.shape, est.frf[10].real.round(6).tolist()
    ((129, 2, 2), [[2.0, -1.0], [0.0, 0.5]])
    """
    u = _channels(u, "u", 2)
    y = _channels(y, "y", None)
    if u.shape[0] != y.shape[0]:
        raise IdentificationError(f"u has {u.shape[0]} samples, y {y.shape[0]}")
    n_in, n_out = u.shape[1], y.shape[1]
    # the checks of a single-channel estimate (segments, window, overlap) on the first pair
    first = frf_estimate(u[:, 0], y[:, 0], sample_rate_hz, resolution_hz=resolution_hz,
                         nperseg=nperseg, window=window, overlap=overlap)
    nperseg, noverlap = first.nperseg, first.noverlap
    scaled_u = [_normalised(u[:, i], f"input {i + 1}") for i in range(n_in)]
    scaled_y = [_normalised(y[:, o], f"output {o + 1}") for o in range(n_out)]
    kwargs = dict(fs=sample_rate_hz, window=window, nperseg=nperseg, noverlap=noverlap,
                  detrend=False)
    u_n = np.array([x for x, _ in scaled_u])
    y_n = np.array([x for x, _ in scaled_y])
    u_scale = np.array([s for _, s in scaled_u])
    y_scale = np.array([s for _, s in scaled_y])
    frequency_hz, guu = signal.csd(u_n[:, None, :], u_n[None, :, :], **kwargs)
    _, guy = signal.csd(u_n[:, None, :], y_n[None, :, :], **kwargs)
    _, gyy = signal.welch(y_n, **kwargs)
    guu = np.moveaxis(guu, -1, 0)                      # (n_f, n_in, n_in)
    guy = np.moveaxis(guy, -1, 0)                      # (n_f, n_in, n_out)
    gyy = gyy.T                                        # (n_f, n_out)
    frf, coherence, h2, hv = _from_spectra(guu, guy, gyy, y_scale[:, None] / u_scale[None, :])
    return FRF(frequency_hz=frequency_hz, frf=frf, coherence=coherence,
               n_averages=first.n_averages, resolution_hz=first.resolution_hz,
               nperseg=nperseg, noverlap=noverlap, sample_rate_hz=float(sample_rate_hz),
               window=window, guu=guu, guy=guy, gyy=gyy, input_scale=u_scale,
               output_scale=y_scale, h2=h2, hv=hv, estimator="H1",
               requested_resolution_hz=resolution_hz, detrend="record", n_records=1)
