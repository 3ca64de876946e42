"""Several response channels: mode shapes at the sensors from an FRF matrix, and the model's.

:func:`fit_mode_shapes` fits one set of poles common to every channel (p-LSCF,
:func:`flexarm.identify.lscf.lscf`) and then a residue per channel with the poles fixed (LSFD,
:func:`flexarm.identify.lscf.modal_residues`): the residues of one mode across the outputs are its
shape
at the sensors. :func:`model_shapes_at` gives the closed-loop model's shapes at the same
sensor positions, to set beside them with :func:`flexarm.identify.lscf.mac`.

Notes
-----
For an accelerometer at position x of link l the measured quantity is the absolute transverse
acceleration :math:`\\ddot w_l(x) = \\sum_i \\phi_{l,i}(x) \\ddot q_i`, with
:math:`\\phi_{l,i}` the shape of system mode i (:meth:`flexarm.modes.SystemModes.shape`) and
:math:`q_i` its modal coordinate. The servo couples the modal coordinates, so the shapes seen
in a closed-loop test are those of the closed loop's eigenvectors v_k:
:math:`\\Phi v_k^{(q)}`, with :math:`\\Phi_{si} = \\phi_{l_s,i}(x_s)`. A residue of mode k is
:math:`\\lambda_k^2 (\\Phi v_k^{(q)}) (w_k^T B)`: its column over the outputs is that shape
times one complex number, so the MAC compares them directly.

References
----------
.. [1] B. Peeters, H. Van der Auweraer, P. Guillaume, J. Leuridan, "The PolyMAX
   frequency-domain method: a new standard for modal parameter estimation?", Shock and
   Vibration 11 (2004) 395-409.
.. [2] R. J. Allemang, "The modal assurance criterion - twenty years of use and abuse",
   Sound and Vibration 37(8), 14-23, 2003.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError, ParameterError
from flexarm.identify.spectra import FRF
from flexarm.parameters import ArmParameters

pd = lazy_module("pandas")
control = lazy_module("control")

__all__ = [
    "ModeShapes",
    "accelerometer_rows",
    "fit_mode_shapes",
    "model_shapes_at",
    "shape_matrix",
]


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
        """One row per mode and sensor: ``mode``, ``sensor``, ``frequency_hz``,
        ``damping_ratio``, ``shape_re``, ``shape_im``.

        Examples
        --------
        >>> import numpy as np
        >>> s = ModeShapes(np.array([1.0]), np.array([0.01]), np.array([-0.06 + 6.28j]),
        ...                np.array([[1.0, 0.5j]]))
        >>> s.to_dataframe().shape
        (2, 6)
        """
        n_modes, n_sensors = self.mode_shape.shape
        mode, sensor = np.meshgrid(np.arange(n_modes), np.arange(n_sensors), indexing="ij")
        v = self.mode_shape.ravel()
        return pd.DataFrame({"mode": mode.ravel(), "sensor": sensor.ravel(),
                             "frequency_hz": self.frequency_hz[mode.ravel()],
                             "damping_ratio": self.damping_ratio[mode.ravel()],
                             "shape_re": v.real, "shape_im": v.imag})


def _unit_shapes(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` scaled to unit norm, largest component real and positive."""
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    big = np.take_along_axis(v, np.argmax(np.abs(v), axis=-1)[:, None], axis=-1)
    return v * np.conj(big) / np.abs(big)


def _from_poles(pole: np.ndarray, shapes: np.ndarray,
                residues: np.ndarray | None) -> ModeShapes:
    wn = np.abs(pole)
    return ModeShapes(frequency_hz=wn / (2 * np.pi), damping_ratio=-pole.real / wn, pole=pole,
                      mode_shape=_unit_shapes(shapes), residues=residues)


