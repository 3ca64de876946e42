"""Exact dynamic stiffness of an Euler-Bernoulli beam and its field between the ends.

For harmonic motion at circular frequency omega, a uniform beam of flexural rigidity EI,
mass per length m and length L satisfies EI w'''' = m omega^2 w (eq. 3 of [1]) with
beta^4 = m omega^2 / EI (eq. 5). Its exact dynamic stiffness matrix D(omega) relates the end
displacements d = [w(0), w'(0), w(L), w'(L)] to the generalised end forces
f = [EI w'''(0), -EI w''(0), -EI w'''(L), EI w''(L)] (the boundary terms of Hamilton's
principle): f = D d. The stationary value of V - omega^2 T over the beam, for given ends, is
d^T D d / 2, so assembling D with the rigid bodies gives the exact characteristic matrix of
the arm.

The entries are written in forms that neither overflow nor lose precision:

* for x = beta L >= 1, numerator and denominator of the classical expressions are divided by
  cosh x (so only tanh x and sech x appear);
* for x < 1, where 1 - cos x cosh x ~ x^4 / 6 would cancel, the Taylor series in x^4 is used
  (coefficients from the closed forms, exact rationals; truncation below 1e-18).

The deflection field between the ends is represented in a basis that is well conditioned for
the x at hand: the Krylov-Duncan functions (as power series) for x < 2 and
{sin, cos, exp(-beta X), exp(-beta (L - X))} for x >= 2.

References
----------
.. [1] Milford & Asokanthan (1999), eqs. (3)-(5).
.. [2] W. H. Wittrick and F. W. Williams, "A general algorithm for computing natural
   frequencies of elastic structures", Q. J. Mech. Appl. Math. 24(3), 263-284, 1971.
   https://doi.org/10.1093/qjmam/24.3.263
.. [3] J. R. Banerjee, "Dynamic stiffness formulation for structural elements: a general
   approach", Computers & Structures 63(1), 101-103, 1997.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "beam_dynamic_stiffness",
    "clamped_clamped_count",
    "field_coefficients",
    "field_values",
]

# Taylor coefficients (in powers x^0, x^4, ..., x^28) of the six distinct entries of
# D L^3 / EI, derived symbolically from the closed forms (docs/model.md).
_SERIES = {
    "d00": (12, -13 / 35, -59 / 161700, -551 / 794593800, -753689 / 547264866456000,
            -52483633 / 19090422758206800000, -16106073149 / 2932807391352313675200000,
            -379400509601 / 34582542540613618264560000000),
    "d01": (6, -11 / 210, -223 / 2910600, -3547 / 23837814000, -4215149 / 14228886527856000,
            -166313573 / 281149862439045600000, -131695884779 / 111446680871387919657600000,
            -3066008353643 / 1298766597636378108157920000000),
    "d02": (-12, -9 / 70, -1279 / 3880800, -5801 / 8475667200, -417329273 / 303549579260928000,
            -80596657487 / 29322889356605644800000,
            -626700893174417 / 114121401212301229729382400000,
            -40404478641956249 / 3682902450405187890702581760000000),
    "d03": (6, 13 / 420, 1681 / 23284800, 112631 / 762810048000, 41460911 / 140099805812736000,
            85141179649 / 143948729568791347200000,
            269708432379293 / 228242802424602459458764800000,
            5796157464381049 / 2455268300270125260468387840000000),
    "d11": (4, -1 / 105, -71 / 4365900, -127 / 3972969000, -20403571 / 320149946876760000,
            -65608307 / 515441414471583600000, -42507296387 / 167170021307081879486400000,
            -4218882069949 / 8305270611201049481115120000000),
    "d13": (2, 1 / 140, 1097 / 69854400, 899 / 28252224000, 5220181117 / 81958386400450560000,
            276451037 / 2172065878267084800000, 174108076817189 / 684728407273807378376294400000,
            437773105619154961 / 861799173394813966424404131840000000),
}
_SERIES_LIMIT = 1.0
_KRYLOV_LIMIT = 2.0


_NAMES = tuple(_SERIES)
_COEFFS = np.array([_SERIES[name] for name in _NAMES])  # (6, 8), powers x^0, x^4, ...


def _entry_array(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The six distinct entries of D L^3/EI (order of ``_SERIES``) and the delta of each x.

    Returns ``(entries, delta)``: entries of shape ``(6,) + x.shape`` and
    delta = (1 - cos x cosh x) / cosh x, the clamped-clamped frequency determinant (zero at
    the beam's poles; positive for 0 < x < 4.730). Only the branch each x needs is
    evaluated; an array of x on one side of the limit is done without masks.
    """
    x = np.asarray(x, dtype=float)
    out = np.empty((6, *x.shape))
    delta = np.empty(x.shape)
    small = x < _SERIES_LIMIT
    if np.all(small):
        out[...], delta[...] = _series_entries(x)
    elif not np.any(small):
        out[...], delta[...] = _closed_entries(x)
    else:
        out[:, small], delta[small] = _series_entries(x[small])
        out[:, ~small], delta[~small] = _closed_entries(x[~small])
    return out, delta


