"""p-LSCF stabilisation diagram on the shipped hammer record, beside sdypy-EMA's LSCF.

The record ``data/impact_test_1.tsv`` (hammer force and acceleration, 25.6 kHz, 1 s). H1 is
built here with ``scipy.signal.csd`` / ``welch`` as ``flexarm identify`` does in the README
example: boxcar window, 8192-sample segments (3.125 Hz bins), half overlap, record mean
removed. Band 600-1000 Hz. Three answers, side by side:

* flexarm's raw peaks (``flexarm.identify.pick_peaks``, the README command's peak step);
* ``flexarm.identify.lscf.lscf``: diagram over polynomial orders 2-60 and the automatic selection,
  unit weights (also shown with ``weights="coherence"``, which needs many averages to be reliable)
  (no frequency given); also timed at orders 2-120, the range sdypy's ``pol_order_high=60``
  spans (it steps the polynomial order 2, 4, ..., 2 * 60);
* sdypy-EMA's LSCF, ``pol_order_high=60``, band 600-1000 Hz, and ``select_closest_poles``
  fed the approximate frequencies (the raw peaks), which it needs and flexarm's selection
  does not. sdypy-EMA is a benchmark-only comparison, not a flexarm dependency; install it
  with ``pip install sdypy-EMA`` (the comparison is skipped when it is missing).

Times are the best of several runs. Also printed: each tool's answer for the FRF scaled by
``1 + 1e-9``, which has the same poles in exact arithmetic, a check of conditioning (sdypy
forms the reduced normal matrix and calls ``numpy.roots`` up to polynomial order 120; flexarm
solves the same problem by QR and a companion eigenproblem). Writes the diagram to
docs/figures/stabilisation_impact.png.

Run: python benchmarks/bench_lscf.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense problems: no thread pool

import contextlib
import io
import time
from pathlib import Path

import numpy as np
import pandas as pd
from _machine import describe
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import signal

from flexarm.identify import frf_estimate, pick_peaks
from flexarm.identify.lscf import lscf
from flexarm.tools import atomic_path

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "data" / "impact_test_1.tsv"
FIGURE = ROOT / "docs" / "figures" / "stabilisation_impact.png"
BAND = (600.0, 1000.0)
RESOLUTION_HZ = 3.125
ORDERS = range(2, 61, 2)
ORDERS_LIKE_SDYPY = range(2, 121, 2)


def best_time(func, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - start)
    return min(times), out


def h1(record: Path):
    table = pd.read_csv(record, sep="\t", comment="#")
    t = table["X_Value"].to_numpy()
    u = table["Force (N)"].to_numpy()
    y = table["Acceleration (m/s^2)"].to_numpy()
    sample_rate_hz = (t.size - 1) / (t[-1] - t[0])
    nperseg = round(sample_rate_hz / RESOLUTION_HZ)
    kw = dict(fs=sample_rate_hz, window="boxcar", nperseg=nperseg, noverlap=nperseg // 2,
              detrend=False)
    u, y = u - u.mean(), y - y.mean()
    frequency_hz, guu = signal.welch(u, **kw)
    _, gyy = signal.welch(y, **kw)
    _, guy = signal.csd(u, y, **kw)          # conj(U) Y: H1 = G_uy / G_uu
    with np.errstate(divide="ignore", invalid="ignore"):
        return frequency_hz, guy / guu, np.abs(guy) ** 2 / (guu * gyy), (u, y, sample_rate_hz)


def sdypy_lscf(frequency_hz, frf, approx_hz):
    """sdypy-EMA's LSCF and closest-pole selection; None when it is not installed."""
    try:
        from sdypy import EMA
    except ImportError:
        return None
    keep = frequency_hz > 0                    # the 0 Hz bin of an H1 is not a modal datum
    quiet = io.StringIO()              # sdypy prints a progress bar in select_closest_poles

    def run():
        with contextlib.redirect_stderr(quiet):
            model = EMA.Model(frf=frf[None, keep], freq=frequency_hz[keep], lower=BAND[0],
                              upper=BAND[1], pol_order_high=60)
            model.get_poles(show_progress=False)
            model.select_closest_poles(list(approx_hz))
        return model

    seconds, model = best_time(run, 3)
    return seconds, np.asarray(model.nat_freq), np.asarray(model.nat_xi)


