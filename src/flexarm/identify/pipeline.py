"""The pipeline: FRF estimate, peaks and modal fit of a record (arrays) or of a log."""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError
from flexarm.formatting import finite_json, plural
from flexarm.identify.modalfit import (
    ModalFitResult,
    fit_modes,
    fit_notes,
    lowest_fit_frequency_hz,
)
from flexarm.identify.peaks import _MAIN_LOBE_BINS, PassedOver, Peak, search_peaks
from flexarm.identify.spectra import (
    FRF,
    RecordSpectrum,
    default_band,
    default_nperseg,
    frf_estimate_records,
    frf_matrix,
    frf_matrix_records,
    record_spectra,
    zero_coherence_level,
)

pd = lazy_module("pandas")

# A positive frequency in Hz inside a phrase ("butterworth order 8 at 40 Hz"); not "-3 Hz".
_HZ = re.compile(r"(?<![-+.0-9])([0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?)\s*Hz\b")

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from flexarm.identify.records import Log
    from flexarm.identify.stabilisation import LSCFResult

METHODS = ("peaks", "lscf", "ssi")
LSCF_WEIGHTS = ("auto", "coherence", "unit")
# Fewer Welch averages than this: the coherence is too uncertain to weight by (the hammer
# record, 5 segments, loses its 851 Hz pole with coherence weights; docs/identification.md).
_COHERENCE_WEIGHT_MIN_SEGMENTS = 10
#: The p-LSCF diagram's FRFs (:class:`LSCFOptions`): chosen by the averages, the Welch
#: estimate, the whole-record ratio.
LSCF_DIAGRAMS = ("auto", "welch", "record")
#: The diagram is fitted on the band widened by this fraction of its width at each end
#: (the lower end at least at half the band's lower edge), and reports the poles inside it.
_DIAGRAM_MARGIN = 0.125
_MAX_DEFAULT_ORDER = 40
# With model frequencies, a model mode no cluster matches is selected if the diagram's poles
# in its interval carry the FRF: their own term peaks at >= 1 |H|
# (flexarm.identify.stabilisation.select_poles,
# model_support; measured on the virtual logs, docs/identification.md section 10)
_MODEL_SUPPORT = 1.0

__all__ = ["Identification", "LSCFOptions", "SSIOptions", "anti_alias_from_metadata",
           "identify", "identify_log", "identify_records", "identify_two_inputs"]

# --- one call from a log --------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify_log`: the estimate, the picked peaks and the fits.

    ``notes`` says what fell short (fewer peaks than asked for); ``spectrum`` is the record
    spectrum the fits were made on (None without a fit); ``band_hz``, ``n_peaks_requested``
    and ``coherence_floor`` are the band searched [Hz], the number of peaks asked for and
    the coherence below which a peak was ignored [-] (for the notes of
    :func:`flexarm.compare.compare_identification`). ``method`` is how the fits were
    started: ``"peaks"`` (picked on |H1|) or ``"lscf"``, in which case ``lscf`` holds the
    stabilisation diagram and the selected poles and ``peaks`` are the starts made from them
    (:func:`flexarm.identify.stabilisation.fit_start`). ``passed_over`` are the maxima that
    qualified on prominence but were not reported, with the reason (coherence floor, rank), and
    ``skipped`` the peaks below the lowest frequency the modal fit supports on the record
    (:func:`flexarm.identify.modalfit.lowest_fit_frequency_hz`). ``frf_matrix`` is the
    2-input H1 of a two-input record (:func:`identify_two_inputs`; ``estimate`` is then its
    column of the first input with the multiple coherence), None otherwise. ``theta2_deg``
    is the record's elbow angle [deg] (a log header's ``elbow_angle_deg``), None if unknown.
    The resonances are numbered from 1 in :meth:`to_dataframe`, the JSON and the CSV (mode
    ``k`` is ``peaks[k - 1]`` and ``fits[k - 1]``).
    """

    estimate: FRF
    peaks: list[Peak]
    fits: list[ModalFitResult]
    source: str | None = None
    theta2_deg: float | None = None
    input_name: str = "voltage_v"
    output_name: str = "tip_accel_m_s2"
    notes: tuple[str, ...] = ()
    spectrum: RecordSpectrum | None = field(default=None, repr=False)
    band_hz: tuple[float, float] | None = None
    n_peaks_requested: int | None = None
    coherence_floor: float | None = None
    method: str = "peaks"
    lscf: LSCFResult | None = field(default=None, repr=False)
    passed_over: tuple[PassedOver, ...] = ()
    skipped: tuple[Peak, ...] = ()
    frf_matrix: FRF | None = field(default=None, repr=False)

    def plot(self, ax: Axes | None = None) -> Axes:
        """|H| with the fitted modes' curve overlaid and each mode's 95 % interval.

        See :func:`flexarm.identify.figures.identification_axes`; the file figure of
        ``flexarm identify --plot`` (with phase and coherence) is
        :func:`flexarm.identify.figures.plot_identification`.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; default a new ``matplotlib.figure.Figure``'s.

        Returns
        -------
        matplotlib.axes.Axes
            ``ax`` (or new axes) with the magnitude: the phase and the coherence are in the
            file figure.
        """
        from flexarm.identify.figures import identification_axes

        return identification_axes(self, ax)

    def to_dataframe(self) -> pd.DataFrame:
        """One row per resonance: its number ``mode`` (from 1, by frequency), the peak
        (``peak_*``) and its fit (``fit_*``, empty without a fit).

        Returns
        -------
        pandas.DataFrame

        Examples
        --------
        >>> import numpy as np
        >>> u = np.random.default_rng(0).standard_normal(8192)
        >>> y = np.convolve(u, [1.0, -1.8, 0.95], "same")
        >>> result = identify(u, y, 100.0, n_peaks=1, fit=False, band=(1.0, 40.0))
        >>> result.to_dataframe().columns.tolist()[:3]
        ['mode', 'peak_frequency_hz', 'peak_magnitude']
        """
        rows = []
        for i, peak in enumerate(self.peaks):
            row = {"mode": i + 1,
                   "peak_frequency_hz": peak.frequency_hz, "peak_magnitude": peak.magnitude,
                   "peak_coherence": peak.coherence, "peak_resolution_hz": peak.resolution_hz,
                   "picked_on": peak.picked_on}
            if i < len(self.fits):
                fit = self.fits[i].to_dataframe().iloc[0].to_dict()
                row.update({f"fit_{key}": value for key, value in fit.items()
                            if key != "peak_frequency_hz"})
            rows.append(row)
        return pd.DataFrame(rows)

    def to_dict(self) -> dict[str, object]:
        """The JSON layout of ``flexarm identify --format json``.

        A number that is not finite (an FRF magnitude beyond the float range, an interval
        that could not be formed) is given as None (JSON null), and a note says which.
        """
        clean, bad = finite_json(self._raw_dict())
        notes = list(self.notes)
        notes += fit_notes(self.fits)
        if bad:
            notes.append(f"not a finite number, given as null: {', '.join(bad)}")
        clean["notes"] = notes
        return clean

    def _raw_dict(self) -> dict[str, object]:
        est = self.estimate
        return {
            "source": self.source,
            "estimator": est.estimator,
            "sample_rate_hz": est.sample_rate_hz,
            "requested_resolution_hz": est.requested_resolution_hz,
            "resolution_hz": est.resolution_hz,
            "nperseg": est.nperseg,
            "n_averages": est.n_averages,
            "n_records": est.n_records,
            "theta2_deg": self.theta2_deg,
            "peaks": [{"frequency_hz": p.frequency_hz, "magnitude": p.magnitude,
                       "coherence": p.coherence, "resolution_hz": p.resolution_hz,
                       "picked_on": p.picked_on}
                      for p in self.peaks],
            "fit": [{"mode": k, "frequency_hz": f.frequency_hz,
                     "damping_ratio": f.damping_ratio,
                     "frequency_std_hz": f.frequency_std_hz,
                     "damping_ratio_std": f.damping_ratio_std,
                     "ci95_hz": list(f.ci95_hz), "ci95_damping": list(f.ci95_damping),
                     "ci_method": f.ci_method, "at_bound": f.at_bound,
                     "band_hz": list(f.band_hz),
                     "fit_resolution_hz": f.resolution_hz}
                    for k, f in enumerate(self.fits, start=1)],
            "method": self.method,
            "passed_over": [{"frequency_hz": p.frequency_hz, "coherence": p.coherence,
                             "prominence": p.prominence, "reason": p.reason}
                            for p in self.passed_over],
            "skipped_peaks": [{"frequency_hz": p.frequency_hz, "coherence": p.coherence,
                               "reason": "below the lowest frequency the modal fit supports"}
                              for p in self.skipped],
            **({} if self.lscf is None else {self.method: _lscf_dict(self.lscf)}),
        }


def _lscf_dict(result: LSCFResult) -> dict[str, object]:
    """The diagram's summary and its selected poles (model modes numbered from 1)."""
    d = result.diagram
    expected = result.expected_hz

    def model(mode: int | None) -> dict[str, object]:
        if mode is None or expected is None:
            return {"model_mode": None, "model_frequency_hz": None}
        return {"model_mode": mode, "model_frequency_hz": float(expected[mode - 1, 0])}

    return {
        "orders": [int(n) for n in d.orders], "band_hz": list(d.band),
        "n_poles": int(d.order.size), "f_tol": d.f_tol, "f_tol_hz": d.f_tol_hz,
        "zeta_tol": d.zeta_tol,
        "selected_poles": [{"frequency_hz": p.frequency_hz, "damping_ratio": p.damping_ratio,
                            "n_stable_orders": p.n_stable_orders, "n_orders": p.n_orders,
                            "frequency_std_hz": p.frequency_std_hz,
                            "damping_ratio_std": p.damping_ratio_std, "support": p.support,
                            **model(p.model_mode)}
                           for p in result.poles],
        "model_modes_not_selected": [model(j) for j in result.not_found],
    }