def fit_mode_shapes(estimate: FRF, *, band: tuple[float, float] | None = None,
                    bands: Sequence[tuple[float, float]] | None = None,
                    orders: Iterable[int] = range(2, 41, 2),
                    poles: Sequence[complex] | None = None,
                    residual_powers: Sequence[int] = (-2, 0, 2)) -> ModeShapes:
    """Common poles across all channels and a residue per channel: the shapes at the sensors.

    Parameters
    ----------
    estimate : FRF
        The FRF matrix (:func:`flexarm.identify.frf_matrix`).
    band : (float, float), optional
        Frequencies fitted [Hz] (one band); or give ``bands``.
    bands : sequence of (float, float), optional
        Several bands [Hz], each fitted on its own (poles and residues): an unweighted
        least-squares fit over decades of an accelerance is ruled by its high-frequency end,
        so a mode an order of magnitude below the others needs its own band.
    orders : iterable of int, optional
        Model orders of the p-LSCF stabilisation diagram (:func:`flexarm.identify.lscf.lscf`);
        orders
        too high for a band's bins are dropped.
    poles : sequence of complex, optional
        Continuous poles [rad/s] to use instead (e.g. from :func:`flexarm.identify.fit_modes`)
        with one ``band``; then ``orders`` is not used.
    residual_powers : sequence of int, optional
        Residual terms of the residue fit (:func:`flexarm.identify.lscf.modal_residues`).

    Returns
    -------
    ModeShapes
        Sorted by frequency; the shape of each mode is its residue column (one input) or the
        first left singular vector of its residue matrix (two inputs).

    Raises
    ------
    IdentificationError
        Neither or both of ``band`` and ``bands``, no pole found in a band, and what the
        residue fit refuses.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from flexarm.identify import frf_matrix
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(40000)
    >>> b, a = signal.iirpeak(10.0, 20.0, fs=100.0)
    >>> x = signal.lfilter(b, a, u)
    >>> est = frf_matrix(u, np.stack([x, -0.5 * x], axis=1), 100.0, nperseg=1024)
    >>> fit = fit_mode_shapes(est, band=(5.0, 15.0), orders=range(2, 12, 2))
    >>> fit.frequency_hz.round(1), fit.mode_shape.real.round(3)
    (array([10.]), array([[ 0.894, -0.447]]))
    """
    from flexarm.identify.lscf import lscf, modal_residues

    if (band is None) == (bands is None):
        raise IdentificationError("give one band or several bands, not both or neither")
    if bands is None:
        bands = [band]
    if poles is not None and len(bands) != 1:
        raise IdentificationError("poles: give them with one band")
    orders = list(orders)
    n_in = estimate.frf.shape[2]
    all_poles, all_shapes, all_residues = [], [], []
    for lo, hi in bands:
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise IdentificationError(f"band {lo!r}:{hi!r} Hz must have 0 < low < high")
        if poles is None:
            n_bins = int(np.sum((estimate.frequency_hz >= lo) & (estimate.frequency_hz <= hi)))
            usable = [o for o in orders if (o + 1) * (n_in + 1) < 2 * n_bins]
            if not usable:
                raise IdentificationError(f"band {lo:g}-{hi:g} Hz: {n_bins} bins are too few "
                                          "for any of the model orders")
            result = lscf(estimate.frequency_hz, estimate.frf, usable, band=(lo, hi),
                          residual_powers=residual_powers)
            pole = np.array([p.pole for p in result.poles], dtype=complex)
        else:
            pole = np.atleast_1d(np.asarray(poles, dtype=complex))
        if pole.size == 0:
            raise IdentificationError(f"no physical pole found in {lo:g}-{hi:g} Hz")
        fit = modal_residues(estimate.frequency_hz, estimate.frf, pole, band=(lo, hi),
                             residual_powers=residual_powers)
        all_poles.append(pole)
        all_shapes.append(fit.mode_shape)
        all_residues.append(fit.residues)
    pole = np.concatenate(all_poles)
    order = np.argsort(np.abs(pole))
    return _from_poles(pole[order], np.concatenate(all_shapes)[order],
                       np.concatenate(all_residues)[order])


def shape_matrix(modes: object, positions: Sequence[tuple[int, float]], *,
                 params: ArmParameters | None = None) -> np.ndarray:
    """Shape values of every mode at the sensors: ``Phi[s, i] = phi_i(x_s)`` on link l_s.

    Parameters
    ----------
    modes : SystemModes
        Exact modes (:func:`flexarm.modes.system_modes`).
    positions : sequence of (int, float)
        Sensor positions: link (1 or 2) and distance from the link's root x [m], on the beam
        (0 <= x <= L_l) or, with ``params``, on the rigid tip body beyond it
        (L_l < x <= L_l + o_tl, the tip offset: link 2's payload centre at x = L_2 + o_t2).
    params : ArmParameters, optional
        The arm the modes are of; needed for points on the tip bodies only.

    Returns
    -------
    ndarray, shape (n_sensors, n_modes)
        Transverse displacement per unit modal coordinate [m]: w_l(x), which in the model
        (docs/model.md) is the absolute displacement across the link's undeformed axis, the
        hub's and the elbow's rigid rotations included (w_1'(0) is the hub angle); on the tip
        body w_l(L_l) + (x - L_l) w_l'(L_l), the point moving rigidly with the beam's end.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.modes import system_modes
    >>> modes = system_modes(default_parameters(), 0.0, 3, shoulder_stiffness=0.0)
    >>> shape_matrix(modes, [(1, 0.25), (1, 0.5)]).shape
    (2, 3)
    """
    if len(positions) == 0:
        raise ParameterError("positions: give at least one (link, x) sensor position")
    n = int(np.asarray(modes.omega).size)
    rows = []
    for s, (link, x) in enumerate(positions):
        if link not in (1, 2):
            raise ParameterError(f"positions[{s}]: link {link!r} must be 1 or 2")
        x = float(x)
        beam = None if params is None else (params.link1 if link == 1 else params.link2)
        if beam is not None and beam.length < x <= beam.length * (1 + 1e-12) + beam.tip_offset:
            end = beam.length
            rows.append([float(modes.shape(i, link, end) + (x - end) * modes.shape(i, link, end, 1))
                         for i in range(n)])
        else:
            rows.append([float(modes.shape(i, link, x)) for i in range(n)])
    return np.array(rows)