def _series_entries(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x4 = x * x
    x4 *= x4
    powers = np.empty((*x.shape, _COEFFS.shape[1]))  # x^0, x^4, ..., x^28
    powers[..., 0] = 1.0
    for i in range(1, _COEFFS.shape[1]):
        np.multiply(powers[..., i - 1], x4, out=powers[..., i])
    acc = np.moveaxis(powers @ _COEFFS.T, -1, 0)  # (x^4 < 1: the terms fall fast)
    # 1 - cos x cosh x = x^4/6 - x^8/2520 + x^12/7484400 - ... (alternating, x < 1)
    delta = x4 * (1 / 6 - x4 * (1 / 2520 - x4 / 7484400)) / np.cosh(x)
    return acc, delta


def _closed_entries(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s, c = np.sin(x), np.cos(x)
    ex = np.exp(-x)
    ex2 = ex * ex
    inverse = 1.0 / (1.0 + ex2)
    sech = 2.0 * ex * inverse
    tanh = (1.0 - ex2) * inverse
    delta = sech - c  # (1 - cos x cosh x) / cosh x
    x1 = x / delta
    x2 = x1 * x
    x3 = x2 * x
    st, ct, ss = s * tanh, c * tanh, s * sech
    out = np.empty((6, *x.shape))
    np.multiply(x3, s + ct, out=out[0, ...])
    np.multiply(x2, st, out=out[1, ...])
    np.multiply(x3, -(ss + tanh), out=out[2, ...])
    np.multiply(x2, 1.0 - c * sech, out=out[3, ...])
    np.multiply(x1, s - ct, out=out[4, ...])
    np.multiply(x1, tanh - ss, out=out[5, ...])
    return out, delta


def _entries(x: np.ndarray) -> dict[str, np.ndarray]:
    """The six distinct entries of D L^3/EI (without the powers of L) at x = beta L."""
    values, _ = _entry_array(x)
    return dict(zip(_NAMES, values))


def beam_dynamic_stiffness(omega: np.ndarray, *, flexural_rigidity: float,
                           mass_per_length: float, length: float) -> np.ndarray:
    """Exact 4x4 dynamic stiffness matrices D(omega) of a uniform beam.

    The beam's properties are keyword-only (three floats, easily swapped), as in
    :func:`field_coefficients` and :func:`field_values`.

    Parameters
    ----------
    omega : array_like
        Circular frequencies [rad/s], any shape ``S``.
    flexural_rigidity : float
        EI [N m^2].
    mass_per_length : float
        m [kg/m].
    length : float
        L [m].

    Returns
    -------
    ndarray, shape ``S + (4, 4)``
        D for the end displacements [w(0), w'(0), w(L), w'(L)] in [m, rad, m, rad].

    Notes
    -----
    With x = beta L and Delta = 1 - cos x cosh x ([3]; docs/model.md)::

        D = EI/(L^3 Delta) [[x^3(sC+cS), x^2 L sS, -x^3(s+S), x^2 L(C-c)], ...]

    where s, c = sin x, cos x and S, C = sinh x, cosh x. At omega = 0 it is the static
    stiffness of the Hermite cubic.

    Examples
    --------
    >>> import numpy as np

    At omega = 0 the matrix is the static stiffness, whose first entry is 12 EI / L^3
    (= 46.875 N/m for EI = 2 N m^2, L = 0.8 m); it stays symmetric at every frequency:

    >>> from flexarm.dynamic_stiffness import beam_dynamic_stiffness
    >>> D = beam_dynamic_stiffness(np.array([0.0, 50.0]), flexural_rigidity=2.0,
    ...                            mass_per_length=0.5, length=0.8)
    >>> D.shape
    (2, 4, 4)
    >>> round(float(D[0, 0, 0]), 6)
    46.875
    >>> bool(np.allclose(D, np.swapaxes(D, -1, -2)))
    True
    """
    omega = np.asarray(omega, dtype=float)
    beta = (mass_per_length * omega**2 / flexural_rigidity) ** 0.25
    e = _entries(beta * length)
    L = length
    d00, d01, d02, d03, d11, d13 = (e[k] for k in ("d00", "d01", "d02", "d03", "d11", "d13"))
    rows = [
        [d00, L * d01, d02, L * d03],
        [L * d01, L**2 * d11, -L * d03, L**2 * d13],
        [d02, -L * d03, d00, -L * d01],
        [L * d03, L**2 * d13, -L * d01, L**2 * d11],
    ]
    out = np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)
    return out * (flexural_rigidity / L**3)


def clamped_clamped_count(x: np.ndarray, delta: np.ndarray | None = None) -> np.ndarray:
    """Number of clamped-clamped natural frequencies of a beam below x = beta L.

    This is J_m of the Wittrick-Williams algorithm [2]: the roots of cos x cosh x = 1
    (x = 4.730, 7.853, 10.996, ...) below ``x``::

        J_m = i - (1 - (-1)^i sgn(1 - cos x cosh x)) / 2,   i = floor(x / pi)

    Parameters
    ----------
    x : array_like
        beta L [-], any shape.
    delta : array_like, optional
        (1 - cos x cosh x) / cosh x at ``x`` if already computed (as by the dynamic
        stiffness), whose sign is then used instead of evaluating it again.

    Returns
    -------
    ndarray of int
        J_m, the shape of ``x``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.dynamic_stiffness import clamped_clamped_count
    >>> clamped_clamped_count(np.array([4.0, 5.0, 8.0, 11.5])).tolist()
    [0, 1, 2, 3]
    """
    x = np.asarray(x, dtype=float)
    i = np.floor(x / np.pi)
    if delta is None:
        ex = np.exp(-x)
        delta = 2.0 * ex / (1.0 + ex * ex) - np.cos(x)
    sign = np.sign(delta)
    parity = np.where(np.mod(i, 2) == 0, 1.0, -1.0)
    return (i - (1.0 - parity * sign) / 2.0).astype(int)


# ---------------------------------------------------------------------------------------------
# The deflection field between the ends
# ---------------------------------------------------------------------------------------------

def _krylov(xi: np.ndarray) -> np.ndarray:
    """Krylov-Duncan functions [S, T, U, V](xi) as power series, shape ``xi.shape + (4,)``.

    S = (cosh + cos)/2, T = (sinh + sin)/2, U = (cosh - cos)/2, V = (sinh - sin)/2;
    S' = V, T' = S, U' = T, V' = U (derivatives in xi).
    """
    xi = np.asarray(xi, dtype=float)
    out = np.zeros((*xi.shape, 4))
    x4 = xi**4
    for j in range(4):
        # sum_k xi^(4k+j) / (4k+j)!, k = 0..9 (|xi| <= 2: truncation < 1e-24)
        term = np.ones_like(xi) if j == 0 else xi**j / float(np.prod(np.arange(1, j + 1)))
        acc = term.copy()
        for k in range(1, 10):
            n = 4 * k + j
            term = term * x4 / ((n - 3) * (n - 2) * (n - 1) * n)
            acc = acc + term
        out[..., j] = acc
    return out


def field_coefficients(omega: float, ends: np.ndarray, *, flexural_rigidity: float,
                       mass_per_length: float, length: float) -> tuple[str, np.ndarray]:
    """Coefficients of the exact deflection field for given end displacements.

    Parameters
    ----------
    omega : float
        Circular frequency [rad/s] (0 gives the static, Hermite-cubic field).
    ends : ndarray, shape (4,) or (4, k)
        [w(0), w'(0), w(L), w'(L)] [m, rad, m, rad]; several columns at once allowed.
    flexural_rigidity, mass_per_length, length : float
        The beam's EI [N m^2], m [kg/m] and L [m] (keyword-only).

    Returns
    -------
    basis : str
        ``"hermite"`` (omega = 0), ``"krylov"`` (beta L < 2) or ``"exponential"``.
    coefficients : ndarray, shape (4,) or (4, k)

    Examples
    --------
    >>> import numpy as np

    The field through given end displacements (here the far end moved 1 mm, beta L = 1.79):

    >>> from flexarm.dynamic_stiffness import field_coefficients, field_values
    >>> ends = np.array([0.0, 0.0, 1e-3, 0.0])
    >>> beam = {"flexural_rigidity": 2.0, "mass_per_length": 0.5, "length": 0.8}
    >>> basis, coeffs = field_coefficients(10.0, ends, **beam)
    >>> basis, coeffs.shape
    ('krylov', (4,))
    >>> field_values(basis, coeffs, np.array([0.0, 0.8]), omega=10.0, **beam).round(12)
    array([0.   , 0.001])
    """
    ends = np.asarray(ends, dtype=float)
    beta = (mass_per_length * omega**2 / flexural_rigidity) ** 0.25
    x = beta * length
    if omega == 0.0:
        return "hermite", ends.copy()
    if x < _KRYLOV_LIMIT:
        s_, t_, u_, v_ = _krylov(np.array(x))
        a = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [s_, t_, u_, v_], [v_, s_, t_, u_]])
    else:
        s, c, ex = np.sin(x), np.cos(x), np.exp(-x)
        a = np.array([[0.0, 1.0, 1.0, ex], [1.0, 0.0, -1.0, ex], [s, c, ex, 1.0],
                      [c, -s, -ex, 1.0]])
        kind = "exponential"
    scaled = ends.copy()
    scaled[1] = ends[1] / beta
    scaled[3] = ends[3] / beta
    coeffs = np.linalg.solve(a, scaled)
    return ("krylov" if x < _KRYLOV_LIMIT else kind), coeffs