def anti_alias_from_metadata(metadata: Mapping[str, object]) -> float | None:
    """The anti-alias corner [Hz] stated by a log header's ``anti_alias`` line, or None.

    The line may be a number (Hz) or a phrase ending in a frequency, as the simulator writes
    it (``butterworth order 8 at 40 Hz``).

    Parameters
    ----------
    metadata : mapping
        The header's ``key: value`` pairs (``Log.metadata``).

    Returns
    -------
    float or None
        The corner [Hz]; None when the header states none.

    Raises
    ------
    IdentificationError
        An ``anti_alias`` line that names no positive frequency.

    Examples
    --------
    >>> anti_alias_from_metadata({"anti_alias": "butterworth order 8 at 40 Hz"})
    40.0
    >>> anti_alias_from_metadata({"anti_alias": 1250}), anti_alias_from_metadata({})
    (1250.0, None)
    """
    value = metadata.get("anti_alias")
    if value is None:
        return None
    if isinstance(value, int | float) and not isinstance(value, bool):
        corner = float(value)
    else:
        found = _HZ.findall(str(value))
        corner = float(found[-1]) if found else math.nan
    if not (math.isfinite(corner) and corner > 0):
        raise IdentificationError(f"header anti_alias {value!r}: expected a frequency in Hz "
                                  "(e.g. 40 or 'butterworth order 8 at 40 Hz')")
    return corner


@dataclass(frozen=True)
class LSCFOptions:
    """The options of :func:`identify` with the p-LSCF stabilisation diagram.

    ``identify(..., method=LSCFOptions(...))``; ``method="lscf"`` is ``LSCFOptions()``.

    Attributes
    ----------
    orders : sequence of int, optional
        Model orders of the diagram. Default: 2, 4, ... up to the highest even order whose
        unknowns ``2 (n + 1)`` are at most half the ``2 n_bins`` real equations of the band,
        and at most 40 (``diagram="record"``: 2-60).
    weights : {"auto", "coherence", "unit"}, optional
        Equation weights of the estimator: the inverse standard deviation of H1 from the
        coherence (:func:`flexarm.identify.lscf.coherence_weights`; best on the
        noise-excited logs), unit weights (best on the 5-average hammer record), or
        ``"auto"``: coherence with at least 10 Welch averages, else unit. A note says which
        was used.
    max_damping_ratio : float, optional
        Diagram poles at or above this damping ratio are dropped [-] (0.5: a mode seen
        through leakage a few bins above 0 Hz has a large apparent damping at low orders).
    model_hz : array_like, shape (n_modes,) or (n_modes, 3), optional
        Model frequencies [Hz] (the closed-loop or exact model's), with
        ``(centre, low, high)`` rows or centres alone (interval one estimate bin either
        side). Each selected pole in an interval is matched to that mode. A model mode no
        cluster of the diagram matches is selected with the model's support when the
        diagram's poles in its interval carry the FRF (``model_support``; a note says so);
        one still not selected gets a note.
    model_support : float or None, optional
        With ``model_hz``: the least peak of such a pole's own term, as a fraction of the
        measured ``|H|`` at its frequency, for it to be selected with the model's support
        (:func:`flexarm.identify.lscf.select_poles`); default 1 (the pole carries the FRF
        there: measured on the virtual logs, docs/identification.md section 10). ``None``:
        only the data's clusters are selected, whatever the model predicts.
    seed_from_model : bool, optional
        Also start a fit at the model frequency of each such mode (never done silently: the
        note says so). Default False: only what the diagram selected is fitted.
    diagram : {"auto", "welch", "record"}, optional
        The FRF the diagram is built on: the Welch estimate, or the whole-record ratio
        ``Y_k / U_k`` with weights ``|U_k|`` (the equation error ``A Y - B U``,
        leakage-free), orders 2-60, stability ``f_tol`` 0.02 and a cluster cut of 0.03
        (``weights`` is then unused). ``"auto"`` (default): the whole record when the Welch
        estimate averages at least 10 segments (a long noise-excited record, whose modes
        may be narrower than a Welch bin), the Welch estimate below (a few hammer hits);
        measured on finite-element rig logs and the hammer hits, docs/identification.md
        section 12. A note says which. Either way the diagram is fitted on the band widened
        by an eighth of its width at each end, and only the poles it selects inside the
        band are reported (a rational fit puts poles at a band's edges for the modes
        outside it; those fall in the margins, noted).

    Examples
    --------
    >>> LSCFOptions(orders=range(2, 21, 2), weights="unit").weights
    'unit'
    """

    orders: Sequence[int] | None = None
    weights: str = "auto"
    max_damping_ratio: float = 0.5
    model_hz: ArrayLike | None = None
    model_support: float | None = _MODEL_SUPPORT
    seed_from_model: bool = False
    diagram: str = "auto"

    def __post_init__(self) -> None:
        if self.weights not in LSCF_WEIGHTS:
            raise IdentificationError(f"lscf weights {self.weights!r} is not one of "
                                      f"{', '.join(LSCF_WEIGHTS)}")
        if self.diagram not in LSCF_DIAGRAMS:
            raise IdentificationError(f"lscf diagram {self.diagram!r} is not one of "
                                      f"{', '.join(LSCF_DIAGRAMS)}")


