"""The virtual experiment of the paper's section 4.2: noise into the servo, tip acceleration out.

The data flow, chunk by chunk so that the memory stays bounded for records of any length:

1. :class:`flexarm.excitation.NoiseSource` draws the band-limited noise voltage v_n at the
   internal rate (held between samples);
2. the closed loop of :func:`flexarm.statespace.closed_loop` (input v_n, output the payload's
   absolute acceleration), discretised *exactly* for that zero-order hold
   (:func:`zoh_discretise`), is run by :class:`DiscreteSimulator`;
3. a DAQ stage filters both channels with the same anti-alias Butterworth lowpass (state
   carried across chunks) and keeps every R-th sample (R = internal rate / logging rate);
4. accelerometer noise (white, Gaussian, at the logging rate) and an optional quantisation
   are added to the acceleration.

The internal-rate signals exist one chunk at a time. :func:`simulate_experiment` keeps the
logging-rate record in memory (an :class:`Experiment`), or, given ``out``, writes each
chunk to the log file as it is made, so its memory does not grow with the duration, and
refuses up front a record that would not fit on the disk. Both give the same numbers: the
log of one is byte for byte the log of the other.

:class:`DiscreteSimulator` evaluates x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k] in
blocks of L samples: a block's output is its inputs times the block-Toeplitz matrix of the
first L Markov parameters plus the free response C A^k x_b of its start state, for all
blocks of a chunk in one matrix product each; only the block-start states are recursive, and
in the eigenvector basis of A they are one first-order recursion per mode, solved for all
modes at once by a blocked scan (with a fall-back to A^L itself when that basis is
ill-conditioned, e.g. when the servo makes a pair of poles nearly repeated). An hour at 1 kHz
through the arm's 20-state model takes a few hundredths of a second.
"""

from __future__ import annotations

import functools
import math
import os
import shutil
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexarm import paper, validation
from flexarm._lazy import lazy_module
from flexarm._version import __version__
from flexarm.errors import ModelError, OutputError, ParameterError
from flexarm.excitation import NoiseSource
from flexarm.identify.records import COLUMNS, EXCITE, TWO_INPUT_COLUMNS, log_writer
from flexarm.parameters import ArmParameters, parameters_digest
from flexarm.sensors import (
    SENSOR_MODE_FACTOR,
    SIGNALS,
    check_sensors,
    check_signals,
    modes_below,
    sensor_rows,
    signal_rows,
)
from flexarm.statespace import ModalModel, closed_loop

control = lazy_module("control")  # imported on first use: start-up time (issue 14)
linalg = lazy_module("scipy.linalg")
pd = lazy_module("pandas")
signal = lazy_module("scipy.signal")

__all__ = [
    "DEFAULTS",
    "DiscreteSimulator",
    "Experiment",
    "SimulatedLog",
    "check_log_fits",
    "estimate_log_bytes",
    "simulate_experiment",
    "zoh_discretise",
]

#: Defaults that reproduce the paper's experiment (section 4.2): 100 Hz logging, white noise
#: up to 20 Hz into the shoulder servo, the Appendix's K_P (:mod:`flexarm.paper`).
DEFAULTS: dict[str, Any] = {
    "kp": paper.SHOULDER_KP_V_PER_RAD,  # K_P [V/rad] of the shoulder servo (Appendix)
    "sample_rate_hz": 100.0,      # logging rate [Hz]
    "internal_rate_hz": 1000.0,   # rate of the held voltage and of the exact ZOH model [Hz]
    "n_modes": 5,                 # free-hub system modes kept, rigid-body mode included
    "noise_rms_v": 1.0,           # injected voltage RMS [V]
    "band_hz": (0.0, 20.0),       # injected voltage band [Hz]
    "accel_noise_rms": 1e-3,      # accelerometer noise RMS [m/s^2]
    "anti_alias_order": 8,        # Butterworth order of the DAQ's anti-alias lowpass
    "anti_alias_fraction": 0.4,   # its cutoff as a fraction of the logging rate
}

ProgressCallback = Callable[[float], None]

# ``excite`` is one of flexarm.identify.records.EXCITE: the noise drives the shoulder v1, the elbow
# v2,
# or both with independent streams; anything but the shoulder needs the elbow gain ``kp2``.


