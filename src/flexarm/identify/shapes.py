"""Mode shapes from FRFs with the poles fixed, and their comparison: arrays in, shapes out.

:func:`modal_residues` fits, with the poles fixed, a residue matrix per pole to an FRF array of
shape ``(n_freq, n_outputs, n_inputs)`` (the least-squares frequency-domain step, LSFD, of
[1]_): the residues of one pole across the outputs are its shape at the sensors.
:class:`ModeShapes` holds poles and shapes; :func:`mac` compares two shapes (Allemang's modal
assurance criterion, [2]_). Nothing here knows the arm: the model's shapes at the same sensors
are :func:`flexarm.compare.model_shapes_at`'s. The poles common to every channel of an FRF
matrix and their shapes in one call: :func:`flexarm.identify.lscf.fit_mode_shapes`.

References
----------
.. [1] B. Peeters, H. Van der Auweraer, P. Guillaume, J. Leuridan, "The PolyMAX
   frequency-domain method: a new standard for modal parameter estimation?", Shock and
   Vibration 11 (2004) 395-409. https://doi.org/10.1155/2004/523692
.. [2] R. J. Allemang, "The modal assurance criterion - twenty years of use and abuse",
   Sound and Vibration 37(8), 14-23, 2003.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError
from flexarm.identify._arrays import band_mask, check_frf, check_weights, real_imag, unit_rows

if TYPE_CHECKING:
    from matplotlib.axes import Axes

pd = lazy_module("pandas")

__all__ = ["ModalResidues", "ModeShapes", "continuous_pole", "mac", "modal_frf", "modal_residues"]


@dataclass(frozen=True, eq=False)
class ModeShapes:
    """Poles and mode shapes at the sensors.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n_modes,)
        Undamped natural frequency of each pole [Hz].
    damping_ratio : ndarray, shape (n_modes,)
        Damping ratio [-].
    pole : ndarray of complex, shape (n_modes,)
        Continuous pole s_k (upper half plane) [rad/s].
    mode_shape : ndarray of complex, shape (n_modes, n_sensors)
        Unit-norm shape, largest component real and positive [-].
    residues : ndarray of complex, shape (n_modes, n_outputs, n_inputs), or None
        Fitted residues [output unit / input unit · rad/s]; None for a model's shapes.
    """

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    pole: np.ndarray
    mode_shape: np.ndarray
    residues: np.ndarray | None = None

    def to_dataframe(self) -> pd.DataFrame:
        """One row per mode and sensor: ``mode`` (numbered from 1), ``sensor`` (index of
        the sensor, from 0), ``frequency_hz``, ``damping_ratio``, ``shape_re``, ``shape_im``.

        Returns
        -------
        pandas.DataFrame

        Examples
        --------
        >>> import numpy as np
        >>> s = ModeShapes(np.array([1.0]), np.array([0.01]), np.array([-0.06 + 6.28j]),
        ...                np.array([[1.0, 0.5j]]))
        >>> s.to_dataframe()[["mode", "sensor"]].values.tolist()
        [[1, 0], [1, 1]]
        """
        n_modes, n_sensors = self.mode_shape.shape
        mode, sensor = np.meshgrid(np.arange(n_modes), np.arange(n_sensors), indexing="ij")
        v = self.mode_shape.ravel()
        return pd.DataFrame({"mode": mode.ravel() + 1, "sensor": sensor.ravel(),
                             "frequency_hz": self.frequency_hz[mode.ravel()],
                             "damping_ratio": self.damping_ratio[mode.ravel()],
                             "shape_re": v.real, "shape_im": v.imag})

    def plot(self, ax: Axes | None = None) -> Axes:
        """Each mode's shape over the sensors: the real part of its unit shape (largest entry
        real and positive) against the sensor number, one line per mode, labelled with its
        frequency.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; by default a new :class:`matplotlib.figure.Figure` of its own (no
            pyplot state).

        Returns
        -------
        matplotlib.axes.Axes

        Examples
        --------
        >>> import numpy as np
        >>> s = ModeShapes(np.array([1.0, 3.0]), np.array([0.01, 0.02]),
        ...                np.array([-0.06 + 6.28j, -0.4 + 18.8j]),
        ...                np.array([[0.6, 0.8], [0.8, -0.6]]))
        >>> [line.get_label() for line in s.plot().get_lines()][:2]
        ['mode 1, 1 Hz', 'mode 2, 3 Hz']
        """
        from flexarm.tools import new_axes

        ax = new_axes(ax)
        sensors = np.arange(1, self.mode_shape.shape[1] + 1)
        for k, shape in enumerate(self.mode_shape):
            ax.plot(sensors, shape.real, marker="o",
                    label=f"mode {k + 1}, {self.frequency_hz[k]:.4g} Hz")
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_xticks(sensors)
        ax.set_xlabel("sensor")
        ax.set_ylabel("shape (real part, unit norm)")
        ax.legend(fontsize="small")
        ax.grid(True, alpha=0.3)
        return ax

    @classmethod
    def from_poles(cls, pole: np.ndarray, shapes: np.ndarray,
                   residues: np.ndarray | None = None) -> ModeShapes:
        """The shapes of continuous poles: frequency and damping from each pole, every shape
        scaled to unit norm with its largest component real and positive.

        Parameters
        ----------
        pole : ndarray of complex, shape (n_modes,)
            Continuous poles s_k, upper half plane [rad/s].
        shapes : ndarray of complex, shape (n_modes, n_sensors)
            A shape per pole, any scale [-].
        residues : ndarray of complex, shape (n_modes, n_outputs, n_inputs), optional
            The fitted residues, if any [output unit / input unit · rad/s].

        Returns
        -------
        ModeShapes

        Examples
        --------
        >>> import numpy as np
        >>> s = ModeShapes.from_poles(np.array([2 * np.pi * (-0.01 + 1j)]), np.array([[-2j, 1j]]))
        >>> s.frequency_hz.round(3).tolist(), s.mode_shape.real.round(3).tolist()
        ([1.0], [[0.894, -0.447]])
        """
        pole = np.asarray(pole, dtype=complex)
        wn = np.abs(pole)
        return cls(frequency_hz=wn / (2 * np.pi), damping_ratio=-pole.real / wn, pole=pole,
                   mode_shape=_phase_normalised(np.asarray(shapes, dtype=complex)),
                   residues=residues)



def mac(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Modal assurance criterion ``|a^H b|^2 / (|a|^2 |b|^2)`` of complex vectors.

    Parameters
    ----------
    a, b : array_like, shape (..., n)
        Mode vectors (broadcast against each other) [-].

    Returns
    -------
    ndarray
        MAC in [0, 1], shape of the broadcast leading axes.

    Examples
    --------
    >>> float(mac([1, 1j], [2, 2j])), float(mac([1, 0], [0, 1]))
    (1.0, 0.0)
    """
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    num = np.abs(np.sum(np.conj(a) * b, axis=-1)) ** 2
    den = np.sum(np.abs(a) ** 2, axis=-1) * np.sum(np.abs(b) ** 2, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, 0.0)