@dataclass(frozen=True)
class SSIOptions:
    """The options of :func:`identify` with the input-output subspace diagram.

    ``identify(..., method=SSIOptions(...))``; ``method="ssi"`` is ``SSIOptions()``.

    Attributes
    ----------
    orders : sequence of int, optional
        State dimensions of the diagram; default 2, 4, ... 80
        (:func:`flexarm.identify.ssi.ssi_diagram`).
    block_rows : int, optional
        Block rows of the Hankel matrices; default the highest order, at least 40.
    max_damping_ratio : float, optional
        Diagram poles at or above this damping ratio are dropped [-].

    Examples
    --------
    >>> SSIOptions(orders=range(2, 41, 2)).block_rows is None
    True
    """

    orders: Sequence[int] | None = None
    block_rows: int | None = None
    max_damping_ratio: float = 0.5


def _options(method: str | LSCFOptions | SSIOptions) -> LSCFOptions | SSIOptions | None:
    """The options of ``method`` (None for the peaks), or a one-line refusal."""
    if isinstance(method, LSCFOptions | SSIOptions):
        return method
    if method not in METHODS:
        raise IdentificationError(f"method {method!r} is not one of {', '.join(METHODS)}, "
                                  "LSCFOptions, SSIOptions")
    return {"peaks": None, "lscf": LSCFOptions(), "ssi": SSIOptions()}[method]


def _default_band_note(band, anti_alias_hz: float | None, hi: float, verb: str) -> list[str]:
    """The note that the band's top was taken from the input spectrum (no band given and no
    anti-alias corner known), or none."""
    if band is not None or anti_alias_hz is not None:
        return []
    return ["no anti-alias corner known (header line anti_alias or --anti-alias HZ): the band "
            f"{verb} ends where the input spectrum falls 10 dB below its maximum, {hi:.4g} Hz"]


def identify(u: ArrayLike, y: ArrayLike, sample_rate_hz: float, *,
             resolution_hz: float | None = None, n_peaks: int = 3,
             band: tuple[float, float] | None = None,
             exclude: Sequence[tuple[float, float]] = (), estimator: str = "H1",
             window: str = "hann", overlap: float = 0.5, min_coherence: float | None = None,
             prominence: float = 0.02, fit: bool = True, select: str | None = None,
             flank: bool = True, anti_alias_hz: float | None = None,
             input_name: str = "input", output_name: str = "output",
             source: str | None = None, theta2_deg: float | None = None,
             method: str | LSCFOptions | SSIOptions = "peaks") -> Identification:
    """H1/H2 estimate, peak picking and modal fit of one record of input ``u``, output ``y``.

    The core of the identification: arrays in, no knowledge of the arm or the simulator.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input and output samples [input unit], [output unit].
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz : float, optional
        Requested bin width of the estimate the peaks are read from [Hz] (0.049 and 0.098 in
        the paper, the defaults of ``flexarm identify`` and of the experiments). Default: from
        the record, segments of :func:`flexarm.identify.default_nperseg` samples (the longest
        power of two giving 32 segments; 2048 for 600 s at 100 Hz). The fit does not depend
        on it beyond its starting points: it uses the whole record (bin ``1/T``).
    n_peaks : int, optional
        Number of resonances: the lowest in frequency of the maxima that qualify, with or
        without a band (``select="prominent"``: the most prominent; see
        :func:`flexarm.identify.pick_peaks`). A maximum qualifies with a prominence of
        ``prominence`` decades: in a noisy estimate its variance makes wiggles that pass
        0.02 (5 %) where the FRF is small; a band that starts above them, a larger
        ``prominence`` or ``select="prominent"`` keeps them out.
    band, exclude, min_coherence, prominence, select, flank
        See :func:`flexarm.identify.pick_peaks`; ``band`` and ``exclude`` restrict the fit
        too.
    estimator, window, overlap, anti_alias_hz
        See :func:`flexarm.identify.frf_estimate`. Without ``anti_alias_hz`` (not known) the
        default band is the input-spectrum rule alone, and a note says so.
    fit : bool, optional
        Run :func:`flexarm.identify.fit_modes` (True) or only pick peaks.
    input_name, output_name, source, theta2_deg
        Channel names, the record's origin and its elbow angle [deg], carried to the result.
    method : {"peaks", "lscf", "ssi"}, LSCFOptions or SSIOptions, optional
        How the fits are started: at peaks picked on |H1| (default), at the poles that the
        p-LSCF stabilisation diagram of the estimate selects (``"lscf"``, or
        :class:`LSCFOptions` for its options), or at those of the input-output subspace
        diagram of the record (``"ssi"`` or :class:`SSIOptions`: time domain, no FRF
        estimate); ``n_peaks``, ``prominence``, ``select`` and ``flank`` are unused by both.
        With a diagram, a fit that wandered off its start, whose interval is wider than its
        band, or that ended on another start's mode is dropped with a note
        (:func:`flexarm.identify.screen.screen_fits`), a data-selected pole's diagram
        estimate reported instead. Measured on the virtual logs (docs/identification.md):
        from the data alone lscf selects mode 1 in 21 of 24 logs at 0.049 Hz and in none at
        0.098 Hz (there it is narrower than a twentieth of the bin and shows at 1-4 of 14
        orders only); with the closed-loop model's frequencies (``LSCFOptions.model_hz``) in
        24 of 24 at both, then supported by the model. The peaks meet the targets at both
        without a model; hence the default.

    Returns
    -------
    Identification
        With fewer peaks (and fits) than ``n_peaks`` when fewer qualify; ``notes`` says so.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(40_000)
    >>> wn, zeta = 2 * np.pi * 5.0, 0.02   # one mode at 5 Hz, sampled at 100 Hz
    >>> z = np.exp(wn * (-zeta + 1j * np.sqrt(1 - zeta**2)) / 100.0)   # its z-plane pole
    >>> b, a = [1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2]      # acceleration-like
    >>> y = signal.lfilter(b, a, u) + 0.1 * rng.standard_normal(u.size)
    >>> result = identify(u, y, 100.0, n_peaks=1, band=(3.0, 20.0))
    >>> round(result.fits[0].frequency_hz, 2), round(result.fits[0].damping_ratio, 3)
    (5.0, 0.02)
    """
    options = _options(method)
    carried = {"input_name": input_name, "output_name": output_name, "source": source,
               "theta2_deg": theta2_deg}
    welch = {"resolution_hz": resolution_hz, "window": window, "overlap": overlap,
             "estimator": estimator}
    if isinstance(options, SSIOptions):
        return _identify_ssi(u, y, sample_rate_hz, welch=welch, band=band, exclude=exclude,
                             fit=fit, anti_alias_hz=anti_alias_hz, options=options,
                             carried=carried)
    if isinstance(options, LSCFOptions):
        return _identify_lscf([(u, y)], sample_rate_hz, welch=welch, band=band,
                              exclude=exclude, fit=fit, anti_alias_hz=anti_alias_hz,
                              options=options, carried=carried)
    return identify_records([(u, y)], sample_rate_hz, resolution_hz=resolution_hz,
                            n_peaks=n_peaks, band=band, exclude=exclude, estimator=estimator,
                            window=window, overlap=overlap, min_coherence=min_coherence,
                            prominence=prominence, fit=fit, select=select, flank=flank,
                            anti_alias_hz=anti_alias_hz, input_name=input_name,
                            output_name=output_name, source=source,
                            theta2_deg=theta2_deg)