def field_values(basis: str, coefficients: np.ndarray, x: np.ndarray, *,
                 flexural_rigidity: float, mass_per_length: float, length: float,
                 omega: float, derivative: int = 0) -> np.ndarray:
    """Deflection (or its ``derivative``-th derivative, 0 to 3) of the field at points ``x``.

    Parameters
    ----------
    basis : str
        As returned by :func:`field_coefficients`.
    coefficients : ndarray
        As returned by :func:`field_coefficients`.
    x : array_like
        Positions from the beam's root [m].
    flexural_rigidity, mass_per_length, length : float
        The beam's EI [N m^2], m [kg/m] and L [m] (keyword-only, like what follows).
    omega : float
        The field's circular frequency [rad/s].
    derivative : {0, 1, 2, 3}
        Order of the derivative in x.

    Returns
    -------
    ndarray
        Shape ``x.shape + coefficients.shape[1:]``; units [m] / [m]^(1 - derivative).

    Examples
    --------
    >>> import numpy as np

    The shear EI d3w/dx3 at the root of the exact field is the first end force D d:

    >>> from flexarm.dynamic_stiffness import (beam_dynamic_stiffness, field_coefficients,
    ...                                        field_values)
    >>> ends = np.array([0.0, 0.0, 1e-3, 0.0])
    >>> beam = {"flexural_rigidity": 2.0, "mass_per_length": 0.5, "length": 0.8}
    >>> basis, coeffs = field_coefficients(200.0, ends, **beam)
    >>> shear = 2.0 * field_values(basis, coeffs, np.array(0.0), omega=200.0, derivative=3,
    ...                            **beam)
    >>> force = beam_dynamic_stiffness(np.array(200.0), **beam) @ ends
    >>> basis, bool(np.isclose(shear, force[0], rtol=1e-9))
    ('exponential', True)
    """
    x = np.asarray(x, dtype=float)
    if basis == "hermite":
        z = x / length
        L = length
        # Hermite cubics and their derivatives in x (static field, omega = 0)
        polys = [
            (1 - 3 * z**2 + 2 * z**3, (-6 * z + 6 * z**2) / L, (-6 + 12 * z) / L**2,
             np.full_like(z, 12 / L**3)),
            (L * (z - 2 * z**2 + z**3), 1 - 4 * z + 3 * z**2, (-4 + 6 * z) / L,
             np.full_like(z, 6 / L**2)),
            (3 * z**2 - 2 * z**3, (6 * z - 6 * z**2) / L, (6 - 12 * z) / L**2,
             np.full_like(z, -12 / L**3)),
            (L * (-(z**2) + z**3), -2 * z + 3 * z**2, (-2 + 6 * z) / L,
             np.full_like(z, 6 / L**2)),
        ]
        funcs = np.stack([p[derivative] for p in polys], axis=-1)
        return funcs @ coefficients
    beta = (mass_per_length * omega**2 / flexural_rigidity) ** 0.25
    xi = beta * x
    if basis == "krylov":
        k = _krylov(xi)
        # d/dxi cycles [S, T, U, V] -> [V, S, T, U]
        order = np.roll(np.arange(4), derivative)
        funcs = k[..., order]
    else:
        s, c = np.sin(xi), np.cos(xi)
        e0 = np.exp(-xi)
        e1 = np.exp(-(beta * length - xi))
        trig = [(s, c), (c, -s), (-s, -c), (-c, s)][derivative]
        sign0 = (-1.0) ** derivative
        funcs = np.stack([trig[0], trig[1], sign0 * e0, e1], axis=-1)
    return funcs @ coefficients * beta**derivative