def continuous_pole(frequency_hz: float, damping_ratio: float) -> complex:
    """The continuous pole ``s`` (upper half plane) of a natural frequency and damping ratio.

    Parameters
    ----------
    frequency_hz : float
        Undamped natural frequency ``|s| / 2 pi`` [Hz].
    damping_ratio : float
        ``-Re(s) / |s|`` [-]; at or above 1 the pole is real.

    Returns
    -------
    complex
        ``s`` [rad/s].

    Examples
    --------
    >>> s = continuous_pole(1.0, 0.6)
    >>> round(s.real, 6), round(s.imag, 6)
    (-3.769911, 5.026548)
    """
    wn = 2 * np.pi * frequency_hz
    return complex(-damping_ratio * wn, wn * math.sqrt(max(1 - damping_ratio ** 2, 0.0)))


def modal_frf(frequency_hz: ArrayLike, poles: ArrayLike,
              residues: ArrayLike | None = None) -> np.ndarray:
    """The FRF of modes: ``sum_k R_k / (i w - s_k) + conj(R_k) / (i w - conj(s_k))``.

    Parameters
    ----------
    frequency_hz : array_like, shape (n_freq,)
        Frequencies [Hz].
    poles : array_like of complex, shape (k,)
        Continuous poles ``s_k``, upper half plane (their conjugates are added) [rad/s].
    residues : array_like of complex, shape (k,) or (k, n_outputs, n_inputs), optional
        Residues ``R_k`` [output unit / input unit · rad/s]; default 1 each.

    Returns
    -------
    ndarray of complex, shape (n_freq,) or (n_freq, n_outputs, n_inputs)
        One FRF with a residue per pole, else the FRF matrix [output unit / input unit].

    Examples
    --------
    >>> h = modal_frf([9.0, 10.0, 11.0], [continuous_pole(10.0, 0.02)])
    >>> int(np.argmax(np.abs(h)))
    1
    """
    iw = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    poles = np.atleast_1d(np.asarray(poles, dtype=complex))
    r = np.ones(poles.size, complex) if residues is None else np.asarray(residues, complex)
    matrix = r.reshape(poles.size, -1, 1) if r.ndim == 1 else r
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.einsum("fk,kom->fom", 1 / (iw[:, None] - poles[None, :]), matrix)
        h = h + np.einsum("fk,kom->fom", 1 / (iw[:, None] - np.conj(poles)[None, :]),
                          np.conj(matrix))
    return h[:, 0, 0] if r.ndim == 1 else h