def _default_orders(n_bins: int) -> range:
    """Default model orders of the diagram for one input and one output: 2, 4, ... up to the
    highest even ``n`` with ``2 (n + 1) <= n_bins`` (half the real equations), at most 40."""
    top = min(_MAX_DEFAULT_ORDER, (n_bins // 2 - 1) // 2 * 2)
    if top < 2:
        raise IdentificationError(f"{n_bins} bins in the band: too few for a stabilisation "
                                  "diagram (order 2 needs 6)")
    return range(2, top + 1, 2)


def _model_intervals(model_hz, bin_hz: float):
    m = np.asarray(model_hz, dtype=float)
    if m.ndim == 1:
        m = np.column_stack([m, m - bin_hz, m + bin_hz])
    return m


def _welch_and_band(records, sample_rate_hz: float, welch: dict, band, anti_alias_hz):
    """The Welch estimate of the records, the band (given, or the estimate's default) and
    the note that the default band's top came from the input spectrum."""
    estimate = frf_estimate_records(records, sample_rate_hz, anti_alias_hz=anti_alias_hz,
                                    **welch)
    lo, hi = default_band(estimate) if band is None else band
    return estimate, lo, hi, _default_band_note(band, anti_alias_hz, hi, "fitted")


def _record_ratio(spectrum: RecordSpectrum, inside: np.ndarray) -> np.ndarray:
    """The whole-record ratio ``Y_k / U_k`` at the bins ``inside``, in the channels' units."""
    return (spectrum.output_dft[inside] / spectrum.input_dft[inside]
            * (spectrum.output_scale / spectrum.input_scale))


def _diagram_fits(result, *, records, sample_rate_hz: float, estimate: FRF, spectra,
                  label: str, orders: list[int], lo: float, hi: float, band, exclude, fit: bool,
                  model_seeds: bool, coherence_at_starts: bool, notes: list[str]):
    """The fits started at a diagram's selected poles (outside ``exclude``), screened, and
    the record spectrum they were made on (``spectra`` computed here when None)."""
    from flexarm.identify.stabilisation import fit_start

    starts = fit_start(result, model_seeds=model_seeds)
    if coherence_at_starts:   # the Welch estimate's coherence at the nearest bin
        ef, coherence = estimate.frequency_hz, estimate.siso().coherence
        starts = [dataclasses.replace(
            p, coherence=float(coherence[np.argmin(np.abs(ef - p.frequency_hz))]))
            for p in starts]
    peaks = [p for p in starts if not any(a <= p.frequency_hz <= b for a, b in exclude)]
    if not result.poles:
        notes.append(f"the {label} (orders {orders[0]}-{orders[-1]}) selected no pole in "
                     f"{lo:.4g}-{hi:.4g} Hz")
    fits = []
    if fit and peaks:
        spectra = record_spectra(records, sample_rate_hz) if spectra is None else spectra
        fits = fit_modes(spectra, peaks, band=band, exclude=exclude)
        peaks, fits = _screened(peaks, fits, result, spectra[0].resolution_hz, notes)
    return peaks, fits, None if spectra is None else spectra[0]


def _diagram_band(lo: float, hi: float, top_hz: float) -> tuple[float, float]:
    """The band a diagram is fitted on: ``(lo, hi)`` widened by :data:`_DIAGRAM_MARGIN` of
    its width at each end, the lower end at least ``lo / 2``, the upper at most ``top_hz``."""
    margin = _DIAGRAM_MARGIN * (hi - lo)
    return max(lo - margin, 0.5 * lo), min(hi + margin, top_hz)


def _in_band(result, lo: float, hi: float, fitted: tuple[float, float], notes: list[str]):
    """``result`` with only the selected poles inside ``lo``-``hi``; a note names the others
    (selected in the margins of the widened band ``fitted``)."""
    outside = [p for p in result.poles if not lo <= p.frequency_hz <= hi]
    if not outside:
        return result
    notes.append(
        f"the diagram was fitted on {fitted[0]:.4g}-{fitted[1]:.4g} Hz (the band widened by "
        f"{_DIAGRAM_MARGIN:g} of its width at each end) and selected "
        f"{', '.join(f'{p.frequency_hz:.4g}' for p in outside)} Hz outside the band "
        f"{lo:.4g}-{hi:.4g} Hz: not reported (a rational fit puts poles at a band's edges "
        "for the modes beyond them)")
    return dataclasses.replace(result, poles=tuple(p for p in result.poles
                                                   if lo <= p.frequency_hz <= hi))


def _identify_lscf(records, sample_rate_hz: float, *, welch: dict, band, exclude, fit: bool,
                   anti_alias_hz, options: LSCFOptions, carried: dict) -> Identification:
    """:func:`identify` with ``method="lscf"``: diagram, selection, fit started from it."""
    from flexarm.identify.lscf import lscf

    estimate, lo, hi, notes = _welch_and_band(records, sample_rate_hz, welch, band,
                                              anti_alias_hz)
    diagram = options.diagram
    if diagram == "auto":
        diagram = ("record" if estimate.n_averages >= _COHERENCE_WEIGHT_MIN_SEGMENTS
                   else "welch")
        what = "whole-record ratio Y/U" if diagram == "record" else "Welch estimate"
        notes.append(f"lscf diagram on the {what} ({plural(estimate.n_averages, 'segment')} "
                     f"averaged; the whole record from {_COHERENCE_WEIGHT_MIN_SEGMENTS})")
    if diagram == "record":
        return _identify_lscf_record(records, sample_rate_hz, estimate=estimate, lo=lo, hi=hi,
                                     band=band, exclude=exclude, fit=fit, options=options,
                                     notes=notes, carried=carried)
    f = estimate.frequency_hz
    fitted = _diagram_band(lo, hi, float(f[-1]))
    n_bins = int(np.count_nonzero((f >= fitted[0]) & (f <= fitted[1]) & (f > 0)))
    orders = _default_orders(n_bins) if options.orders is None else list(options.orders)
    weights = options.weights
    if weights == "auto":
        weights = ("coherence" if estimate.n_averages >= _COHERENCE_WEIGHT_MIN_SEGMENTS
                   else "unit")
        notes.append(f"lscf weights {weights} ({plural(estimate.n_averages, 'segment')} "
                     f"averaged; coherence weights need >= {_COHERENCE_WEIGHT_MIN_SEGMENTS})")
    expected = (None if options.model_hz is None
                else _model_intervals(options.model_hz, estimate.resolution_hz))
    h, coherence = estimate.siso()
    result = lscf(f, h, orders, band=fitted, coherence=coherence,
                  weights="coherence" if weights == "coherence" else None,
                  max_damping_ratio=options.max_damping_ratio, expected_hz=expected,
                  model_support=None if expected is None else options.model_support)
    result = _in_band(result, lo, hi, fitted, notes)
    for p in result.poles:
        if p.support == "model":
            notes.append(
                f"model mode {p.model_mode} at {expected[p.model_mode - 1, 0]:.4f} Hz selected "
                f"with the model's support at {p.frequency_hz:.4f} Hz: a pole in the model's "
                f"interval at {p.n_orders} of {len(orders)} orders, {p.n_stable_orders} of them "
                "stable in frequency (a cluster needs half), "
                f"its term peaking at {p.contribution:.2f} |H|; its damping "
                f"{p.damping_ratio:.3f} is the estimate's width, not the mode's")
    for j in result.not_found:
        action = ("the fit was started at the model's frequency (seed from model)"
                  if options.seed_from_model else "not fitted (ask for --seed-from-model to "
                  "start a fit at the model's frequency)")
        notes.append(f"model mode {j} at {expected[j - 1, 0]:.4f} Hz not selected by the "
                     f"diagram: {action}")
    peaks, fits, spectrum = _diagram_fits(
        result, records=records, sample_rate_hz=sample_rate_hz, estimate=estimate,
        spectra=None, label="diagram", orders=orders, lo=lo, hi=hi, band=band,
        exclude=exclude, fit=fit, model_seeds=options.seed_from_model,
        coherence_at_starts=False, notes=notes)
    return Identification(estimate=estimate, peaks=peaks, fits=fits, notes=tuple(notes),
                          spectrum=spectrum, band_hz=(lo, hi), n_peaks_requested=None,
                          coherence_floor=zero_coherence_level(estimate.n_averages),
                          method="lscf", lscf=result, **carried)


_RECORD_DIAGRAM = {"orders": range(2, 61, 2), "f_tol": 0.02, "cluster_distance": 0.03}


def _identify_lscf_record(records, sample_rate_hz: float, *, estimate: FRF, lo: float,
                          hi: float, band, exclude, fit: bool, options: LSCFOptions,
                          notes: list[str], carried: dict) -> Identification:
    """``LSCFOptions(diagram="record")``: the p-LSCF diagram on the whole-record ratio Y/U."""
    from flexarm.identify.lscf import lscf

    spectra = record_spectra(records, sample_rate_hz)
    spectrum = spectra[0]
    rf = spectrum.frequency_hz
    fitted = _diagram_band(lo, hi, float(rf[-1]))
    inside = ((rf >= fitted[0]) & (rf <= fitted[1]) & (rf > 0)
              & (np.abs(spectrum.input_dft) > 0))
    orders = list(_RECORD_DIAGRAM["orders"] if options.orders is None else options.orders)
    expected = (None if options.model_hz is None
                else _model_intervals(options.model_hz, estimate.resolution_hz))
    result = lscf(rf[inside], _record_ratio(spectrum, inside), orders, band=fitted,
                  weights=np.abs(spectrum.input_dft[inside]),
                  max_damping_ratio=options.max_damping_ratio, f_tol=_RECORD_DIAGRAM["f_tol"],
                  cluster_distance=_RECORD_DIAGRAM["cluster_distance"], expected_hz=expected,
                  model_support=None if expected is None else options.model_support)
    result = _in_band(result, lo, hi, fitted, notes)
    notes.append(f"lscf diagram on the whole-record ratio Y/U ({int(inside.sum())} bins of "
                 f"{spectrum.resolution_hz:.4g} Hz, weights |U|), orders "
                 f"{orders[0]}-{orders[-1]}")
    for j in result.not_found:
        notes.append(f"model mode {j} at {expected[j - 1, 0]:.4f} Hz not selected by the "
                     "diagram" + (": the fit was started at the model's frequency"
                                  if options.seed_from_model else ""))
    peaks, fits, spectrum = _diagram_fits(
        result, records=records, sample_rate_hz=sample_rate_hz, estimate=estimate,
        spectra=spectra, label="diagram", orders=orders, lo=lo, hi=hi, band=band,
        exclude=exclude, fit=fit, model_seeds=options.seed_from_model,
        coherence_at_starts=True, notes=notes)
    return Identification(estimate=estimate, peaks=peaks, fits=fits, notes=tuple(notes),
                          spectrum=spectrum, band_hz=(lo, hi), n_peaks_requested=len(peaks),
                          coherence_floor=zero_coherence_level(estimate.n_averages),
                          method="lscf", lscf=result, **carried)


def _maxima_hz(search) -> list[float]:
    """The qualifying maxima of a peak search: those picked and those passed over by the
    rule's rank (coherent maxima; one passed over for its coherence is no resonance the
    estimate shows)."""
    return sorted({p.frequency_hz for p in search.peaks}
                  | {p.frequency_hz for p in search.passed_over if p.reason == "rank"})


def _screened_peaks(peaks, fits, maxima_hz, record_bin_hz: float, notes: list[str]):
    """The fits started at picked peaks, less those that describe something else, each
    dropped with its peak and a note (a peak has no estimate of its own to report instead):

    * a fit that ended nearer another qualifying maximum of ``|H|`` (``maxima_hz``: the
      peaks picked and the coherent ones passed over by rank) than its own peak: it found
      that resonance, not this one (the fit's search around a peak spans 30 % of its
      frequency, so a weak peak's fit can end on a strong neighbour);
    * then :func:`flexarm.identify.screen.screen_fits` rules 1 and 3: no interval or one wider
      than the band, or a second fit of one mode. Its "wandered" rule is not applied: a
      peak is read off a leakage-biased estimate (several bins off a mode narrower than a
      bin, or off a heavily damped mode's natural frequency), and the nearest-maximum rule
      is what tells a fit that left its peak.
    """
    from flexarm.identify.screen import screen_fits

    kept_peaks, kept_fits = [], []
    for peak, fit in zip(peaks, fits, strict=True):
        rivals = [m for m in maxima_hz if m != peak.frequency_hz]
        nearest = min(rivals, key=lambda m: abs(m - fit.frequency_hz), default=None)
        if nearest is not None and (abs(nearest - fit.frequency_hz)
                                    < abs(peak.frequency_hz - fit.frequency_hz)):
            notes.append(f"peak {peak.frequency_hz:.6g} Hz: whole-record fit dropped: it "
                         f"ended at {fit.frequency_hz:.6g} Hz, nearer the maximum of |H| at "
                         f"{nearest:.6g} Hz than its own peak: it describes that resonance")
            continue
        kept_peaks.append(peak)
        kept_fits.append(fit)
    kept_peaks, kept_fits, dropped = screen_fits(
        kept_peaks, kept_fits, [0.0] * len(kept_peaks), record_bin_hz,
        reach_hz=[math.inf] * len(kept_peaks))
    notes.extend(dropped)
    return kept_peaks, kept_fits


def _screened(peaks, fits, result, record_bin_hz: float, notes: list[str]):
    """:func:`screen_fits` with each start's scatter over the diagram (0 for a model seed)."""
    from flexarm.identify.screen import diagram_estimate, screen_fits

    spread, estimates = [], []
    for p, f in zip(peaks, fits, strict=True):
        match = [q for q in result.poles if q.frequency_hz == p.frequency_hz]
        spread.append(match[0].frequency_std_hz if match else math.nan)
        estimates.append(diagram_estimate(match[0].frequency_hz, match[0].damping_ratio,
                                          match[0].frequency_std_hz, match[0].damping_ratio_std,
                                          f.band_hz, f.resolution_hz)
                         if match and match[0].support == "data" else None)
    kept_peaks, kept_fits, dropped = screen_fits(peaks, fits, spread, record_bin_hz, estimates)
    notes.extend(dropped)
    return kept_peaks, kept_fits


def _identify_ssi(u, y, sample_rate_hz: float, *, welch: dict, band, exclude, fit: bool,
                  anti_alias_hz, options: SSIOptions, carried: dict) -> Identification:
    """:func:`identify` with ``method="ssi"``: subspace diagram, selection, screened fit.

    The starts' coherence is the Welch estimate's at the nearest bin."""
    from flexarm.identify.ssi import DEFAULT_BLOCK_ROWS, DEFAULT_MAX_ORDER, ssi

    records = [(u, y)]
    estimate, lo, hi, notes = _welch_and_band(records, sample_rate_hz, welch, band,
                                              anti_alias_hz)
    orders = (list(range(2, DEFAULT_MAX_ORDER + 1, 2)) if options.orders is None
              else sorted({int(n) for n in options.orders}))
    rows = (max(DEFAULT_BLOCK_ROWS, orders[-1]) if options.block_rows is None
            else int(options.block_rows))
    spectra = record_spectra(records, sample_rate_hz)
    rf = spectra[0].frequency_hz
    inside = (rf >= lo) & (rf <= hi) & (np.abs(spectra[0].input_dft) > 0)
    result = ssi(u, y, sample_rate_hz, band=(lo, hi), orders=orders, block_rows=rows,
                 max_damping_ratio=options.max_damping_ratio,
                 frf=(rf[inside], _record_ratio(spectra[0], inside)))
    notes.append(f"ssi: PO-MOESP, {rows} block rows, orders {orders[0]}-{orders[-1]}, "
                 f"decimated to {sample_rate_hz / _decimation(sample_rate_hz, hi):.6g} Hz; "
                 f"{len(result.poles)} poles selected")
    peaks, fits, spectrum = _diagram_fits(
        result, records=records, sample_rate_hz=sample_rate_hz, estimate=estimate,
        spectra=spectra, label="ssi diagram", orders=orders, lo=lo, hi=hi, band=band,
        exclude=exclude, fit=fit, model_seeds=False, coherence_at_starts=True, notes=notes)
    return Identification(estimate=estimate, peaks=peaks, fits=fits, notes=tuple(notes),
                          spectrum=spectrum, band_hz=(lo, hi), n_peaks_requested=len(peaks),
                          coherence_floor=zero_coherence_level(estimate.n_averages),
                          method="ssi", lscf=result, **carried)


def _decimation(sample_rate_hz: float, top_hz: float) -> int:
    from flexarm.identify.ssi import decimation_factor

    return decimation_factor(sample_rate_hz, top_hz)


def identify_records(records: Sequence[tuple[ArrayLike, ArrayLike]], sample_rate_hz: float, *,
                     resolution_hz: float | None = None, n_peaks: int = 3,
                     band: tuple[float, float] | None = None,
                     exclude: Sequence[tuple[float, float]] = (), estimator: str = "H1",
                     window: str = "hann", overlap: float = 0.5,
                     min_coherence: float | None = None, prominence: float = 0.02,
                     fit: bool = True, select: str | None = None, flank: bool = True,
                     anti_alias_hz: float | None = None, input_name: str = "input",
                     output_name: str = "output", source: str | None = None,
                     theta2_deg: float | None = None) -> Identification:
    """:func:`identify` of several records of one configuration, averaged.

    The auto and cross spectra are averaged over the records and their segments
    (:func:`flexarm.identify.frf_estimate_records`); the modal fit is one fit to all the
    record spectra (:func:`flexarm.identify.record_spectra`): one frequency response, each
    record's own transient. K records of one length give K times the bins, so the fit's
    standard errors shrink by about :math:`\\sqrt K`.

    Parameters
    ----------
    records : sequence of (u, y)
        Input and output samples of each record; for the fit, all of one length.
    sample_rate_hz : float
        Sample rate of every record [Hz].
    resolution_hz, n_peaks, band, exclude, estimator, window, overlap, min_coherence
        See :func:`identify`.
    prominence, fit, select, flank, anti_alias_hz, input_name, output_name, source
        See :func:`identify`.
    theta2_deg : float, optional
        See :func:`identify`.

    Returns
    -------
    Identification
        ``estimate.n_records`` records, ``estimate.n_averages`` averages.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> rng = np.random.default_rng(3)
    >>> wn, zeta = 2 * np.pi * 5.0, 0.02
    >>> z = np.exp(wn * (-zeta + 1j * np.sqrt(1 - zeta**2)) / 100.0)
    >>> a = [1.0, -2 * z.real, abs(z) ** 2]
    >>> records = [(u, signal.lfilter([1.0, -2.0, 1.0], a, u)
    ...             + 0.1 * rng.standard_normal(u.size)) for u in rng.standard_normal((3, 20_000))]
    >>> result = identify_records(records, 100.0, n_peaks=1, band=(3.0, 20.0))
    >>> result.estimate.n_records, result.estimate.n_averages
    (3, 114)
    >>> round(result.fits[0].frequency_hz, 2)
    5.0
    """
    estimate = frf_estimate_records(records, sample_rate_hz, resolution_hz=resolution_hz,
                                    window=window, overlap=overlap, estimator=estimator,
                                    anti_alias_hz=anti_alias_hz)
    lo, hi = default_band(estimate) if band is None else band
    search, skipped, notes = _search(
        estimate, estimate, n_peaks, band=band, exclude=exclude, min_coherence=min_coherence,
        prominence=prominence, select=select, flank=flank, fit=fit,
        record_length=np.asarray(records[0][0]).size, n_records=len(records))
    notes += _default_band_note(band, anti_alias_hz, hi, "searched")
    peaks = search.peaks
    spectrum, fits = None, []
    if fit and peaks:
        spectra = record_spectra(records, sample_rate_hz)
        spectrum = spectra[0]
        fits = fit_modes(spectra, peaks, band=band, exclude=exclude)
        peaks, fits = _screened_peaks(peaks, fits, _maxima_hz(search), spectrum.resolution_hz,
                                      notes)
    notes += leakage_notes(estimate, peaks, fits)
    return Identification(estimate=estimate, peaks=peaks, fits=fits, source=source,
                          theta2_deg=theta2_deg, input_name=input_name,
                          output_name=output_name, notes=tuple(notes),
                          spectrum=spectrum, band_hz=(lo, hi), n_peaks_requested=n_peaks,
                          coherence_floor=search.min_coherence,
                          passed_over=tuple(search.passed_over), skipped=tuple(skipped))


def identify_two_inputs(records: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike]],
                        sample_rate_hz: float, *, resolution_hz: float | None = None,
                        n_peaks: int = 3, band: tuple[float, float] | None = None,
                        exclude: Sequence[tuple[float, float]] = (), window: str = "hann",
                        overlap: float = 0.5, min_coherence: float | None = None,
                        prominence: float = 0.02, fit: bool = True,
                        select: str | None = None, flank: bool = True,
                        anti_alias_hz: float | None = None,
                        input_names: tuple[str, str] = ("voltage_v", "voltage2_v"),
                        output_name: str = "output", source: str | None = None,
                        theta2_deg: float | None = None) -> Identification:
    """:func:`identify` of records driven by two independent inputs (both servos excited).

    The peaks are read from the 2-input H1 (:func:`flexarm.identify.frf_matrix`, the input
    cross-spectral matrix solved per bin): on the norm of its row over the two inputs, with
    the multiple coherence, so that each pole shows once whichever input excites it, and
    neither input's response is taken as noise on the other's. The modal fit is the
    whole-record fit (:func:`flexarm.identify.fit_modes`) with both inputs: one set of
    poles, residues and an out-of-band polynomial per input, each record's transient.

    Parameters
    ----------
    records : sequence of (u1, u2, y)
        The two inputs and the output of each record [input unit], [output unit].
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz, n_peaks, band, exclude, window, overlap, min_coherence
        See :func:`identify` (the estimator is H1).
    prominence, fit, select, flank, anti_alias_hz, output_name, source, theta2_deg
        See :func:`identify`.
    input_names : (str, str), optional
        Names of the two inputs.

    Returns
    -------
    Identification
        ``frf_matrix`` holds the 2-input H1; ``estimate`` is its first input's column with
        the multiple coherence (the curve the figures and FRF exports show), and the peaks'
        magnitudes are read from it.

    Raises
    ------
    IdentificationError
        Fully correlated inputs, and what :func:`identify_records` refuses.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> rng = np.random.default_rng(4)
    >>> u1, u2 = rng.standard_normal((2, 40_000))
    >>> z = np.exp(2 * np.pi * 5.0 * (-0.02 + 1j * np.sqrt(1 - 0.02**2)) / 100.0)
    >>> a = [1.0, -2 * z.real, abs(z) ** 2]
    >>> y = signal.lfilter([1.0, -2.0, 1.0], a, u1) - 0.5 * signal.lfilter([1.0, 0, -1.0], a, u2)
    >>> result = identify_two_inputs([(u1, u2, y)], 100.0, n_peaks=1, band=(1.0, 20.0))
    >>> round(result.fits[0].frequency_hz, 2), result.frf_matrix.frf.shape[2]
    (5.0, 2)
    """
    if not records:
        raise IdentificationError("no record given")
    if resolution_hz is None:  # one resolution for every record: the shortest record's default
        resolution_hz = sample_rate_hz / default_nperseg(
            min(np.asarray(y).size for _, _, y in records))
    matrices = [frf_matrix(np.column_stack([u1, u2]), np.asarray(y, dtype=float)[:, None],
                           sample_rate_hz, resolution_hz=resolution_hz, window=window,
                           overlap=overlap) for u1, u2, y in records]
    matrix = frf_matrix_records(matrices)
    first = frf_estimate_records([(u1, y) for u1, _, y in records], sample_rate_hz,
                                 resolution_hz=resolution_hz, window=window, overlap=overlap,
                                 anti_alias_hz=anti_alias_hz)
    column = matrix.frf[:, 0, 0]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = first.output_scale[0] / first.input_scale[0]
        guy = np.where(np.isfinite(column), column / ratio, np.nan) * first.guu[:, 0, 0]
        estimate = dataclasses.replace(
            first, frf=column[:, None, None], coherence=matrix.coherence[:, :1],
            guy=guy[:, None, None], h2=None, hv=None)
    lo, hi = default_band(estimate) if band is None else band
    search, skipped, notes = _search(
        estimate, matrix, n_peaks, band=(lo, hi), exclude=exclude,
        min_coherence=min_coherence, prominence=prominence, select=select, flank=flank,
        fit=fit, record_length=np.asarray(records[0][0]).size, n_records=len(records),
        n_inputs=2)
    peaks = [dataclasses.replace(p, magnitude=float(abs(column[p.index])))
             for p in search.peaks]
    skipped = [dataclasses.replace(p, magnitude=float(abs(column[p.index]))) for p in skipped]
    notes.insert(0, f"two inputs, {input_names[0]} and {input_names[1]}: peaks of the 2-input "
                    "H1 (norm over both inputs, multiple coherence); the whole-record modal "
                    "fit has both inputs (residues, damping and intervals of the two-input "
                    f"fit; the residues reported are {input_names[0]}'s)")
    notes += _default_band_note(band, anti_alias_hz, hi, "searched")
    spectrum, fits = None, []
    if fit and peaks:
        first_in = record_spectra([(u1, y) for u1, _, y in records], sample_rate_hz)
        second_in = record_spectra([(u2, y) for _, u2, y in records], sample_rate_hz)
        # one frequency response per input (residues and polynomial per input), each input
        # on its own scale; the residues reported are the first input's (its scale)
        spectra = [dataclasses.replace(a, input_dft=np.column_stack([a.input_dft,
                                                                     b.input_dft]))
                   for a, b in zip(first_in, second_in, strict=True)]
        spectrum = spectra[0]
        fits = fit_modes(spectra, peaks, band=band, exclude=exclude)
        peaks, fits = _screened_peaks(peaks, fits, _maxima_hz(search), spectrum.resolution_hz,
                                      notes)
    notes += leakage_notes(estimate, peaks, fits)
    return Identification(estimate=estimate, peaks=peaks, fits=fits, source=source,
                          theta2_deg=theta2_deg, input_name=input_names[0],
                          output_name=output_name, notes=tuple(notes), spectrum=spectrum,
                          band_hz=(lo, hi), n_peaks_requested=n_peaks,
                          coherence_floor=search.min_coherence,
                          passed_over=tuple(search.passed_over), skipped=tuple(skipped),
                          frf_matrix=matrix)


