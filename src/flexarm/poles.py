"""Poles of a damped linear system: the one result type for the FE and the state-space models.

:func:`split_poles` sorts complex poles s [rad/s] into oscillatory pairs and real poles;
:class:`Poles` holds them. Both :mod:`flexarm.fem` (the quadratic eigenproblem) and
:mod:`flexarm.statespace` (the closed loop) return it, so the two can be compared field by
field. This module imports neither of them.

Ordering (one convention for both): oscillatory poles (one of each conjugate pair, Im s > 0)
by ascending natural frequency |s|; real poles by ascending magnitude |s| (so a free hub's
rigid pole at s = 0 comes first, then the slowest decay).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only
    import pandas as pd
    from matplotlib.axes import Axes

__all__ = ["Poles", "split_poles"]


@dataclass(frozen=True, eq=False)
class Poles:
    """Poles of a system, as continuous-time equivalents s [rad/s].

    Attributes
    ----------
    frequency_hz : numpy.ndarray, shape (n_pairs,)
        Undamped natural frequency |s| / (2 pi) of each oscillatory pole pair, ascending [Hz].
    damping_ratio : numpy.ndarray, shape (n_pairs,)
        Damping ratio -Re(s) / |s| of each pair, in the order of ``frequency_hz`` [-].
    real_poles : numpy.ndarray, shape (n_real,)
        The real poles s, ascending magnitude [1/s].
    poles : numpy.ndarray of complex
        Every pole s: the oscillatory ones (Im s > 0, in the order of ``frequency_hz``),
        then the real ones [rad/s].
    dt : float or None
        Sample time of the system the poles came from [s]; None for continuous time. For a
        discrete system s = ln(z) / dt.

    Examples
    --------
    >>> p = split_poles(np.array([-1.0, -0.4 + 2j, -0.4 - 2j]))  # |s| = sqrt(4.16) rad/s
    >>> p.frequency_hz.round(4), p.real_poles
    (array([0.3246]), array([-1.]))
    """

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    real_poles: np.ndarray
    poles: np.ndarray
    dt: float | None = None

    @property
    def omega(self) -> np.ndarray:
        """Undamped natural circular frequency |s| of each pair [rad/s]."""
        return 2 * np.pi * self.frequency_hz

    def to_dataframe(self) -> pd.DataFrame:  # pandas imported here only
        """One row per pole: ``kind`` (oscillatory/real), ``frequency_hz``, ``damping_ratio``,
        ``real`` and ``imag`` of s.

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        n_osc = self.frequency_hz.size
        real_freq = np.abs(self.real_poles) / (2 * np.pi)
        return pd.DataFrame({
            "kind": ["oscillatory"] * n_osc + ["real"] * self.real_poles.size,
            "frequency_hz": np.concatenate([self.frequency_hz, real_freq]),
            "damping_ratio": np.concatenate([self.damping_ratio,
                                             np.where(self.real_poles < 0, 1.0, -1.0)]),
            "real": self.poles.real, "imag": self.poles.imag})

    def plot(self, ax: Axes | None = None) -> Axes:
        """The poles in the s-plane (and their conjugates); returns the axes.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; a new figure (no pyplot state) when None.
        """
        from flexarm.tools import new_axes

        ax = new_axes(ax)
        s = np.concatenate([self.poles, np.conj(self.poles[:self.frequency_hz.size])])
        ax.plot(s.real, s.imag, "x")
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
        return ax


def split_poles(p: np.ndarray, *, real_tol: float = 1e-9, scale: float = 0.0,
                dt: float | None = None) -> Poles:
    """Sort poles s into oscillatory pairs and real poles (the module's ordering).

    Parameters
    ----------
    p : ndarray of complex
        All poles s [rad/s], conjugate pairs included.
    real_tol : float
        A pole counts as real when ``|Im s| <= real_tol * max(|s|, scale)`` [-].
    scale : float
        A frequency floor [rad/s] below which the test is absolute: it catches a double zero
        pole split by round-off into +-1e-8 i (a free, undamped hub). 0: purely relative.
    dt : float, optional
        Sample time to record [s].

    Returns
    -------
    Poles

    Examples
    --------
    >>> import numpy as np

    The pair s = -0.1 +- 1j has |s| = sqrt(1.01) rad/s (0.15995 Hz) and damping ratio
    0.1 / sqrt(1.01) = 0.0995; the real poles come by ascending magnitude:

    >>> from flexarm.poles import split_poles
    >>> s = np.array([-2.0, 0.0, -0.5 + 3j, -0.5 - 3j, -0.1 + 1j, -0.1 - 1j])
    >>> poles = split_poles(s)
    >>> poles.frequency_hz.round(5), poles.damping_ratio.round(4)
    (array([0.15995, 0.48405]), array([0.0995, 0.1644]))
    >>> poles.real_poles
    array([ 0., -2.])
    """
    p = np.asarray(p, dtype=complex).ravel()
    is_real = np.abs(p.imag) <= real_tol * np.maximum(np.abs(p), scale)
    osc = p[~is_real & (p.imag > 0)]
    osc = osc[np.argsort(np.abs(osc))]
    real = p[is_real].real
    real = real[np.argsort(np.abs(real))]
    magnitude = np.abs(osc)
    zeta = -osc.real / magnitude + 0.0 if osc.size else np.zeros(0)
    return Poles(frequency_hz=magnitude / (2 * np.pi), damping_ratio=zeta, real_poles=real,
                 poles=np.concatenate([osc, real.astype(complex)]), dt=dt)