def accelerometer_rows(system: control.StateSpace, modes: object,
                       positions: Sequence[tuple[int, float]], *,
                       params: ArmParameters | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Output rows (C, D) of accelerometers at ``positions`` for a continuous closed loop.

    The acceleration is ``Phi q''`` with ``q''`` read off the rows of ``A x + B u`` that
    belong to the modal rates (states named ``..q<i>_dot``).

    Parameters
    ----------
    system : control.StateSpace
        Continuous closed loop built on ``modes`` (:func:`flexarm.statespace.closed_loop`).
    modes : SystemModes
        The modes the loop was built from.
    positions : sequence of (int, float)
        Sensor positions (link, x [m]), as in :func:`shape_matrix`.
    params : ArmParameters, optional
        The arm, for points on the tip bodies (:func:`shape_matrix`).

    Returns
    -------
    (ndarray, ndarray)
        C of shape (n_sensors, n_states) and D of shape (n_sensors, n_inputs) [m/s² per unit
        state and per unit input].

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.modes import system_modes
    >>> from flexarm.statespace import closed_loop
    >>> params = default_parameters()
    >>> modes = system_modes(params, 0.0, 3, shoulder_stiffness=0.0)
    >>> c, d = accelerometer_rows(closed_loop(params, 0.0, 8.7, modes=modes), modes, [(1, 0.5)])
    >>> c.shape, d.shape
    ((1, 6), (1, 2))
    """
    a, b = np.asarray(system.A, float), np.asarray(system.B, float)
    phi = shape_matrix(modes, positions, params=params)
    n = phi.shape[1]
    labels = list(system.state_labels)
    rate = [next((k for k, name in enumerate(labels) if name.endswith(f"q{i}_dot")), None)
            for i in range(1, n + 1)]
    if None in rate or system.isdtime(strict=True):
        raise ParameterError("system: a continuous closed loop whose states are the modes' "
                             "q<i>, q<i>_dot is needed")
    return phi @ a[rate], phi @ b[rate]


def model_shapes_at(params: ArmParameters, theta2: float,
                    positions: Sequence[tuple[int, float]], *,
                    kp: float | tuple[float, float], n_modes: int = 5,
                    damping_ratio: float | Sequence[float] = 0.0) -> ModeShapes:
    """The closed loop's oscillatory modes and their shapes at sensor positions.

    Parameters
    ----------
    params : ArmParameters
        Arm and motors.
    theta2 : float
        Elbow angle [rad].
    positions : sequence of (int, float)
        Sensor positions (link, x [m]) as in :func:`shape_matrix` (points on the tip bodies
        included); the quantity is the absolute transverse displacement across the link's
        undeformed axis (or acceleration: the same shape), rigid rotations included.
    kp : float or (float, float)
        K_P [V/rad] of the shoulder servo (elbow locked), or (K_P1, K_P2) for both servos.
    n_modes : int, optional
        System modes kept (free hub; and free elbow with two servos).
    damping_ratio : float or sequence of float, optional
        Structural modal damping of the flexible modes [-].

    Returns
    -------
    ModeShapes
        Oscillatory closed-loop poles by frequency, shapes ``Phi v_k`` (see the module notes).

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> shapes = model_shapes_at(default_parameters(), 0.0, [(1, 0.5), (2, 0.54)], kp=8.7,
    ...                          n_modes=3)
    >>> shapes.frequency_hz.round(3), shapes.mode_shape.shape
    (array([0.174, 0.919]), (2, 2))
    """
    from flexarm.modes import system_modes
    from flexarm.statespace import closed_loop

    two = isinstance(kp, (tuple, list, np.ndarray))
    modes = system_modes(params, theta2, n_modes, shoulder_stiffness=0.0,
                         elbow_stiffness=0.0 if two else math.inf)
    system = closed_loop(params, theta2, kp, damping_ratio=damping_ratio, modes=modes)
    a = np.asarray(system.A, float)
    labels = list(system.state_labels)
    n = int(np.asarray(modes.omega).size)
    disp = [next(k for k, name in enumerate(labels) if name.endswith(f"q{i}"))
            for i in range(1, n + 1)]
    lam, vec = np.linalg.eig(a)
    osc = np.flatnonzero(lam.imag > 1e-9 * np.abs(lam))
    osc = osc[np.argsort(np.abs(lam[osc]))]
    shapes = (shape_matrix(modes, positions, params=params) @ vec[disp][:, osc]).T
    return _from_poles(lam[osc], shapes, None)