def _search(estimate: FRF, source, n_peaks: int, *, band, exclude, min_coherence,
            prominence: float, select, flank: bool, fit: bool, record_length: int,
            n_records: int, n_inputs: int = 1):
    """Peaks of ``source`` (the estimate, or a two-input FRF matrix) above the lowest
    frequency the modal fit supports on records of ``record_length`` samples; the peaks
    skipped below it; and the notes on what was not reported and why."""
    lo, hi = default_band(estimate) if band is None else band
    notes: list[str] = []
    floor = lo
    if fit:
        floor = lowest_fit_frequency_hz(estimate.sample_rate_hz / record_length, n_records,
                                        n_inputs)
        if floor >= hi:
            raise IdentificationError(
                f"the record ({record_length} samples) is too short for a modal fit below "
                f"{hi:.4g} Hz, the top of the band: the fit needs f_n >= {floor:.4g} Hz "
                "(a longer record, or fit=False for the peaks alone)")
    skipped: list[Peak] = []
    if floor > lo:
        try:
            skipped = search_peaks(source, 1000, band=(lo, floor), exclude=exclude,
                                   min_coherence=min_coherence, prominence=prominence,
                                   flank=flank).peaks
        except IdentificationError:   # no bin of the estimate below the floor
            skipped = []
        skipped = [p for p in skipped if p.frequency_hz < floor]
    search = search_peaks(source, n_peaks, band=(max(lo, floor), hi) if floor > lo
                          else band if band is not None else (lo, hi),
                          exclude=exclude, min_coherence=min_coherence,
                          prominence=prominence, select=select, flank=flank)
    if skipped:
        df = estimate.sample_rate_hz / record_length
        notes.append(
            f"skipped {plural(len(skipped), 'peak')} below {floor:.4g} Hz, the lowest natural "
            "frequency the modal fit supports on this record (its band f_n +- 0.9 f_n must "
            f"hold enough whole-record bins of {df:.4g} Hz): "
            + ", ".join(f"{p.frequency_hz:.4g} Hz" for p in skipped)
            + "; the next peaks above were taken (a longer record fits lower)")
    peaks = search.peaks
    by_coherence = [p for p in search.passed_over if p.reason == "coherence"]
    if len(peaks) < n_peaks:
        notes.append(f"found {len(peaks)} of {plural(n_peaks, 'peak')} in "
                     f"{search.band_hz[0]:.4g}-{hi:.4g} Hz with prominence >= {prominence:g} "
                     f"decades and coherence >= {search.min_coherence:.3g} "
                     f"({plural(source.n_averages, 'segment')} averaged)")
    top = peaks[-1].frequency_hz if len(peaks) == n_peaks else math.inf
    lobe = (_MAIN_LOBE_BINS + 1) * estimate.resolution_hz   # one resonance with a peak
    missing = [p for p in by_coherence if p.frequency_hz < top
               and all(abs(p.frequency_hz - q.frequency_hz) > lobe for q in peaks)]
    if missing:
        notes.append(
            f"passed over for coherence below the floor {search.min_coherence:.3g}: "
            + ", ".join(f"the maximum at {p.frequency_hz:.4g} Hz (coherence {p.coherence:.3g})"
                        for p in missing)
            + "; a lower min_coherence reports it (leakage of a mode narrower than the bin "
              "pulls the coherence at its peak down)")
    return search, skipped, notes