def main() -> None:
    frequency_hz, frf, coherence, (u, y, sample_rate_hz) = h1(RECORD)
    estimate = frf_estimate(u, y, sample_rate_hz, resolution_hz=RESOLUTION_HZ, window="boxcar")
    peaks = pick_peaks(estimate, 3, band=BAND)
    peak_hz = [p.frequency_hz for p in peaks]

    t_lscf, result = best_time(lambda: lscf(frequency_hz, frf, ORDERS, band=BAND,
                                            coherence=coherence), 5)
    t_120, result_120 = best_time(lambda: lscf(frequency_hz, frf, ORDERS_LIKE_SDYPY, band=BAND), 3)
    weighted = lscf(frequency_hz, frf, ORDERS, band=BAND, coherence=coherence,
                    weights="coherence")
    sdypy = sdypy_lscf(frequency_hz, frf, peak_hz)
    # conditioning: the poles of H and of (1 + 1e-9) H are the same in exact arithmetic
    scaled = frf * (1 + 1e-9)
    result_scaled = lscf(frequency_hz, scaled, ORDERS, band=BAND)
    sdypy_scaled = sdypy_lscf(frequency_hz, scaled, peak_hz)

    fig = Figure(figsize=(9, 6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = result.plot(fig.add_subplot())
    ax.set_title(f"{RECORD.name}: H1, {RESOLUTION_HZ} Hz bins, p-LSCF orders "
                 f"{ORDERS.start}-{ORDERS.stop - 1}")
    with atomic_path(FIGURE) as tmp:
        fig.savefig(tmp, dpi=110, format="png")

    n_bins = int(np.sum((frequency_hz >= BAND[0]) & (frequency_hz <= BAND[1])))
    print(f"machine: {describe()}")
    print(f"record: {RECORD.name}, {sample_rate_hz:.1f} Hz, H1 boxcar {RESOLUTION_HZ} Hz bins, "
          f"{n_bins} bins in {BAND[0]:g}-{BAND[1]:g} Hz")
    print(f"peaks (flexarm pick_peaks, 3):   {', '.join(f'{f:.2f}' for f in peak_hz)} Hz")
    print(f"flexarm.identify.lscf orders {ORDERS.start}-{ORDERS.stop - 1} ({len(ORDERS)} orders), "
          f"automatic: {t_lscf * 1e3:.0f} ms, {result.diagram.order.size} poles in the diagram")
    for p in result.poles:
        print(f"    {p.frequency_hz:8.2f} Hz  zeta {p.damping_ratio:.5f}  stable over "
              f"{p.n_stable_orders:2d} orders  std {p.frequency_std_hz:.3f} Hz / "
              f"{p.damping_ratio_std:.5f}")
    print(f"flexarm.identify.lscf orders {ORDERS_LIKE_SDYPY.start}-{ORDERS_LIKE_SDYPY.stop - 1}: "
          f"{t_120 * 1e3:.0f} ms, selected "
          f"{', '.join(f'{p.frequency_hz:.2f}' for p in result_120.poles)} Hz")
    print(f"flexarm.identify.lscf weights='coherence' (inverse std of H1; the record has "
          f"{estimate.n_averages} segments): "
          f"{', '.join(f'{p.frequency_hz:.2f}' for p in weighted.poles)} Hz")
    print(f"flexarm.identify.lscf on (1 + 1e-9) H: "
          f"{', '.join(f'{p.frequency_hz:.2f}' for p in result_scaled.poles)} Hz")
    if sdypy is None:
        print("sdypy-EMA: not installed (pip install sdypy-EMA), comparison skipped")
    else:
        seconds, f_sd, zeta_sd = sdypy
        approx = ", ".join(f"{f:.2f}" for f in peak_hz)
        print(f"sdypy-EMA LSCF pol_order_high=60 + select_closest_poles({approx}): "
              f"{seconds * 1e3:.0f} ms")
        for f, z in zip(f_sd, zeta_sd):
            print(f"    {f:8.2f} Hz  zeta {z:.5f}")
        print(f"time ratio sdypy / flexarm (orders to 120 both): {seconds / t_120:.1f}x")
        print("H scaled by (1 + 1e-9), same poles in exact arithmetic:")
        print(f"    sdypy-EMA:    {', '.join(f'{f:.2f}' for f in sdypy_scaled[1])} Hz")
    print(f"figure: {FIGURE.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
