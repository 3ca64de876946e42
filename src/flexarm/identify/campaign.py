"""The campaign pipeline: the records of one configuration identified in one call.

:func:`identify_campaign` runs what ``flexarm identify`` runs on time records, from
:class:`~flexarm.identify.records.Log` objects to every number the command prints and writes:

1. which inputs carry a signal (one input, v2 alone, or both servos excited);
2. the impact-test preprocessing (:class:`ImpactTest`): each hit cut at a trigger level,
   double hits and clipping noted (or refused), the force or exponential window applied;
3. the FRF estimate (H1/H2, or the 2-input H1), its peaks (or the poles of a stabilisation
   diagram) and the whole-record modal fit (:mod:`flexarm.identify.pipeline`);
4. the damping the exponential window added, taken off each fit (the exact shift of the
   pole's real part, :meth:`~flexarm.identify.impact.ExponentialWindow.corrected_damping`);
5. with two inputs, the peaks of each input's column of the 2-input H1 (the library's peak
   rule, :func:`~flexarm.identify.peaks.search_peaks`, with its coherence gate);
6. with several response channels, the FRF matrix and each fitted mode's residue at every
   channel with the fit's pole (the mode shapes at the sensors) and their auto-MAC.

Like the rest of :mod:`flexarm.identify` it knows nothing of the arm: the model's
frequencies (for a diagram's model support) come in as numbers, and the comparison with the
model (frequencies, MAC against the model's shapes at the sensors) is
:mod:`flexarm.compare`'s.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError, LogFormatError, ParameterError
from flexarm.formatting import plural
from flexarm.identify.pipeline import (
    Identification,
    LSCFOptions,
    SSIOptions,
    anti_alias_from_metadata,
    identify_log,
    identify_records,
    identify_two_inputs,
)

if TYPE_CHECKING:
    from flexarm.identify.impact import ExponentialWindow
    from flexarm.identify.modalfit import ModalFitResult
    from flexarm.identify.peaks import Peak
    from flexarm.identify.records import Log
    from flexarm.identify.spectra import FRF

pd = lazy_module("pandas")

__all__ = ["IMPACT_WINDOWS", "Campaign", "ImpactTest", "InputPeaks", "SensorShape",
           "SensorShapes", "check_same_configuration", "corrected_damping", "excitation",
           "identify_campaign", "impact_records", "input_peaks", "sensor_shapes"]

#: Impact-test windows on the whole record (not segment windows).
IMPACT_WINDOWS = ("force", "exponential")


@dataclass(frozen=True)
class ImpactTest:
    """How hammer records are prepared before the spectra.

    Attributes
    ----------
    window : {"force", "exponential"} or None
        ``"force"``: a tapered rectangle on the input's pulse
        (:func:`~flexarm.identify.impact.force_window`); ``"exponential"``: ``exp(-t/tau)``
        on input and output, 1 % left at the record's end
        (:func:`~flexarm.identify.impact.exponential_window`), the damping it adds taken off
        the fits. With either, the Welch segments are boxcar.
    trigger : float, optional
        Cut each record into hits where the input reaches this level (negative: falls to
        it) [input unit] (:func:`~flexarm.identify.impact.split_hits`).
    pre_trigger : int
        Samples kept before each trigger; with ``window="exponential"`` and no trigger, the
        sample where the window starts [samples].
    strict : bool
        Refuse a record with a double hit or a clipped channel instead of noting it.
    """

    window: str | None = None
    trigger: float | None = None
    pre_trigger: int = 0
    strict: bool = False

    def __post_init__(self) -> None:
        if self.window is not None and self.window not in IMPACT_WINDOWS:
            raise ParameterError(f"impact window {self.window!r} is not one of "
                                 f"{', '.join(map(repr, IMPACT_WINDOWS))}")
        if self.trigger is not None and not (math.isfinite(self.trigger) and self.trigger):
            raise ParameterError(f"trigger {self.trigger!r}: expected a finite level other "
                                 "than 0")
        if isinstance(self.pre_trigger, bool) or not isinstance(self.pre_trigger, int) or (
                self.pre_trigger < 0):
            raise ParameterError(f"pre_trigger {self.pre_trigger!r}: expected a whole number "
                                 ">= 0")
        if self.pre_trigger and self.trigger is None and self.window != "exponential":
            raise ParameterError(f"pre_trigger={self.pre_trigger}: applies with trigger= "
                                 "or window='exponential' only")


@dataclass(frozen=True, eq=False)
class InputPeaks:
    """The peaks of each input's column of a 2-input H1.

    Attributes
    ----------
    matrix : FRF
        The 2-input H1 (one output, two inputs) with its multiple coherence.
    band_hz : (float, float)
        The band searched [Hz].
    peaks : tuple of (str, list of Peak)
        ``("v1", peaks)`` and ``("v2", peaks)``: the peaks of :math:`|H_{1j}|` by the
        library's rule (:func:`~flexarm.identify.peaks.search_peaks`: prominence in decades,
        flank maxima, the multiple coherence's floor, the selection rule).
    """

    matrix: FRF = field(repr=False)
    band_hz: tuple[float, float]
    peaks: tuple[tuple[str, list[Peak]], ...]

    def to_dataframe(self) -> pd.DataFrame:
        """One row per peak: ``input``, ``frequency_hz``, ``magnitude``, ``coherence``,
        ``picked_on``."""
        return pd.DataFrame([{"input": name, "frequency_hz": p.frequency_hz,
                              "magnitude": p.magnitude, "coherence": p.coherence,
                              "picked_on": p.picked_on}
                             for name, found in self.peaks for p in found],
                            columns=["input", "frequency_hz", "magnitude", "coherence",
                                     "picked_on"])

    def to_dict(self) -> dict[str, object]:
        """The ``two_input`` part of ``flexarm identify --format json``."""
        lo, hi = self.band_hz
        f = self.matrix.frequency_hz
        good = self.matrix.coherence[(f >= lo) & (f <= hi) & (f > 0), 0]
        return {"estimator": "H1 (2 inputs)", "resolution_hz": float(self.matrix.resolution_hz),
                "n_averages": int(self.matrix.n_averages), "band_hz": [float(lo), float(hi)],
                "inputs": [{"input": name, "peaks": [
                    {"frequency_hz": p.frequency_hz, "magnitude": p.magnitude,
                     "coherence": p.coherence, "picked_on": p.picked_on} for p in found]}
                    for name, found in self.peaks],
                "multiple_coherence": {"min": float(np.min(good)) if good.size else None,
                                       "median": float(np.median(good)) if good.size else None}}


@dataclass(frozen=True, eq=False)
class SensorShape:
    """One fitted mode at the response channels.

    Attributes
    ----------
    mode : int
        The fit's number (1-based, the order of ``Identification.fits``).
    fit : ModalFitResult
        The fit whose pole the residues share.
    band_hz : (float, float)
        Frequencies of the residue fit [Hz].
    shape : ndarray of complex, shape (n_outputs,)
        Unit-norm shape, largest component real and positive [-].
    residues : ndarray of complex, shape (n_outputs, n_inputs)
        Residue of the pole at each channel [output unit · rad/s / input unit].
    """

    mode: int
    fit: ModalFitResult = field(repr=False)
    band_hz: tuple[float, float]
    shape: np.ndarray
    residues: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class SensorShapes:
    """The mode shapes at the response channels: common poles (the fit's), a residue each.

    Attributes
    ----------
    output_names : tuple of str
        The response channels, in the order of the shapes' components.
    matrix : FRF
        The FRF matrix of all response channels.
    modes : tuple of SensorShape
        One per fitted mode whose residues could be fitted (the others are noted).
    """

    output_names: tuple[str, ...]
    matrix: FRF = field(repr=False)
    modes: tuple[SensorShape, ...]

    def auto_mac(self) -> np.ndarray:
        """MAC between the identified shapes, shape (n_modes, n_modes) [-]: near 0 off the
        diagonal for shapes the channels tell apart.

        Examples
        --------
        >>> import numpy as np
        >>> from flexarm.identify import frf_matrix
        >>> rng = np.random.default_rng(0)
        >>> shapes = SensorShapes(("a", "b"), frf_matrix(rng.standard_normal(512),
        ...     rng.standard_normal((512, 2)), 100.0, nperseg=64), ())
        >>> shapes.auto_mac().shape
        (0, 0)
        """
        from flexarm.identify.shapes import mac

        v = np.array([m.shape for m in self.modes], dtype=complex).reshape(
            len(self.modes), len(self.output_names))
        return np.asarray(mac(v[:, None, :], v[None, :, :]), dtype=float)

    def to_dataframe(self) -> pd.DataFrame:
        """One row per mode and channel: ``mode``, ``frequency_hz``, ``damping_ratio``,
        ``channel``, ``shape_re``, ``shape_im``, ``shape_abs``, ``phase_deg``."""
        return pd.DataFrame([{"mode": m.mode, "frequency_hz": m.fit.frequency_hz,
                              "damping_ratio": m.fit.damping_ratio, "channel": name,
                              "shape_re": float(v.real), "shape_im": float(v.imag),
                              "shape_abs": float(abs(v)),
                              "phase_deg": float(np.degrees(np.angle(v)))}
                             for m in self.modes
                             for name, v in zip(self.output_names, m.shape, strict=True)],
                            columns=["mode", "frequency_hz", "damping_ratio", "channel",
                                     "shape_re", "shape_im", "shape_abs", "phase_deg"])

    def to_dict(self) -> dict[str, object]:
        """The ``mode_shapes`` part of ``flexarm identify --format json`` (no model: ``mac``,
        ``model_frequency_hz`` and ``model_mode`` null, ``model_compared`` false)."""
        return {
            "method": "common poles (the fit's), a residue per channel in a band around each "
                      "mode (flexarm.identify.fit_mode_shapes)",
            "n_outputs": len(self.output_names), "outputs": list(self.output_names),
            "frf_matrix": {"resolution_hz": float(self.matrix.resolution_hz),
                           "n_averages": int(self.matrix.n_averages),
                           "n_inputs": int(self.matrix.frf.shape[2])},
            "modes": [{"mode": m.mode, "frequency_hz": m.fit.frequency_hz,
                       "damping_ratio": m.fit.damping_ratio,
                       "band_hz": [m.band_hz[0], m.band_hz[1]],
                       "shape": [{"channel": name, "re": float(v.real), "im": float(v.imag),
                                  "abs": float(abs(v)),
                                  "phase_deg": float(np.degrees(np.angle(v)))}
                                 for name, v in zip(self.output_names, m.shape, strict=True)],
                       "mac": None, "model_frequency_hz": None, "model_mode": None}
                      for m in self.modes],
            "model_compared": False}


@dataclass(frozen=True, eq=False)
class Campaign:
    """The result of :func:`identify_campaign`.

    Attributes
    ----------
    identification : Identification
        Estimate, peaks (or poles) and fits; with an exponential window, the fits' damping
        is the corrected one (before the window).
    sources : tuple of str or None
        Each record's file (None for a record made in memory).
    excitation : {"v1", "v2", "both"}
        Which inputs drove the identification.
    reader_notes : tuple of str
        What the readers assumed (units, sample rate), once each.
    notes : tuple of str
        The preprocessing's notes: impact checks, the exponential window's correction, the
        inputs used (before the identification's own notes in :meth:`to_dict`).
    exponential_window : ExponentialWindow or None
        The exponential window applied.
    windowed_damping : tuple of float
        With an exponential window, each fit's damping on the windowed records [-].
    two_input : InputPeaks or None
        With both inputs excited, the peaks of each input's column.
    shapes : SensorShapes or None
        With several response channels, the mode shapes at the sensors.
    shape_notes : tuple of str
        Modes whose residues could not be fitted.
    """

    identification: Identification
    sources: tuple[str | None, ...]
    excitation: str = "v1"
    reader_notes: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    exponential_window: ExponentialWindow | None = field(default=None, repr=False)
    windowed_damping: tuple[float, ...] = ()
    two_input: InputPeaks | None = field(default=None, repr=False)
    shapes: SensorShapes | None = field(default=None, repr=False)
    shape_notes: tuple[str, ...] = ()

    def to_dataframe(self) -> pd.DataFrame:
        """One row per resonance (:meth:`Identification.to_dataframe`); with an exponential
        window, ``fit_damping_ratio_windowed`` too."""
        table = self.identification.to_dataframe()
        if self.exponential_window is not None and len(table):
            windowed = list(self.windowed_damping) + [math.nan] * len(table)
            table["fit_damping_ratio_windowed"] = windowed[:len(table)]
        return table

    def to_dict(self) -> dict[str, object]:
        """The JSON layout of ``flexarm identify --format json`` without the model (the
        CLI adds ``channels``, ``comparison`` and the MAC against the model)."""
        identification = self.identification
        payload = identification.to_dict()
        payload["records"] = [str(s) for s in self.sources]
        payload["n_averages"] = identification.estimate.n_averages
        payload["notes"] = [*self.reader_notes, *self.notes, *payload["notes"],
                            *self.shape_notes]
        if self.shapes is not None:
            payload["mode_shapes"] = self.shapes.to_dict()
        payload["input_name"] = identification.input_name
        if self.two_input is not None:
            payload["two_input"] = self.two_input.to_dict()
        window = self.exponential_window
        if window is not None:
            payload["exponential_window"] = {"tau_s": window.tau_s,
                                             "end_fraction": window.end_fraction,
                                             "start_sample": window.start}
            for fit, zeta in zip(payload["fit"], self.windowed_damping, strict=True):
                fit["damping_ratio_windowed"] = zeta if math.isfinite(zeta) else None
        return payload


def _name(log: Log) -> str:
    from pathlib import Path

    return "record" if log.source is None else Path(log.source).name


def excitation(logs: Sequence[Log]) -> tuple[str, list[str]]:
    """Which inputs of the records carry a signal, and the notes saying so.

    Parameters
    ----------
    logs : sequence of Log
        The records of one configuration.

    Returns
    -------
    str
        ``"v1"`` (one input, or ``voltage2_v`` all zero), ``"v2"`` (``voltage_v`` all zero:
        the single-input path on ``voltage2_v``) or ``"both"``.
    list of str
        Notes on an input found all zero.

    Raises
    ------
    IdentificationError
        Two identical inputs, or a header ``excite`` line naming an input that is all zero.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from flexarm.identify.records import Log
    >>> u = np.random.default_rng(0).standard_normal(1000)
    >>> log = Log(pd.DataFrame({"time_s": np.arange(1000) / 100.0, "voltage_v": u,
    ...                         "voltage2_v": 0.0 * u, "tip_accel_m_s2": u}), 100.0)
    >>> excitation([log])
    ('v1', ['voltage2_v (v2) is all zero: one input, v1'])
    """
    second = [entry.voltage2_v for entry in logs]
    if any(v is None for v in second):
        return "v1", []
    for entry in logs:
        v1 = np.asarray(entry.input, dtype=float)
        v2 = np.asarray(entry.voltage2_v, dtype=float)
        if np.array_equal(v1, v2):
            raise IdentificationError(
                f"{entry.source}: voltage2_v (v2) is identical to voltage_v (v1): the two "
                "inputs cannot be told apart (the response is the sum of both paths); record "
                "independent inputs, or drop one column (--ignore-column)")
        excite = entry.metadata.get("excite")   # the header's excite line against the data
        silent = ("voltage2_v (v2)" if excite in ("elbow", "both") and not np.any(v2) else
                  "voltage_v (v1)" if excite in ("shoulder", "both") and not np.any(v1)
                  else None)
        if silent is not None:
            raise IdentificationError(f"{entry.source}: header excite: {excite}, but {silent} "
                                      "is all zero; the header and the record disagree")
    if all(not np.any(np.asarray(v, dtype=float)) for v in second):
        return "v1", ["voltage2_v (v2) is all zero: one input, v1"]
    if all(not np.any(np.asarray(entry.input, dtype=float)) for entry in logs):
        return "v2", ["voltage_v (v1) is all zero: one input, v2 (voltage2_v); peaks and fit "
                      "are of tip acceleration / v2"]
    return "both", []


def check_same_configuration(logs: Sequence[Log]) -> None:
    """Refuse records that disagree in sample rate, channels or header elbow angle, in one
    line naming both files.

    Parameters
    ----------
    logs : sequence of Log
        Records meant to be averaged.

    Raises
    ------
    LogFormatError
        The first record that is not of the first one's configuration, and how.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from pathlib import Path
    >>> from flexarm.identify.records import Log
    >>> frame = pd.DataFrame({"time_s": np.arange(10) / 100.0, "voltage_v": np.ones(10),
    ...                       "tip_accel_m_s2": np.ones(10)})
    >>> a, b = (Log(frame, rate, source=Path(name)) for rate, name in ((100.0, "a.csv"),
    ...                                                                  (50.0, "b.csv")))
    >>> check_same_configuration([a, a])   # they agree: nothing
    >>> try:
    ...     check_same_configuration([a, b])
    ... except LogFormatError as exc:
    ...     print(str(exc).split("; ")[0])
    b.csv: not the configuration of a.csv: sample rate 50 Hz, a.csv 100 Hz
    """
    first = logs[0]
    for log in logs[1:]:
        if not math.isclose(log.sample_rate_hz, first.sample_rate_hz, rel_tol=1e-9):
            what = (f"sample rate {log.sample_rate_hz:.9g} Hz, {first.source} "
                    f"{first.sample_rate_hz:.9g} Hz")
        elif (log.input_name, log.output_name) != (first.input_name, first.output_name):
            what = (f"channels {log.input_name} -> {log.output_name}, {first.source} "
                    f"{first.input_name} -> {first.output_name}")
        elif list(log.channels) != list(first.channels):  # whichever record comes first
            what = (f"response channels {', '.join(log.channels) or 'none of its own'}, "
                    f"{first.source} {', '.join(first.channels) or 'none of its own'}")
        elif (log.voltage2_v is None) != (first.voltage2_v is None):
            count = {True: "one input", False: "two inputs"}
            what = (f"{count[log.voltage2_v is None]}, {first.source} "
                    f"{count[first.voltage2_v is None]}")
        elif (log.theta2_deg is None) != (first.theta2_deg is None) or (
                log.theta2_deg is not None
                and not math.isclose(log.theta2_deg, first.theta2_deg,
                                     rel_tol=0.0, abs_tol=1e-9)):
            what = (f"header elbow angle {log.theta2_deg} deg, {first.source} "
                    f"{first.theta2_deg} deg")
        else:
            continue
        raise LogFormatError(f"{log.source}: not the configuration of {first.source}: {what}; "
                             "averaged records must agree")


def _checked(notes: list[str], strict: bool, check, *args, **kwargs) -> None:
    """Run an impact check (``refuse=True``): its one-line message becomes a note, or with
    ``strict`` the refusal."""
    try:
        check(*args, refuse=True, **kwargs)
    except IdentificationError as exc:
        if strict:
            raise
        notes.append(str(exc))


def impact_records(logs: Sequence[Log], impact: ImpactTest
                   ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str],
                              ExponentialWindow | None]:
    """The records of an impact test: each log, or each hit of it (``impact.trigger``),
    checked for a double hit and clipping, with the force or exponential window applied.

    Parameters
    ----------
    logs : sequence of Log
        Hammer records of one configuration (input ``voltage_v``: the force).
    impact : ImpactTest
        Trigger, window and strictness.

    Returns
    -------
    list of (u, y)
        The prepared records, all cut to the shortest.
    list of str
        Notes: records cut, double hits and clipping (without ``strict``).
    ExponentialWindow or None
        The exponential window applied (None without one).

    Raises
    ------
    IdentificationError
        A record without a complete hit at the trigger; with ``strict``, a double hit or a
        clipped channel.

    Examples
    --------
    >>> from flexarm.identify.records import read_measurement
    >>> hammer = read_measurement("data/impact_test_1.tsv", columns={
    ...     "time_s": "X_Value", "voltage_v": "Force (N)",
    ...     "tip_accel_m_s2": "Acceleration (m/s^2)"})      # doctest: +SKIP
    >>> records, notes, window = impact_records([hammer], ImpactTest(window="exponential"))
    ... # doctest: +SKIP
    >>> round(window.tau_s, 4), notes                        # doctest: +SKIP
    (0.2171, [])
    """
    from flexarm.identify.impact import (
        check_clipping,
        check_double_hit,
        exponential_window,
        force_window,
        split_hits,
    )

    pieces: list[tuple[str, Log, np.ndarray, np.ndarray]] = []
    notes: list[str] = []
    for log in logs:
        u = np.asarray(log.input, dtype=float)
        y = np.asarray(log.tip_accel_m_s2, dtype=float)
        if impact.trigger is None:
            pieces.append((_name(log), log, u, y))
            continue
        hits = split_hits(u, log.sample_rate_hz, level=impact.trigger,
                          pretrigger_samples=impact.pre_trigger)
        if hits.n_hits == 0:
            raise IdentificationError(f"{log.source}: no complete hit at trigger="
                                      f"{impact.trigger:g} with pre_trigger="
                                      f"{impact.pre_trigger} ({len(hits.dropped)} too near "
                                      "the record's ends)")
        pieces += [(f"{_name(log)} hit {k + 1}", log, hits.segment(k, u), hits.segment(k, y))
                   for k in range(hits.n_hits)]
    length = min(u.size for _, _, u, _ in pieces)
    if any(u.size > length for _, _, u, _ in pieces):
        notes.append(f"records cut to the shortest, {length} samples, for the common fit")
    records, window = [], None
    for name, log, u, y in pieces:
        u, y = u[:length], y[:length]
        rate = log.sample_rate_hz
        _checked(notes, impact.strict, check_double_hit, u, rate, name=name)
        _checked(notes, impact.strict, check_clipping, u, name=name, channel=log.input_name)
        _checked(notes, impact.strict, check_clipping, y, name=name, channel=log.output_name)
        if impact.window == "force":
            u = force_window(u, rate).apply(u)
        elif impact.window == "exponential":
            start = impact.pre_trigger if impact.trigger is not None else 0
            window = exponential_window(length, rate, start=start)
            u, y = window.apply(u), window.apply(y)
        records.append((u, y))
    return records, notes, window


def corrected_damping(identification: Identification, window: ExponentialWindow
                      ) -> tuple[Identification, list[str], list[float]]:
    """The fits' damping before the exponential window.

    Each fit's damping and interval ends are shifted by the window's exact shift of the
    pole's real part (:meth:`~flexarm.identify.impact.ExponentialWindow.corrected_damping`).

    Parameters
    ----------
    identification : Identification
        Identified on the windowed records.
    window : ExponentialWindow
        The window applied.

    Returns
    -------
    Identification
        With corrected fits (a fit without a usable frequency or damping left as it is).
    list of str
        A note per corrected mode.
    list of float
        Each fit's damping on the windowed records [-].

    Examples
    --------
    >>> from flexarm.identify.impact import exponential_window
    >>> window = exponential_window(25600, 25600.0)     # 1 s, 1 % left at its end
    >>> round(window.corrected_damping(0.002, 850.0), 5)   # 0.002 windowed
    0.00114
    """
    fits, notes, windowed = [], [], []
    for fit in identification.fits:
        zeta, f_n = fit.damping_ratio, fit.frequency_hz
        windowed.append(zeta)
        if not (math.isfinite(zeta) and math.isfinite(f_n) and 0 <= zeta < 1 and f_n > 0):
            fits.append(fit)
            continue
        low, high = (window.corrected_damping(min(max(z, 0.0), 1 - 1e-12), f_n)
                     if math.isfinite(z) else z for z in fit.ci95_damping)
        corrected = window.corrected_damping(zeta, f_n)
        fits.append(dataclasses.replace(fit, damping_ratio=corrected, ci95_damping=(low, high)))
        notes.append(
            f"exponential window (tau = {window.tau_s:.6g} s, {100 * window.end_fraction:g} % "
            f"at the record's end) added {window.added_damping(f_n):.4g} damping at "
            f"{f_n:.6g} Hz: zeta {zeta:.4g} on the windowed records, {corrected:.4g} corrected")
    return dataclasses.replace(identification, fits=fits), notes, windowed


def input_peaks(identification: Identification, n_peaks: int, *,
                band: tuple[float, float] | None = None,
                exclude: Sequence[tuple[float, float]] = (),
                min_coherence: float | None = None, prominence: float = 0.02,
                select: str | None = None) -> InputPeaks:
    """The peaks of each input's column of a two-input identification's 2-input H1.

    The rule is the one the identification's own peaks follow
    (:func:`~flexarm.identify.peaks.search_peaks`), on :math:`|H_{1j}|` of input j with the
    multiple coherence as the coherence of every bin.

    Parameters
    ----------
    identification : Identification
        Of :func:`~flexarm.identify.pipeline.identify_two_inputs` (``frf_matrix`` set).
    n_peaks, exclude, min_coherence, prominence, select
        See :func:`~flexarm.identify.peaks.pick_peaks`.
    band : (float, float), optional
        Band searched [Hz]; default the identification's.

    Returns
    -------
    InputPeaks

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from flexarm.identify import identify_two_inputs
    >>> rng = np.random.default_rng(4)
    >>> u1, u2 = rng.standard_normal((2, 40_000))
    >>> z = np.exp(2 * np.pi * 5.0 * (-0.02 + 1j * np.sqrt(1 - 0.02**2)) / 100.0)
    >>> a = [1.0, -2 * z.real, abs(z) ** 2]
    >>> y = signal.lfilter([1.0, -2.0, 1.0], a, u1) - 0.5 * signal.lfilter([1.0, 0, -1.0], a, u2)
    >>> both = identify_two_inputs([(u1, u2, y)], 100.0, n_peaks=1, band=(1.0, 20.0))
    >>> found = input_peaks(both, 1, select="prominent")
    >>> [(name, round(p[0].frequency_hz, 1)) for name, p in found.peaks]
    [('v1', 5.0), ('v2', 5.0)]
    """
    from flexarm.identify.peaks import search_peaks

    matrix = identification.frf_matrix
    if matrix is None or matrix.frf.shape[2] != 2:
        raise IdentificationError("input peaks need a two-input identification "
                                  "(identify_two_inputs)")
    band = identification.band_hz if band is None else band
    found = []
    for j, name in enumerate(("v1", "v2")):
        # one input's column of the 2-input H1 (its spectra belong to both inputs: left out,
        # so the peaks are read from |H_1j| itself)
        column = dataclasses.replace(matrix, frf=matrix.frf[:, :, j:j + 1], guu=None,
                                     guy=None)
        found.append((name, search_peaks(column, n_peaks, band=band, exclude=exclude,
                                         min_coherence=min_coherence, prominence=prominence,
                                         select=select).peaks))
    return InputPeaks(matrix=matrix, band_hz=(float(band[0]), float(band[1])),
                      peaks=tuple(found))


def _shape_bands(f_n: list[float], top_hz: float) -> list[tuple[float, float]]:
    """A band around each fitted frequency for its residues: from the geometric mean with
    the mode below (half the frequency for the lowest) to that with the mode above (twice
    the frequency, at most ``top_hz``, for the highest)."""
    bands = []
    for k, f in enumerate(f_n):
        lo = math.sqrt(f * f_n[k - 1]) if k > 0 else 0.5 * f
        hi = math.sqrt(f * f_n[k + 1]) if k + 1 < len(f_n) else min(2.0 * f, top_hz)
        bands.append((lo, hi))
    return bands


def _pole(fit: ModalFitResult) -> complex:
    """The fit's continuous pole with positive imaginary part [rad/s]."""
    wn = 2 * math.pi * fit.frequency_hz
    zeta = fit.damping_ratio
    return complex(-zeta * wn, wn * math.sqrt(max(1 - zeta ** 2, 0.0)))


def sensor_shapes(identification: Identification, inputs: Sequence[ArrayLike],
                  responses: Sequence[ArrayLike], sample_rate_hz: float, *,
                  output_names: Sequence[str], resolution_hz: float | None = None,
                  window: str = "hann") -> tuple[SensorShapes, list[str]]:
    """The mode shapes at the sensors of the identification's fitted modes.

    The FRF matrix of all response channels (averaged over the records) and, for each fitted
    mode, the residue at every channel of the fit's pole (common to the channels,
    :func:`~flexarm.identify.lscf.fit_mode_shapes` with ``poles``) in a band around it.

    Parameters
    ----------
    identification : Identification
        Its fits give the poles.
    inputs : sequence of array_like, each (n,) or (n, 2)
        Each record's input(s) [input unit].
    responses : sequence of array_like, each (n, n_outputs)
        Each record's response channels [output unit].
    sample_rate_hz : float
        Sample rate [Hz].
    output_names : sequence of str
        The response channels' names.
    resolution_hz : float, optional
        Requested bin width of the FRF matrix [Hz].
    window : str, optional
        Segment window.

    Returns
    -------
    SensorShapes
    list of str
        A note per mode whose residues could not be fitted.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from flexarm.identify import identify
    >>> rng = np.random.default_rng(2)
    >>> u = rng.standard_normal(40_000)
    >>> z = np.exp(2 * np.pi * 5.0 * (-0.02 + 1j * np.sqrt(1 - 0.02**2)) / 100.0)
    >>> x = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    >>> result = identify(u, x, 100.0, n_peaks=1, band=(1.0, 20.0))
    >>> shapes, notes = sensor_shapes(result, [u], [np.column_stack([x, -0.5 * x])], 100.0,
    ...                               output_names=["a", "b"])
    >>> shapes.modes[0].shape.real.round(3), notes
    (array([ 0.894, -0.447]), [])
    """
    from flexarm.identify.lscf import fit_mode_shapes
    from flexarm.identify.spectra import frf_matrix, frf_matrix_records

    matrix = frf_matrix_records([frf_matrix(u, y, sample_rate_hz, resolution_hz=resolution_hz,
                                            window=window)
                                 for u, y in zip(inputs, responses, strict=True)])
    fits = [(k, fit) for k, fit in enumerate(identification.fits, start=1)
            if math.isfinite(fit.frequency_hz) and math.isfinite(fit.damping_ratio)
            and fit.frequency_hz > 0 and 0 <= fit.damping_ratio < 1]
    bands = _shape_bands([fit.frequency_hz for _, fit in fits],
                         float(matrix.frequency_hz[-1]))
    modes, notes = [], []
    for (k, fit), band in zip(fits, bands, strict=True):
        try:
            found = fit_mode_shapes(matrix, band=band, poles=[_pole(fit)])
        except IdentificationError as exc:
            notes.append(f"mode {k} ({fit.frequency_hz:.6g} Hz): no shape ({exc})")
            continue
        modes.append(SensorShape(mode=k, fit=fit, band_hz=band, shape=found.mode_shape[0],
                                 residues=found.residues[0]))
    return SensorShapes(output_names=tuple(output_names), matrix=matrix,
                        modes=tuple(modes)), notes


def _refuse_combinations(first: Log, *, several: bool, excited: str | None, impact: bool,
                         method: str, estimator: str, n_records: int) -> None:
    """The combinations of records and options the pipeline has no path for (``excited``
    None: before the inputs are known, the response channels alone)."""
    if several and (impact or method in ("lscf", "ssi")):
        raise ParameterError(f"{first.source}: several response channels take the default "
                             "method='peaks' without an impact window or trigger")
    if excited is None:
        return
    if excited != "v1" and (impact or method in ("lscf", "ssi")):
        raise ParameterError(f"{first.source}: a log excited on v2 takes the default "
                             "method='peaks' without an impact window or trigger")
    if excited == "both" and estimator != "H1":
        raise ParameterError(f"{first.source}: a log excited on both inputs takes "
                             "estimator='H1' (the 2-input H1; H2 has no two-input form here)")
    if method in ("lscf", "ssi") and (n_records > 1 or impact):
        raise ParameterError(f"method={method!r}: takes one record without an impact "
                             "window or trigger (use the default method='peaks' for several "
                             "records)")


def identify_campaign(records: Sequence[Log], *, resolution_hz: float | None = None,
                      n_peaks: int = 3, band: tuple[float, float] | None = None,
                      exclude: Sequence[tuple[float, float]] = (), estimator: str = "H1",
                      window: str = "hann", min_coherence: float | None = None,
                      prominence: float = 0.02, select: str | None = None,
                      anti_alias_hz: float | None = None, impact: ImpactTest | None = None,
                      responses: Mapping[str, ArrayLike] | Sequence[ArrayLike] | None = None,
                      output_names: Sequence[str] | None = None,
                      input_name: str | None = None, output_name: str | None = None,
                      method: str | LSCFOptions | SSIOptions = "peaks") -> Campaign:
    """Identify the records of one configuration: preprocessing, FRF, peaks or poles, fit,
    mode shapes at the sensors.

    What ``flexarm identify RECORD...`` runs on time records (the command adds the reading
    of files, the channels' units and the comparison with the arm model).

    Parameters
    ----------
    records : sequence of Log
        Records of one configuration (one sample rate, the same channels): logs read from
        files (:func:`flexarm.identify.records.read_measurement`) or made from arrays
        (``Log(pandas.DataFrame({"time_s": t, "voltage_v": u, "tip_accel_m_s2": y}),
        sample_rate_hz)``). Input ``voltage_v`` (and ``voltage2_v``), output
        ``tip_accel_m_s2``.
    resolution_hz : float, optional
        Requested Welch bin width [Hz] (default: derived from the record).
    n_peaks : int, optional
        Number of resonances reported.
    band, exclude, estimator, min_coherence, prominence, select
        See :func:`~flexarm.identify.pipeline.identify`.
    window : str, optional
        Segment window (``scipy.signal.get_window`` name); boxcar with an impact window.
    anti_alias_hz : float, optional
        Anti-alias corner [Hz]; default the first record's header (``anti_alias`` line).
    impact : ImpactTest, optional
        Hammer-record preprocessing (trigger, force or exponential window, strictness).
    responses : sequence or mapping of array_like (n, n_outputs), optional
        Each record's response channels in physical units (a mapping: by ``str(source)``);
        default: the records' own channels (``Log.channels``) as read. With more than one
        channel, the mode shapes at the sensors are added.
    output_names : sequence of str, optional
        Names of the response channels (default: the records' channel names).
    input_name, output_name : str, optional
        Names of the input and the output stated in the results and exports (default the
        records' column names).
    method : {"peaks", "lscf", "ssi"}, LSCFOptions or SSIOptions, optional
        Start the fit at peaks, or at the poles of a p-LSCF or SSI stabilisation diagram
        (one record, no impact preprocessing, one response channel, one input); the options
        of a diagram as :class:`~flexarm.identify.pipeline.LSCFOptions` or
        :class:`~flexarm.identify.pipeline.SSIOptions`.

    Returns
    -------
    Campaign

    Raises
    ------
    ParameterError
        A combination without a path (several channels, v2 or two inputs with an impact
        test or a diagram; two inputs with H2; a diagram on several records).
    IdentificationError
        What the preprocessing and the identification refuse.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from scipy import signal
    >>> from flexarm.identify.records import Log
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(40_000)
    >>> z = np.exp(2 * np.pi * 5.0 * (-0.02 + 1j * np.sqrt(1 - 0.02**2)) / 100.0)
    >>> y = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    >>> log = Log(pd.DataFrame({"time_s": np.arange(u.size) / 100.0, "voltage_v": u,
    ...                         "tip_accel_m_s2": y}), 100.0)
    >>> result = identify_campaign([log], n_peaks=1, band=(1.0, 20.0))
    >>> round(result.identification.fits[0].frequency_hz, 2), result.excitation
    (5.0, 'v1')
    """
    records = list(records)
    if not records:
        raise IdentificationError("no record given")
    check_same_configuration(records)
    first = records[0]
    if responses is None and first.channels:
        responses = [np.column_stack([entry.channels[name] for name in first.channels])
                     for entry in records]
    if isinstance(responses, Mapping):
        responses = [responses[str(entry.source)] for entry in records]
    if output_names is None:
        output_names = list(first.channels)
    several = responses is not None and len(output_names) > 1
    preparing = impact is not None and (impact.window is not None or impact.trigger is not None)
    method_name = ("lscf" if isinstance(method, LSCFOptions)
                   else "ssi" if isinstance(method, SSIOptions) else method)
    checks = dict(several=several, impact=preparing, method=method_name, estimator=estimator,
                  n_records=len(records))
    _refuse_combinations(first, excited=None, **checks)
    excited, input_notes = excitation(records)
    _refuse_combinations(first, excited=excited, **checks)
    input_name = first.input_name if input_name is None else input_name
    output_name = first.output_name if output_name is None else output_name
    reader_notes = tuple(dict.fromkeys(note for entry in records for note in entry.notes))
    segment_window = "boxcar" if preparing and impact.window is not None else window
    if preparing:
        pairs, impact_notes, exp_window = impact_records(records, impact)
    else:
        pairs = [(entry.input if excited != "v2" else entry.voltage2_v,
                  entry.tip_accel_m_s2) for entry in records]
        impact_notes, exp_window = [], None
    names = [_name(entry) for entry in records]
    source = (str(first.source) if len(records) == 1
              else f"{names[0]} and {plural(len(records) - 1, 'more record')}")
    anti_alias = (anti_alias_hz if anti_alias_hz is not None
                  else anti_alias_from_metadata(first.metadata))
    peak_rule = dict(min_coherence=min_coherence, select=select, prominence=prominence)
    carried = dict(output_name=output_name, source=source,
                   theta2_deg=first.theta2_deg)
    try:  # the identification's refusals name the record and how its rate was found
        if method_name in ("lscf", "ssi"):
            identification = identify_log(
                first, resolution_hz=resolution_hz, n_peaks=n_peaks, band=band, exclude=exclude,
                estimator=estimator, window=window, anti_alias_hz=anti_alias_hz, method=method)
        elif excited == "both":
            identification = identify_two_inputs(
                [(entry.voltage_v, entry.voltage2_v, entry.tip_accel_m_s2) for entry in records],
                first.sample_rate_hz, resolution_hz=resolution_hz, n_peaks=n_peaks, band=band,
                exclude=exclude, window=segment_window, anti_alias_hz=anti_alias,
                input_names=(input_name, "voltage2_v"), **peak_rule, **carried)
        else:
            identification = identify_records(
                pairs, first.sample_rate_hz, resolution_hz=resolution_hz, n_peaks=n_peaks,
                band=band, exclude=exclude, estimator=estimator, window=segment_window,
                anti_alias_hz=anti_alias,
                input_name="voltage2_v" if excited == "v2" else input_name, **peak_rule, **carried)
    except IdentificationError as exc:
        where = (str(first.source) if len(records) == 1
                 else f"{names[0]} (and {len(records) - 1} more)")
        raise IdentificationError(f"{where}: {exc} ({first.sample_rate_note})") from None
    window_notes: list[str] = []
    windowed: list[float] = []
    if exp_window is not None:
        identification, window_notes, windowed = corrected_damping(identification, exp_window)
    two_input = None
    if excited == "both":
        two_input = input_peaks(identification, n_peaks, band=band, exclude=exclude,
                                **peak_rule)
    shapes, shape_notes = None, []
    if several:
        inputs = [np.column_stack([entry.voltage_v, entry.voltage2_v]) if excited == "both"
                  else entry.voltage2_v if excited == "v2" else entry.input
                  for entry in records]
        shapes, shape_notes = sensor_shapes(identification, inputs, responses,
                                            first.sample_rate_hz, output_names=output_names,
                                            resolution_hz=resolution_hz, window=segment_window)
    return Campaign(identification=identification,
                    sources=tuple(None if e.source is None else str(e.source) for e in records),
                    excitation=excited, reader_notes=reader_notes,
                    notes=(*impact_notes, *window_notes, *input_notes),
                    exponential_window=exp_window, windowed_damping=tuple(windowed),
                    two_input=two_input, shapes=shapes, shape_notes=tuple(shape_notes))
