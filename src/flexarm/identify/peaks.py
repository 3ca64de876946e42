"""Peak picking on an FRF estimate: the resonances read off |H| (and |H|/omega^2 on flanks)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError
from flexarm.identify.spectra import (
    FRF,
    _check_band_has_bins,
    _check_intervals,
    _in_intervals,
    default_band,
    zero_coherence_level,
)

signal = lazy_module("scipy.signal")
pd = lazy_module("pandas")

__all__ = ["PassedOver", "Peak", "PeakSearch", "pick_peaks", "search_peaks"]

SELECT_RULES = ("lowest", "prominent")

_PICKED_ON = ("|H|", "|H|/omega^2")
# The power p of omega in the curve |H|/omega^p that each label names: what the modal fit's
# start computes with (Peak.omega_power), so that no computation compares display labels.
_OMEGA_POWER = {_PICKED_ON[0]: 0, _PICKED_ON[1]: 2}
# Peaks: bins 0-1 of a Hann-window estimate lie in the main lobe of DC (removed with the
# mean), and two maxima within the main lobe (+-2 bins) are one resonance.
_FIRST_BIN = 2
_MAIN_LOBE_BINS = 2


@dataclass(frozen=True)
class Peak:
    """A peak of :math:`|H|` on the frequency grid.

    Attributes
    ----------
    frequency_hz : float
        Bin frequency of the local maximum [Hz].
    magnitude : float
        :math:`|H|` there [output unit / input unit].
    coherence : float
        Coherence there [-].
    resolution_hz : float
        The bin width [Hz]: a raw peak is known to ± one bin.
    index : int
        Bin index.
    prominence : float
        Prominence of :math:`\\log_{10}` of the picked curve [decades].
    picked_on : str
        ``"|H|"``: a local maximum of :math:`|H|` itself (the paper's reading);
        ``"|H|/omega^2"``: a local maximum of :math:`|H|/\\omega^2` only, i.e. of the
        displacement-like FRF, for a weak mode on the rising flank of a stronger one whose
        :math:`|H|` has no maximum of its own (see :func:`pick_peaks`).
    """

    frequency_hz: float
    magnitude: float
    coherence: float
    resolution_hz: float
    index: int
    prominence: float
    picked_on: str = "|H|"

    def __post_init__(self) -> None:
        if self.picked_on not in _OMEGA_POWER:
            raise IdentificationError(f"picked_on {self.picked_on!r} is not one of "
                                      f"{', '.join(map(repr, _PICKED_ON))}")

    @property
    def omega_power(self) -> int:
        """The power p of the curve :math:`|H|/\\omega^p` the peak is a maximum of: 0 for
        ``"|H|"``, 2 for ``"|H|/omega^2"`` [-]."""
        return _OMEGA_POWER[self.picked_on]

    def to_dataframe(self) -> pd.DataFrame:
        """The peak as a one-row table (its fields as columns).

        Examples
        --------
        >>> Peak(2.0, 1.5, 0.9, 0.05, 41, 0.3).to_dataframe()["frequency_hz"].tolist()
        [2.0]
        """
        return pd.DataFrame([dataclasses.asdict(self)])




@dataclass(frozen=True)
class PassedOver:
    """A local maximum of the FRF that qualified on prominence but was not reported.

    Attributes
    ----------
    frequency_hz : float
        Bin frequency of the maximum [Hz].
    coherence : float
        Coherence there [-].
    prominence : float
        Prominence of :math:`\\log_{10}` of the picked curve [decades].
    reason : str
        ``"coherence"`` (below the coherence floor) or ``"rank"`` (not among the
        ``n_peaks`` the selection rule keeps).
    """

    frequency_hz: float
    coherence: float
    prominence: float
    reason: str


@dataclass(frozen=True)
class PeakSearch:
    """The result of :func:`search_peaks`: the peaks reported and the maxima passed over.

    Attributes
    ----------
    peaks : list of Peak
        The peaks reported, in order of frequency.
    passed_over : list of PassedOver
        Maxima as prominent as a reported peak must be, inside the band, that were not
        reported, with the reason (for notes that say why a resonance is missing).
    band_hz : (float, float)
        The band searched [Hz].
    min_coherence : float
        The coherence floor applied [-].
    select : str
        The selection rule applied (``"lowest"`` or ``"prominent"``).
    """

    peaks: list[Peak]
    passed_over: list[PassedOver]
    band_hz: tuple[float, float]
    min_coherence: float
    select: str

    def to_dataframe(self) -> pd.DataFrame:
        """One row per maximum, reported or passed over: ``frequency_hz``, ``coherence``,
        ``prominence`` and ``status`` (``"reported"``, ``"coherence"`` or ``"rank"``).

        Examples
        --------
        >>> PeakSearch([Peak(2.0, 1.5, 0.9, 0.05, 41, 0.3)], [PassedOver(0.5, 0.01, 0.1,
        ...            "coherence")], (0.1, 10.0), 0.05, "lowest").to_dataframe()["status"].tolist()
        ['coherence', 'reported']
        """
        rows = [{"frequency_hz": p.frequency_hz, "coherence": p.coherence,
                 "prominence": p.prominence, "status": "reported"} for p in self.peaks]
        rows += [{"frequency_hz": p.frequency_hz, "coherence": p.coherence,
                  "prominence": p.prominence, "status": p.reason} for p in self.passed_over]
        return pd.DataFrame(rows, columns=["frequency_hz", "coherence", "prominence",
                                           "status"]).sort_values(
            "frequency_hz", ignore_index=True)


def _maxima(values: np.ndarray, usable: np.ndarray, prominence: float, distance: int = 1):
    """Local maxima of ``values`` (non-finite treated as its minimum) that are ``usable``,
    at least ``distance`` bins apart (the less prominent of two closer ones dropped)."""
    finite = np.isfinite(values)
    if not finite.any():
        return np.array([], dtype=int), np.array([])
    values = np.where(finite, values, np.min(values[finite]))
    # Local maxima of the whole curve; the band and exclusions only discard some, so that
    # the edge of an excluded interval is never mistaken for a peak. The prominences (which
    # reach out over the whole curve) are computed only for the usable maxima: the same
    # numbers and selection as find_peaks(values, prominence=..., distance=...), without the
    # cost of every maximum of a long record curve.
    index, _ = signal.find_peaks(values, distance=distance)
    index = index[usable[index]]
    prominences = signal.peak_prominences(values, index)[0]
    keep = prominence <= prominences
    return index[keep], prominences[keep]


def _unclaimed(flank: np.ndarray, own: np.ndarray) -> np.ndarray:
    """Maxima of |H|/omega^2 that are neither the nearest one to a maximum of |H| nor
    within the main lobe (two bins) of one."""
    if own.size == 0 or flank.size == 0:
        return flank
    claimed = {int(flank[np.argmin(np.abs(flank - i))]) for i in own}
    return np.array([i for i in flank if int(i) not in claimed
                     and np.min(np.abs(own - i)) > _MAIN_LOBE_BINS], dtype=int)


def _normalised_frf(estimate: FRF) -> np.ndarray:
    """The estimator of ``estimate`` on its normalised channels (``frf`` over the scale
    ratio, computed without forming that ratio)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if estimate.estimator == "H1":
            return estimate.guy[:, 0, 0] / estimate.guu[:, 0, 0]
        return estimate.gyy[:, 0] / np.conj(estimate.guy[:, 0, 0])


def pick_peaks(estimate: FRF, n_peaks: int, *,
               band: tuple[float, float] | None = None,
               exclude: Sequence[tuple[float, float]] = (),
               min_coherence: float | None = None, prominence: float = 0.02,
               select: str = "lowest",
               flank: bool = True) -> list[Peak]:
    """The first ``n_peaks`` resonances read off the FRF estimate, in order of frequency.

    A resonance is a local maximum of :math:`|H|` (the paper's reading) with a prominence of
    :math:`\\log_{10}|H|` of at least ``prominence`` and a coherence of at least
    ``min_coherence``, inside the band and outside the excluded intervals. A weak mode on the
    rising flank of a stronger one may have no maximum of :math:`|H|` at all (mode 1 of the
    Table 2 arm at 0.098 Hz bins); with ``flank`` the maxima of :math:`|H|/\\omega^2` (the
    same estimate divided by a smooth known function, which removes the :math:`\\omega^2`
    rise of an acceleration FRF) that are not the nearest such maximum to any maximum of
    :math:`|H|` are resonances too, marked ``picked_on="|H|/omega^2"``.

    Parameters
    ----------
    estimate : FRF
        The FRF estimate.
    n_peaks : int
        Number of peaks wanted.
    band : (float, float), optional
        Frequency interval searched [Hz]; default :func:`default_band` (below the anti-alias
        corner, where the input spectrum is within 10 dB of its maximum).
    exclude : sequence of (float, float), optional
        Frequency intervals ignored [Hz] (mains, known disturbances).
    min_coherence : float, optional
        Peaks where the coherence is lower are ignored [-]. Default: the level that zero
        coherence exceeds with probability 5% over the estimate's :math:`n_d` segments,
        :math:`1 - 0.05^{1/(n_d - 1)}` [3]_ (0.052 for 57 segments, 0.026 for 116). It is
        low on purpose: a lightly damped mode that rings longer than a segment leaks, and
        leakage alone pulls the coherence at its peak down to 0.04-0.4 (Table 2 logs).
    prominence : float, optional
        Least prominence of :math:`\\log_{10}|H|` [decades] (0.02 is 5%).
    select : {"lowest", "prominent"}, optional
        Which of the qualifying maxima are reported, with or without a ``band``: the
        ``n_peaks`` lowest in frequency (default: the first resonances; the default band of
        a Table 2 log holds six modes, and modes 4-5 are more prominent than mode 1), or
        the ``n_peaks`` most prominent (an impact test's band that holds weaker side
        peaks). ``None`` is read as ``"lowest"``.
    flank : bool, optional
        Also look for resonances on the flank of stronger ones (see above).

    Returns
    -------
    list of Peak
        At most ``n_peaks``, fewer when fewer qualify (never an error: a study over many
        logs goes on; :func:`identify_log` notes the shortfall). :func:`search_peaks`
        returns the same peaks with the maxima passed over and why.

    Raises
    ------
    IdentificationError
        ``n_peaks`` below 1, a bad band, exclusion or ``select``; a band above the Nyquist
        frequency or without a bin of the estimate.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from flexarm.identify import frf_estimate
    >>> u = np.random.default_rng(1).standard_normal(40_000)   # 400 s at 100 Hz
    >>> y = signal.lfilter([1.0], [1.0, -1.8, 0.95], u)         # one resonance, 6.28 Hz
    >>> peaks = pick_peaks(frf_estimate(u, y, 100.0, resolution_hz=0.098), 1, band=(1.0, 20.0))
    >>> round(peaks[0].frequency_hz, 2), peaks[0].picked_on     # to one bin (0.098 Hz)
    (6.25, '|H|')
    """
    return search_peaks(estimate, n_peaks, band=band, exclude=exclude,
                        min_coherence=min_coherence, prominence=prominence, select=select,
                        flank=flank).peaks


def _peak_curve(estimate: FRF) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """log10 of the curve peaks are read from, its magnitude in units, the coherence and
    the number of averages: |H| of one input (on the normalised channels when the spectra
    are known); the norm of the FRF's row over its inputs (the mode indicator of one
    output) and the multiple coherence with two."""
    if estimate.n_outputs != 1:
        raise IdentificationError(f"an FRF of {estimate.n_outputs} outputs: peaks are read "
                                  "from one output")
    coherence = estimate.coherence[:, 0]
    if estimate.n_inputs == 1 and estimate.guu is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            # log|H| of the normalised channels: |H| less a constant (the log of the scale
            # ratio), which neither the maxima nor their prominences see, and finite even
            # where the ratio is beyond the float range.
            log_mag = np.log10(np.abs(_normalised_frf(estimate)))
        return log_mag, np.abs(estimate.frf[:, 0, 0]), coherence, estimate.n_averages
    with np.errstate(invalid="ignore"):
        magnitude = np.linalg.norm(estimate.frf[:, 0, :], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_mag = np.log10(magnitude)
    return log_mag, magnitude, coherence, estimate.n_averages


def search_peaks(estimate: FRF, n_peaks: int, *,
                 band: tuple[float, float] | None = None,
                 exclude: Sequence[tuple[float, float]] = (),
                 min_coherence: float | None = None, prominence: float = 0.02,
                 select: str = "lowest", flank: bool = True) -> PeakSearch:
    """:func:`pick_peaks`, with the maxima it passed over and why.

    Parameters
    ----------
    estimate : FRF
        The FRF estimate of one output and one or two inputs; with two it is read on the
        norm of its row over the inputs (one peak per pole that either input excites) with
        the multiple coherence.
    n_peaks, band, exclude, min_coherence, prominence, select, flank
        See :func:`pick_peaks`.

    Returns
    -------
    PeakSearch

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.identify import frf_estimate
    >>> u = np.random.default_rng(0).standard_normal(8192)
    >>> y = np.convolve(u, [1.0, -1.8, 0.95], "same")
    >>> found = search_peaks(frf_estimate(u, y, 100.0, nperseg=512), 1, band=(1.0, 40.0))
    >>> len(found.peaks), found.select
    (1, 'lowest')
    """
    if n_peaks < 1:
        raise IdentificationError(f"n_peaks {n_peaks!r} must be at least 1")
    if select is None:
        select = "lowest"
    if select not in SELECT_RULES:
        raise IdentificationError(f"select {select!r} is not one of 'lowest', 'prominent'")
    _check_intervals(band, exclude)
    frequency_hz = estimate.frequency_hz
    first = np.arange(frequency_hz.size) >= _FIRST_BIN
    if band is not None:
        _check_band_has_bins(band, frequency_hz[first], estimate.sample_rate_hz,
                             f"the {estimate.resolution_hz:.4g} Hz estimate")
    lo, hi = default_band(estimate) if band is None else band
    log_mag, magnitude, coherence, n_averages = _peak_curve(estimate)
    if min_coherence is None:
        min_coherence = zero_coherence_level(n_averages)
    with np.errstate(invalid="ignore"):
        searched = (first & (frequency_hz >= lo) & (frequency_hz <= hi)
                    & ~_in_intervals(frequency_hz, exclude))
        coherent = coherence >= min_coherence
    distance = _MAIN_LOBE_BINS + 1
    own, own_prom = _maxima(log_mag, searched, prominence, distance)
    found = [(int(i), float(p), _PICKED_ON[0]) for i, p in zip(own, own_prom, strict=True)]
    if flank:
        # Bins 0-1 are left out of the displacement-like curve altogether, so that it may
        # peak at its first bin: a mode at or below bin 2 on the flank of the next.
        with np.errstate(divide="ignore"):
            log_disp = np.where(first, log_mag - 2 * np.log10(2 * np.pi * frequency_hz), -np.inf)
        disp, disp_prom = _maxima(log_disp, searched, prominence, distance)
        # coherent flank maxima are claimed by the coherent maxima of |H| (the picking);
        # the others by any maximum of |H| (what is passed over for want of coherence)
        extra = set(_unclaimed(disp[coherent[disp]], own[coherent[own]]).tolist())
        extra |= set(_unclaimed(disp[~coherent[disp]], own).tolist())
        found += [(int(i), float(p), _PICKED_ON[1])
                  for i, p in zip(disp, disp_prom, strict=True) if int(i) in extra]
    passed = [PassedOver(float(frequency_hz[i]), float(coherence[i]), prom, "coherence")
              for i, prom, _ in found if not coherent[i]]
    found = [item for item in found if coherent[item[0]]]
    if select == "lowest":
        found.sort(key=lambda item: item[0])
    else:
        found.sort(key=lambda item: -item[1])
    chosen = sorted(found[:n_peaks], key=lambda item: item[0])
    passed += [PassedOver(float(frequency_hz[i]), float(coherence[i]), prom, "rank")
               for i, prom, _ in found[n_peaks:]]
    peaks = [Peak(frequency_hz=float(frequency_hz[i]), magnitude=float(magnitude[i]),
                  coherence=float(coherence[i]), resolution_hz=estimate.resolution_hz,
                  index=i, prominence=prom, picked_on=kind) for i, prom, kind in chosen]
    return PeakSearch(peaks=peaks, passed_over=sorted(passed, key=lambda p: p.frequency_hz),
                      band_hz=(float(lo), float(hi)), min_coherence=float(min_coherence),
                      select=select)


