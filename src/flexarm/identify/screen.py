"""What a diagram-started fit may report: the screen between the starts and the results.

A whole-record fit started from a stabilisation diagram's pole can leave it: a weak pole's
fit slides down a strong neighbour's flank, or into a broad hump with an interval wider than
the band it was fitted on, and two starts can end on one mode (the weak one captured the
strong one). Such a fit is not a measurement of the pole it was started from.
:func:`screen_fits` drops it, and says so in a note.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from flexarm.identify.modalfit import ModalFitResult
from flexarm.identify.peaks import Peak

__all__ = ["diagram_estimate", "screen_fits"]


def screen_fits(peaks: Sequence[Peak], fits: Sequence[ModalFitResult],
                spread_hz: Sequence[float], record_bin_hz: float,
                diagram_estimates: Sequence[ModalFitResult | None] | None = None, *,
                reach_hz: Sequence[float] | None = None,
                ) -> tuple[list[Peak], list[ModalFitResult], list[str]]:
    """Keep the fits that stayed on their start and are measurements; note the others.

    Rules, in this order, for start ``k`` (a selected pole at ``f_k``, scatter ``sigma_k``
    over the diagram's orders) and its fit (``f``, 95 % interval ``[a, b]``, fitted on the
    band ``[lo, hi]``):

    1. the interval is not finite, or wider than the band: ``b - a > hi - lo`` (the data do
       not fix the frequency where the fit was made);
    2. the fit wandered: ``|f - f_k| > max(1 record bin, 1.5 u_k, 3 sigma_k, r_k)``, ``u_k``
       the start's ``resolution_hz`` (the fit's own start search spans 1.5 of it), ``r_k``
       a further reach of start ``k`` (``reach_hz``): it now describes something else than
       the pole it started from;
    3. two kept fits whose intervals overlap, or closer than a record bin: one mode, two
       starts. The fit whose start is farther from the common frequency is dropped.

    Parameters
    ----------
    peaks : sequence of Peak
        The starts, one per fit (``frequency_hz`` the diagram's estimate).
    fits : sequence of ModalFitResult
        The fits, in the order of ``peaks``.
    spread_hz : sequence of float
        Standard deviation of each start's frequency over the diagram's orders [Hz].
    record_bin_hz : float
        Bin of the record spectrum the fits were made on, ``1/T`` [Hz].
    reach_hz : sequence of float, optional
        A further distance each fit may lie from its start [Hz] (``inf``: the rule is not
        applied); default none.
    diagram_estimates : sequence of ModalFitResult or None, optional
        For each start, the diagram's own estimate (``ci_method="diagram"``, see
        :func:`diagram_estimate`), reported in place of a fit dropped by rule 1 or 2, with a
        note; None (or a None entry): the start is dropped.

    Returns
    -------
    (list of Peak, list of ModalFitResult, list of str)
        The kept starts, their fits and one note per dropped fit.

    Examples
    --------
    >>> from flexarm.identify.peaks import Peak
    >>> from flexarm.identify.modalfit import ModalFitResult
    >>> p = Peak(10.0, 1.0, 1.0, 0.1, 0, float("nan"))
    >>> far = ModalFitResult(12.0, 0.2, (5.0, 19.0), (0.1, 0.3), 3.5, 0.05, 1j, 10.0,
    ...                      "covariance", (8.0, 16.0), 80, 0.1)
    >>> screen_fits([p], [far], [0.01], 0.1)[2][0][:45]
    'start 10 Hz: whole-record fit dropped: 95 % i'
    """
    keep: list[int] = []
    notes: list[str] = []
    fits = list(fits)
    for k, (peak, fit) in enumerate(zip(peaks, list(fits), strict=True)):
        lo, hi = fit.ci95_hz
        band_width = fit.band_hz[1] - fit.band_hz[0]
        tol = max(record_bin_hz, 1.5 * peak.resolution_hz,
                  3.0 * (spread_hz[k] if math.isfinite(spread_hz[k]) else 0.0),
                  0.0 if reach_hz is None else reach_hz[k])
        fallback = None if diagram_estimates is None else diagram_estimates[k]
        head = (f"start {peak.frequency_hz:.6g} Hz: whole-record fit dropped"
                + (", the diagram's estimate reported instead (its interval is the scatter "
                   "over the diagram's orders, not a fit's)" if fallback is not None else ""))
        if not (math.isfinite(lo) and math.isfinite(hi)):
            reason = (f"it has no 95 % interval (it ended at {fit.frequency_hz:.6g} Hz on a "
                      "bound of its search): the data do not fix it there")
        elif hi - lo > band_width:
            reason = (f"95 % interval {lo:.6g}-{hi:.6g} Hz wider than the {band_width:.4g} Hz "
                      "band it was fitted on: the data do not fix it there")
        elif abs(fit.frequency_hz - peak.frequency_hz) > tol:
            reason = (f"it wandered to {fit.frequency_hz:.6g} Hz, more than {tol:.3g} Hz from "
                      "its start: it no longer describes that pole")
        else:
            keep.append(k)
            continue
        notes.append(f"{head}: {reason}")
        if fallback is not None:
            fits[k] = fallback
            keep.append(k)
    changed = True
    while changed:
        changed = False
        for a, b in itertools.pairwise(keep):
            fa, fb = fits[a], fits[b]
            overlap = fa.ci95_hz[1] >= fb.ci95_hz[0] or (fb.frequency_hz - fa.frequency_hz
                                                        < record_bin_hz)
            if overlap:
                common = 0.5 * (fa.frequency_hz + fb.frequency_hz)
                drop = (a if abs(peaks[a].frequency_hz - common) > abs(peaks[b].frequency_hz
                                                                       - common) else b)
                other = b if drop == a else a
                notes.append(f"start {peaks[drop].frequency_hz:.6g} Hz: dropped (it ended "
                             f"on the mode started at {peaks[other].frequency_hz:.6g} Hz, "
                             f"{fits[other].frequency_hz:.6g} Hz)")
                keep.remove(drop)
                changed = True
                break
    return [peaks[k] for k in keep], [fits[k] for k in keep], notes


def diagram_estimate(frequency_hz: float, damping_ratio: float, frequency_std_hz: float,
                     damping_ratio_std: float, band_hz: tuple[float, float],
                     resolution_hz: float = math.nan) -> ModalFitResult:
    """A selected pole as a result: its median frequency and damping over the diagram's
    orders, with ``estimate +- 1.96 std`` of their scatter over the orders as the interval
    (``ci_method="diagram"``: a spread, not a confidence interval of a fit).

    Examples
    --------
    >>> diagram_estimate(851.6, 0.0012, 0.05, 1e-4, (800.0, 900.0)).ci_method
    'diagram'
    """
    half_f, half_z = 1.96 * frequency_std_hz, 1.96 * damping_ratio_std
    return ModalFitResult(
        frequency_hz=float(frequency_hz), damping_ratio=float(damping_ratio),
        ci95_hz=(frequency_hz - half_f, frequency_hz + half_f),
        ci95_damping=(damping_ratio - half_z, damping_ratio + half_z),
        frequency_std_hz=float(frequency_std_hz), damping_ratio_std=float(damping_ratio_std),
        residue=complex("nan"),
        peak_frequency_hz=float(frequency_hz), ci_method="diagram",
        band_hz=(float(band_hz[0]), float(band_hz[1])), resolution_hz=float(resolution_hz))
