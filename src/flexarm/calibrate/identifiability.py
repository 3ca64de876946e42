"""Identifiability: which combinations of the free parameters the frequencies determine.

The weighted Jacobian J_w of the residuals (f_model - f) / sigma with respect to the
log-parameters ln p has singular values s_k: the combination along the k-th right singular
vector is known to a relative standard error 1/s_k. A direction known worse than
``max_relative_sigma`` is not identified and is named in a sentence (a parameter without
effect, parameters that scale together, or two that trade off), docs/calibration.md
section 3.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flexarm.calibrate.names import join_names

__all__: list[str] = []  # the fit's step; CalibrationResult carries what it found


@dataclass(frozen=True)
class Identifiability:
    """The singular value decomposition of a weighted Jacobian, read for identifiability.

    Attributes
    ----------
    singular_values : numpy.ndarray
        Descending [-] (relative parameter units).
    vt : numpy.ndarray
        Right singular vectors, one per row, in the order of ``singular_values``.
    weak : numpy.ndarray of bool
        The directions not identified.
    sentences : tuple of str
        One sentence per weak direction, naming the parameters involved.
    involved : frozenset of int
        Indices of the parameters that take part in some weak direction.
    """

    singular_values: np.ndarray
    vt: np.ndarray
    weak: np.ndarray
    sentences: tuple[str, ...]
    involved: frozenset[int]

    def covariance_log(self) -> np.ndarray:
        """(J_w^T J_w)^-1 of the log-parameters with the weak directions left out [-]."""
        s, weak = self.singular_values, self.weak
        inv_s2 = np.where(weak, 0.0, 1.0 / np.where(weak, 1.0, s) ** 2)
        return (self.vt.T * inv_s2) @ self.vt


def identifiability(jac: np.ndarray, labels: Sequence[str], max_relative_sigma: float
                    ) -> Identifiability:
    """The identified and unidentified directions of a weighted Jacobian.

    Parameters
    ----------
    jac : numpy.ndarray, shape (n_rows, n_parameters)
        d((f_model - f) / sigma) / d ln p.
    labels : sequence of str
        The parameters' short names, one per column.
    max_relative_sigma : float
        A direction whose relative standard error exceeds this is not identified [-]; so is
        one below 1e-9 of the largest singular value (numerically zero).

    Returns
    -------
    Identifiability

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.calibrate.identifiability import identifiability
    >>> jac = np.array([[1.0, -1.0], [2.0, -2.0], [3.0, -3.0]]) * 100  # only the ratio is seen
    >>> identifiability(jac, ["EI1", "EI2"], 1.0).sentences[0][:48]
    'EI1 and EI2 move in proportion: scaling them by '
    """
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    weak = s < max(1.0 / max_relative_sigma, s[0] * 1e-9)
    sentences, involved = [], set()
    for k in np.flatnonzero(weak):
        text, who = _direction_sentence(vt[k], labels)
        sentences.append(text)
        involved.update(who)
    return Identifiability(s, vt, weak, tuple(sentences), frozenset(involved))


def _direction_sentence(vector: np.ndarray, labels: Sequence[str], significant: float = 0.2
                        ) -> tuple[str, list[int]]:
    """A sentence naming the parameter combination along a (near-)null direction."""
    v = vector / np.max(np.abs(vector))
    involved = [j for j in range(v.size) if abs(v[j]) >= significant]  # in the order given
    names = [labels[j] for j in involved]
    if len(involved) == 1:
        return (f"the frequencies do not depend on {names[0]} (in this model and these "
                f"configurations): it cannot be estimated; fix it", involved)
    signs = np.sign(v[involved])
    if np.all(signs == signs[0]):
        spread = np.abs(v[involved])
        together = "in proportion" if spread.min() > 0.7 else "together"
        return (f"{join_names(names)} move {together}: scaling them by one factor leaves the "
                "frequencies unchanged, so only their ratios are informative; fix one of them",
                involved)
    up = [labels[j] for j in involved if v[j] > 0]
    down = [labels[j] for j in involved if v[j] < 0]
    return (f"the data cannot separate {join_names(up)} from {join_names(down)}: raising the "
            "first and lowering the second (in relative terms) leaves the frequencies "
            "unchanged; fix one of them", involved)