def _phase_normalised(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` scaled to unit norm, largest component real and positive (a zero row
    stays zero)."""
    v = unit_rows(v)
    big = np.argmax(np.abs(v), axis=-1)
    ref = np.take_along_axis(v, big[..., None], axis=-1)
    return v * np.conj(ref) / np.where(np.abs(ref) > 0, np.abs(ref), 1.0)


# ---------------------------------------------------------------------------------------------
# residues with the poles fixed (LSFD)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ModalResidues:
    """Residues and mode shapes with the poles fixed, from :func:`modal_residues`.

    Attributes
    ----------
    pole : ndarray of complex, shape (k,)
        The fixed poles [rad/s].
    residues : ndarray of complex, shape (k, n_outputs, n_inputs)
        ``R_k`` of ``H = sum_k R_k / (i w - s_k) + conj(R_k) / (i w - conj(s_k)) + residuals``
        [output unit / input unit · rad/s].
    mode_shape : ndarray of complex, shape (k, n_outputs)
        First left singular vector of each ``R_k`` (its only column with one input), unit norm,
        largest component real and positive.
    residual_powers : tuple of int
        Powers ``p`` of the residual terms ``c_p (i w / w_c)^p``.
    residual_coefficients : ndarray, shape (n_residual_terms, n_outputs, n_inputs)
        Their real coefficients ``c_p`` [output unit / input unit].
    omega_c : float
        Reference frequency ``w_c`` of the residual terms (centre of the band) [rad/s].
    """

    pole: np.ndarray
    residues: np.ndarray
    mode_shape: np.ndarray
    residual_powers: tuple[int, ...]
    residual_coefficients: np.ndarray
    omega_c: float

    def to_dataframe(self) -> pd.DataFrame:
        """The residues as a table, one row per pole, output and input.

        Returns
        -------
        pandas.DataFrame
            Columns mode (the pole's number, from 1), output, input (indices, from 0),
            frequency_hz, damping_ratio,
            residue_real, residue_imag [output unit / input unit · rad/s].
        """
        k, n_out, m = self.residues.shape
        mode, out, inp = np.meshgrid(np.arange(k), np.arange(n_out), np.arange(m),
                                     indexing="ij")
        wn = np.abs(self.pole)
        with np.errstate(invalid="ignore", divide="ignore"):
            zeta = -self.pole.real / wn
        r = self.residues.ravel()
        return pd.DataFrame({"mode": mode.ravel() + 1, "output": out.ravel(),
                             "input": inp.ravel(),
                             "frequency_hz": (wn / (2 * np.pi))[mode.ravel()],
                             "damping_ratio": zeta[mode.ravel()],
                             "residue_real": r.real, "residue_imag": r.imag})

    def synthesize(self, frequency_hz) -> np.ndarray:
        """The fitted FRF at ``frequency_hz`` [Hz], shape (n_freq, n_outputs, n_inputs).

        Parameters
        ----------
        frequency_hz : array_like, shape (n_freq,)
            Frequencies [Hz].
        """
        iw = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        h = modal_frf(frequency_hz, self.pole, self.residues)
        with np.errstate(divide="ignore", invalid="ignore"):
            for p, c in zip(self.residual_powers, self.residual_coefficients):
                h = h + ((iw / self.omega_c) ** p)[:, None, None] * c[None]
        return h


def modal_residues(frequency_hz: ArrayLike, frf: ArrayLike, poles: ArrayLike, *,
                   weights: ArrayLike | None = None,
                   band: tuple[float, float] | None = None,
                   residual_powers: Sequence[int] = (-2, 0, 2)) -> ModalResidues:
    """Least-squares residues and residual terms with the poles fixed (LSFD).

    Parameters
    ----------
    frequency_hz : array_like, shape (n_freq,)
        Frequencies [Hz].
    frf : array_like, shape (n_freq, n_outputs, n_inputs)
        FRF [output unit / input unit].
    poles : array_like of complex, shape (k,)
        Continuous poles ``s_k`` [rad/s] (their conjugates are added).
    weights : array_like, shape (n_freq,) or (n_freq, n_outputs), optional
        Weight of each equation (as in :func:`flexarm.identify.lscf.lscf_poles`); default 1.
    band : (float, float), optional
        Frequencies fitted [Hz]; default all finite bins above 0 Hz.
    residual_powers : sequence of int, optional
        Residual terms ``c_p (i w / w_c)^p`` with real ``c_p``, ``w_c`` the band centre:
        ``-2`` the lower residual of a receptance (modes below the band), ``0`` a constant
        (upper residual of a receptance, lower one of an accelerance), ``2`` the upper residual
        of an accelerance. ``()`` fits the modes alone.

    Returns
    -------
    ModalResidues

    Notes
    -----
    The model, real-linear in ``Re R_k``, ``Im R_k`` and ``c_p``, is fitted to the real and
    imaginary parts of each FRF by ``numpy.linalg.lstsq``; every output and input has the same
    columns, so one solve per output gives all its inputs. This is the least-squares
    frequency-domain (LSFD) step of [2], with full residue matrices rather than mode shapes
    times fixed participation factors.

    References
    ----------
    .. [2] B. Peeters et al., Shock and Vibration 11 (2004) 395-409.

    Examples
    --------
    >>> import numpy as np
    >>> f = np.linspace(1, 20, 400)
    >>> s = continuous_pole(10.0, 0.02)                            # 10 Hz, 2 %
    >>> fit = modal_residues(f, modal_frf(f, [s], [3j]), [s], residual_powers=())
    >>> r = complex(fit.residues[0, 0, 0])
    >>> round(abs(r.real), 9), round(r.imag, 9)
    (0.0, 3.0)
    """
    frequency_hz, frf = check_frf(frequency_hz, frf)
    w = check_weights(weights, frequency_hz, frf)
    mask, (lo, hi) = band_mask(frequency_hz, frf, band)
    poles = np.atleast_1d(np.asarray(poles, dtype=complex))
    powers = tuple(int(p) for p in residual_powers)
    n_col = 2 * poles.size + len(powers)
    if 2 * mask.sum() < n_col:
        raise IdentificationError(f"band {lo:g}-{hi:g} Hz: {mask.sum()} bins are too few for "
                                  f"{poles.size} poles and {len(powers)} residual terms")
    iw = 2j * np.pi * frequency_hz[mask]
    omega_c = float(np.pi * (lo + hi)) if lo > 0 else float(np.pi * hi)
    a = 1 / (iw[:, None] - poles[None, :])
    b = 1 / (iw[:, None] - np.conj(poles)[None, :])
    cols = [a + b, 1j * (a - b)] + [((iw / omega_c) ** p)[:, None] for p in powers]
    g = np.concatenate(cols, axis=1)                                      # (n_f, n_col)
    n_out, m = frf.shape[1:]
    k = poles.size
    residues = np.empty((k, n_out, m), complex)
    coeff = np.empty((len(powers), n_out, m))
    h = frf[mask]
    for o in range(n_out):
        wo = w[mask, o][:, None]
        sol, *_ = np.linalg.lstsq(real_imag(wo * g), real_imag(wo * h[:, o, :]), rcond=None)
        residues[:, o, :] = sol[:k] + 1j * sol[k:2 * k]
        coeff[:, o, :] = sol[2 * k:]
    if m == 1:
        shape = residues[:, :, 0]
    else:
        shape = np.array([np.linalg.svd(r)[0][:, 0] for r in residues]).reshape(k, n_out)
    return ModalResidues(pole=poles, residues=residues, mode_shape=_phase_normalised(shape),
                         residual_powers=powers, residual_coefficients=coeff, omega_c=omega_c)
