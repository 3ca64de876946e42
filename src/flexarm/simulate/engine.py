"""The LTI engine of the simulator: exact zero-order-hold discretisation and a blocked run.

:class:`DiscreteSimulator` evaluates x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k] in
blocks of L samples: a block's output is its inputs times the block-Toeplitz matrix of the
first L Markov parameters plus the free response C A^k x_b of its start state, for all
blocks of a chunk in one matrix product each; only the block-start states are recursive, and
in the eigenvector basis of A they are one first-order recursion per mode, solved for all
modes at once by a blocked scan (with a fall-back to A^L itself when that basis is
ill-conditioned, e.g. when the servo makes a pair of poles nearly repeated). An hour at 1 kHz
through the arm's 20-state model takes a few hundredths of a second.

It knows nothing of the arm: matrices in, samples out.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import ModelError

linalg = lazy_module("scipy.linalg")

__all__ = ["DiscreteSimulator", "zoh_discretise"]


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
