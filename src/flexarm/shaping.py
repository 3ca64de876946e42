"""Input shapers: commands that do not excite the arm's modes, scheduled on the elbow angle.

An input shaper is a sequence of impulses (times t_i [s], amplitudes A_i summing to 1); the
command is the desired reference convolved with it, so a step becomes a staircase. A linear
mode of natural frequency omega and damping ratio zeta, excited by the shaped command, is left
with the fraction V(omega, zeta) of the vibration the unshaped command leaves (eq. 8 of [1]):

    V = exp(-zeta omega t_n) sqrt(C^2 + S^2),
    C = sum_i A_i exp(zeta omega t_i) cos(omega_d t_i),
    S = sum_i A_i exp(zeta omega t_i) sin(omega_d t_i),

with omega_d = omega sqrt(1 - zeta^2) and t_n the last impulse's time.

* :func:`zv`, :func:`zvd`, :func:`zvdd`: zero vibration at the design point, with zero first
  (ZVD) and second (ZVDD) derivatives with respect to the frequency ([1], [3]);
* :func:`ei`: extra insensitive, V equal to a vibration tolerance at the design point, with a
  zero slope there and V = 0 at one frequency below and one above ([2]);
* :func:`convolve`: multi-mode shapers as the convolution of single-mode ones ([3]); the
  convolution's V at any mode is the product of its factors' V there;
* :func:`scheduled_shaper`: the shaper for the closed loop's own poles at an elbow angle
  (:func:`flexarm.statespace.closed_loop_poles`), with the shoulder servo alone or both servos.

References
----------
.. [1] N. C. Singer and W. P. Seering, "Preshaping command inputs to reduce system
   vibration", Journal of Dynamic Systems, Measurement, and Control 112(1), 76-82, 1990.
   https://doi.org/10.1115/1.2894142
.. [2] W. Singhose, W. Seering and N. Singer, "Residual vibration reduction using vector
   diagrams to generate shaping inputs", Journal of Mechanical Design 116(2), 654-659, 1994.
   https://doi.org/10.1115/1.2919428
.. [3] W. Singhose, "Command shaping for flexible systems: a review of the first 50 years",
   International Journal of Precision Engineering and Manufacturing 10(4), 153-168, 2009.
   https://doi.org/10.1007/s12541-009-0084-2
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from flexarm import validation
from flexarm.errors import ModelError, ParameterError
from flexarm.parameters import ArmParameters
from flexarm.poles import Poles
from flexarm.tools import new_axes

if TYPE_CHECKING:  # annotations only: the servo layer is imported where it is used
    import pandas as pd
    from matplotlib.axes import Axes

    from flexarm.statespace import ModalModel

__all__ = [
    "HINGE_DAMPING",
    "KINDS",
    "Shaper",
    "convolve",
    "design",
    "ei",
    "guaranteed_residual",
    "residual_vibration",
    "scheduled_shaper",
    "sensitivity",
    "shaper_from_poles",
    "unshaped",
    "vibration_modes",
    "zv",
    "zvd",
    "zvdd",
]

#: The shaper kinds by name (``none`` is the unshaped command, one unit impulse).
KINDS = ("none", "zv", "zvd", "zvdd", "ei")

#: Oscillatory closed-loop poles damped more than this are not vibration modes of the arm
#: (the elbow hinge mode of the two-servo loop has zeta 0.4-0.9, docs/model.md) and are not
#: numbered among the modes a scheduled shaper may target [-].
HINGE_DAMPING = 0.3

#: Impulses closer than this [s] are merged by :func:`convolve` (a ZVD on two modes whose
#: half periods add up to the same time gives coincident impulses).
_MERGE_S = 1e-12


@dataclass(frozen=True, eq=False)
class Shaper:
    """An input shaper: impulses at ``times_s`` with ``amplitudes`` summing to 1.

    Attributes
    ----------
    times_s : numpy.ndarray
        Impulse times, ascending, the first 0 [s].
    amplitudes : numpy.ndarray
        Impulse amplitudes (sum 1) [-].
    kind : str
        One of :data:`KINDS` (the kind of every factor of a convolution).
    frequency_hz : numpy.ndarray
        Natural (undamped) frequency of each mode it was designed for [Hz].
    damping_ratio : numpy.ndarray
        Damping ratio of each of those modes [-].
    vibration_tolerance : float or None
        The EI shaper's tolerance V_tol [-]; None for the other kinds.
    modes : tuple of int
        The mode numbers designed for (1 = the lowest), when known; else ().
    notes : tuple of str
        What the design assumed or dropped, in words.
    """

    times_s: np.ndarray
    amplitudes: np.ndarray
    kind: str
    frequency_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    damping_ratio: np.ndarray = field(default_factory=lambda: np.zeros(0))
    vibration_tolerance: float | None = None
    modes: tuple[int, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        """Time from the first to the last impulse: the delay the shaper adds [s]."""
        return float(self.times_s[-1] - self.times_s[0])

    @property
    def n_impulses(self) -> int:
        """Number of impulses."""
        return int(self.times_s.size)

    def residual(self, omega: np.ndarray | float, damping_ratio: np.ndarray | float
                 ) -> np.ndarray:
        """V(omega, zeta) of this shaper (:func:`residual_vibration`) [-]."""
        return residual_vibration(self.times_s, self.amplitudes, omega, damping_ratio)

    def command(self, time_s: np.ndarray, step: float = 1.0) -> np.ndarray:
        """The shaped step: ``step`` times the sum of the amplitudes of impulses at or before
        each time (a staircase) [unit of ``step``]."""
        t = np.asarray(time_s, dtype=float)
        reached = t[..., np.newaxis] >= self.times_s
        return step * (reached * self.amplitudes).sum(axis=-1)

    def to_dict(self) -> dict:
        """JSON-ready: ``kind``, ``times_s``, ``amplitudes``, ``duration_s``, the design
        modes' ``frequency_hz`` and ``damping_ratio``, ``vibration_tolerance``, ``notes``."""
        return {"kind": self.kind, "modes": list(self.modes),
                "frequency_hz": self.frequency_hz.tolist(),
                "damping_ratio": self.damping_ratio.tolist(),
                "vibration_tolerance": self.vibration_tolerance,
                "duration_s": self.duration_s, "times_s": self.times_s.tolist(),
                "amplitudes": self.amplitudes.tolist(), "notes": list(self.notes)}

    def to_dataframe(self) -> pd.DataFrame:  # pandas imported here only
        """One row per impulse: ``times_s`` [s], ``amplitudes`` [-].

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        return pd.DataFrame({"times_s": self.times_s, "amplitudes": self.amplitudes})

    def plot(self, ax: Axes | None = None) -> Axes:
        """The impulses as stems (amplitude against time); returns the axes.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; a new figure (no pyplot state) when None.
        """
        ax = new_axes(ax)
        ax.stem(self.times_s, self.amplitudes, basefmt=" ")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("impulse amplitude [-]")
        return ax


def residual_vibration(times_s: np.ndarray, amplitudes: np.ndarray,
                       omega: np.ndarray | float,
                       damping_ratio: np.ndarray | float) -> np.ndarray:
    """Residual vibration V(omega, zeta) of an impulse sequence (eq. 8 of [1]).

    Parameters
    ----------
    times_s : array_like
        Impulse times t_i [s].
    amplitudes : array_like
        Impulse amplitudes A_i [-] (a shaper's sum to 1).
    omega : float or array_like
        Natural (undamped) frequency of the mode [rad/s], > 0.
    damping_ratio : float or array_like
        Its damping ratio zeta, 0 <= zeta < 1 [-]; broadcast against ``omega``.

    Returns
    -------
    numpy.ndarray
        The amplitude of the vibration left after the last impulse, as a fraction of that of
        a single unit impulse at t = 0 (1 for the unshaped command) [-].

    Notes
    -----
    V = exp(-zeta omega t_n) |sum_i A_i exp((zeta omega + i omega_d) t_i)|, omega_d = omega
    sqrt(1 - zeta^2): the vibration after t_n is the sum of the damped sinusoids each impulse
    starts, and this is its amplitude relative to one unit impulse's at the same time.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.shaping import residual_vibration

    Two half impulses half a period apart cancel an undamped mode of 1 rad/s:

    >>> float(residual_vibration([0.0, np.pi], [0.5, 0.5], 1.0, 0.0)) < 1e-15
    True
    >>> float(residual_vibration([0.0], [1.0], 2.0, 0.05))
    1.0
    """
    t = np.asarray(times_s, dtype=float)
    a = np.asarray(amplitudes, dtype=float)
    if t.ndim != 1 or t.shape != a.shape or t.size == 0:
        raise ParameterError(f"times_s and amplitudes: one-dimensional, of one length (got "
                             f"{t.shape} and {a.shape})")
    w, z = np.broadcast_arrays(np.asarray(omega, dtype=float),
                               np.asarray(damping_ratio, dtype=float))
    if np.any(~np.isfinite(w)) or np.any(w <= 0):
        raise ParameterError("omega: must be finite and > 0 [rad/s]")
    if np.any(~np.isfinite(z)) or np.any(z < 0) or np.any(z >= 1):
        raise ParameterError("damping_ratio: must lie in [0, 1) [-]")
    w, z = w[..., np.newaxis], z[..., np.newaxis]
    wd = w * np.sqrt(1.0 - z * z)
    phase = np.exp(z * w * (t - t[-1])) * np.exp(1j * wd * t)
    return np.abs((a * phase).sum(axis=-1))


def _checked_mode(frequency_hz: float, damping_ratio: float) -> tuple[float, float]:
    f = validation.positive("frequency_hz", frequency_hz, "Hz")
    z = validation.nonnegative("damping_ratio", damping_ratio)
    if z >= 1:
        raise ParameterError(f"damping_ratio = {z!r}: a mode with zeta >= 1 does not "
                             "oscillate and needs no shaper")
    return f, z


def _half_period_and_k(frequency_hz: float, damping_ratio: float) -> tuple[float, float]:
    """Half the damped period T_d / 2 [s] and K = exp(-zeta pi / sqrt(1 - zeta^2)) [-]."""
    f, z = _checked_mode(frequency_hz, damping_ratio)
    root = math.sqrt(1.0 - z * z)
    return 1.0 / (2.0 * f * root), math.exp(-z * math.pi / root)


def _binomial(frequency_hz: float, damping_ratio: float, order: int, kind: str) -> Shaper:
    """ZV (order 1), ZVD (2), ZVDD (3): amplitudes binomial(n, i) K^i / (1 + K)^n at
    i T_d / 2 ([1], [3])."""
    half, k = _half_period_and_k(frequency_hz, damping_ratio)
    i = np.arange(order + 1)
    amplitudes = np.array([math.comb(order, j) for j in i], dtype=float) * k**i
    return Shaper(times_s=i * half, amplitudes=amplitudes / amplitudes.sum(), kind=kind,
                  frequency_hz=np.array([float(frequency_hz)]),
                  damping_ratio=np.array([float(damping_ratio)]))


def zv(frequency_hz: float, damping_ratio: float = 0.0) -> Shaper:
    """The zero-vibration (ZV) shaper: two impulses half a damped period apart ([1]).

    Parameters
    ----------
    frequency_hz : float
        Natural (undamped) frequency of the mode [Hz].
    damping_ratio : float
        Its damping ratio, 0 <= zeta < 1 [-].

    Returns
    -------
    Shaper
        Amplitudes 1 / (1 + K), K / (1 + K) at 0, T_d / 2, with K = exp(-zeta pi / sqrt(1 -
        zeta^2)) and T_d = 1 / (f sqrt(1 - zeta^2)).

    Examples
    --------
    >>> from flexarm.shaping import zv
    >>> shaper = zv(0.5)
    >>> shaper.times_s.tolist(), shaper.amplitudes.tolist()
    ([0.0, 1.0], [0.5, 0.5])
    """
    return _binomial(frequency_hz, damping_ratio, 1, "zv")


def zvd(frequency_hz: float, damping_ratio: float = 0.0) -> Shaper:
    """The zero-vibration-and-derivative (ZVD) shaper: three impulses over a damped period.

    V and dV/domega are zero at the design point ([1]).

    Parameters
    ----------
    frequency_hz : float
        Natural (undamped) frequency of the mode [Hz].
    damping_ratio : float
        Its damping ratio, 0 <= zeta < 1 [-].

    Returns
    -------
    Shaper
        Amplitudes (1, 2K, K^2) / (1 + K)^2 at 0, T_d / 2, T_d.

    Examples
    --------
    >>> from flexarm.shaping import zvd
    >>> shaper = zvd(0.5)
    >>> shaper.times_s.tolist(), shaper.amplitudes.tolist(), shaper.duration_s
    ([0.0, 1.0, 2.0], [0.25, 0.5, 0.25], 2.0)
    """
    return _binomial(frequency_hz, damping_ratio, 2, "zvd")


def zvdd(frequency_hz: float, damping_ratio: float = 0.0) -> Shaper:
    """The ZVDD shaper: four impulses over one and a half damped periods ([3]).

    V and its first two derivatives with respect to the frequency are zero at the design
    point.

    Parameters
    ----------
    frequency_hz : float
        Natural (undamped) frequency of the mode [Hz].
    damping_ratio : float
        Its damping ratio, 0 <= zeta < 1 [-].

    Returns
    -------
    Shaper
        Amplitudes (1, 3K, 3K^2, K^3) / (1 + K)^3 at 0, T_d / 2, T_d, 3 T_d / 2.

    Examples
    --------
    >>> from flexarm.shaping import zvdd
    >>> zvdd(0.5).amplitudes.tolist()
    [0.125, 0.375, 0.375, 0.125]
    """
    return _binomial(frequency_hz, damping_ratio, 3, "zvdd")


def _ei_equations(x: np.ndarray, w: float, z: float, tol: float) -> np.ndarray:
    """The EI conditions on (A1, A2, t2, t3, r_lo, r_hi) (A3 = 1 - A1 - A2; r = omega / w)."""
    a1, a2, t2, t3, r_lo, r_hi = x
    t = np.array([0.0, t2, t3])
    a = np.array([a1, a2, 1.0 - a1 - a2])

    def vector(r: float) -> complex:
        om = r * w
        wd = om * math.sqrt(1.0 - z * z)
        return complex((a * np.exp(z * om * (t - t3)) * np.exp(1j * wd * t)).sum())

    h = 1e-6
    v0 = abs(vector(1.0))
    slope = (abs(vector(1.0 + h)) - abs(vector(1.0 - h))) / (2 * h)
    lo, hi = vector(r_lo), vector(r_hi)
    return np.array([v0 - tol, slope, lo.real, lo.imag, hi.real, hi.imag])


def ei(frequency_hz: float, damping_ratio: float = 0.0, vibration_tolerance: float = 0.05
       ) -> Shaper:
    """The extra-insensitive (EI) shaper: three impulses, V = V_tol at the design point ([2]).

    Parameters
    ----------
    frequency_hz : float
        Natural (undamped) frequency of the mode [Hz].
    damping_ratio : float
        Its damping ratio, 0 <= zeta < 0.3 [-].
    vibration_tolerance : float
        V_tol, the residual vibration allowed at the design point, 0 < V_tol < 0.3 [-]
        (5 % is the usual choice).

    Returns
    -------
    Shaper
        For zeta = 0 the closed form of [2]: (1 + V_tol) / 4, (1 - V_tol) / 2,
        (1 + V_tol) / 4 at 0, T / 2, T. For zeta > 0 the same conditions solved numerically
        (see Notes).

    Notes
    -----
    The conditions ([2]): the amplitudes sum to 1; V(omega_m) = V_tol and dV/domega = 0 at
    the design frequency omega_m (a local maximum); V = 0 at one frequency below and one
    above it. With damping the six unknowns (two amplitudes, two times, the two
    zero-vibration frequencies) are found by :func:`scipy.optimize.fsolve` from the undamped
    solution; Singhose's curve fits [3] approximate the same solution.

    Examples
    --------
    >>> from flexarm.shaping import ei
    >>> shaper = ei(0.5, 0.0, 0.05)
    >>> shaper.amplitudes.round(6).tolist(), shaper.times_s.round(6).tolist()
    ([0.2625, 0.475, 0.2625], [0.0, 1.0, 2.0])
    >>> round(float(shaper.residual(2 * 3.141592653589793 * 0.5, 0.0)), 6)
    0.05
    """
    f, z = _checked_mode(frequency_hz, damping_ratio)
    tol = validation.positive("vibration_tolerance", vibration_tolerance)
    if not tol < 0.3:
        raise ParameterError(f"vibration_tolerance = {tol!r}: must lie in (0, 0.3) [-]")
    if not z < 0.3:
        raise ParameterError(f"damping_ratio = {z!r}: the EI shaper is designed here for "
                             "zeta < 0.3 [-]")
    period = 1.0 / f
    a1, a2 = (1 + tol) / 4, (1 - tol) / 2
    if z == 0:
        times, amplitudes = np.array([0.0, period / 2, period]), np.array([a1, a2, a1])
    else:
        from scipy import optimize

        w = 2 * math.pi * f
        r_zero = math.acos(-a2 / (2 * a1)) / math.pi  # the undamped lower zero
        start = np.array([a1, a2, period / 2, period, r_zero, 2 - r_zero])
        # the two zero-vibration frequencies kept on either side of the design frequency
        lower = [0.0, 0.0, 0.0, 0.0, 0.3, 1.0 + 1e-6]
        upper = [1.0, 1.0, 2 * period, 2 * period, 1.0 - 1e-6, 1.7]
        fit = optimize.least_squares(lambda y: _ei_equations(y, w, z, tol), start,
                                     bounds=(lower, upper), x_scale=[1, 1, period, period, 1, 1],
                                     xtol=1e-15, ftol=1e-15, gtol=1e-15)
        x = fit.x
        if np.max(np.abs(_ei_equations(x, w, z, tol))) > 1e-9:
            raise ModelError(f"ei: no EI shaper for zeta = {z:g}, V_tol = {tol:g} (the "
                             "conditions cannot all be met)")
        times = np.array([0.0, x[2], x[3]])
        amplitudes = np.array([x[0], x[1], 1.0 - x[0] - x[1]])
    return Shaper(times_s=times, amplitudes=amplitudes, kind="ei",
                  frequency_hz=np.array([f]), damping_ratio=np.array([z]),
                  vibration_tolerance=tol)


def unshaped() -> Shaper:
    """The unshaped command: one unit impulse at t = 0 (kind ``"none"``).

    Returns
    -------
    Shaper

    Examples
    --------
    >>> from flexarm.shaping import unshaped
    >>> unshaped().duration_s, float(unshaped().residual(1.0, 0.0))
    (0.0, 1.0)
    """
    return Shaper(times_s=np.zeros(1), amplitudes=np.ones(1), kind="none")


def design(kind: str, frequency_hz: float | Sequence[float],
           damping_ratio: float | Sequence[float] = 0.0, *,
           vibration_tolerance: float = 0.05) -> Shaper:
    """A shaper of one kind for one or several modes (convolved, lowest mode first).

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    frequency_hz : float or sequence of float
        Natural (undamped) frequency of each mode [Hz].
    damping_ratio : float or sequence of float
        Damping ratio of each mode (one value for all, or one per mode) [-].
    vibration_tolerance : float
        V_tol of an EI shaper [-]; not used by the other kinds.

    Returns
    -------
    Shaper

    Examples
    --------
    >>> from flexarm.shaping import design
    >>> shaper = design("zvd", [0.5, 2.0])
    >>> shaper.n_impulses, shaper.duration_s
    (9, 2.5)
    """
    if kind not in KINDS:
        raise ParameterError(f"kind = {kind!r}: must be one of {', '.join(KINDS)}")
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    z = np.atleast_1d(np.asarray(damping_ratio, dtype=float))
    if f.ndim != 1 or f.size == 0 or z.size not in (1, f.size):
        raise ParameterError(f"frequency_hz ({f.size}) and damping_ratio ({z.size}): one "
                             "damping ratio for all modes or one per mode")
    z = np.broadcast_to(z, f.shape)
    if kind == "none":
        return unshaped()
    single = {"zv": zv, "zvd": zvd, "zvdd": zvdd}
    parts = [ei(fi, zi, vibration_tolerance) if kind == "ei" else single[kind](fi, zi)
             for fi, zi in zip(f, z, strict=True)]
    return convolve(*parts)


def convolve(*shapers: Shaper) -> Shaper:
    """The convolution of shapers: every sum of impulse times, every product of amplitudes.

    Parameters
    ----------
    *shapers : Shaper
        One or more shapers (each with amplitudes summing to 1).

    Returns
    -------
    Shaper
        Impulses at coincident times merged. Its V at any (omega, zeta) is the product of
        the factors' V (the vector sums multiply); its duration the sum of theirs. Kind,
        design modes and tolerance are those of the factors (kind ``"mixed"`` when they
        differ).

    Examples
    --------
    >>> from flexarm.shaping import convolve, zv
    >>> both = convolve(zv(0.5), zv(1.0))
    >>> both.times_s.tolist(), both.amplitudes.tolist()
    ([0.0, 0.5, 1.0, 1.5], [0.25, 0.25, 0.25, 0.25])
    """
    if not shapers:
        raise ParameterError("convolve: give at least one shaper")
    times, amplitudes = np.zeros(1), np.ones(1)
    for s in shapers:
        times = (times[:, np.newaxis] + s.times_s[np.newaxis, :]).ravel()
        amplitudes = (amplitudes[:, np.newaxis] * s.amplitudes[np.newaxis, :]).ravel()
        order = np.argsort(times, kind="stable")
        times, amplitudes = times[order], amplitudes[order]
        new = np.concatenate([[True], np.diff(times) > _MERGE_S])
        groups = np.cumsum(new) - 1
        amplitudes = np.bincount(groups, weights=amplitudes)
        times = times[new]
    kinds = {s.kind for s in shapers if s.kind != "none"}
    tolerances = {s.vibration_tolerance for s in shapers if s.vibration_tolerance is not None}
    return Shaper(times_s=times, amplitudes=amplitudes,
                  kind=kinds.pop() if len(kinds) == 1 else ("none" if not kinds else "mixed"),
                  frequency_hz=np.concatenate([s.frequency_hz for s in shapers]),
                  damping_ratio=np.concatenate([s.damping_ratio for s in shapers]),
                  vibration_tolerance=tolerances.pop() if len(tolerances) == 1 else None,
                  modes=tuple(m for s in shapers for m in s.modes),
                  notes=tuple(n for s in shapers for n in s.notes))


def vibration_modes(poles: Poles) -> tuple[np.ndarray, np.ndarray]:
    """The vibration modes among a system's poles, numbered from 1 by frequency.

    Parameters
    ----------
    poles : Poles
        The system's poles (:func:`flexarm.statespace.closed_loop_poles`).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Natural frequencies [Hz] and damping ratios [-] of the oscillatory poles damped less
        than :data:`HINGE_DAMPING`, ascending in frequency.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.poles import split_poles
    >>> from flexarm.shaping import vibration_modes
    >>> poles = split_poles(np.array([-0.05 + 3j, -0.05 - 3j, -5 + 4j, -5 - 4j, -2.0]))
    >>> [a.round(4) for a in vibration_modes(poles)]  # the pole with zeta 0.78 left out
    [array([0.4775]), array([0.0167])]
    """
    keep = np.asarray(poles.damping_ratio) < HINGE_DAMPING
    return (np.asarray(poles.frequency_hz)[keep], np.asarray(poles.damping_ratio)[keep])


def scheduled_shaper(params: ArmParameters, theta2: float, kp: float,
                     modes: Sequence[int] = (1, 2, 3), kind: str = "zvd", *,
                     kp2: float | None = None, n_modes: int = 8,
                     damping_ratio: float = 0.0, vibration_tolerance: float = 0.05,
                     structure: ModalModel | None = None) -> Shaper:
    """The shaper for the closed loop's own modes at the elbow angle ``theta2``.

    Parameters
    ----------
    params : ArmParameters
        Arm and motors, e.g. Table 2 or a calibrated parameter file.
    theta2 : float
        Elbow angle [rad].
    kp : float
        Shoulder servo gain K_P [V/rad] (eq. A2).
    modes : sequence of int
        The vibration modes to shape, 1 = the lowest oscillatory closed-loop pole (poles
        damped more than :data:`HINGE_DAMPING` are not counted).
    kind : str
        One of :data:`KINDS`.
    kp2 : float, optional
        Elbow servo gain K_P2 [V/rad]: both joints servo-driven
        (:func:`flexarm.statespace.two_servo_loop`); None: the elbow locked.
    n_modes : int
        Free-hub (or, with ``kp2``, free-free) system modes in the closed-loop model.
    damping_ratio : float
        Structural modal damping ratio of the flexible modes [-].
    vibration_tolerance : float
        V_tol of an EI shaper [-].
    structure : ModalModel, optional
        The structure's modes to close the loop on instead of the exact ones (the ``modes``
        of :func:`flexarm.statespace.closed_loop`: free hub, or free-free with ``kp2``),
        e.g. computed once for a shaper and a simulated move at the same angle.

    Returns
    -------
    Shaper
        Designed on the natural frequency |s| / 2 pi and damping ratio of each chosen
        closed-loop pole s (:func:`flexarm.statespace.closed_loop_poles`); ``modes`` records
        the mode numbers.

    Raises
    ------
    ParameterError
        A mode number below 1 or repeated, or one the model does not have (give more
        ``n_modes``).

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters
    >>> from flexarm.shaping import scheduled_shaper
    >>> shaper = scheduled_shaper(default_parameters(), math.radians(90), 8.7)
    >>> shaper.frequency_hz.round(3), shaper.n_impulses, round(shaper.duration_s, 2)
    (array([0.217, 0.626, 4.427]), 27, 6.43)
    """
    from flexarm.statespace import closed_loop, closed_loop_poles  # the servo layer

    gain = kp if kp2 is None else (kp, kp2)
    poles = closed_loop_poles(closed_loop(params, theta2, gain, n_modes=n_modes,
                                          damping_ratio=damping_ratio, modes=structure))
    return shaper_from_poles(poles, modes, kind, vibration_tolerance=vibration_tolerance)


def shaper_from_poles(poles: Poles, modes: Sequence[int] = (1, 2, 3), kind: str = "zvd", *,
                      vibration_tolerance: float = 0.05) -> Shaper:
    """The shaper for chosen vibration modes among a system's poles.

    Parameters
    ----------
    poles : Poles
        E.g. :func:`flexarm.statespace.closed_loop_poles` of a closed loop, or
        :func:`flexarm.fem.fe_damped_poles`.
    modes : sequence of int
        Vibration modes to shape, 1 = the lowest oscillatory pole damped less than
        :data:`HINGE_DAMPING` (see :func:`vibration_modes`).
    kind : str
        One of :data:`KINDS`.
    vibration_tolerance : float
        V_tol of an EI shaper [-].

    Returns
    -------
    Shaper

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.poles import split_poles
    >>> from flexarm.shaping import shaper_from_poles
    >>> s = -0.01 * 2 * np.pi + 2j * np.pi * np.sqrt(1 - 0.01**2)   # 1 Hz, zeta 0.01
    >>> shaper = shaper_from_poles(split_poles(np.array([s, np.conj(s)])), modes=(1,))
    >>> shaper.frequency_hz.round(6), shaper.damping_ratio.round(6), shaper.n_impulses
    (array([1.]), array([0.01]), 3)
    """
    wanted = [validation.count("modes", m) for m in modes]
    if not wanted or len(set(wanted)) != len(wanted):
        raise ParameterError(f"modes = {tuple(modes)!r}: give distinct mode numbers >= 1")
    if kind == "none":
        return unshaped()
    f, z = vibration_modes(poles)
    if max(wanted) > f.size:
        raise ParameterError(f"modes = {tuple(modes)!r}: the model has {f.size} vibration "
                             "modes (give the closed loop more n_modes)")
    index = np.array(wanted) - 1
    shaper = design(kind, f[index], z[index], vibration_tolerance=vibration_tolerance)
    notes = []
    n_dropped = int(np.count_nonzero(np.asarray(poles.damping_ratio) >= HINGE_DAMPING))
    if n_dropped:
        notes.append(f"{n_dropped} oscillatory pole(s) damped more than zeta = "
                     f"{HINGE_DAMPING:g} (the elbow hinge) not counted as vibration modes")
    return Shaper(times_s=shaper.times_s, amplitudes=shaper.amplitudes, kind=shaper.kind,
                  frequency_hz=f[index], damping_ratio=z[index],
                  vibration_tolerance=shaper.vibration_tolerance, modes=tuple(wanted),
                  notes=tuple(notes))


def sensitivity(shaper: Shaper, frequency_error: np.ndarray | Sequence[float] = (
        -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)) -> np.ndarray:
    """Residual vibration of each design mode when its frequency is off by a fraction.

    Parameters
    ----------
    shaper : Shaper
        A shaper with its design modes (``frequency_hz``, ``damping_ratio``).
    frequency_error : array_like
        Relative errors e of the natural frequency: the mode is at f (1 + e) [-], > -1.

    Returns
    -------
    numpy.ndarray, shape (n_errors, n_modes)
        V of the whole shaper at (2 pi f_k (1 + e), zeta_k) for each error and mode [-].

    Examples
    --------
    >>> from flexarm.shaping import sensitivity, zv
    >>> sensitivity(zv(1.0), [-0.1, 0.0, 0.1]).round(4).ravel().tolist()
    [0.1564, 0.0, 0.1564]
    """
    e = np.atleast_1d(np.asarray(frequency_error, dtype=float))
    if np.any(~np.isfinite(e)) or np.any(e <= -1):
        raise ParameterError("frequency_error: must be finite and > -1 [-]")
    if shaper.frequency_hz.size == 0:
        return np.ones((e.size, 0))
    omega = 2 * np.pi * np.outer(1 + e, shaper.frequency_hz)
    zeta = np.broadcast_to(shaper.damping_ratio, omega.shape)
    return shaper.residual(omega, zeta)


def guaranteed_residual(shaper: Shaper, frequency_interval_hz: np.ndarray,
                        damping_interval: np.ndarray, *, n_grid: int = 41) -> np.ndarray:
    """The largest residual vibration of each mode over its interval of frequency and damping.

    Parameters
    ----------
    shaper : Shaper
        The shaper.
    frequency_interval_hz : array_like, shape (n_modes, 2)
        Each mode's natural-frequency interval (low, high) [Hz], e.g. an identification's
        95 % interval.
    damping_interval : array_like, shape (n_modes, 2)
        Each mode's damping-ratio interval (low, high) [-], clipped to [0, 0.99].
    n_grid : int
        Grid points across each frequency interval (7 across each damping interval).

    Returns
    -------
    numpy.ndarray, shape (n_modes,)
        max V over the grid of each mode's box [-]: the residual the shaper guarantees for a
        mode whose frequency and damping lie in their intervals (to the grid's resolution);
        NaN where an interval is not finite (no guarantee).

    Examples
    --------
    >>> from flexarm.shaping import guaranteed_residual, zvd
    >>> shaper = zvd(1.0, 0.01)
    >>> guaranteed_residual(shaper, [[0.99, 1.01]], [[0.005, 0.015]]).round(5).tolist()
    [0.0003]
    """
    f = np.asarray(frequency_interval_hz, dtype=float).reshape(-1, 2)
    z = np.asarray(damping_interval, dtype=float).reshape(-1, 2)
    if f.shape != z.shape:
        raise ParameterError(f"frequency_interval_hz {f.shape} and damping_interval "
                             f"{z.shape}: one (low, high) row per mode each")
    n_grid = validation.count("n_grid", n_grid, lo=2)
    out = np.full(f.shape[0], np.nan)
    for k, ((f_lo, f_hi), (z_lo, z_hi)) in enumerate(zip(f, z, strict=True)):
        if not np.all(np.isfinite([f_lo, f_hi, z_lo, z_hi])) or f_lo <= 0:
            continue
        freq = np.linspace(f_lo, f_hi, n_grid)
        zeta = np.clip(np.linspace(z_lo, z_hi, 7), 0.0, 0.99)
        omega, damping = np.meshgrid(2 * np.pi * freq, zeta)
        out[k] = float(np.max(shaper.residual(omega, damping)))
    return out
