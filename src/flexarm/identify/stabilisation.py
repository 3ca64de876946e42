"""Stabilisation diagram, clustering and automatic selection of poles, shared by the estimators.

An estimator run at several model orders (p-LSCF, :func:`flexarm.identify.lscf.lscf_diagram`;
input-output SSI, :func:`flexarm.identify.ssi.ssi_diagram`) returns its poles of each order as
:class:`OrderPoles`; :func:`diagram_from_orders` flags each pole stable in frequency, damping and
mode vector against the nearest pole of the previous order and gathers them in one
:class:`StabilisationDiagram`. :func:`select_poles` picks the physical poles by clustering the
stable ones across orders and fits their residues with the poles fixed
(:func:`flexarm.identify.shapes.modal_residues`); :class:`LSCFResult` holds diagram and
selection, and :func:`fit_start` turns the selection into the starting points of the
whole-record modal fit. Arrays in, no knowledge of the arm.

References
----------
.. [2] B. Peeters, H. Van der Auweraer, P. Guillaume, J. Leuridan, "The PolyMAX
   frequency-domain method: a new standard for modal parameter estimation?", Shock and
   Vibration 11 (2004) 395-409. https://doi.org/10.1155/2004/523692
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm import validation
from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError, ParameterError
from flexarm.identify.peaks import Peak
from flexarm.identify.shapes import ModalResidues, continuous_pole, mac, modal_residues

if TYPE_CHECKING:
    from matplotlib.axes import Axes

pd = lazy_module("pandas")
hierarchy = lazy_module("scipy.cluster.hierarchy")  # on first use: start-up time

#: Poles at or above this damping ratio are dropped by the estimators of the package
#: (p-LSCF, SSI, the FRF-file and record pipelines) unless told otherwise [-]. 0.5, not less:
#: a mode narrower than the Welch bin a few bins above 0 Hz is seen through the window's
#: leakage with an apparent damping of 0.4-0.9 (docs/identification.md, section 10).
DEFAULT_MAX_DAMPING_RATIO = 0.5

__all__ = ["DEFAULT_MAX_DAMPING_RATIO", "LSCFResult", "OrderPoles", "SelectedPole",
           "StabilisationDiagram", "diagram_from_orders", "fit_start",
           "select_poles"]


# ---------------------------------------------------------------------------------------------
# the poles of each order and the diagram
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class OrderPoles:
    """Poles of one model order (stable, in band), from :func:`flexarm.identify.lscf.lscf_poles`
    (or an SSI order of :func:`flexarm.identify.ssi.ssi_diagram`).

    Attributes
    ----------
    order : int
        Model order ``n`` (degree of the matrix polynomials).
    pole : ndarray of complex, shape (k,)
        Continuous poles ``s = ln(z) / dt`` [rad/s], positive imaginary part.
    frequency_hz : ndarray, shape (k,)
        Undamped natural frequency ``|s| / 2 pi`` [Hz].
    damping_ratio : ndarray, shape (k,)
        ``-Re(s) / |s|`` [-].
    participation : ndarray of complex, shape (k, n_inputs)
        Participation factors ``l_k`` (left null vectors of ``A(z_k)``, unit norm).
    mode_shape : ndarray of complex, shape (k, n_outputs)
        ``B(z_k) u_k`` (unit norm): the mode vector over the outputs at this order.
    """

    order: int
    pole: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    participation: np.ndarray
    mode_shape: np.ndarray

    def to_dataframe(self) -> pd.DataFrame:
        """The poles as a table, one row per pole.

        Returns
        -------
        pandas.DataFrame
            Columns order, frequency_hz, damping_ratio, pole_real, pole_imag [rad/s].
        """
        return pd.DataFrame({"order": np.full(self.pole.size, self.order),
                             "frequency_hz": self.frequency_hz,
                             "damping_ratio": self.damping_ratio,
                             "pole_real": self.pole.real, "pole_imag": self.pole.imag})


@dataclass(frozen=True, eq=False)
class StabilisationDiagram:
    """Poles over model orders with their stability flags, from :func:`diagram_from_orders`.

    One entry per pole (all orders concatenated, in order then frequency), so the diagram is
    one table (:meth:`to_dataframe`).

    Attributes
    ----------
    orders : ndarray of int
        The model orders, increasing.
    order : ndarray of int, shape (n_poles,)
        Model order of each pole.
    pole : ndarray of complex, shape (n_poles,)
        Continuous poles [rad/s].
    frequency_hz, damping_ratio : ndarray, shape (n_poles,)
        Undamped natural frequency [Hz] and damping ratio [-].
    mode_shape : ndarray of complex, shape (n_poles, n_outputs)
        Mode vector at that order (unit norm).
    participation : ndarray of complex, shape (n_poles, n_inputs)
        Participation factors at that order (unit norm).
    mac_previous : ndarray, shape (n_poles,)
        MAC with the nearest-frequency pole of the previous order (NaN at the first order or
        when the previous order has no pole).
    stable_frequency, stable_damping, stable_vector : ndarray of bool, shape (n_poles,)
        Relative frequency change < ``f_tol``, relative damping change < ``zeta_tol``, MAC >
        ``mac_tol`` against that pole (``stable_vector`` is True with one output: a single
        output has no mode vector to compare).
    f_tol, zeta_tol, mac_tol : float
        The criteria used.
    f_tol_hz : float
        Absolute floor of the frequency tolerance [Hz] (``stable_frequency`` is
        ``|f - f_prev| < max(f_tol f_prev, f_tol_hz)``).
    frf_frequency_hz : ndarray, shape (n_freq,)
        Frequencies of the data [Hz] (``frequency_hz`` are the poles').
    frf : ndarray of complex, shape (n_freq, n_outputs, n_inputs)
        The FRF the poles were estimated from.
    weights : ndarray, shape (n_freq, n_outputs)
        The equation weights used.
    coherence : ndarray, shape (n_freq,) or None
        Coherence to draw behind the poles (mean over channels), if given.
    band : (float, float)
        Frequencies fitted [Hz].
    """

    orders: np.ndarray
    order: np.ndarray
    pole: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    mode_shape: np.ndarray
    participation: np.ndarray
    mac_previous: np.ndarray
    stable_frequency: np.ndarray
    stable_damping: np.ndarray
    stable_vector: np.ndarray
    f_tol: float
    zeta_tol: float
    mac_tol: float
    f_tol_hz: float
    frf_frequency_hz: np.ndarray
    frf: np.ndarray
    weights: np.ndarray
    coherence: np.ndarray | None
    band: tuple[float, float]

    @property
    def stable(self) -> np.ndarray:
        """Stable in frequency, damping and vector (bool, shape (n_poles,))."""
        return self.stable_frequency & self.stable_damping & self.stable_vector

    def at_order(self, order: int) -> np.ndarray:
        """Indices of the poles of one model order.

        Parameters
        ----------
        order : int
            A model order of :attr:`orders`.
        """
        return np.flatnonzero(self.order == order)

    def to_dataframe(self) -> pd.DataFrame:
        """The diagram as a table, one row per pole (CSV-able with ``.to_csv``).

        Returns
        -------
        pandas.DataFrame
            Columns order, frequency_hz, damping_ratio, mac_previous, stable_frequency,
            stable_damping, stable_vector, stable.
        """
        return pd.DataFrame({
            "order": self.order, "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio, "mac_previous": self.mac_previous,
            "stable_frequency": self.stable_frequency, "stable_damping": self.stable_damping,
            "stable_vector": self.stable_vector, "stable": self.stable})

    def plot(self, ax=None, *, selected: Sequence[SelectedPole] = (),
             expected_hz=None, reference_hz: Mapping[str, ArrayLike] | None = None) -> Axes:
        """Draw the stabilisation diagram: poles by order over frequency, the FRF behind.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; default a new :class:`matplotlib.figure.Figure` (no pyplot state).
        selected : sequence of SelectedPole, optional
            Poles to highlight (vertical line and star at their median order; a
            model-supported pole, ``support="model"``, an open star on a dashed line).
        expected_hz : array_like, shape (n_modes, 3), optional
            Model frequencies (centre, low, high) [Hz]: a dotted line and a shaded interval.
        reference_hz : mapping of str to array_like, optional
            Further model frequencies [Hz] drawn as dashed vertical lines, one colour per
            label (e.g. ``{"exact clamped": ..., "closed loop": ...}``).

        Returns
        -------
        matplotlib.axes.Axes
            The diagram's axes (its twins hold the FRF and the coherence).
        """
        if ax is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(9, 6), layout="constrained")
            FigureCanvasAgg(fig)
            ax = fig.add_subplot()
        lo, hi = self.band
        shown = (self.frf_frequency_hz >= lo) & (self.frf_frequency_hz <= hi)
        ax_h = ax.twinx()
        ax_h.semilogy(self.frf_frequency_hz[shown], np.sum(np.abs(self.frf[shown]), axis=(1, 2)),
                      color="0.6", lw=1, zorder=0, label="sum |H|")
        ax_h.set_ylabel("sum of |H|")
        if self.coherence is not None:
            ax_c = ax.twinx()
            ax_c.spines.right.set_position(("axes", 1.1))
            ax_c.plot(self.frf_frequency_hz[shown], self.coherence[shown], color="C9", lw=0.8,
                      alpha=0.6, label="coherence")
            ax_c.set_ylim(0, 1.05)
            ax_c.set_ylabel("coherence", color="C9")
        ax.set_zorder(ax_h.get_zorder() + 2)
        ax.patch.set_visible(False)
        if lo > 0 and hi >= 10 * lo:
            # a band of a decade or more: on a linear axis its lowest modes crowd together
            ax.set_xscale("log")
        sf, sd, sv = self.stable_frequency, self.stable_damping, self.stable_vector
        if self.frf.shape[1] == 1:
            sv = np.zeros_like(sv)          # one output: no vector to be stable in
        groups = [(~sf, ".", "0.5", "new / unstable"),
                  (sf & ~sd & ~sv, "+", "C1", "stable frequency"),
                  (sf & sd & ~sv, "x", "C2", "stable frequency, damping"),
                  (sf & ~sd & sv, "^", "C4", "stable frequency, vector"),
                  (sf & sd & sv, "o", "C0", "stable frequency, damping, vector")]
        for mask, marker, color, label in groups:
            if mask.any():
                ax.plot(self.frequency_hz[mask], self.order[mask], marker, color=color, ms=5,
                        ls="none", mfc="none" if marker == "o" else color, label=label)
        if expected_hz is not None:
            for i, (f, f_lo, f_hi) in enumerate(_check_expected(expected_hz)):
                ax.axvspan(f_lo, f_hi, color="C3", alpha=0.08, lw=0)
                ax.axvline(f, color="C3", ls=":", lw=1, label="model" if i == 0 else None)
        for k, (label, freqs) in enumerate((reference_hz or {}).items()):
            for i, f in enumerate(np.atleast_1d(np.asarray(freqs, dtype=float))):
                if lo <= f <= hi:
                    ax.axvline(f, color=("C5", "C6", "C8")[k % 3], ls="--", lw=1,
                               label=label if i == 0 else None)
        labelled = set()
        for p in selected:
            by_model = p.support == "model"
            label = "selected (model-supported)" if by_model else "selected"
            ax.axvline(p.frequency_hz, color="k", lw=0.8, alpha=0.6, ls="--" if by_model
                       else "-")
            ax.plot(p.frequency_hz, p.median_order, "*", color="C3", ms=14, mec="k",
                    mfc="none" if by_model else "C3",
                    label=None if label in labelled else label)
            labelled.add(label)
        ax.set_xlim(lo, hi)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("model order")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize="small")
        return ax


def _nearest(f_prev: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Index into sorted ``f_prev`` of the frequency nearest each ``f``."""
    j = np.clip(np.searchsorted(f_prev, f), 1, f_prev.size - 1) if f_prev.size > 1 else \
        np.zeros(f.size, int)
    if f_prev.size > 1:
        left = np.abs(f - f_prev[j - 1]) <= np.abs(f_prev[j] - f)
        j = np.where(left, j - 1, j)
    return j


def diagram_from_orders(poles: Sequence[OrderPoles], *, f_tol: float, zeta_tol: float,
                        f_tol_hz: float, mac_tol: float | None, frf_frequency_hz: np.ndarray,
                        frf: np.ndarray, weights: np.ndarray, coherence: np.ndarray | None,
                        band: tuple[float, float]) -> StabilisationDiagram:
    """The poles of each model order flagged stable against the previous order, as one diagram.

    Parameters
    ----------
    poles : sequence of OrderPoles
        The poles of each order, in increasing order, each sorted by frequency.
    f_tol, zeta_tol : float
        Stable in frequency: ``|f - f_prev| < max(f_tol f_prev, f_tol_hz)``; in damping:
        ``|zeta - zeta_prev| < zeta_tol zeta_prev``, against the pole of the previous order
        nearest in frequency [-].
    f_tol_hz : float
        Absolute floor of the frequency tolerance [Hz].
    mac_tol : float or None
        Stable in vector: MAC with that pole above ``mac_tol`` [-] (every pole of a single
        output passes from the second order on). None: the estimator has no mode vectors to
        compare; ``mac_previous`` is NaN and every pole stable in vector.
    frf_frequency_hz, frf, weights, coherence, band
        The data the poles were estimated from, drawn behind the diagram and used by the
        residue fit of :func:`select_poles` (see :class:`StabilisationDiagram`).

    Returns
    -------
    StabilisationDiagram

    Examples
    --------
    >>> import numpy as np
    >>> one = lambda n, f: OrderPoles(n, np.array([2j * np.pi * f]), np.array([f]),
    ...                               np.array([0.02]), np.ones((1, 1)), np.ones((1, 1)))
    >>> d = diagram_from_orders([one(2, 10.0), one(4, 10.01)], f_tol=0.01, zeta_tol=0.05,
    ...                         f_tol_hz=0.0, mac_tol=None, frf_frequency_hz=np.arange(20.0),
    ...                         frf=np.ones((20, 1, 1)), weights=np.ones((20, 1)),
    ...                         coherence=None, band=(1.0, 19.0))
    >>> d.stable_frequency.tolist(), d.stable_damping.tolist()
    ([False, True], [False, True])
    """
    single_output = frf.shape[1] == 1
    rows = []
    previous = None
    for cur in poles:
        k = cur.pole.size
        mac_prev = np.full(k, np.nan)
        sf = np.zeros(k, bool)
        sd = np.zeros(k, bool)
        if previous is not None and previous.pole.size and k:
            j = _nearest(previous.frequency_hz, cur.frequency_hz)
            fp, zp = previous.frequency_hz[j], previous.damping_ratio[j]
            sf = np.abs(cur.frequency_hz - fp) < np.maximum(f_tol * fp, f_tol_hz)
            sd = np.abs(cur.damping_ratio - zp) < zeta_tol * zp
            if mac_tol is not None:
                mac_prev = mac(cur.mode_shape, previous.mode_shape[j])
        if mac_tol is None:
            sv = np.ones(k, bool)
        else:
            sv = (np.ones(k, bool) if single_output else mac_prev > mac_tol) \
                & np.isfinite(mac_prev)
        rows.append((cur, mac_prev, sf, sd, sv))
        previous = cur

    def cat(get):
        return np.concatenate([get(r) for r in rows])

    return StabilisationDiagram(
        orders=np.array([p.order for p in poles], dtype=int),
        order=cat(lambda r: np.full(r[0].pole.size, r[0].order)),
        pole=cat(lambda r: r[0].pole), frequency_hz=cat(lambda r: r[0].frequency_hz),
        damping_ratio=cat(lambda r: r[0].damping_ratio),
        mode_shape=np.concatenate([r[0].mode_shape for r in rows], axis=0),
        participation=np.concatenate([r[0].participation for r in rows], axis=0),
        mac_previous=cat(lambda r: r[1]), stable_frequency=cat(lambda r: r[2]),
        stable_damping=cat(lambda r: r[3]), stable_vector=cat(lambda r: r[4]),
        f_tol=float(f_tol), zeta_tol=float(zeta_tol),
        mac_tol=0.0 if mac_tol is None else float(mac_tol), f_tol_hz=float(f_tol_hz),
        frf_frequency_hz=frf_frequency_hz, frf=frf, weights=weights, coherence=coherence,
        band=band)


# ---------------------------------------------------------------------------------------------
# automatic selection
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class SelectedPole:
    """A physical pole chosen by :func:`select_poles`.

    Attributes
    ----------
    frequency_hz : float
        Median undamped natural frequency over the cluster [Hz].
    damping_ratio : float
        Median damping ratio over the cluster [-].
    pole : complex
        The continuous pole of that frequency and damping [rad/s].
    n_stable_orders : int
        Number of model orders at which the pole was stable (carried the stability flags the
        selection requires): a cluster's size; for a model-supported pole, how many of the
        poles in the model's interval were stable.
    frequency_std_hz : float
        Standard deviation of the frequency over the cluster [Hz].
    damping_ratio_std : float
        Standard deviation of the damping ratio over the cluster [-].
    median_order : float
        Median model order of the cluster (where the diagram draws it).
    mode_shape : ndarray of complex, shape (n_outputs,)
        Mode vector from the residue fit with the selected poles fixed (unit norm).
    residue : ndarray of complex, shape (n_outputs, n_inputs)
        Its residue matrix [output unit / input unit · rad/s].
    model_mode : int or None
        Number (from 1) of the model mode whose interval holds this pole: row
        ``model_mode - 1`` of ``expected_hz``; None when no interval holds it.
    contribution : float
        Peak of the mode's own term, ``||residue|| / (-Re pole)``, over ``||H||`` measured at
        the bin nearest its frequency [-] (see :func:`select_poles`, ``min_contribution``).
    support : {"data", "model"}
        Why the pole was selected: ``"data"``, its cluster repeats over enough orders;
        ``"model"``, no cluster did, but the model predicts a mode here and the diagram's
        poles in that mode's interval carry the FRF (see :func:`select_poles`,
        ``model_support``). A model-supported pole's frequency and damping are the medians
        over the orders with a pole in the interval (``n_orders`` of them, stable or not);
        its damping is then the width the estimate shows (the window's, for a mode narrower
        than a bin), not the mode's.
    n_orders : int or None
        Number of model orders with a pole in the cluster (equal to ``n_stable_orders``) or,
        model-supported, in the model's interval.
    """

    frequency_hz: float
    damping_ratio: float
    pole: complex
    n_stable_orders: int
    frequency_std_hz: float
    damping_ratio_std: float
    median_order: float
    mode_shape: np.ndarray
    residue: np.ndarray
    model_mode: int | None
    contribution: float = math.nan
    support: str = "data"
    n_orders: int | None = None

    def to_dataframe(self) -> pd.DataFrame:
        """The pole as a one-row table (``pandas.concat`` several for a list).

        Returns
        -------
        pandas.DataFrame
            Columns frequency_hz, damping_ratio, n_stable_orders, n_orders,
            frequency_std_hz, damping_ratio_std, median_order, model_mode, contribution, support.
        """
        return pd.DataFrame([{"frequency_hz": self.frequency_hz,
                              "damping_ratio": self.damping_ratio,
                              "n_stable_orders": self.n_stable_orders,
                              "n_orders": self.n_orders,
                              "frequency_std_hz": self.frequency_std_hz,
                              "damping_ratio_std": self.damping_ratio_std,
                              "median_order": self.median_order,
                              "model_mode": self.model_mode,
                              "contribution": self.contribution,
                              "support": self.support}])


def _check_expected(expected_hz) -> np.ndarray:
    e = np.asarray(expected_hz, dtype=float)
    if e.ndim == 1 and e.size == 3:
        e = e[None, :]
    if e.ndim != 2 or e.shape[1] != 3 or not np.all(np.isfinite(e)):
        raise IdentificationError(f"expected_hz: shape {np.shape(expected_hz)} is not "
                                  "(n_modes, 3) finite (frequency, low, high) [Hz]")
    bad = np.flatnonzero(~((e[:, 1] <= e[:, 0]) & (e[:, 0] <= e[:, 2])))
    if bad.size:
        raise IdentificationError(f"expected_hz: row {bad[0]} is not low <= frequency <= high")
    return e


def _contribution(diagram: StabilisationDiagram, fit: ModalResidues) -> np.ndarray:
    """Peak of each mode's own term over the measured FRF there: ``||R_k|| / (-Re s_k)`` over
    ``||H||`` at the bin nearest the pole's frequency (Frobenius norms over the channels)."""
    wn = np.abs(fit.pole)
    i = np.argmin(np.abs(diagram.frf_frequency_hz[:, None] - wn[None, :] / (2 * np.pi)), axis=0)
    peak = np.linalg.norm(fit.residues, axis=(1, 2)) / -fit.pole.real
    measured = np.linalg.norm(diagram.frf[i], axis=(1, 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(measured > 0, peak / measured, np.inf)


_APART = 1e6   # distance of two poles of one order: never in one cluster (finite for scipy)
_FLAGS = ("frequency", "damping", "vector")


def _candidates(diagram: StabilisationDiagram, require: Sequence[str]) -> np.ndarray:
    unknown = [r for r in require if r not in _FLAGS]
    if unknown:
        raise IdentificationError(f"require: {unknown[0]!r} is not one of {', '.join(_FLAGS)}")
    ok = np.ones(diagram.order.size, bool)
    for name in require:
        ok &= getattr(diagram, f"stable_{name}")
    return np.flatnonzero(ok)


def _clusters(diagram: StabilisationDiagram, idx: np.ndarray, cluster_distance: float):
    """Complete-linkage clusters of the poles ``idx``: lists of indices."""
    if idx.size == 0:
        return []
    if idx.size == 1:
        return [idx]
    f = diagram.frequency_hz[idx]
    # relative distance, measured against at least f_tol_hz / f_tol (the frequency below
    # which the stability criterion is absolute): the same floor as the criterion's
    f_floor = diagram.f_tol_hz / diagram.f_tol
    d_f = np.abs(f[:, None] - f[None, :]) / np.maximum(np.maximum(f[:, None], f[None, :]),
                                                       f_floor)
    if diagram.frf.shape[1] > 1:
        v = diagram.mode_shape[idx]
        d_f = d_f + np.clip(1 - mac(v[:, None, :], v[None, :, :]), 0.0, None)
    order = diagram.order[idx]
    d_f[order[:, None] == order[None, :]] = _APART     # one pole per order in a cluster
    np.fill_diagonal(d_f, 0.0)
    condensed = d_f[np.triu_indices(idx.size, 1)]
    tree = hierarchy.linkage(condensed, method="complete")
    label = hierarchy.fcluster(tree, t=cluster_distance, criterion="distance")
    return [idx[label == c] for c in np.unique(label)]


def select_poles(diagram: StabilisationDiagram, *, require: Sequence[str] | None = None,
                 min_fraction: float = 0.5, cluster_distance: float | None = None,
                 expected_hz: ArrayLike | None = None,
                 residual_powers: Sequence[int] = (-2, 0, 2),
                 min_contribution: float = 0.0,
                 model_support: float | None = None) -> tuple[SelectedPole, ...]:
    """Physical poles: clusters of stable poles that repeat over enough model orders.

    Parameters
    ----------
    diagram : StabilisationDiagram
        From :func:`flexarm.identify.lscf.lscf_diagram` or
        :func:`flexarm.identify.ssi.ssi_diagram`.
    require : sequence of {"frequency", "damping", "vector"}, optional
        Stability flags a pole needs to be clustered. Default ``("frequency", "vector")`` with
        several outputs, ``("frequency",)`` with one.
    min_fraction : float, optional
        A cluster is kept when it holds poles of at least ``min_fraction`` of the diagram's
        orders [-] (0.5).
    cluster_distance : float, optional
        Cut of the complete-linkage tree [-]: every two poles of one cluster are within this
        distance. Default 0.1 with several outputs (frequency and shape), the diagram's
        ``f_tol`` with one (frequency alone).
    expected_hz : array_like, shape (n_modes, 3), optional
        Model frequencies (centre, low, high) [Hz]; each selected pole whose frequency lies in
        a row's interval gets that row's number (from 1) as ``model_mode`` (the nearest
        centre if several).
    residual_powers : sequence of int, optional
        Residual terms of the residue fit (see :func:`flexarm.identify.shapes.modal_residues`).
    min_contribution : float, optional
        A kept cluster is a physical pole only if its mode's own term peaks at no less than
        this fraction of the measured ``||H||`` at its frequency [-]; default 0 (off). The
        least significant pole below it is dropped and the residues refitted until every
        pole passes.
    model_support : float, optional
        With ``expected_hz``: the contribution a model-supported pole needs [-]; default None
        (off). For each model mode in the band that no cluster matches, the diagram's poles
        inside its interval (any order, stable or not, one per order) become one candidate
        pole (``support="model"``), kept if its own term peaks at no less than
        ``model_support`` times the measured ``||H||`` at its frequency; at most one per model
        mode. ``flexarm.identify.identify`` uses 1 (see Notes).

    Returns
    -------
    tuple of SelectedPole
        Sorted by frequency.

    Notes
    -----
    Rule. The poles that carry the ``require`` flags are clustered by hierarchical clustering
    (``scipy.cluster.hierarchy``, complete linkage) on the distance
    ``d_ij = |f_i - f_j| / max(f_i, f_j) + (1 - MAC_ij)`` (the MAC term only with several
    outputs), two poles of the same order being never in one cluster. A cluster is a physical
    pole when it holds poles of at least ``min_fraction`` of the orders.

    Why. A physical pole is estimated again at every order once the order suffices, at nearly
    the same frequency and with the same shape, so its cluster grows with the number of orders;
    a noise or computational pole moves with the order and rarely meets the stability criteria
    at the same place twice. A mode appears at most once per order, so two modes closer than
    the cut (two modes 1 % apart, found at the same orders) still make two clusters; complete
    linkage bounds the spread inside a cluster, so a chain of drifting poles does not merge
    neighbours. Half of the orders lets a mode that needs the upper half of the range to
    appear still count. Damping is not required by default: it is the least well
    estimated of the three (the linearised estimator's damping has a bias and a scatter at low
    SNR). Measured on the synthetic five-mode system of the tests at 40 dB SNR, 20 seeds: with
    three outputs, requiring damping lost the mode 40 dB below its neighbour (its damping moves
    10-30 % between orders) in 20 of 20 seeds, while frequency and vector selected the five
    true poles and no other in 20 of 20 (no spurious pole at 30 dB either); its MAC between
    distant orders falls to 0.85, hence the cut of 0.1. With one output (no vector), frequency
    alone at a cut of ``f_tol`` found the strong modes in 20 of 20 seeds, the 1 % pair in 17
    and 19 of 20 and one spurious pole in 20 seeds; requiring damping as well lost the pair.

    Modal contribution (``min_contribution``). With the residues fitted to all kept poles
    (:func:`modal_residues`), the term of pole ``k`` peaks at ``||R_k|| / (-Re s_k)`` near its
    damped frequency; a physical mode carries the FRF there (an isolated mode's peak is
    ``|H|`` itself; narrower than the bin, the Welch estimate's peak is lower, so more than
    ``|H|``), while a pole that only models a small systematic error of the estimate (leakage
    bias between modes, where the coherence weights are largest) peaks at a few per cent of
    ``|H|``. Measured on the virtual logs of docs/identification.md (24 logs, 0.049 Hz,
    orders 2-40, ``min_fraction`` 0.45): the closed-loop modes 1.19 to 11.5, the one pole
    that repeats in the high-coherence region between modes 2 and 3 (2.57 Hz) 0.065; with
    looser counts (0.3-0.4 of the orders, five logs checked) such poles at 1.8-3.9 Hz
    0.035-0.36. In standard deviations of H1 those poles are as significant as the modes
    (peaks 44-103 standard deviations against 11-30 for mode 1), so the random error alone
    does not separate them. Not a default: a mode 40 dB below a neighbour peaks on the
    neighbour's flank (the synthetic system of the tests: contribution 0.2).

    Model support (``model_support``). The exact model is a prior: where it predicts a mode,
    less evidence is asked of the data, and only there. A mode narrower than the Welch bin a
    few bins above 0 Hz (mode 1 of the arm at 0.098 Hz) is a leakage bump of low coherence
    that the coherence weights nearly ignore; the estimator puts a pole inside its interval at
    1-4 of 14 orders only, too few for the count, and a count low enough to admit it admits
    bias poles elsewhere. In the model's interval the count is therefore waived, and what is
    asked instead is that the pole carries the FRF there: with the residues fitted to all
    selected poles, its own term peaks at ``model_support`` times the measured ``||H||`` or
    more (1: an isolated, resolved mode's term is ``|H|`` at its peak; a mode narrower than
    the bin more). Measured on the 24 virtual logs (docs/identification.md, section 10, the
    intervals one bin either side of the closed-loop modes): mode 1's candidates 1.65-10.5
    (all 24 logs kept at 0.098 Hz and the three the count misses at 0.049 Hz), the
    candidates in fake intervals at 1.2, 3.0 and 5.5 Hz at most 0.79 (none kept). A
    model-supported pole is reported with the medians over the orders with a pole in the
    interval (``n_orders`` counts those orders); its damping is the width the estimate
    shows, for a mode narrower than the bin the window's, not the mode's.

    Each selected pole is reported with the median frequency and damping over its cluster,
    their standard deviations and the cluster's size (``n_stable_orders``); the residues and
    mode shapes come from :func:`modal_residues` with all selected poles fixed.

    Examples
    --------
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.linspace(1, 20, 400)
    >>> h = modal_frf(f, [continuous_pole(10.0, 0.02)])          # one mode: 10 Hz, 2 %
    >>> from flexarm.identify.lscf import lscf_diagram
    >>> picked = select_poles(lscf_diagram(f, h, range(2, 21)), expected_hz=[10, 9, 11])
    >>> [(round(p.frequency_hz, 6), p.model_mode) for p in picked]
    [(10.0, 1)]
    """
    if validation.positive("min_fraction", min_fraction) > 1:
        raise ParameterError(f"min_fraction = {min_fraction!r}: must lie in (0, 1]")
    validation.nonnegative("min_contribution", min_contribution)
    if model_support is not None:
        validation.positive("model_support", model_support)
    several = diagram.frf.shape[1] > 1
    if require is None:
        require = ("frequency", "vector") if several else ("frequency",)
    if cluster_distance is None:
        cluster_distance = 0.1 if several else diagram.f_tol
    validation.positive("cluster_distance", cluster_distance)
    expected = None if expected_hz is None else _check_expected(expected_hz)
    min_size = min_fraction * diagram.orders.size
    picked = []
    for members in _clusters(diagram, _candidates(diagram, require), cluster_distance):
        if members.size >= min_size:
            picked.append(members)
    stable = np.zeros(diagram.order.size, bool)
    stable[_candidates(diagram, require)] = True
    stats = [_Candidate.of(diagram, members, "data", _model_index(expected, members, diagram),
                           stable) for members in picked]
    thresholds = {"data": min_contribution, "model": model_support}
    stats, fit, contribution = _refit(diagram, stats, thresholds, residual_powers)
    if model_support is not None and expected is not None:
        extra = _model_supported(diagram, expected, stats, picked, stable)
        if extra:
            stats, fit, contribution = _refit(diagram, stats + extra, thresholds,
                                              residual_powers)
    out = []
    for k, c in enumerate(stats):
        out.append(SelectedPole(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio,
                                pole=complex(fit.pole[k]), n_stable_orders=c.n_stable,
                                n_orders=c.n_orders,
                                frequency_std_hz=c.frequency_std_hz,
                                damping_ratio_std=c.damping_ratio_std, median_order=c.median_order,
                                mode_shape=fit.mode_shape[k], residue=fit.residues[k],
                                model_mode=(None if c.model_index is None
                                            else c.model_index + 1),
                                contribution=float(contribution[k]), support=c.support))
    return tuple(sorted(out, key=lambda p: p.frequency_hz))



@dataclass(frozen=True)
class _Candidate:
    """A pole proposed for the selection: the medians over its diagram poles."""

    frequency_hz: float
    damping_ratio: float
    n_orders: int
    n_stable: int
    frequency_std_hz: float
    damping_ratio_std: float
    median_order: float
    support: str
    model_index: int | None  # row of expected_hz (0-based); the pole's model_mode is this + 1

    @classmethod
    def of(cls, diagram: StabilisationDiagram, members: np.ndarray, support: str,
           model_index: int | None, stable: np.ndarray) -> _Candidate:
        """The candidate of the diagram poles ``members``; ``stable`` marks the diagram's
        poles that carry the required stability flags."""
        f, z = diagram.frequency_hz[members], diagram.damping_ratio[members]
        return cls(float(np.median(f)), float(np.median(z)), int(members.size),
                   int(np.count_nonzero(stable[members])), float(np.std(f)), float(np.std(z)),
                   float(np.median(diagram.order[members])), support, model_index)


def _model_index(expected, members: np.ndarray, diagram: StabilisationDiagram) -> int | None:
    """The row of ``expected`` whose interval holds the cluster's median (nearest centre if
    several), or None."""
    if expected is None:
        return None
    f = float(np.median(diagram.frequency_hz[members]))
    inside = np.flatnonzero((expected[:, 1] <= f) & (f <= expected[:, 2]))
    return None if inside.size == 0 else int(inside[np.argmin(np.abs(expected[inside, 0] - f))])


def _refit(diagram: StabilisationDiagram, stats: list[_Candidate], thresholds: dict,
           residual_powers):
    """Residues of all candidates; the least significant one below its support's threshold
    of contribution is dropped and the rest refitted until every one passes."""
    stats = list(stats)
    while True:
        if not stats:
            return [], None, np.zeros(0)
        poles = np.array([continuous_pole(c.frequency_hz, c.damping_ratio) for c in stats])
        fit = modal_residues(diagram.frf_frequency_hz, diagram.frf, poles,
                             weights=diagram.weights, band=diagram.band,
                             residual_powers=residual_powers)
        contribution = _contribution(diagram, fit)
        need = np.array([thresholds[c.support] for c in stats], dtype=float)
        failing = np.flatnonzero(contribution < need)
        if failing.size == 0:
            return stats, fit, contribution
        del stats[int(failing[np.argmin(contribution[failing])])]


def _model_supported(diagram: StabilisationDiagram, expected: np.ndarray,
                     stats: list[_Candidate], picked: list[np.ndarray],
                     stable: np.ndarray) -> list[_Candidate]:
    """One candidate per model mode in the band that no selected pole matches: the diagram's
    poles inside the mode's interval (any order, stable or not; one per order, the nearest
    the centre; none of a selected cluster)."""
    lo, hi = diagram.band
    matched = {c.model_index for c in stats}
    used = np.zeros(diagram.order.size, bool)
    for members in picked:
        used[members] = True
    out = []
    for j, (centre, f_lo, f_hi) in enumerate(expected):
        if j in matched or f_hi < lo or f_lo > hi:
            continue
        inside = np.flatnonzero((diagram.frequency_hz >= f_lo) & (diagram.frequency_hz <= f_hi)
                                & ~used)
        nearest: dict[int, int] = {}
        for i in inside:
            n = int(diagram.order[i])
            if n not in nearest or (abs(diagram.frequency_hz[i] - centre)
                                    < abs(diagram.frequency_hz[nearest[n]] - centre)):
                nearest[n] = int(i)
        if nearest:
            members = np.array(sorted(nearest.values()), dtype=int)
            out.append(_Candidate.of(diagram, members, "model", j, stable))
    return out



@dataclass(frozen=True, eq=False)
class LSCFResult:
    """Stabilisation diagram, selected poles and their match to the model, from
    :func:`flexarm.identify.lscf.lscf` (or :func:`flexarm.identify.ssi.ssi`).

    Attributes
    ----------
    diagram : StabilisationDiagram
    poles : tuple of SelectedPole
        The automatically selected physical poles, by frequency.
    expected_hz : ndarray, shape (n_modes, 3) or None
        Model frequencies (centre, low, high) [Hz], if given.
    not_found : tuple of int
        Numbers (from 1, as ``SelectedPole.model_mode``) of the model modes inside the band
        that no selected pole matches: modes the model predicts but the data does not show
        (row ``j - 1`` of ``expected_hz`` for mode ``j``).
    """

    diagram: StabilisationDiagram
    poles: tuple[SelectedPole, ...]
    expected_hz: np.ndarray | None
    not_found: tuple[int, ...]

    def to_dataframe(self) -> pd.DataFrame:
        """The selected poles, then the model modes not found, as one table.

        Returns
        -------
        pandas.DataFrame
            One row per selected pole (``kind`` "selected") and per model mode not found
            (``kind`` "not found"), columns kind, frequency_hz, damping_ratio,
            n_stable_orders, n_orders, frequency_std_hz, damping_ratio_std, model_mode
            (numbered from 1), model_frequency_hz, support (``"data"`` or ``"model"``, see
            :class:`SelectedPole`).
        """
        rows = []
        for p in self.poles:
            rows.append({"kind": "selected", "frequency_hz": p.frequency_hz,
                         "damping_ratio": p.damping_ratio, "n_stable_orders": p.n_stable_orders,
                         "n_orders": p.n_orders,
                         "frequency_std_hz": p.frequency_std_hz,
                         "damping_ratio_std": p.damping_ratio_std,
                         "model_mode": p.model_mode,
                         "model_frequency_hz": (None if p.model_mode is None
                                                else float(self.expected_hz[p.model_mode - 1,
                                                                            0])),
                         "support": p.support})
        for j in self.not_found:
            rows.append({"kind": "not found", "frequency_hz": None, "damping_ratio": None,
                         "n_stable_orders": 0, "n_orders": 0, "frequency_std_hz": None,
                         "damping_ratio_std": None, "model_mode": j,
                         "model_frequency_hz": float(self.expected_hz[j - 1, 0]),
                         "support": None})
        columns = ["kind", "frequency_hz", "damping_ratio", "n_stable_orders", "n_orders",
                   "frequency_std_hz", "damping_ratio_std", "model_mode", "model_frequency_hz",
                   "support"]
        return pd.DataFrame(rows, columns=columns)

    def plot(self, ax=None, *, reference_hz: Mapping[str, ArrayLike] | None = None) -> Axes:
        """The stabilisation diagram with the selected poles and the model frequencies.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; default a new Figure (no pyplot state).
        reference_hz : mapping of str to array_like, optional
            Further model frequencies [Hz] as dashed lines (see
            :meth:`StabilisationDiagram.plot`).

        Returns
        -------
        matplotlib.axes.Axes
        """
        return self.diagram.plot(ax, selected=self.poles, expected_hz=self.expected_hz,
                                 reference_hz=reference_hz)

    @classmethod
    def of(cls, diagram: StabilisationDiagram, poles: Sequence[SelectedPole],
           expected_hz: ArrayLike | None = None) -> LSCFResult:
        """Diagram and selection, with the model modes in the band that no pole matches.

        Parameters
        ----------
        diagram : StabilisationDiagram
        poles : sequence of SelectedPole
            From :func:`select_poles` (with the same ``expected_hz``).
        expected_hz : array_like, shape (n_modes, 3), optional
            Model frequencies (centre, low, high) [Hz].

        Returns
        -------
        LSCFResult
            ``not_found``: the numbers (from 1) of the model modes whose interval meets the
            band and that no pole's ``model_mode`` names.

        Examples
        --------
        >>> import numpy as np
        >>> from flexarm.identify.lscf import lscf_diagram
        >>> from flexarm.identify.shapes import continuous_pole, modal_frf
        >>> f = np.linspace(1, 20, 400)
        >>> d = lscf_diagram(f, modal_frf(f, [continuous_pole(10.0, 0.02)]), range(2, 21))
        >>> expected = [[10, 9, 11], [15, 14, 16]]
        >>> LSCFResult.of(d, select_poles(d, expected_hz=expected), expected).not_found
        (2,)
        """
        poles = tuple(poles)
        expected = None if expected_hz is None else _check_expected(expected_hz)
        not_found: tuple[int, ...] = ()
        if expected is not None:
            lo, hi = diagram.band
            matched = {p.model_mode for p in poles}
            not_found = tuple(j + 1 for j in range(expected.shape[0])
                              if j + 1 not in matched and expected[j, 2] >= lo
                              and expected[j, 1] <= hi)
        return cls(diagram=diagram, poles=poles, expected_hz=expected, not_found=not_found)

    def to_long_dataframe(self, reference_hz: Mapping[str, ArrayLike] | None = None
                          ) -> pd.DataFrame:
        """Everything the diagram draws, as one long table (the CLI's ``--stabilisation``
        CSV).

        Parameters
        ----------
        reference_hz : mapping of str to array_like, optional
            Model frequencies [Hz] by label, as given to :meth:`plot`.

        Returns
        -------
        pandas.DataFrame
            Column ``kind``: ``"pole"`` rows (order, frequency_hz, damping_ratio,
            mac_previous, stable_frequency, stable_damping, stable_vector, stable),
            ``"selected"`` rows (frequency_hz, damping_ratio, n_stable_orders,
            frequency_std_hz, damping_ratio_std, order = median order, model_mode (numbered
            from 1), support ``"data"`` or ``"model"``), ``"model"`` rows (label, model_mode,
            frequency_hz) and ``"frf"`` rows (frequency_hz, sum_abs_frf, coherence) for the
            band.
        """
        d = self.diagram
        poles = d.to_dataframe()
        poles.insert(0, "kind", "pole")
        selected = pd.DataFrame([{"kind": "selected", "order": p.median_order,
                                  "frequency_hz": p.frequency_hz,
                                  "damping_ratio": p.damping_ratio,
                                  "n_stable_orders": p.n_stable_orders,
                                  "n_orders": p.n_orders,
                                  "frequency_std_hz": p.frequency_std_hz,
                                  "damping_ratio_std": p.damping_ratio_std,
                                  "model_mode": p.model_mode, "support": p.support}
                                 for p in self.poles])
        models = []
        for label, freqs in (reference_hz or {}).items():
            for j, f in enumerate(np.atleast_1d(np.asarray(freqs, dtype=float))):
                models.append({"kind": "model", "label": label, "model_mode": j + 1,
                               "frequency_hz": float(f)})
        lo, hi = d.band
        shown = (d.frf_frequency_hz >= lo) & (d.frf_frequency_hz <= hi)
        frf = pd.DataFrame({"kind": "frf", "frequency_hz": d.frf_frequency_hz[shown],
                            "sum_abs_frf": np.sum(np.abs(d.frf[shown]), axis=(1, 2)),
                            "coherence": (np.nan if d.coherence is None
                                          else d.coherence[shown])})
        columns = ["kind", "order", "frequency_hz", "damping_ratio", "mac_previous",
                   "stable_frequency", "stable_damping", "stable_vector", "stable",
                   "n_stable_orders", "n_orders", "frequency_std_hz", "damping_ratio_std",
                   "model_mode", "support", "label", "sum_abs_frf", "coherence"]
        parts = [t for t in (poles, selected, pd.DataFrame(models), frf) if not t.empty]
        table = pd.concat(parts, ignore_index=True).reindex(columns=columns)
        # counts and mode numbers stay integers beside the empty cells of other kinds
        return table.astype({"n_stable_orders": "Int64", "n_orders": "Int64",
                             "model_mode": "Int64"})


# ---------------------------------------------------------------------------------------------
# starting values of the whole-record fit
# ---------------------------------------------------------------------------------------------

def fit_start(result: LSCFResult, *, model_seeds: bool = False,
              exclude: Sequence[tuple[float, float]] = (),
              coherence_of: object | None = None) -> list[Peak]:
    """The selected poles as the starting points of :func:`flexarm.identify.fit_modes`.

    Parameters
    ----------
    result : LSCFResult
        From :func:`flexarm.identify.lscf.lscf` (or :func:`flexarm.identify.ssi.ssi`) on one
        input and one output.
    model_seeds : bool, optional
        Also start a fit at the centre frequency of every model mode the selection did not
        find (``result.not_found``, numbered from 1): the exact model seeds
        what the diagram could not show (a mode a few bins above 0 Hz at a coarse
        resolution). Those peaks have ``picked_on`` ``"|H|/omega^2"`` and ``prominence`` 0.
    exclude : sequence of (float, float), optional
        Intervals [Hz]: no start inside one (its ends included).
    coherence_of : FRF, optional
        An estimate whose coherence at the bin nearest each start replaces the diagram's
        (``frequency_hz`` and ``coherence`` of shape (n_freq,)): the Welch estimate's, when
        the diagram was built on another FRF (the whole-record ratio of an SSI or record
        diagram).

    Returns
    -------
    list of flexarm.identify.Peak
        By frequency. For each selected pole: ``frequency_hz`` its natural frequency,
        ``resolution_hz`` the bin width of the FRF the diagram was built from (the fit looks
        for its start within 1.5 of it), ``magnitude`` and ``coherence`` those of the nearest
        bin, ``prominence`` NaN (no peak was picked), ``picked_on`` ``"|H|"``.

    Raises
    ------
    IdentificationError
        Several outputs or inputs (the whole-record fit is single-channel).

    Examples
    --------
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.linspace(1, 20, 400)
    >>> h = modal_frf(f, [continuous_pole(10.0, 0.02)])          # one mode: 10 Hz, 2 %
    >>> from flexarm.identify.lscf import lscf
    >>> [round(p.frequency_hz, 6) for p in fit_start(lscf(f, h, range(2, 21)))]
    [10.0]
    """
    diagram = result.diagram
    if diagram.frf.shape[1:] != (1, 1):
        raise IdentificationError(f"frf: {diagram.frf.shape[1]} outputs and "
                                  f"{diagram.frf.shape[2]} inputs; the whole-record fit takes "
                                  "one of each")
    f_grid = diagram.frf_frequency_hz
    lo, hi = diagram.band
    inside = (f_grid >= lo) & (f_grid <= hi)
    bin_hz = float(np.median(np.diff(f_grid[inside]))) if inside.sum() > 1 else \
        float(np.median(np.diff(f_grid)))
    peaks = []
    for pole in result.poles:
        i = int(np.argmin(np.abs(f_grid - pole.frequency_hz)))
        coherence = math.nan if diagram.coherence is None else float(diagram.coherence[i])
        peaks.append(Peak(frequency_hz=float(pole.frequency_hz),
                          magnitude=float(np.abs(diagram.frf[i, 0, 0])), coherence=coherence,
                          resolution_hz=bin_hz, index=i, prominence=math.nan))
    if model_seeds and result.expected_hz is not None:
        for j in result.not_found:
            f = float(result.expected_hz[j - 1, 0])
            i = int(np.argmin(np.abs(f_grid - f)))
            coherence = math.nan if diagram.coherence is None else float(diagram.coherence[i])
            peaks.append(Peak(frequency_hz=f, magnitude=float(np.abs(diagram.frf[i, 0, 0])),
                              coherence=coherence, resolution_hz=bin_hz, index=i,
                              prominence=0.0, picked_on="|H|/omega^2"))
    if coherence_of is not None:
        ef, ec = np.asarray(coherence_of.frequency_hz), np.asarray(coherence_of.coherence)
        peaks = [dataclasses.replace(p, coherence=float(ec[np.argmin(np.abs(ef - p.frequency_hz))]))
                 for p in peaks]
    peaks = [p for p in peaks if not any(a <= p.frequency_hz <= b for a, b in exclude)]
    return sorted(peaks, key=lambda p: p.frequency_hz)
