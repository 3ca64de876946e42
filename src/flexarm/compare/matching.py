"""Mode matching: which identified frequency is which mode of the model.

One rule serves every comparison of identified with model modes in flexarm (the comparison
tables of ``flexarm identify``, the plan's statistics, the calibration's pairing of a
frequency table with the model, the MAC of a mode shape against the model's): a pair's
distance is the log-ratio of the frequencies, |ln(f / f_model)|, and a pair is accepted
within a gate ln(max_ratio) + k_sigma sigma / f, so that a frequency known to sigma may lie
k_sigma of its standard errors beyond the ratio. Each model mode takes one identified
frequency at most, and each identified frequency serves one model mode at most.

Two assignments are offered (``rule``):

* ``"closest_first"`` (default): the closest pairs (in units of their gate) are taken first;
  a frequency whose nearest mode is taken goes to its next-nearest within the gate.
* ``"mutual"``: a pair only when each is the other's nearest (a spurious peak beside a mode
  is left unmatched rather than given to a neighbouring mode).

The estimators of :mod:`flexarm.identify` know nothing of the arm: the LSCF selection takes
the model's expected frequency intervals as an input (``expected_hz``) and never calls this
module.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from flexarm.errors import ParameterError

__all__ = ["MATCH_RULES", "MAX_RATIO", "match_modes"]

#: The assignments :func:`match_modes` offers.
MATCH_RULES = ("closest_first", "mutual")
#: Default gate of :func:`match_modes`: matched frequencies are within this factor [-].
MAX_RATIO = 1.5


def match_modes(identified_hz: ArrayLike, model_hz: ArrayLike, *, max_ratio: float = MAX_RATIO,
                frequency_std_hz: ArrayLike | None = None, k_sigma: float = 0.0,
                modes: Sequence[int | None] | None = None,
                rule: str = "closest_first") -> list[int | None]:
    """For each model frequency, the index of the identified frequency matched to it, or None.

    Parameters
    ----------
    identified_hz : array_like
        Identified frequencies [Hz]; a non-positive or NaN one matches nothing.
    model_hz : array_like
        Model frequencies [Hz]; a non-positive or NaN one is matched by nothing.
    max_ratio : float
        Largest accepted ratio between matched frequencies, before the standard errors
        widen it [-]; ``math.inf``: no gate.
    frequency_std_hz : array_like, optional
        Standard error of each identified frequency [Hz]; with ``k_sigma``, widens its gate
        to ln(max_ratio) + k_sigma * frequency_std_hz / f. Default: no widening.
    k_sigma : float
        Standard errors added to the gate [-].
    modes : sequence of int or None, optional
        A model mode number (1-based) stated for each identified frequency, or None where
        unknown: a numbered frequency can match only that mode, and claims it before the
        unnumbered ones. Default: none stated.
    rule : {"closest_first", "mutual"}
        The assignment (see the module's description).

    Returns
    -------
    list of int or None
        One entry per model frequency: the 0-based index into ``identified_hz``.

    Raises
    ------
    ParameterError
        An unknown rule, a gate that is not positive, or inputs of mismatched lengths.

    Examples
    --------
    >>> from flexarm.compare import match_modes
    >>> match_modes([0.95, 4.4, 12.0], [0.18, 0.93, 4.5])
    [None, 0, 1]

    A spurious peak at 1.1 Hz beside a mode at 0.93 Hz: taken by the next mode (1.45 Hz)
    closest first, left unmatched by the mutual rule:

    >>> match_modes([0.92, 1.1], [0.93, 1.45]), match_modes([0.92, 1.1], [0.93, 1.45],
    ...                                                    rule="mutual")
    ([0, 1], [0, None])
    """
    if rule not in MATCH_RULES:
        raise ParameterError(f"rule = {rule!r}: must be one of {', '.join(MATCH_RULES)}")
    if not max_ratio > 1.0:
        raise ParameterError(f"max_ratio = {max_ratio!r}: must be > 1")
    f = np.atleast_1d(np.asarray(identified_hz, float))
    m = np.atleast_1d(np.asarray(model_hz, float))
    result: list[int | None] = [None] * m.size
    if f.size == 0 or m.size == 0:
        return result
    sigma = (np.zeros(f.shape) if frequency_std_hz is None
             else np.broadcast_to(np.asarray(frequency_std_hz, float), f.shape))
    stated = [None] * f.size if modes is None else list(modes)
    if len(stated) != f.size:
        raise ParameterError(f"modes: {len(stated)} entries for {f.size} identified "
                             "frequencies")
    with np.errstate(invalid="ignore", divide="ignore"):
        distance = np.abs(np.log(f[:, None] / m[None, :]))
        gate = math.log(max_ratio) + k_sigma * sigma / f
    usable = (f[:, None] > 0) & (m[None, :] > 0) & np.isfinite(distance)
    allowed = usable & (distance <= gate[:, None])
    for i, mode in enumerate(stated):
        if mode is not None and not (isinstance(mode, float) and math.isnan(mode)):
            own = int(mode) - 1
            allowed[i, [j for j in range(m.size) if j != own]] = False
    if rule == "mutual":
        near = np.where(usable, distance, np.inf)
        for i in range(f.size):
            j = int(np.argmin(near[i]))
            if allowed[i, j] and int(np.argmin(near[:, j])) == i:
                result[j] = i
        return result
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = distance / gate[:, None] if math.isfinite(max_ratio) else distance
    numbered = [mode is not None and not (isinstance(mode, float) and math.isnan(mode))
                for mode in stated]
    pairs = sorted((0 if numbered[i] else 1, float(scaled[i, j]), j, i)
                   for i, j in zip(*np.nonzero(allowed)))
    used: set[int] = set()
    for _, _, j, i in pairs:
        if result[j] is None and i not in used:
            result[j] = int(i)
            used.add(int(i))
    return result
