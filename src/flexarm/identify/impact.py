"""Impact (hammer) test records: windows, double hits, overloads and the pre-trigger split.

Arrays in, results out: nothing here knows the arm, the simulator or a log's column names. A
hammer record is a force pulse of a few samples and a decaying response. Before spectra:

- :func:`force_window`: 1 on the force pulse, a cosine taper each side, 0 elsewhere, so the
  force channel's noise before and after the pulse adds nothing to the input spectrum [1]_;
- :func:`exponential_window`: ``exp(-t/τ)`` on the response, so a lightly damped response
  that has not died out by the record's end leaks less; it adds damping to every mode, which
  :meth:`ExponentialWindow.added_damping` states for subtraction [1]_, [2]_;
- :func:`check_double_hit`: a second pulse after the first has decayed (the hammer bounced);
- :func:`check_clipping`: runs of samples at the channel's extreme or at the ADC range (an
  overloaded channel);
- :func:`split_hits`: a long record with several hits cut at a trigger level, with a number
  of pre-trigger samples kept before each trigger.

The checks return a result (``ok``); with ``refuse=True`` they raise
:class:`~flexarm.errors.IdentificationError` naming the record instead.

References
----------
.. [1] K. G. McConnell and P. S. Varoto, *Vibration Testing: Theory and Practice*, 2nd ed.,
   Wiley, 2008, ch. 6 (impact testing: force and exponential windows).
.. [2] D. J. Ewins, *Modal Testing: Theory, Practice and Application*, 2nd ed., Research
   Studies Press, 2000, sec. 3.10 (windowing, the damping an exponential window adds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexarm import validation
from flexarm.errors import IdentificationError, ParameterError

if TYPE_CHECKING:  # annotations only: pandas is imported where a table is made
    import pandas as pd

__all__ = ["ClippingCheck", "DoubleHitCheck", "ExponentialWindow", "ForceWindow", "Hits",
           "check_clipping", "check_double_hit", "exponential_added_damping",
           "exponential_window", "force_window", "split_hits"]


def _signal(name: str, values: object, minimum: int = 2) -> np.ndarray:
    """A one-dimensional finite float array of at least ``minimum`` samples."""
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ParameterError(f"{name}: must be one-dimensional, has shape {array.shape}")
    if array.size < minimum:
        raise ParameterError(f"{name}: {array.size} samples, need at least {minimum}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise ParameterError(f"{name}: sample {int(bad[0])} is {array[bad[0]]}, not finite")
    return array


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first index, length) of every run of True in a boolean array."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.diff(padded)
    starts = np.flatnonzero(edges == 1)
    return starts, np.flatnonzero(edges == -1) - starts


def _half_cosine(n: int) -> np.ndarray:
    """n weights rising from just above 0 to just below 1 (a half period of 1 - cos)."""
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(1, n + 1) / (n + 1)))


# --- windows --------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ForceWindow:
    """A force window: 1 on the pulse, a cosine taper each side, 0 elsewhere.

    Attributes
    ----------
    weights : ndarray, shape (n,)
        The window [-].
    sample_rate_hz : float
        Sample rate [Hz].
    start, stop : int
        The rectangle covers samples ``start <= k < stop``.
    taper : int
        Samples in each cosine taper, before ``start`` and from ``stop`` (cut at the record's
        ends).
    peak_index : int
        The sample of the largest force magnitude.
    peak : float
        The force there (in the channel's unit).
    """

    weights: np.ndarray
    sample_rate_hz: float
    start: int
    stop: int
    taper: int
    peak_index: int
    peak: float

    @property
    def length_s(self) -> float:
        """Length of the rectangle [s]."""
        return (self.stop - self.start) / self.sample_rate_hz

    def apply(self, values: np.ndarray) -> np.ndarray:
        """The samples times the window (same length as the window)."""
        return _apply(self.weights, values)

    def to_dataframe(self) -> pd.DataFrame:
        """One row per sample: ``time_s`` [s] (from the record's first sample), ``weight``.

        Returns
        -------
        pandas.DataFrame
        """
        return _window_table(self.weights, self.sample_rate_hz)


@dataclass(frozen=True, eq=False)
class ExponentialWindow:
    """An exponential window ``exp(-(t - t0)/τ)`` from sample ``start`` on (1 before it).

    Attributes
    ----------
    weights : ndarray, shape (n,)
        The window [-].
    sample_rate_hz : float
        Sample rate [Hz].
    tau_s : float
        Time constant τ [s].
    end_fraction : float
        The window's value at the last sample [-].
    start : int
        First sample of the decay (t0 = start / sample_rate_hz).
    """

    weights: np.ndarray
    sample_rate_hz: float
    tau_s: float
    end_fraction: float
    start: int

    def apply(self, values: np.ndarray) -> np.ndarray:
        """The samples times the window (same length as the window)."""
        return _apply(self.weights, values)

    def added_damping(self, frequency_hz: float | np.ndarray) -> float | np.ndarray:
        """The damping ratio this window adds to a mode of natural frequency ``frequency_hz``
        [Hz]: ``1 / (τ ω_n)``, see :func:`exponential_added_damping`."""
        return exponential_added_damping(self.tau_s, frequency_hz)

    def corrected_damping(self, damping_ratio: float, frequency_hz: float) -> float:
        """The damping ratio of a mode before the window, from the one identified on the
        windowed record (``damping_ratio`` [-] at ``frequency_hz`` [Hz]), by the exact shift
        of the pole's real part (see Notes of :func:`exponential_added_damping`)."""
        zeta = validation.within("damping_ratio", damping_ratio, 0.0, 1.0 - 1e-12)
        omega = 2 * np.pi * validation.positive("frequency_hz", frequency_hz, "Hz")
        sigma = zeta * omega - 1.0 / self.tau_s
        omega_d = omega * math.sqrt(1.0 - zeta * zeta)
        return float(sigma / math.hypot(sigma, omega_d))

    def to_dataframe(self) -> pd.DataFrame:
        """One row per sample: ``time_s`` [s] (from the record's first sample), ``weight``.

        Returns
        -------
        pandas.DataFrame
        """
        return _window_table(self.weights, self.sample_rate_hz)


def _window_table(weights: np.ndarray, sample_rate_hz: float):  # -> pandas.DataFrame
    """A window's ``to_dataframe``: ``time_s`` [s] and ``weight`` per sample."""
    import pandas as pd

    return pd.DataFrame({"time_s": np.arange(weights.size) / sample_rate_hz,
                         "weight": weights})


def _one_row(check: object, index_field: str):  # -> pandas.DataFrame
    """A check's ``to_dataframe``: one row with its fields, -1 for an ``index_field`` of None."""
    import pandas as pd

    index = getattr(check, index_field)
    return pd.DataFrame([{**check.__dict__, index_field: -1 if index is None else index}])


def _apply(weights: np.ndarray, values: object) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape[-1:] != weights.shape:
        raise ParameterError(f"values: last axis has {array.shape[-1:] or 'no'} samples, the "
                             f"window {weights.size}")
    return array * weights


def force_window(force: np.ndarray, sample_rate_hz: float, *, length_s: float | None = None,
                 taper_s: float | None = None, threshold: float = 0.05) -> ForceWindow:
    """A force window for a hammer record: rectangular on the pulse, cosine-tapered.

    Parameters
    ----------
    force : array_like, shape (n,)
        The force channel (any unit).
    sample_rate_hz : float
        Sample rate [Hz].
    length_s : float, optional
        Length of the rectangle from the pulse's start [s]; by default the pulse itself: the
        samples around the peak whose magnitude is at least ``threshold`` times the peak's.
        It must cover the pulse.
    taper_s : float, optional
        Length of each cosine taper [s]; by default as long as the pulse.
    threshold : float, optional
        Where the pulse ends, as a fraction of the peak magnitude [-], in (0, 1).

    Returns
    -------
    ForceWindow

    Raises
    ------
    ParameterError
        A force that is not a finite 1-D array, all zero, or a ``length_s`` shorter than the
        pulse.

    Examples
    --------
    >>> force = np.array([0.1, -0.1, 0.2, 5.0, 10.0, 4.0, 0.2, -0.1, 0.1, 0.0])
    >>> window = force_window(force, 1000.0, taper_s=0.002)
    >>> window.start, window.stop, window.taper
    (3, 6, 2)
    >>> window.weights.round(2)
    array([0.  , 0.25, 0.75, 1.  , 1.  , 1.  , 0.75, 0.25, 0.  , 0.  ])
    """
    force = _signal("force", force)
    rate = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    fraction = validation.within("threshold", threshold, 0.0, 1.0)
    if not 0.0 < fraction < 1.0:
        raise ParameterError(f"threshold = {threshold}: must be in (0, 1)")
    magnitude = np.abs(force)
    peak_index = int(np.argmax(magnitude))
    if magnitude[peak_index] == 0.0:
        raise ParameterError("force: all samples are zero: no pulse to window")
    below = magnitude < fraction * magnitude[peak_index]
    before = np.flatnonzero(below[:peak_index])
    start = int(before[-1]) + 1 if before.size else 0
    after = np.flatnonzero(below[peak_index:])
    stop = peak_index + int(after[0]) if after.size else force.size
    pulse = stop - start
    if length_s is not None:
        length = round(validation.positive("length_s", length_s, "s") * rate)
        if length < pulse:
            raise ParameterError(f"length_s = {length_s}: shorter than the pulse ({pulse} "
                                 f"samples, {pulse / rate:.6g} s above {fraction:g} of the "
                                 "peak)")
        stop = min(start + length, force.size)
    taper = pulse if taper_s is None else round(
        validation.nonnegative("taper_s", taper_s, "s") * rate)
    weights = np.zeros(force.size)
    weights[start:stop] = 1.0
    rise = _half_cosine(taper)
    lead = rise[max(0, taper - start):]
    weights[start - lead.size:start] = lead
    fall = rise[::-1][:max(0, force.size - stop)]
    weights[stop:stop + fall.size] = fall
    return ForceWindow(weights=weights, sample_rate_hz=rate, start=start, stop=stop,
                       taper=taper, peak_index=peak_index, peak=float(force[peak_index]))


def exponential_window(n_samples: int, sample_rate_hz: float, *, end_fraction: float = 0.01,
                       start: int = 0) -> ExponentialWindow:
    """An exponential window that decays from 1 at sample ``start`` to ``end_fraction`` at
    the record's last sample.

    Parameters
    ----------
    n_samples : int
        Record length (samples).
    sample_rate_hz : float
        Sample rate [Hz].
    end_fraction : float, optional
        The window's value at the last sample [-], in (0, 1); 0.01 is 1 %.
    start : int, optional
        First sample of the decay (the trigger); 1 before it.

    Returns
    -------
    ExponentialWindow
        With ``tau_s = (n_samples - 1 - start) / sample_rate_hz / ln(1 / end_fraction)``.

    Notes
    -----
    The window multiplies a mode's free decay ``exp(-ζ ω_n t) sin(ω_d t)`` by ``exp(-t/τ)``:
    its decay rate grows by exactly 1/τ, its damped frequency stays. The identified damping
    ratio grows by ``1 / (τ ω_n)`` to first order; see :func:`exponential_added_damping`.

    Examples
    --------
    >>> window = exponential_window(1001, 1000.0, end_fraction=0.01)
    >>> round(window.tau_s, 6), round(float(window.weights[-1]), 12)
    (0.217147, 0.01)
    >>> round(window.added_damping(10.0), 5)  # 1 / (τ 2π 10 Hz)
    0.07329
    """
    n = validation.count("n_samples", n_samples, 2)
    rate = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    fraction = validation.within("end_fraction", end_fraction, 0.0, 1.0)
    if not 0.0 < fraction < 1.0:
        raise ParameterError(f"end_fraction = {end_fraction}: must be in (0, 1)")
    first = validation.count("start", start, 0, n - 2)
    tau_s = (n - 1 - first) / rate / math.log(1.0 / fraction)
    k = np.arange(n)
    weights = np.exp(-np.clip(k - first, 0, None) / rate / tau_s)
    return ExponentialWindow(weights=weights, sample_rate_hz=rate, tau_s=tau_s,
                             end_fraction=fraction, start=first)


def exponential_added_damping(tau_s: float, frequency_hz: float | np.ndarray
                              ) -> float | np.ndarray:
    """The damping ratio an exponential window ``exp(-t/τ)`` adds to a mode: ``1 / (τ ω_n)``.

    Parameters
    ----------
    tau_s : float
        The window's time constant τ [s].
    frequency_hz : float or array_like
        The mode's natural frequency [Hz] (ω_n = 2π ``frequency_hz``).

    Returns
    -------
    float or ndarray
        ζ_add [-], to subtract from the damping ratio identified on the windowed record.

    Notes
    -----
    A mode's impulse response ``exp(-ζ ω_n t) sin(ω_d t)`` times ``exp(-t/τ)`` is
    ``exp(-(ζ ω_n + 1/τ) t) sin(ω_d t)``: the pole's real part moves by exactly -1/τ. With
    ``ζ' ω_n' = ζ ω_n + 1/τ`` and ``ω_n' ≈ ω_n`` the identified ratio is ζ' = ζ + 1/(τ ω_n)
    [1]_; the neglected change of ω_n' (``ω_n'² = ω_n² + 2ζω_n/τ + 1/τ²``) is second order:
    with ω_n' (the identified frequency) for ω_n, the tests measure the first-order ζ within
    9e-6 of the true one for ζ' up to 0.042 (a closed-form single mode, windowed and fitted).
    :meth:`ExponentialWindow.corrected_damping` applies the exact shift.

    Examples
    --------
    >>> round(exponential_added_damping(0.1, 50.0), 6)  # 1 / (0.1 s * 2π * 50 Hz)
    0.031831
    """
    tau = validation.positive("tau_s", tau_s, "s")
    frequency = np.asarray(frequency_hz, dtype=float)
    if not np.all(np.isfinite(frequency) & (frequency > 0)):
        raise ParameterError(f"frequency_hz = {frequency_hz!r}: must be positive and finite "
                             "[Hz]")
    added = 1.0 / (tau * 2 * np.pi * frequency)
    return float(added) if added.ndim == 0 else added


# --- checks ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class DoubleHitCheck:
    """The double-hit check of one record.

    Attributes
    ----------
    name : str
        The record, as given (a file name).
    ok : bool
        No second pulse.
    first_index : int
        The first pulse's peak sample.
    first_peak : float
        Its force (in the channel's unit).
    second_index : int or None
        The second pulse's largest sample, None without one.
    second_peak : float
        Its force (0 without one).
    ratio : float
        ``|second_peak| / |first_peak|`` [-] (0 without one).
    delay_s : float
        Time from the first peak to the second [s] (0 without one).
    fraction : float
        The threshold used, as a fraction of the first peak [-].
    """

    name: str
    ok: bool
    first_index: int
    first_peak: float
    second_index: int | None
    second_peak: float
    ratio: float
    delay_s: float
    fraction: float

    def to_dataframe(self) -> pd.DataFrame:
        """One row with the fields.

        Returns
        -------
        pandas.DataFrame
        """
        return _one_row(self, "second_index")


def check_double_hit(force: np.ndarray, sample_rate_hz: float, *, fraction: float = 0.1,
                     decay_fraction: float = 0.02, name: str = "record",
                     refuse: bool = False) -> DoubleHitCheck:
    """Whether a hammer record holds a second pulse after the first has decayed.

    Parameters
    ----------
    force : array_like, shape (n,)
        The force channel.
    sample_rate_hz : float
        Sample rate [Hz].
    fraction : float, optional
        A second pulse is a sample whose magnitude reaches ``fraction`` of the first pulse's
        peak [-], in (0, 1].
    decay_fraction : float, optional
        The first pulse has decayed once its magnitude falls below ``decay_fraction`` of its
        peak [-], in (0, ``fraction``). It must lie above the channel's noise.
    name : str, optional
        The record's name for the result and the message.
    refuse : bool, optional
        Raise instead of returning a result that is not ``ok``.

    Returns
    -------
    DoubleHitCheck

    Raises
    ------
    IdentificationError
        With ``refuse``, for a double hit: one line naming the record.

    Notes
    -----
    The first pulse starts at the first sample reaching ``fraction`` of the record's largest
    magnitude (so a second hit harder than the first is still the second) and peaks at the
    largest magnitude before it decays.

    Examples
    --------
    >>> force = np.zeros(200)
    >>> force[10:13] = [40.0, 100.0, 40.0]
    >>> check_double_hit(force, 10_000.0, name="hit1").ok
    True
    >>> force[60:63] = [10.0, 30.0, 10.0]
    >>> check_double_hit(force, 10_000.0, name="hit1", refuse=True)
    Traceback (most recent call last):
    ...
    flexarm.errors.IdentificationError: hit1: double hit: a second pulse of 30 (30 % of the
    first, 100) at 0.0061 s, 5 ms after the first; repeat the hit
    """
    force = _signal("force", force)
    rate = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    level = validation.within("fraction", fraction, 0.0, 1.0)
    decay = validation.within("decay_fraction", decay_fraction, 0.0, 1.0)
    if not 0.0 < decay < level:
        raise ParameterError(f"decay_fraction = {decay_fraction}: must be in (0, fraction = "
                             f"{fraction})")
    magnitude = np.abs(force)
    top = float(magnitude.max())
    if top == 0.0:
        raise ParameterError(f"{name}: force: all samples are zero: no hit")
    onset = int(np.argmax(magnitude >= level * top))
    # The first pulse: from its onset to where it falls below decay x (its peak so far).
    running = np.maximum.accumulate(magnitude[onset:])
    decayed = np.flatnonzero(magnitude[onset:] < decay * running)
    if decayed.size == 0:
        end = force.size
    else:
        end = onset + int(decayed[0])
    first_index = onset + int(np.argmax(magnitude[onset:end]))
    first = float(magnitude[first_index])
    later = np.flatnonzero(magnitude[end:] >= level * first)
    if later.size == 0:
        return DoubleHitCheck(name=name, ok=True, first_index=first_index,
                              first_peak=float(force[first_index]), second_index=None,
                              second_peak=0.0, ratio=0.0, delay_s=0.0, fraction=level)
    # The second pulse: from its onset to where it decays in turn.
    second_onset = end + int(later[0])
    tail = magnitude[second_onset:]
    gone = np.flatnonzero(tail < decay * np.maximum.accumulate(tail))
    stop = second_onset + (int(gone[0]) if gone.size else tail.size)
    second_index = second_onset + int(np.argmax(magnitude[second_onset:stop]))
    result = DoubleHitCheck(
        name=name, ok=False, first_index=first_index, first_peak=float(force[first_index]),
        second_index=second_index, second_peak=float(force[second_index]),
        ratio=float(magnitude[second_index] / first),
        delay_s=(second_index - first_index) / rate, fraction=level)
    if refuse:
        raise IdentificationError(
            f"{name}: double hit: a second pulse of {result.second_peak:.3g} "
            f"({100 * result.ratio:.0f} % of the first, {result.first_peak:.3g}) at "
            f"{second_index / rate:.6g} s, {1e3 * result.delay_s:.3g} ms after the first; "
            "repeat the hit")
    return result


@dataclass(frozen=True)
class ClippingCheck:
    """The overload (clipping) check of one channel of one record.

    Attributes
    ----------
    name : str
        The record.
    channel : str
        The channel.
    ok : bool
        No run of clipped samples.
    n_runs : int
        Runs of at least ``min_run`` samples at a clipping level.
    longest_run : int
        Samples in the longest such run (0 without one).
    first_index : int or None
        First sample of the first run, None without one.
    level : float
        The value of that run (NaN without one).
    n_clipped : int
        Samples in all those runs.
    low, high : float
        The clipping levels: the stated ADC range, or the channel's minimum and maximum.
    min_run : int
        The shortest run that counts.
    """

    name: str
    channel: str
    ok: bool
    n_runs: int
    longest_run: int
    first_index: int | None
    level: float
    n_clipped: int
    low: float
    high: float
    min_run: int

    def to_dataframe(self) -> pd.DataFrame:
        """One row with the fields.

        Returns
        -------
        pandas.DataFrame
        """
        return _one_row(self, "first_index")


def check_clipping(values: np.ndarray, *, adc_range: float | tuple[float, float] | None = None,
                   min_run: int | None = None, name: str = "record", channel: str = "channel",
                   refuse: bool = False) -> ClippingCheck:
    """Whether a channel was overloaded: runs of samples at its extreme or at the ADC range.

    Parameters
    ----------
    values : array_like, shape (n,)
        The channel.
    adc_range : float or (float, float), optional
        The input range of the channel, ``±adc_range`` or ``(low, high)`` in the channel's
        unit: samples at or beyond it are clipped. By default the channel's own minimum and
        maximum: a saturated converter repeats its extreme code.
    min_run : int, optional
        Fewest consecutive samples at a level that count: 1 with ``adc_range`` (reaching the
        range is an overload), 3 without (two equal neighbouring samples at a smooth peak
        happen by quantisation).
    name, channel : str, optional
        The record and channel, for the result and the message.
    refuse : bool, optional
        Raise instead of returning a result that is not ``ok``.

    Returns
    -------
    ClippingCheck

    Raises
    ------
    IdentificationError
        With ``refuse``, for a clipped channel: one line naming the record and channel.

    Examples
    --------
    >>> accel = np.sin(np.linspace(0.0, 20.0, 400))
    >>> check_clipping(accel, name="hit1", channel="tip").ok
    True
    >>> check_clipping(np.clip(1.5 * accel, -1.0, 1.0), name="hit1", channel="tip",
    ...                refuse=True)
    Traceback (most recent call last):
    ...
    flexarm.errors.IdentificationError: hit1: channel tip clipped: 7 runs of up to 34
    samples at its extreme, first at sample 15 (1); measure with a larger input range
    """
    values = _signal("values", values)
    if adc_range is None:
        low, high = float(values.min()), float(values.max())
        where = "at its extreme"
    else:
        if isinstance(adc_range, tuple | list):
            if len(adc_range) != 2:
                raise ParameterError(f"adc_range = {adc_range!r}: must be a number or (low, "
                                     "high)")
            low = validation.finite("adc_range low", adc_range[0])
            high = validation.finite("adc_range high", adc_range[1])
        else:
            high = validation.positive("adc_range", adc_range)
            low = -high
        if not low < high:
            raise ParameterError(f"adc_range = {adc_range!r}: low must be below high")
        where = f"at the ADC range [{low:.6g}, {high:.6g}]"
    shortest = validation.count("min_run", 1 if adc_range is not None else 3
                                if min_run is None else min_run, 1)
    starts, lengths, levels = [], [], []
    for mask, level in ((values >= high, high), (values <= low, low)):
        s, n = _runs(mask)
        keep = n >= shortest
        starts.append(s[keep])
        lengths.append(n[keep])
        levels.append(np.full(int(keep.sum()), level))
    start = np.concatenate(starts)
    length = np.concatenate(lengths)
    level_of = np.concatenate(levels)
    order = np.argsort(start, kind="stable")
    start, length, level_of = start[order], length[order], level_of[order]
    ok = start.size == 0
    result = ClippingCheck(
        name=name, channel=channel, ok=ok, n_runs=int(start.size),
        longest_run=int(length.max()) if not ok else 0,
        first_index=None if ok else int(start[0]),
        level=math.nan if ok else float(level_of[0]), n_clipped=int(length.sum()),
        low=low, high=high, min_run=shortest)
    if refuse and not ok:
        raise IdentificationError(
            f"{name}: channel {channel} clipped: {result.n_runs} "
            f"run{'s' if result.n_runs > 1 else ''} of up to {result.longest_run} samples "
            f"{where}, first at sample {result.first_index} ({result.level:.6g}); measure "
            "with a larger input range")
    return result


# --- pre-trigger ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Hits:
    """The hits of a long record, cut at a trigger level.

    Attributes
    ----------
    sample_rate_hz : float
        Sample rate [Hz].
    level : float
        The trigger level (in the channel's unit; negative: a falling trigger).
    pretrigger_samples : int
        Samples kept before each trigger.
    triggers : tuple of int
        The trigger sample of each complete hit.
    starts, stops : tuple of int
        Each hit covers samples ``start <= k < stop`` (``start = trigger - pretrigger``).
    dropped : tuple of int
        Trigger samples of hits left out: too near the record's start for the pre-trigger, or
        (with a fixed length) too near its end.
    """

    sample_rate_hz: float
    level: float
    pretrigger_samples: int
    triggers: tuple[int, ...]
    starts: tuple[int, ...]
    stops: tuple[int, ...]
    dropped: tuple[int, ...]

    @property
    def n_hits(self) -> int:
        """Number of complete hits."""
        return len(self.triggers)

    def segment(self, hit: int, values: np.ndarray) -> np.ndarray:
        """The samples of hit number ``hit`` (0-based) of a channel of the record."""
        k = validation.count("hit", hit, 0, self.n_hits - 1)
        return np.asarray(values)[..., self.starts[k]:self.stops[k]]

    def to_dataframe(self) -> pd.DataFrame:
        """One row per hit: ``hit``, ``trigger``, ``trigger_time_s`` [s], ``start``, ``stop``,
        ``n_samples``.

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        return pd.DataFrame({
            "hit": np.arange(self.n_hits), "trigger": np.array(self.triggers, dtype=int),
            "trigger_time_s": np.array(self.triggers, dtype=float) / self.sample_rate_hz,
            "start": np.array(self.starts, dtype=int), "stop": np.array(self.stops, dtype=int),
            "n_samples": np.array(self.stops, dtype=int) - np.array(self.starts, dtype=int)})


def split_hits(force: np.ndarray, sample_rate_hz: float, *, level: float,
               pretrigger_samples: int = 0, length_samples: int | None = None) -> Hits:
    """Cut a record with several hits at a trigger level, keeping pre-trigger samples.

    Parameters
    ----------
    force : array_like, shape (n,)
        The trigger channel (the hammer's force).
    sample_rate_hz : float
        Sample rate [Hz].
    level : float
        Trigger level in the channel's unit: a hit starts where the force rises to ``level``
        or above (for a negative ``level``: falls to it or below).
    pretrigger_samples : int, optional
        Samples kept before each trigger sample.
    length_samples : int, optional
        Samples per hit, pre-trigger included; the trigger re-arms only after a hit's end, so
        a bounce within it stays in the hit. By default a hit runs to the next hit's start
        (or the record's end), the trigger re-arming once the force is back below the level.

    Returns
    -------
    Hits

    Examples
    --------
    >>> force = np.zeros(100)
    >>> force[[10, 11, 50, 51, 90]] = [5.0, 2.0, 6.0, 1.0, 4.0]
    >>> hits = split_hits(force, 1000.0, level=3.0, pretrigger_samples=4, length_samples=20)
    >>> hits.triggers, hits.starts, hits.stops, hits.dropped
    ((10, 50), (6, 46), (26, 66), (90,))
    """
    force = _signal("force", force)
    rate = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    trigger_level = validation.finite("level", level)
    if trigger_level == 0.0:
        raise ParameterError("level = 0: must be above (or, falling, below) the force's rest")
    pre = validation.count("pretrigger_samples", pretrigger_samples, 0, force.size - 1)
    length = None if length_samples is None else validation.count(
        "length_samples", length_samples, pre + 1)
    above = force >= trigger_level if trigger_level > 0 else force <= trigger_level
    crossings = np.flatnonzero(above & ~np.concatenate(([True], above[:-1])))
    triggers: list[int] = []
    armed_from = 0
    for k in crossings.tolist():
        if k < armed_from:
            continue
        triggers.append(k)
        if length is not None:
            armed_from = k - pre + length
    kept, starts, stops, dropped = [], [], [], []
    for i, k in enumerate(triggers):
        start = k - pre
        if length is not None:
            stop = start + length
        else:
            stop = triggers[i + 1] - pre if i + 1 < len(triggers) else force.size
        if start < 0 or stop > force.size or stop <= k:
            dropped.append(k)
            continue
        kept.append(k)
        starts.append(start)
        stops.append(stop)
    return Hits(sample_rate_hz=rate, level=trigger_level, pretrigger_samples=pre,
                triggers=tuple(kept), starts=tuple(starts), stops=tuple(stops),
                dropped=tuple(dropped))