def zoh_discretise(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: A_d = e^(A dt), B_d = int_0^dt e^(A s) ds B.

    Parameters
    ----------
    a : numpy.ndarray, shape (n, n)
        Continuous dynamics matrix [1/s].
    b : numpy.ndarray, shape (n, m)
        Continuous input matrix.
    dt : float
        Sample time [s].

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        A_d and B_d, from the exponential of the augmented matrix [[A, B], [0, 0]] dt.

    Examples
    --------
    >>> import numpy as np

    A double integrator held for dt = 0.1 s: A_d = [[1, dt], [0, 1]], B_d = [dt^2/2, dt]:

    >>> from flexarm.simulate import zoh_discretise
    >>> a_d, b_d = zoh_discretise(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
    ...                           0.1)
    >>> a_d.round(12).tolist(), b_d.round(12).ravel().tolist()
    ([[1.0, 0.1], [0.0, 1.0]], [0.005, 0.1])
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a * dt
    aug[:n, n:] = b * dt
    phi = linalg.expm(aug)
    return phi[:n, :n], phi[:n, n:]


class DiscreteSimulator:
    """Run x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k] chunk by chunk, exactly.

    Parameters
    ----------
    a, b, c, d : array_like
        Discrete state-space matrices, shapes (n, n), (n, m), (p, n), (p, m).
    block_len : int
        Block length L [samples]. Per sample the in-block work is about 2 L m p (L for one
        input and one output: a triangular product) + 2 n (m + p) flops of matrix products,
        and the block-start recursion runs once per L samples; 48 to 96 cost the same for the
        arm's 20-state model (measured), 64 is in the middle.
    x0 : array_like, optional
        Initial state (default zero).
    max_condition : float
        Largest condition number of the eigenvector basis for which the block-start states
        are propagated mode by mode (see Notes); above it they are propagated with A^L in
        the original coordinates, more slowly but free of the basis's rounding.
    scan : {"numpy", "numba"}
        How the block-start recursion runs: ``"numpy"`` (default) the blocked scan in numpy,
        ``"numba"`` one loop compiled by numba (the optional extra ``fast``). Both give the
        recursion to rounding; see Notes for what each costs.

    Notes
    -----
    Within a block of L samples starting in state x_b,

        y[bL + k] = C A^k x_b + sum_{j<=k} h[k-j] u[bL + j],   h[0] = D, h[i] = C A^(i-1) B,

    and the next block starts in x_(b+1) = A^L x_b + sum_j A^(L-1-j) B u[bL + j]. With the
    inputs of every block as the rows of one matrix U, the drives of all block starts are one
    product U R, and once the starts X are known all outputs are U T + X O (T the
    block-Toeplitz matrix of the L Markov parameters, O the free response C A^k): three
    matrix products per chunk. Only the block-start recursion is sequential. In the
    eigenvector basis of A (one complex coordinate per pole pair or real pole,
    x = sum 2 Re(v z) over pairs + sum v z over real poles) it is a first-order recursion per
    mode, z_(b+1) = lambda^L z_b + e_b, solved for all modes at once by a blocked scan
    (:func:`_first_order_scan`). When that basis is ill-conditioned (nearly repeated or
    defective poles: its condition number above ``max_condition``) the starts are propagated
    with A^L itself, one block at a time. The result equals the plain recursion to rounding:
    the basis's (about cond eps per block, accumulating over the record; the per-block rates
    are Rayleigh quotients of A^L, so their error is second order), measured at 4e-12 of the
    largest output over 20 s of the arm's 20-state model at 1 kHz and 6e-12 against
    ``scipy.signal.dlsim`` over six minutes (the original coordinates: 8e-14).

    The products run on one BLAS thread (:mod:`threadpoolctl`), and for one input and one
    output the Toeplitz product is a triangular one (``dtrmm``); the work arrays are kept from
    chunk to chunk.

    Cost, measured on a 2-core AMD EPYC (1 h at 1 kHz through the arm's 20-state model,
    ``benchmarks/bench_simulate.py``): the products about 26-30 ms; the numpy scan 12-15 ms
    (S vectorised steps per level over 11 complex modes), the numba loop 1.2 ms. numba
    itself costs about 0.5 s to import and 0.35 s to load the cached loop (1.3 s to compile
    it the first time) once per process, and about 100 MB of resident memory (LLVM): a
    10-hour ``flexarm simulate`` peaks at 270 MB with it against 170 MB without, and the loop
    repays the load only after some 60 hours of 1 kHz simulation in one process. So it is
    asked for (``scan="numba"``), not the default.
    """

    def __init__(self, a, b, c, d, *, block_len: int = 64, x0=None,
                 max_condition: float = 1e6, scan: str = "numpy") -> None:
        a, b, c, d = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (a, b, c, d))
        n, m, p = a.shape[0], b.shape[1], c.shape[0]
        if a.shape != (n, n) or b.shape != (n, m) or c.shape != (p, n) or d.shape != (p, m):
            raise ModelError(f"state-space shapes do not fit: A {a.shape}, B {b.shape}, "
                             f"C {c.shape}, D {d.shape}")
        if isinstance(block_len, bool) or not isinstance(block_len, int) or block_len < 1:
            raise ModelError(f"block_len = {block_len!r}: must be a whole number >= 1")
        if scan not in ("numpy", "numba"):
            raise ModelError(f"scan = {scan!r}: must be 'numpy' or 'numba'")
        self._scan = _first_order_scan
        if scan == "numba":
            self._scan = _compiled_scan()
            if self._scan is None:
                raise ModelError("scan = 'numba' needs numba: pip install numba (or the "
                                 "extra: pip install '.[fast]' in the repository)")
        self.scan = scan
        self.n_states, self.n_inputs, self.n_outputs = n, m, p
        self.block_len = big_l = block_len
        powers = np.empty((big_l + 1, n, n))            # A^0 .. A^L
        powers[0] = np.eye(n)
        for k in range(1, big_l + 1):
            powers[k] = powers[k - 1] @ a
        self._powers = powers
        reach = powers[:big_l] @ b                      # A^k B, (L, n, m)
        markov = np.empty((big_l, p, m))                # h[0] = D, h[i] = C A^(i-1) B
        markov[0] = d
        markov[1:] = c @ reach[:big_l - 1]
        # T[j m + r, k p + q] = h[k - j][q, r] for k >= j: a block's inputs to its outputs
        toeplitz = np.zeros((big_l, m, big_l, p))
        for lag in range(big_l):
            j = np.arange(big_l - lag)
            toeplitz[j, :, j + lag, :] = markov[lag].T
        self._forced = toeplitz.reshape(big_l * m, big_l * p)
        # R[j m + r, :] = (A^(L-1-j) B)[:, r]: a block's inputs to the next start state
        drive = reach[::-1].transpose(0, 2, 1).reshape(big_l * m, n)
        free = (c @ powers[:big_l]).reshape(big_l * p, n)               # C A^k, (L p, n)
        self._basis, self._rates = self._modal_basis(a, max_condition)
        if self._rates is None:                         # coordinates x themselves
            self._drive, self._free = drive, np.ascontiguousarray(free.T)
        else:
            # w = (Re z_1, Im z_1, Re z_2, ...): x = basis @ w; read as complex, w is z
            inverse = np.linalg.pinv(self._basis)
            self._drive = np.ascontiguousarray(drive @ inverse.T)
            self._free = np.ascontiguousarray((free @ self._basis).T)
            # The per-block rates as Rayleigh quotients of A^L itself rather than lambda^L:
            # the error of an approximate eigenpair enters them to second order, and the
            # rates' error is what accumulates (as phase) over a long record.
            block = inverse @ powers[big_l] @ self._basis
            self._block_rates = block.diagonal()[0::2] + 1j * block.diagonal(-1)[0::2]
        x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)
        self._w = np.linalg.lstsq(self._basis, x, rcond=None)[0]
        self._work: dict[str, np.ndarray] = {}

    def _buffer(self, name: str, rows: int, columns: int) -> np.ndarray:
        """A work array (rows, columns), kept between calls: chunk after chunk of one length
        reuses its memory instead of mapping fresh pages (which costs as much as the
        arithmetic here)."""
        held = self._work.get(name)
        if held is None or held.shape[0] < rows:
            held = self._work[name] = np.empty((rows, columns))
        return held[:rows]

    @staticmethod
    def _modal_basis(a: np.ndarray, max_condition: float):
        """(basis, eigenvalues): x = basis @ w with w the interleaved (Re z, Im z) of one
        coordinate per pole pair (x gets 2 Re(v z)) or real pole (Im z unused, its column
        zero); or (identity, None) when the basis's condition number exceeds
        ``max_condition``."""
        n = a.shape[0]
        lam, vec = np.linalg.eig(a)
        keep = lam.imag >= 0
        if 2 * np.count_nonzero(lam.imag > 0) + np.count_nonzero(lam.imag == 0) != n:
            return np.eye(n), None
        lam, vec = lam[keep], vec[:, keep] / np.linalg.norm(vec[:, keep], axis=0)
        pair = lam.imag > 0
        vec = np.where(pair, 2.0, 1.0) * vec            # x = sum Re(v z), pairs counted twice
        basis = np.empty((n, 2 * lam.size))
        basis[:, 0::2], basis[:, 1::2] = vec.real, -vec.imag * pair
        used = np.concatenate([np.ones((lam.size, 1), bool), pair[:, np.newaxis]], axis=1)
        condition = np.linalg.cond(basis[:, used.ravel()])
        if not np.isfinite(condition) or condition > max_condition:
            return np.eye(n), None
        return basis, lam

    @property
    def state(self) -> np.ndarray:
        """The state x after the samples run so far."""
        return self._basis @ self._w

    def _starts(self, drive: np.ndarray) -> np.ndarray:
        """Block-start states w_0 .. w_(nb-1), one row each, for the drives (nb, len(w));
        ``self._w`` becomes w_nb."""
        starts = self._buffer("starts", *drive.shape)
        if self._rates is None:
            a_l, x = self._powers[-1], self._w
            for blk in range(drive.shape[0]):
                starts[blk] = x
                x = a_l @ x + drive[blk]
            self._w = x
        else:
            z_end = self._scan(self._block_rates, drive.view(complex),
                               self._w.view(complex), starts.view(complex))
            self._w = z_end.view(float)
        return starts

    def _advance(self, r: int) -> np.ndarray:
        """A^r x for the current state, in the coordinates w (r < L)."""
        if self._rates is None:
            return self._powers[r] @ self._w
        return (self._w.view(complex) * self._rates**r).view(float)

    def run(self, u: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
        """Advance by ``u.shape[-1]`` samples; returns the outputs and updates ``state``.

        Parameters
        ----------
        u : numpy.ndarray, shape (m, N) or (N,) for one input
            Input samples u[0..N-1].
        out : numpy.ndarray, shape (p, N), optional
            Where to write the outputs (float64, each row contiguous): a caller that runs
            chunk after chunk can reuse one array instead of new memory each time.

        Returns
        -------
        numpy.ndarray, shape (p, N)
            Outputs y[0..N-1] (``out`` when given).
        """
        u = np.asarray(u, dtype=float)
        if u.ndim == 1:
            u = u[np.newaxis, :]
        if u.ndim != 2 or u.shape[0] != self.n_inputs:
            raise ModelError(f"u: expected shape ({self.n_inputs}, N), got {u.shape}")
        p, total = self.n_outputs, u.shape[1]
        n_blocks, tail = divmod(total, self.block_len)
        if out is None:
            y = np.empty((p, total))
        elif out.shape != (p, total) or out.dtype != np.float64 or out.strides[1] != 8:
            raise ModelError(f"out: expected contiguous float64 rows of shape ({p}, {total}), "
                             f"got {out.dtype} {out.shape}")
        else:
            y = out
        with _blas().limit(limits=1, user_api="blas"):
            self._run_blocks(u, y, n_blocks, tail)
        return y

    def _run_blocks(self, u: np.ndarray, y: np.ndarray, n_blocks: int, tail: int) -> None:
        """:meth:`run`'s arithmetic, with BLAS held to one thread: its products are small
        (a few hundred thousand flops each), and a threaded BLAS on a machine whose other
        cores are busy makes them 10-20 times slower (measured here: 0.2 ms on one thread
        against 4.5 ms on two for a 937 x 64 by 64 x 64 product on a shared machine)."""
        big_l, m, p = self.block_len, self.n_inputs, self.n_outputs
        done = n_blocks * big_l
        if n_blocks:
            # one row per block: its inputs (a view for one input), its outputs (a view of
            # y for one output)
            inputs = u[:, :done].T.reshape(n_blocks, big_l * m)
            outputs = y[0, :done].reshape(n_blocks, big_l) if p == 1 else \
                np.empty((n_blocks, big_l * p))
            triangular = m == p == 1        # T is triangular: half the flops of a product
            if triangular:                  # computed in place over a copy of the inputs,
                outputs[...] = inputs       # which the drives then read from the cache
            drive = np.matmul(outputs if triangular else inputs, self._drive,
                              out=self._buffer("drive", n_blocks, self._drive.shape[1]))
            starts = self._starts(drive)
            # BLAS works on the transposes (Fortran order) of these row-major arrays, in place
            blas = linalg.blas
            if triangular:
                forced = blas.dtrmm(1.0, self._forced.T, outputs.T, side=0, lower=1,
                                    overwrite_b=1)
            else:
                forced = np.matmul(inputs, self._forced, out=outputs).T
            total = blas.dgemm(1.0, self._free.T, starts.T, beta=1.0, c=forced,
                               overwrite_c=1)                  # + the free responses
            if not np.shares_memory(total, outputs):           # BLAS had to copy
                outputs.T[...] = total
            if p > 1:
                y[:, :done] = outputs.reshape(-1, p).T
        if tail:
            ut = u[:, done:].T.reshape(tail * m)
            y_tail = ut @ self._forced[:tail * m, :tail * p] + self._w @ self._free[:, :tail * p]
            self._w = self._advance(tail) + ut @ self._drive[(big_l - tail) * m:]
            y[:, done:] = y_tail.reshape(tail, p).T         # (after: out may be u itself)


@functools.cache
def _blas() -> Any:
    """The process's BLAS libraries, as threadpoolctl finds them (once: finding them takes
    about a millisecond)."""
    from scipy.linalg import blas  # noqa: F401  (loads scipy's BLAS, so that it is held too)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _scan_loop(mu: np.ndarray, e: np.ndarray, z0: np.ndarray, out: np.ndarray) -> np.ndarray:
    """:func:`_first_order_scan`'s recursion as a plain loop, step by step: what
    :func:`_compiled_scan` compiles."""
    z = z0.copy()
    for blk in range(e.shape[0]):
        for i in range(mu.shape[0]):
            out[blk, i] = z[i]
            z[i] = mu[i] * z[i] + e[blk, i]
    return z


@functools.cache
def _compiled_scan() -> Callable[..., np.ndarray] | None:
    """:func:`_scan_loop` compiled by numba (cached on disk where numba can write), or
    ``None`` when numba is not installed."""
    try:
        import numba
    except ImportError:
        return None
    try:
        return numba.njit(cache=True, nogil=True)(_scan_loop)
    except RuntimeError:        # no writable cache location: compile in memory each process
        return numba.njit(cache=False, nogil=True)(_scan_loop)


def _first_order_scan(mu: np.ndarray, e: np.ndarray, z0: np.ndarray, out: np.ndarray, *,
                      step: int = 8) -> np.ndarray:
    """z[b] into ``out[b]`` for z[b+1] = mu z[b] + e[b], z[0] = z0, all columns at once.

    Parameters
    ----------
    mu, z0 : numpy.ndarray, shape (k,)
        Rates and start values (complex).
    e : numpy.ndarray, shape (N, k)
        Inputs (complex).
    out : numpy.ndarray, shape (N, k)
        Receives z[0] .. z[N-1] (C-contiguous, as ``e``).
    step : int
        Superblock length S.

    Returns
    -------
    numpy.ndarray, shape (k,)
        z[N].

    Notes
    -----
    The N steps are cut into superblocks of S (the last N mod S steps are taken one by one):
    S vectorised steps give every superblock's response from a zero start; the
    superblock-start states obey the same recursion with mu^S and those responses as inputs,
    N / S long (solved by this function); S more steps add mu^j times each start. The
    arithmetic is the recursion's own, regrouped; about 4 S log_S(N) array operations serve
    all columns, which is what a chunk of a few thousand blocks costs. ``e`` and ``out`` must
    be C-contiguous (the superblocks are views of them).
    """
    if not (e.flags.c_contiguous and out.flags.c_contiguous):
        raise ModelError("_first_order_scan: e and out must be C-contiguous")
    total = e.shape[0]
    n_super = total // step
    full = n_super * step
    z = z0
    if n_super >= 2:
        # in place in ``out``, with only (n_super, k) temporaries: on a virtual machine the
        # first write to freshly mapped memory costs as much as this arithmetic
        inputs, local = e[:full].reshape(n_super, step, -1), out[:full].reshape(n_super, step, -1)
        local[:, 0] = 0.0
        for j in range(1, step):
            np.multiply(local[:, j - 1], mu, out=local[:, j])
            local[:, j] += inputs[:, j - 1]
        acc = local[:, -1] * mu + inputs[:, -1]
        first = np.empty_like(acc)
        z = _first_order_scan(mu**step, acc, z0, first, step=step)
        rate = np.ones_like(mu)
        for j in range(step):
            local[:, j] += first * rate
            rate = rate * mu
    else:
        full = 0
    for blk in range(full, total):          # the ragged end (or a short input), one by one
        out[blk] = z
        z = mu * z + e[blk]
    return z


@dataclass(frozen=True)
class Experiment:
    """A simulated log and how it was made.

    Attributes
    ----------
    data : pandas.DataFrame
        Columns ``time_s`` [s], ``voltage_v`` (injected voltage v_n, or v1, as logged) [V],
        ``tip_accel_m_s2`` (payload absolute acceleration as logged) [m/s^2]; with ``kp2``
        also ``voltage2_v`` (the elbow servo's excitation v2 as logged) [V].
    metadata : dict
        The header of the log (elbow_angle_deg, sample_rate_hz, kp_v_per_rad, seed, ...).
    system : control.StateSpace
        The continuous (or servo-rate) closed loop that was simulated.
    """

    data: pd.DataFrame
    metadata: dict[str, Any] = field(default_factory=dict)
    system: control.StateSpace | None = None

    def to_dataframe(self) -> pd.DataFrame:
        """The record as a table, one row per logged sample (a copy of :attr:`data`).

        Returns
        -------
        pandas.DataFrame
            Columns ``time_s`` [s], ``voltage_v`` [V], ``tip_accel_m_s2`` [m/s^2]; its
            ``attrs`` hold ``sample_rate_hz`` [Hz] and the header's ``metadata``, as
            :meth:`flexarm.identify.records.Log.to_dataframe` gives them for the log read back.

        Examples
        --------
        >>> import math
        >>> from flexarm import default_parameters, simulate_experiment
        >>> experiment = simulate_experiment(default_parameters(), math.radians(30),
        ...                                  duration_s=20.0, seed=1, n_modes=3)
        >>> table = experiment.to_dataframe()
        >>> table.shape, list(table.columns)
        ((2000, 3), ['time_s', 'voltage_v', 'tip_accel_m_s2'])
        >>> table.attrs["sample_rate_hz"], table.attrs["metadata"]["kp_v_per_rad"]
        (100.0, 8.7)
        """
        frame = self.data.copy()
        frame.attrs = {"sample_rate_hz": float(self.metadata["sample_rate_hz"]),
                       "metadata": dict(self.metadata)}
        return frame

    def as_log(self):
        """The record as a :class:`flexarm.identify.records.Log` in memory, as
        :func:`flexarm.identify.records.read_log`
        gives it for the file :meth:`to_log` writes: the step from a simulation to
        :func:`flexarm.identify.identify_log` without a file.

        Returns
        -------
        flexarm.identify.records.Log
            Its ``data`` a copy of :attr:`data`, its ``metadata`` the header's.

        Examples
        --------
        >>> import math
        >>> from flexarm import default_parameters, simulate_experiment
        >>> experiment = simulate_experiment(default_parameters(), math.radians(30),
        ...                                  duration_s=20.0, seed=1, n_modes=3)
        >>> log = experiment.as_log()
        >>> log.sample_rate_hz, log.elbow_angle_deg, log.n_samples
        (100.0, 30.0, 2000)
        """
        from flexarm.identify.records import Log

        rate = float(self.metadata["sample_rate_hz"])
        return Log(self.data.copy(), rate, metadata=dict(self.metadata),
                   sample_rate_note=f"sample rate {rate:g} Hz from the simulation's header",
                   input2_name="voltage2_v" if "voltage2_v" in self.data.columns else None)

    def to_log(self, path: str | Path) -> Path:
        """Write the CSV log of ``docs/log-format.md`` with the metadata header, atomically."""
        from flexarm.identify.records import write_log

        second = self.data.get("voltage2_v")
        extra = {name: self.data[name].to_numpy() for name in self.data.columns
                 if name not in TWO_INPUT_COLUMNS}
        return write_log(path, self.data["time_s"].to_numpy(),
                         self.data["voltage_v"].to_numpy(),
                         self.data["tip_accel_m_s2"].to_numpy(), self.metadata,
                         voltage2_v=None if second is None else second.to_numpy(),
                         extra=extra or None)


@dataclass(frozen=True)
class SimulatedLog:
    """A log that :func:`simulate_experiment` wrote (with ``out``), and how it was made.

    Attributes
    ----------
    path : Path
        The log file.
    n_samples : int
        Rows written.
    duration_s : float
        Record length n_samples / sample rate [s].
    metadata : dict
        The header written (the same as :attr:`Experiment.metadata`).
    system : control.StateSpace
        The continuous (or servo-rate) closed loop that was simulated.
    """

    path: Path
    n_samples: int
    duration_s: float
    metadata: dict[str, Any] = field(default_factory=dict)
    system: control.StateSpace | None = None

    def to_dataframe(self) -> pd.DataFrame:
        """The log's samples read back from :attr:`path`, one row per sample.

        The whole file is read into memory (float64); for a log too long
        for that, read it in pieces with ``pandas.read_csv(..., chunksize=...)``. The file is
        not recorded as an input (unlike :func:`flexarm.identify.records.read_log`).

        Returns
        -------
        pandas.DataFrame
            The columns and ``attrs`` of :meth:`Experiment.to_dataframe`, the same numbers
            as ``simulate_experiment`` with the same arguments.

        Examples
        --------
        >>> import math, tempfile
        >>> from pathlib import Path
        >>> from flexarm import default_parameters, simulate_experiment
        >>> tmp = tempfile.TemporaryDirectory()
        >>> params, theta2 = default_parameters(), math.radians(30)
        >>> written = simulate_experiment(params, theta2, duration_s=20.0, seed=1, n_modes=3,
        ...                               out=Path(tmp.name) / "log.csv")
        >>> table = written.to_dataframe()
        >>> table.shape
        (2000, 3)
        >>> in_memory = simulate_experiment(params, theta2, duration_s=20.0, seed=1, n_modes=3)
        >>> bool(table.equals(in_memory.to_dataframe()))
        True
        >>> tmp.cleanup()
        """
        frame = pd.read_csv(self.path, comment="#", dtype=float, engine="c")
        frame.attrs = {"sample_rate_hz": float(self.metadata["sample_rate_hz"]),
                       "metadata": dict(self.metadata)}
        return frame


def _decimation(internal_rate_hz: float, sample_rate_hz: float) -> int:
    ratio = internal_rate_hz / sample_rate_hz
    if not math.isfinite(ratio):
        raise ModelError(f"internal_rate_hz = {internal_rate_hz:g} over sample_rate_hz = "
                         f"{sample_rate_hz:g} overflows")
    factor = round(ratio)
    if factor < 1 or abs(ratio - factor) > 1e-9 * ratio:
        raise ModelError(f"internal_rate_hz = {internal_rate_hz:g} must be a whole multiple of "
                         f"the logging rate sample_rate_hz = {sample_rate_hz:g}")
    return int(factor)


#: Most internal-rate samples a request may ask for: beyond 2^53 the sample index is no
#: longer exact in float64 (and the run would take millennia).
_MAX_INTERNAL_SAMPLES = 2**53

#: Bytes per value of the voltage and acceleration columns assumed by the size estimate: a
#: sign, "0.", leading zeros and the up to 17 significant digits of a round-trip repr
#: (measured on simulated logs: 18 to 20 on average).
_BYTES_PER_SIGNAL_VALUE = 22

#: Bytes an in-memory record holds per sample and column: a float64, and once more while the
#: DataFrame is built from the columns.
_MEMORY_BYTES_PER_VALUE = 16


def _size(n_bytes: float) -> str:
    """``n_bytes`` in binary units, three significant digits (``745 GiB``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n_bytes) < 1024 or unit == "PiB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1024
    raise AssertionError("unreachable")


def _sample_count(duration_s: float, sample_rate_hz: float, factor: int) -> int:
    """Logging samples of the request, refused when none or absurdly many."""
    samples = duration_s * sample_rate_hz
    if not math.isfinite(samples) or samples * factor > _MAX_INTERNAL_SAMPLES:
        raise ModelError(f"duration_s = {duration_s:g} at sample_rate_hz = {sample_rate_hz:g}: "
                         f"{samples:.3g} samples ({samples * factor:.3g} at the internal rate) "
                         f"are more than a record can hold (2^53 internal samples)")
    n_log = math.floor(samples + 1e-9)
    if n_log < 1:
        raise ModelError(f"duration_s = {duration_s:g}: shorter than one logging sample")
    return n_log


def estimate_log_bytes(n_samples: int, sample_rate_hz: float, *, n_signals: int = 2) -> int:
    """An estimate, on the high side, of the size of a simulated log of ``n_samples`` rows.

    Parameters
    ----------
    n_samples : int
        Rows of the log.
    sample_rate_hz : float
        Logging rate [Hz] (the time column's widest value is
        (n_samples - 1) / sample_rate_hz).
    n_signals : int
        Columns besides the time: 2 (voltage and acceleration), 3 for a two-input log.

    Returns
    -------
    int
        Bytes: per row the width of the last time value, 22 bytes for each of the voltage
        and acceleration values (a round-trip ``repr``: measured 18 to 20 on average) and
        a separator or newline after each column; plus 2 KiB for the header.

    Examples
    --------
    >>> from flexarm.simulate import estimate_log_bytes

    An hour at 100 Hz: 360 000 rows of len("3599.99") = 7 bytes of time, 2 x 22 bytes of
    values and 3 separators, plus the 2 KiB allowed for the header:

    >>> estimate_log_bytes(360_000, 100.0)
    19442048
    >>> 360_000 * (len("3599.99") + 2 * 22 + 3) + 2048
    19442048
    """
    time_width = len(repr((n_samples - 1) / sample_rate_hz))
    return n_samples * (time_width + n_signals * (_BYTES_PER_SIGNAL_VALUE + 1) + 1) + 2048


def _existing_folder(path: Path) -> Path:
    folder = path.absolute().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def check_log_fits(path: str | Path, n_samples: int, sample_rate_hz: float, *,
                   n_signals: int = 2) -> None:
    """Refuse a log that would not fit in the free space of its folder.

    Parameters
    ----------
    path : str or Path
        The log file to be written (its nearest existing folder is measured).
    n_samples : int
        Rows of the log.
    sample_rate_hz : float
        Its sample rate [Hz] (see :func:`estimate_log_bytes`).
    n_signals : int
        Columns besides the time (see :func:`estimate_log_bytes`).

    Raises
    ------
    OutputError
        The estimated size exceeds the free space; the message gives both figures.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.errors import OutputError
    >>> from flexarm.simulate import check_log_fits
    >>> tmp = tempfile.TemporaryDirectory()
    >>> check_log_fits(Path(tmp.name) / "log.csv", 60_000, 100.0)  # 10 minutes: fits
    >>> try:  # 10^15 rows (300 000 years at 100 Hz) fit on no disk
    ...     check_log_fits(Path(tmp.name) / "log.csv", 10**15, 100.0)
    ... except OutputError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    the log would take about 56 PiB (1000000000000000 rows of ~63 bytes) but ... free
    >>> tmp.cleanup()
    """
    path, n_log = Path(path), n_samples
    folder = _existing_folder(path)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return  # no figure to compare with: the write itself reports a full disk
    need = estimate_log_bytes(n_log, sample_rate_hz, n_signals=n_signals)
    if need > free:
        raise OutputError(f"{path}: the log would take about {_size(need)} ({n_log} rows of "
                          f"~{need // n_log} bytes) but {folder} has {_size(free)} free")


def _check_memory(duration_s: float, n_log: int, n_columns: int) -> None:
    """Refuse an in-memory record larger than the machine's memory."""
    need = n_log * n_columns * _MEMORY_BYTES_PER_VALUE
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return  # not a POSIX system that tells: numpy's MemoryError is the refusal there
    if need > total:
        raise ModelError(f"duration_s = {duration_s:g}: {n_log} samples need about "
                         f"{_size(need)} in memory, more than this machine's {_size(total)}; "
                         "simulate_experiment(..., out=FILE) streams them to a file instead")


def _display_degrees(theta2: float, given_deg: float | None) -> float | int:
    """The elbow angle for the header: the degrees given, else degrees(theta2) to 12 digits.

    A whole number of degrees is written without a fraction (``30``, not ``30.0``).
    """
    exact = math.degrees(theta2)
    if given_deg is None:
        value = float(f"{exact:.12g}")
    else:
        value = float(given_deg)
        if not math.isfinite(value) or abs(value - exact) > 1e-9 * max(1.0, abs(exact)):
            raise ModelError(f"elbow_angle_deg = {given_deg!r} is not theta2 = {theta2!r} rad "
                             f"({exact!r} deg)")
    return int(value) if value.is_integer() and abs(value) < 1e15 else value


@dataclass(frozen=True)
class _Run:
    """A checked request: the model to run, its DAQ stage and the header to write."""

    n_log: int
    sample_rate_hz: float
    factor: int
    plant: DiscreteSimulator
    sources: tuple[NoiseSource | None, ...]     # one per plant input; None: held at zero
    sensor_rng: np.random.Generator
    anti_alias: np.ndarray
    accel_noise_rms: float
    quantisation_lsb: float | None
    chunk_log: int
    system: control.StateSpace
    metadata: dict[str, Any]
    sensors: tuple[str, ...] = ()               # further accelerometers' columns
    signals: tuple[str, ...] = ()               # recorded signals' columns (angles, currents)
    sensor_rngs: tuple[np.random.Generator, ...] = ()

    @property
    def columns(self) -> tuple[str, ...]:
        """The log's columns: :data:`~flexarm.identify.records.COLUMNS`, or with ``voltage2_v``;
        then the
        further accelerometers and the recorded signals."""
        base = COLUMNS if len(self.sources) == 1 else TWO_INPUT_COLUMNS
        return (*base, *self.sensors, *self.signals)


def _checked(duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms, quantisation_lsb,
             chunk_s, seed, servo_rate_hz) -> tuple[float, float, float, float, float | None,
                                                    float, int, int]:
    """The request's numbers checked (before any model is built)."""
    duration_s = validation.positive("duration_s", duration_s, "s")
    sample_rate_hz = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    internal_rate_hz = validation.positive("internal_rate_hz", internal_rate_hz, "Hz")
    accel_noise_rms = validation.nonnegative("accel_noise_rms", accel_noise_rms, "m/s^2")
    if quantisation_lsb is not None:
        quantisation_lsb = validation.positive("quantisation_lsb", quantisation_lsb, "m/s^2")
    chunk_s = validation.positive("chunk_s", chunk_s, "s")
    validation.count("seed", seed, lo=0)
    factor = _decimation(internal_rate_hz, sample_rate_hz)
    if servo_rate_hz is not None and \
            abs(servo_rate_hz - internal_rate_hz) > 1e-9 * sample_rate_hz:
        raise ModelError(f"servo_rate_hz = {servo_rate_hz!r}: a sampled controller must run "
                         f"at the internal rate {internal_rate_hz:g} Hz")
    n_log = _sample_count(duration_s, sample_rate_hz, factor)
    return (duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms, quantisation_lsb,
            chunk_s, factor, n_log)


def _checked_excite(kp2: float | None, excite: str) -> float | None:
    """``kp2`` checked (finite, >= 0) and ``excite`` one of :data:`EXCITE` that it allows."""
    if excite not in EXCITE:
        raise ParameterError(f"excite = {excite!r}: must be one of {', '.join(EXCITE)}")
    if kp2 is None:
        if excite != "shoulder":
            raise ParameterError(f"excite = {excite!r} needs kp2, the elbow servo's gain "
                                 "[V/rad] (without it the elbow is locked and has no input)")
        return None
    return validation.nonnegative("kp2", kp2, "V/rad")


def _build(params, theta2, kp, sample_rate_hz, internal_rate_hz, factor, n_log, *, seed,
           n_modes, noise_rms_v, band_hz, accel_noise_rms, quantisation_lsb, damping_ratio,
           servo_rate_hz, anti_alias_order, chunk_s, modes, elbow_angle_deg, kp2,
           excite, sensors=None, signals=()) -> _Run:
    """The closed loop, its exact discretisation, the noise streams and the header.

    The seed's streams are SeedSequence children: 0 the shoulder voltage, 1 the
    accelerometer noise (the single-servo record uses only these two), 2 the elbow voltage,
    3, 4, ... the further accelerometers' noise, one each.
    """
    sensors = sensors or {}
    n_modes, mode_rule = _mode_count(params, theta2, n_modes, band_hz, sensors, kp2, modes)
    if sensors and modes is None:
        from flexarm.modes import system_modes  # a separate layer

        modes = system_modes(params, theta2, validation.count("n_modes", n_modes),
                             shoulder_stiffness=0.0,
                             elbow_stiffness=math.inf if kp2 is None else 0.0)
    if kp2 is None:
        system = closed_loop(params, theta2, kp, n_modes=n_modes, damping_ratio=damping_ratio,
                             servo_rate_hz=servo_rate_hz, modes=modes)
        inputs = ["v_n"]
    else:
        try:
            system = closed_loop(params, theta2, (kp, kp2), n_modes=n_modes,
                                 damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                                 modes=modes)
        except ModelError as error:
            raise ModelError(f"kp2 = {kp2:g}: {error}") from None
        inputs = ["v1", "v2"]
    inp = [system.input_labels.index(name) for name in inputs]
    out = system.output_labels.index("tip_accel")
    a = np.asarray(system.A, dtype=float)
    b = np.asarray(system.B, dtype=float)[:, inp]
    c = np.asarray(system.C, dtype=float)[[out], :]
    d = np.asarray(system.D, dtype=float)[[out]][:, inp]
    if sensors:
        c_s, d_s = sensor_rows(system, modes, list(sensors.values()), params,
                               damping_ratio=damping_ratio)
        c, d = np.vstack([c, c_s]), np.vstack([d, d_s[:, inp]])
    signal_names, c_r, d_r = signal_rows(system, params, signals)
    c, d = np.vstack([c, c_r]), np.vstack([d, d_r[:, inp]])
    if servo_rate_hz is None:
        a, b = zoh_discretise(a, b, 1.0 / internal_rate_hz)
    seeds = np.random.SeedSequence(int(seed)).spawn(3 + len(sensors))

    def source(child: int) -> NoiseSource:
        return NoiseSource(internal_rate_hz, rms_v=noise_rms_v, band_hz=band_hz,
                           seed=seeds[child])

    if kp2 is None:
        sources: tuple[NoiseSource | None, ...] = (source(0),)
    else:
        sources = (source(0) if excite in ("shoulder", "both") else None,
                   source(2) if excite in ("elbow", "both") else None)
    anti_alias = signal.butter(anti_alias_order,
                               DEFAULTS["anti_alias_fraction"] * sample_rate_hz, btype="lowpass",
                               fs=internal_rate_hz, output="sos")
    metadata: dict[str, Any] = {
        "elbow_angle_deg": _display_degrees(theta2, elbow_angle_deg),
        "sample_rate_hz": sample_rate_hz,
        "kp_v_per_rad": float(kp),
        **({} if kp2 is None else {"kp2_v_per_rad": float(kp2), "excite": excite}),
        "seed": int(seed),
        "n_modes": int(system.nstates // 2),
        "internal_rate_hz": internal_rate_hz,
        "servo_rate_hz": "continuous" if servo_rate_hz is None else float(servo_rate_hz),
        "noise_rms_v": float(noise_rms_v),
        "band_hz": f"{float(band_hz[0]):g}:{float(band_hz[1]):g}",
        "accel_noise_rms_m_s2": accel_noise_rms,
        "quantisation_lsb_m_s2": "none" if quantisation_lsb is None else quantisation_lsb,
        "damping_ratio": float(damping_ratio),
        "anti_alias": f"butterworth order {anti_alias_order} at "
                      f"{DEFAULTS['anti_alias_fraction'] * sample_rate_hz:g} Hz",
        "model": ("flexarm.statespace.closed_loop (free-hub system modes, servo A1-A2)"
                  if kp2 is None else "flexarm.statespace.closed_loop (both joints "
                  "servo-driven: free-free system modes, servos A1-A2 at both joints)"),
        "params_sha256": parameters_digest(params),
        "flexarm_version": __version__,
    }
    if mode_rule is not None:
        metadata["n_modes_rule"] = mode_rule
    metadata.update(_sensor_header(params, sensors))
    if signal_names:
        metadata["signals"] = ", ".join(signal_names)
    return _Run(n_log=n_log, sample_rate_hz=sample_rate_hz, factor=factor,
                plant=DiscreteSimulator(a, b, c, d),
                sources=sources, sensor_rng=np.random.default_rng(seeds[1]),
                anti_alias=anti_alias, accel_noise_rms=accel_noise_rms,
                quantisation_lsb=quantisation_lsb,
                chunk_log=max(1, int(chunk_s * sample_rate_hz)),
                system=system, metadata=metadata, sensors=tuple(sensors),
                signals=tuple(signal_names),
                sensor_rngs=tuple(np.random.default_rng(s) for s in seeds[3:]))


def _mode_count(params, theta2, n_modes, band_hz, sensors, kp2, modes
                ) -> tuple[int, str | None]:
    """``n_modes``, or the default: 5 for the tip alone, else every mode below
    :data:`~flexarm.sensors.SENSOR_MODE_FACTOR` times the band's top, with the rule (for the
    header's ``n_modes_rule``)."""
    if n_modes is not None or modes is not None:
        return (DEFAULTS["n_modes"] if n_modes is None else n_modes), None
    if not sensors:
        return DEFAULTS["n_modes"], None
    top = SENSOR_MODE_FACTOR * float(band_hz[1])
    count = modes_below(params, theta2, top, elbow_free=kp2 is not None,
                        minimum=DEFAULTS["n_modes"])
    kind = "free-hub" if kp2 is None else "free-free"
    return count, (f"every {kind} mode below {top:g} Hz ({SENSOR_MODE_FACTOR:g} x the band's "
                   f"top), for the accelerometers along the links")


def _sensor_header(params, sensors) -> dict[str, Any]:
    """The header lines of further accelerometers: ``outputs``, and a position for each
    (the tip's too) and a unit where the name states none."""
    if not sensors:
        return {}
    from flexarm.identify.records import stated_unit

    tip = params.link2.length + params.link2.tip_offset
    header: dict[str, Any] = {"outputs": ", ".join(["tip_accel_m_s2", *sensors]),
                              "position.tip_accel_m_s2": f"link2:{tip!r}"}
    for name, (link, x) in sensors.items():
        header[f"position.{name}"] = f"link{link}:{x!r}"
        if stated_unit(name) is None:
            header[f"unit.{name}"] = "m/s^2"
    return header


def _chunks(run: _Run, progress: ProgressCallback | None
            ) -> Iterator[tuple[np.ndarray, ...]]:
    """(time, voltage, acceleration[, voltage2]) at the logging rate, one chunk at a time.

    The accelerometer noise is drawn chunk by chunk from one generator: numpy's
    ``Generator.standard_normal(n)`` drawn in pieces gives the numbers of one call, so the
    record does not depend on the chunk length through the noise. The filtered channels are
    (v, a) for one input and (v1, a, v2) for two; an input without a source is held at zero.
    """
    n_out = 1 + len(run.sensors) + len(run.signals)
    n_channels = len(run.sources) + n_out
    zi = np.zeros((run.anti_alias.shape[0], n_channels, 2))  # (sections, channels, 2)
    done = 0
    while done < run.n_log:
        count = min(run.chunk_log, run.n_log - done)
        n_int = count * run.factor
        v_int = np.vstack([np.zeros(n_int) if src is None else src.draw(n_int)
                           for src in run.sources])
        y_int = run.plant.run(v_int)
        filtered, zi = signal.sosfilt(run.anti_alias, np.vstack([v_int[0], y_int, *v_int[1:]]),
                                      axis=-1, zi=zi)
        voltage = filtered[0, ::run.factor]
        # the tip and every further accelerometer: the same sensor noise and quantisation,
        # each from its own stream (the tip's is the record's without further sensors)
        accels = [filtered[1 + k, ::run.factor] for k in range(1 + len(run.sensors))]
        for accel, rng in zip(accels, (run.sensor_rng, *run.sensor_rngs), strict=True):
            if run.accel_noise_rms > 0:
                accel += run.accel_noise_rms * rng.standard_normal(count)
        if run.quantisation_lsb is not None:
            accels = [run.quantisation_lsb * np.round(a / run.quantisation_lsb) for a in accels]
        recorded = filtered[1 + len(accels):n_out + 1, ::run.factor]
        rows = (np.arange(done, done + count) / run.sample_rate_hz, voltage, accels[0],
                *(filtered[n_out + 1:, ::run.factor]), *accels[1:], *recorded)
        yield rows
        done += count
        if progress is not None:
            progress(done / run.n_log)


def _prepare(params, theta2, kp, duration_s, sample_rate_hz, *, seed, n_modes,
             internal_rate_hz, noise_rms_v, band_hz, accel_noise_rms, quantisation_lsb,
             damping_ratio, servo_rate_hz, anti_alias_order, chunk_s, modes, elbow_angle_deg,
             kp2, excite, admit: Callable[[float, int, float, int], None], sensors=None,
             signals=()) -> _Run:
    """Check the request, let ``admit(duration_s, n_log, sample_rate_hz, n_signals)`` refuse
    its size (memory or disk) before anything is built, then build the run."""
    kp2 = _checked_excite(kp2, excite)
    theta2 = validation.finite("theta2", theta2, "rad")
    if abs(theta2) > math.pi and elbow_angle_deg is not None:   # given in degrees (the CLI)
        raise ParameterError(f"elbow angle {elbow_angle_deg} deg is beyond +-180 deg")
    if abs(theta2) > math.pi:
        raise ParameterError(f"theta2 = {theta2!r} rad is beyond +-pi: the angle is in "
                             f"radians (if {theta2:g} is in degrees, pass "
                             f"math.radians({theta2:g}) = {math.radians(theta2):.6g})")
    (duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms, quantisation_lsb, chunk_s,
     factor, n_log) = _checked(duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms,
                               quantisation_lsb, chunk_s, seed, servo_rate_hz)
    sensors = check_sensors(params, sensors)
    signals = check_signals(signals)
    n_recorded = sum(len(SIGNALS[s]) if kp2 is not None else 1 for s in signals)
    admit(duration_s, n_log, sample_rate_hz,
          (2 if kp2 is None else 3) + len(sensors) + n_recorded)
    return _build(params, theta2, kp, sample_rate_hz, internal_rate_hz, factor, n_log,
                  seed=seed, n_modes=n_modes, noise_rms_v=noise_rms_v, band_hz=band_hz,
                  accel_noise_rms=accel_noise_rms, quantisation_lsb=quantisation_lsb,
                  damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                  anti_alias_order=anti_alias_order, chunk_s=chunk_s, modes=modes,
                  elbow_angle_deg=elbow_angle_deg, kp2=kp2, excite=excite, sensors=sensors,
                  signals=signals)


def simulate_experiment(params: ArmParameters, theta2: float, kp: float = DEFAULTS["kp"],
                        duration_s: float = 600.0,
                        sample_rate_hz: float = DEFAULTS["sample_rate_hz"], *,
                        seed: int = 0, n_modes: int | None = None,
                        internal_rate_hz: float = DEFAULTS["internal_rate_hz"],
                        noise_rms_v: float = DEFAULTS["noise_rms_v"],
                        band_hz: tuple[float, float] = DEFAULTS["band_hz"],
                        accel_noise_rms: float = DEFAULTS["accel_noise_rms"],
                        quantisation_lsb: float | None = None,
                        damping_ratio: float = 0.0,
                        servo_rate_hz: float | None = None,
                        anti_alias_order: int = DEFAULTS["anti_alias_order"],
                        chunk_s: float = 300.0,
                        modes: ModalModel | None = None,
                        progress: ProgressCallback | None = None,
                        elbow_angle_deg: float | None = None,
                        kp2: float | None = None, excite: str = "shoulder",
                        out: str | Path | None = None,
                        sensors: Mapping[str, tuple[int, float]] | None = None,
                        signals: Sequence[str] = ()) -> Experiment | SimulatedLog:
    """Simulate the virtual experiment: noise voltage into the shoulder servo, tip accel out.

    Without ``out`` the record is held in memory (an :class:`Experiment`). With ``out`` it is
    written to that log file as it is made, chunk by chunk, in bounded memory for records of
    any length (a :class:`SimulatedLog`): each chunk goes into a temporary file beside
    ``out`` (:func:`flexarm.identify.records.log_writer`), moved onto ``out`` when the record is
    complete;
    on any error nothing is left under ``out``. The file is byte for byte
    ``simulate_experiment(...).to_log(out)`` with the same arguments.

    Parameters
    ----------
    params : ArmParameters
        Arm and servo parameters.
    theta2 : float
        Elbow angle theta_2 [rad].
    kp : float
        Shoulder servo gain K_P [V/rad] (eq. A2); default the Appendix's
        (:data:`flexarm.paper.SHOULDER_KP_V_PER_RAD`).
    duration_s : float
        Record length [s].
    sample_rate_hz : float
        Logging rate [Hz]; ``internal_rate_hz`` must be a whole multiple of it.
    seed : int
        Seed of the excitation and of the accelerometer noise (independent streams spawned
        from it); the same seed gives the same log.
    n_modes : int, optional
        Free-hub system modes in the model (rigid-body mode included). None (default): 5
        (``DEFAULTS["n_modes"]``) for the tip accelerometer alone; with ``sensors``, every
        mode below :data:`flexarm.sensors.SENSOR_MODE_FACTOR` times the top of ``band_hz``
        (at least 5), since a point along a link needs more modes than the payload (13 for
        the default 20 Hz band at 45 deg; the header's ``n_modes_rule`` says so).
    internal_rate_hz : float
        Rate at which the voltage is drawn and held and the model is discretised [Hz].
    noise_rms_v : float
        Expected RMS of the injected voltage v_n [V].
    band_hz : tuple of float
        Band (low, high) of the injected voltage [Hz].
    accel_noise_rms : float
        RMS of white Gaussian accelerometer noise added at the logging rate [m/s^2].
    quantisation_lsb : float, optional
        Acceleration quantisation step [m/s^2]; None for none.
    damping_ratio : float
        Structural modal damping of the flexible modes [-].
    servo_rate_hz : float, optional
        Sampled controller rate [Hz]; it must equal ``internal_rate_hz`` (the loop is then
        discrete at that rate). None: continuous controller.
    anti_alias_order : int
        Order of the DAQ's Butterworth anti-alias lowpass at 0.4 ``sample_rate_hz``.
    chunk_s : float
        Length of the chunks processed at a time [s]; bounds the memory of the
        internal-rate signals (300 s at 1 kHz: about 20 MB of them). Shorter chunks cost
        time: the simulator's per-chunk work is a fixed ~0.2 ms.
    modes : SystemModes, optional
        Free-hub modes to use instead of computing them (see
        :func:`flexarm.statespace.closed_loop`).
    progress : callable, optional
        Called with the fraction done (0..1] after each chunk.
    out : str or Path, optional
        A log file to stream the record into; refused up front when the estimated size
        (:func:`estimate_log_bytes`) exceeds its folder's free space.
    elbow_angle_deg : float, optional
        The elbow angle as the caller wrote it [deg], for the header's ``elbow_angle_deg``
        (it must be ``theta2`` in degrees to 1e-9). None: degrees(theta2) rounded to 12
        significant digits, so 30 deg reads ``30``, not ``29.999999999999996``.
    kp2 : float, optional
        Elbow servo gain K_P2 [V/rad] (finite, >= 0): the arm as built, both joints under
        proportional control (:func:`flexarm.statespace.two_servo_loop`, inputs v1 and v2,
        ``n_modes`` then counting both rigid-body modes), and the log gains the column
        ``voltage2_v`` (v2 as logged). None (default): the single-servo loop, the elbow
        locked; the log is that of a call without ``kp2``, byte for byte.
    excite : {"shoulder", "elbow", "both"}
        Which excitation voltages carry noise: v1, v2, or both with independent streams of
        the same RMS and band (an input not excited is held at zero and logged as zeros).
        Anything but ``"shoulder"`` needs ``kp2``. The shoulder stream and the accelerometer
        noise are those of the single-servo record with the same seed; the elbow stream is a
        third child of the seed, the same for ``"elbow"`` and ``"both"``, so a ``"both"``
        record is the sum of the ``"shoulder"`` and ``"elbow"`` records (without sensor noise
        and quantisation, to rounding).

    sensors : mapping of str to (int, float), optional
        Further accelerometers: column name -> (link 1 or 2, x [m] from the link's root, up
        to L_l + o_tl on the tip body), each logging the absolute transverse acceleration
        of its point [m/s^2] through the tip's DAQ stage, with its own noise stream of
        ``accel_noise_rms`` and the same quantisation. The header gains ``outputs`` (the tip,
        then these), ``position.COLUMN`` for each (the tip's too) and ``unit.COLUMN: m/s^2``
        where the name states no unit, so that ``flexarm identify`` reads the positions from
        it. With a sampled servo, modelled for the shoulder servo alone.
    signals : sequence of str
        Recorded signals, logged after the accelerometers through the same anti-alias stage
        without sensor noise: ``"hub_angle"`` (column ``hub_angle_rad``, the shoulder
        encoder psi0; with ``kp2`` also ``elbow_angle_rad``, psi2 - psi1) and
        ``"motor_current"`` (``motor_current_a``; with ``kp2`` also ``motor2_current_a``).
        The header's ``signals`` line names them; the reader leaves them out.

    Returns
    -------
    Experiment or SimulatedLog
        Without ``out``: the log at ``sample_rate_hz`` and its metadata; with ``out``: the
        path, the number of rows, the duration and the header written. The header records
        the model (n_modes,
        kp_v_per_rad, servo_rate_hz, damping_ratio, internal_rate_hz, anti_alias), the seed,
        ``params_sha256`` (:func:`flexarm.parameters.parameters_digest`) and
        ``flexarm_version``; with ``kp2``, also ``kp2_v_per_rad`` and ``excite``.

    Raises
    ------
    ParameterError
        A bad argument value: a non-positive duration or rate, a negative noise RMS or
        seed, a reversed band, an ``excite`` other than shoulder without ``kp2``, ...
    ModelError
        Valid arguments the experiment cannot meet: rates that are not whole multiples, a
        band above the Nyquist frequency, a sample count past 2^53, a record larger than the
        machine's memory, ...

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters, simulate_experiment
    >>> experiment = simulate_experiment(default_parameters(), math.radians(30),
    ...                                  duration_s=20.0, seed=1, n_modes=3)
    >>> experiment.data.shape
    (2000, 3)
    >>> {k: experiment.metadata[k] for k in ("elbow_angle_deg", "sample_rate_hz", "seed")}
    {'elbow_angle_deg': 30, 'sample_rate_hz': 100.0, 'seed': 1}

    The injected voltage has the 1 V RMS asked for, within the statistical error
    sqrt(f_s / (2 B N)) = 3.5 % of a 20 s record (:mod:`flexarm.excitation`):

    >>> round(float(experiment.data["voltage_v"].std()), 1)
    1.0

    Both joints servo-driven and both excited, by independent streams:

    >>> both = simulate_experiment(default_parameters(), math.radians(30), duration_s=20.0,
    ...                            seed=1, n_modes=4, kp2=43.9, excite="both")
    >>> list(both.data.columns)
    ['time_s', 'voltage_v', 'tip_accel_m_s2', 'voltage2_v']
    >>> both.metadata["kp2_v_per_rad"], both.metadata["excite"]
    (43.9, 'both')
    >>> bool(both.data["voltage_v"].equals(experiment.data["voltage_v"]))  # same v1 stream
    True
    >>> import math, tempfile
    >>> from pathlib import Path
    >>> from flexarm import default_parameters
    >>> from flexarm.simulate import simulate_experiment
    >>> tmp = tempfile.TemporaryDirectory()
    >>> written = simulate_experiment(default_parameters(), math.radians(30), duration_s=20.0,
    ...                               seed=1, n_modes=3, out=Path(tmp.name) / "log.csv")
    >>> written.n_samples, written.duration_s
    (2000, 20.0)
    >>> written.path.read_text().splitlines()[0]
    '# elbow_angle_deg: 30'
    >>> tmp.cleanup()
    """
    if out is not None:  # streamed to the file, bounded memory
        path = Path(out)
        run = _prepare(params, theta2, kp, duration_s, sample_rate_hz, seed=seed, n_modes=n_modes,
                       internal_rate_hz=internal_rate_hz, noise_rms_v=noise_rms_v, band_hz=band_hz,
                       accel_noise_rms=accel_noise_rms, quantisation_lsb=quantisation_lsb,
                       damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                       anti_alias_order=anti_alias_order, chunk_s=chunk_s, modes=modes,
                       elbow_angle_deg=elbow_angle_deg, kp2=kp2, excite=excite,
                       admit=lambda _duration, n_log, rate, n_signals: check_log_fits(
                           path, n_log, rate, n_signals=n_signals),
                       sensors=sensors, signals=signals)
        with log_writer(path, run.metadata, columns=run.columns) as log:
            write = log.write_columns if run.sensors or run.signals else log.write
            for rows in _chunks(run, progress):
                write(*rows)
        return SimulatedLog(path=path, n_samples=log.n_rows,
                            duration_s=log.n_rows / run.sample_rate_hz,
                            metadata=run.metadata, system=run.system)
    run = _prepare(params, theta2, kp, duration_s, sample_rate_hz, seed=seed, n_modes=n_modes,
                   internal_rate_hz=internal_rate_hz, noise_rms_v=noise_rms_v, band_hz=band_hz,
                   accel_noise_rms=accel_noise_rms, quantisation_lsb=quantisation_lsb,
                   damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                   anti_alias_order=anti_alias_order, chunk_s=chunk_s, modes=modes,
                   elbow_angle_deg=elbow_angle_deg, kp2=kp2, excite=excite,
                   admit=lambda duration, n_log, _rate, n_signals: _check_memory(
                       duration, n_log, n_signals + 1),
                   sensors=sensors, signals=signals)
    n_log = run.n_log
    columns = [np.empty(n_log) for _ in run.columns]
    done = 0
    for rows in _chunks(run, progress):
        for column, values in zip(columns, rows, strict=True):
            column[done:done + values.size] = values
        done += rows[0].size
    data = pd.DataFrame(dict(zip(run.columns, columns, strict=True)))
    return Experiment(data=data, metadata=run.metadata, system=run.system)