#: A resonance whose half-power width 2 zeta f_n is below this many Welch bins is narrower
#: than the resolution: H1 and the coherence at its peak are biased low by leakage.
_LEAKAGE_BINS = 1.0


def leakage_notes(estimate: FRF, peaks: Sequence[Peak],
                  fits: Sequence[ModalFitResult]) -> list[str]:
    """Notes on the resonances narrower than the Welch bin (leakage), one for all.

    With fits, a resonance's half-power width is ``2 zeta f_n`` of its fit; without, a peak
    whose neighbouring bins are both below ``1/sqrt(2)`` of it is narrower than a bin.

    Parameters
    ----------
    estimate : FRF
        The Welch estimate the peaks were read from.
    peaks : sequence of Peak
        The reported peaks.
    fits : sequence of ModalFitResult
        Their fits (empty without a fit).

    Returns
    -------
    list of str
        No note, or one naming the narrow resonances and what the fit does about it.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.identify import frf_estimate
    >>> u = np.random.default_rng(0).standard_normal(8192)
    >>> leakage_notes(frf_estimate(u, u, 100.0, nperseg=512), [], [])
    []
    """
    bin_hz = estimate.resolution_hz
    narrow = []
    if fits:
        for fit in fits:
            width = 2.0 * fit.damping_ratio * fit.frequency_hz
            if math.isfinite(width) and width < _LEAKAGE_BINS * bin_hz:
                narrow.append((fit.frequency_hz, width, fit.resolution_hz))
    else:
        magnitude = np.abs(estimate.siso().frf)
        for peak in peaks:
            i = peak.index
            if 0 < i < magnitude.size - 1 and max(magnitude[i - 1], magnitude[i + 1]) < (
                    magnitude[i] / math.sqrt(2)):
                narrow.append((peak.frequency_hz, None, None))
    if not narrow:
        return []
    parts = []
    for f, width, _ in narrow:
        k = int(np.argmin(np.abs(estimate.frequency_hz - f)))
        coherence = float(estimate.siso().coherence[k])
        parts.append(f"{f:.4g} Hz" + ("" if width is None else
                                     f" (half-power width {width:.3g} Hz = "
                                     f"{width / bin_hz:.2g} bin)")
                     + f", coherence {coherence:.2g} there")
    record_bins = [w / b for _, w, b in narrow if w is not None and b]
    action = ("the modal fit uses the DFT of the whole record with its transient term, "
              "which models that leakage, so its frequencies and damping are not biased by "
              "it" + (f" (record bin {narrow[0][2]:.3g} Hz, "
                      + (f"{min(record_bins):.2g}" if min(record_bins) == max(record_bins)
                         else f"{min(record_bins):.2g}-{max(record_bins):.2g}")
                      + " record bins per half-power width)" if record_bins else "")
              if fits else "without a fit the peak magnitudes and damping are not usable; "
              "the peak frequency is known to one bin")
    return [f"resonance{'s' if len(narrow) > 1 else ''} narrower than the "
            f"{bin_hz:.4g} Hz resolution: " + "; ".join(parts)
            + ". Leakage biases |H1| and the coherence at such a peak low (a coherence well "
              f"below 1 there does not mean noise); {action}"]


def _as_log(log: object) -> Log:
    """A :class:`flexarm.identify.records.Log` of what :func:`identify_log` was given, or a one-line
    refusal."""
    from flexarm.identify.records import Log

    if isinstance(log, Log):
        return log
    as_log = getattr(log, "as_log", None)
    if callable(as_log) and hasattr(log, "metadata") and hasattr(log, "data"):
        return as_log()
    if isinstance(log, str | os.PathLike):
        raise IdentificationError(
            f"log {str(log)!r} is a path: identify_log takes a Log; read the file first "
            f"(flexarm.read_log({str(log)!r}), or flexarm.identify.records.read_measurement "
            "for TDMS, UFF, .mat, HDF5)")
    raise IdentificationError("log: expected a flexarm.identify.records.Log or a simulated "
                              f"Experiment, got {type(log).__name__}")


def identify_log(log: Log, *, resolution_hz: float | None = None, n_peaks: int = 3,
                 band: tuple[float, float] | None = None,
                 exclude: Sequence[tuple[float, float]] = (), estimator: str = "H1",
                 window: str = "hann", overlap: float = 0.5,
                 min_coherence: float | None = None,
                 prominence: float = 0.02, fit: bool = True,
                 select: str | None = None, flank: bool = True,
                 anti_alias_hz: float | None = None,
                 method: str | LSCFOptions | SSIOptions = "peaks") -> Identification:
    """:func:`identify` of a :class:`flexarm.identify.records.Log` (input ``voltage_v``, output
    ``tip_accel_m_s2``).

    A log of two inputs (``voltage2_v``, both servos excited) is identified by
    :func:`identify_two_inputs` (the 2-input H1 and fit); one whose ``voltage_v`` is all zero
    on its second input alone.

    Parameters
    ----------
    log : flexarm.identify.records.Log or flexarm.simulate.Experiment
        The record: a log read from a file (:func:`flexarm.identify.records.read_log`,
        :func:`flexarm.identify.records.read_measurement`), or a simulated experiment in memory (its
        :meth:`~flexarm.simulate.Experiment.as_log`). A path is refused: read it first.
    resolution_hz, n_peaks, band, exclude, estimator, window, overlap, min_coherence
        See :func:`identify`.
    prominence, fit, select, flank
        See :func:`identify`.
    anti_alias_hz : float, optional
        Anti-alias corner of the recording [Hz]; default: the header's ``anti_alias`` line
        (:func:`anti_alias_from_metadata`), else not known.
    method : {"peaks", "lscf", "ssi"}, LSCFOptions or SSIOptions, optional
        See :func:`identify`.

    Returns
    -------
    Identification

    Raises
    ------
    IdentificationError
        ``log`` neither a Log nor an Experiment (a path: read it first), and what
        :func:`identify` refuses.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from scipy import signal
    >>> from flexarm.identify.records import Log
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(40_000)
    >>> wn, zeta = 2 * np.pi * 5.0, 0.02
    >>> z = np.exp(wn * (-zeta + 1j * np.sqrt(1 - zeta**2)) / 100.0)   # its z-plane pole
    >>> b, a = [1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2]      # acceleration-like
    >>> data = pd.DataFrame({"time_s": np.arange(u.size) / 100.0, "voltage_v": u,
    ...                      "tip_accel_m_s2": signal.lfilter(b, a, u)})
    >>> log = Log(data, 100.0, metadata={"anti_alias": "butterworth order 8 at 40 Hz"})
    >>> round(identify_log(log, n_peaks=1, band=(1.0, 20.0)).fits[0].frequency_hz, 2)
    5.0
    """
    options = _options(method)
    log = _as_log(log)
    if anti_alias_hz is None:
        anti_alias_hz = anti_alias_from_metadata(log.metadata)
    second = log.voltage2_v
    if second is not None and np.any(second) and np.any(log.voltage_v):
        if options is not None or estimator != "H1":
            raise IdentificationError(f"{log.source or 'log'}: both inputs excited: "
                                      "identified by method 'peaks' with the H1 estimator "
                                      "(identify_two_inputs)")
        return identify_two_inputs(
            [(log.voltage_v, second, log.tip_accel_m_s2)], log.sample_rate_hz,
            resolution_hz=resolution_hz, n_peaks=n_peaks, band=band, exclude=exclude,
            window=window, overlap=overlap, min_coherence=min_coherence,
            prominence=prominence, fit=fit, select=select, flank=flank,
            anti_alias_hz=anti_alias_hz, input_names=(log.input_name, "voltage2_v"),
            output_name=log.output_name,
            source=None if log.source is None else str(log.source),
            theta2_deg=log.theta2_deg)
    if second is not None and np.any(second) and not np.any(log.voltage_v):
        log = dataclasses.replace(log, data=log.data.assign(voltage_v=second),
                                  input_name="voltage2_v")
    return identify(log.input, log.tip_accel_m_s2, log.sample_rate_hz,
                    resolution_hz=resolution_hz, n_peaks=n_peaks, band=band, exclude=exclude,
                    estimator=estimator, window=window, overlap=overlap,
                    min_coherence=min_coherence, prominence=prominence, fit=fit,
                    select=select, flank=flank, anti_alias_hz=anti_alias_hz,
                    input_name=log.input_name, output_name=log.output_name,
                    source=None if log.source is None else str(log.source),
                    theta2_deg=log.theta2_deg, method=method)
