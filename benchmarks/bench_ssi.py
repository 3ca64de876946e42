"""Input-output SSI on the five hammer hits: flexarm's beside pyOMA2's SSI-IOcov and sdypy-EMA.

Run: ``python benchmarks/bench_ssi.py`` (pyOMA2 and sdypy-EMA are measurement-only peers:
``pip install pyoma-2 sdypy-EMA``; each is skipped when missing).

* flexarm: ``flexarm.identify.ssi.ssi`` on each hit (band 600-1000 Hz, orders 2-80, 80 block
  rows, decimated by 6), poles selected automatically; CPU time of the diagram and selection.
* pyOMA2 ``SSI(method="IOcov")``, the same decimated channels, ``br=81``, ``ordmax=80``, hard
  criteria off except ``xi_max`` 0.5 (its MPC/MPD criteria remove every pole of one channel);
  it has no automatic selection for one setup, so a pole counts when its stable poles fall in
  one 1 Hz bin at >= 20 of the 80 orders.
* sdypy-EMA's LSCF on the H1 (boxcar, 3.125 Hz), ``pol_order_high=60``, and its
  ``select_closest_poles`` at the six physical poles (it needs them).
"""

from __future__ import annotations

import contextlib
import io
import time
from pathlib import Path

import numpy as np
import scipy.signal

from flexarm.identify import frf_estimate
from flexarm.identify.records import read_log
from flexarm.identify.ssi import ssi

DATA = Path(__file__).resolve().parents[1] / "data"
COLUMNS = {"time_s": "X_Value", "voltage_v": "Force (N)",
           "tip_accel_m_s2": "Acceleration (m/s^2)"}
BAND = (600.0, 1000.0)
PHYSICAL_HZ = (722.7, 810.4, 825.3, 851.5, 900.0, 906.2)


def flexarm_ssi(u, y, fs):
    t = time.process_time()
    result = ssi(u, y, fs, band=BAND, orders=range(2, 81, 2), block_rows=80)
    return time.process_time() - t, [p.frequency_hz for p in result.poles]


def pyoma_ssi(u, y, fs):
    try:
        import pyoma2.algorithms as algorithms
        from pyoma2.setup import SingleSetup
    except ImportError:
        return None
    q = 6
    ud = scipy.signal.decimate(u, q, ftype="fir", zero_phase=True)
    yd = scipy.signal.decimate(y, q, ftype="fir", zero_phase=True)
    setup = SingleSetup(yd[:, None], fs=fs / q)
    alg = algorithms.SSI(name="io", method="IOcov", br=81, ordmax=80, U=ud[:, None],
                         hc={"xi_max": 0.5, "mpc_lim": None, "mpd_lim": None,
                             "CoV_max": None})
    setup.add_algorithms(alg)
    quiet = io.StringIO()
    t = time.process_time()
    with contextlib.redirect_stderr(quiet):
        setup.run_by_name("io")
    seconds = time.process_time() - t
    fn = alg.result.Fn_poles[alg.result.Lab == 1]
    fn = fn[(fn > BAND[0]) & (fn < BAND[1])]
    bins, counts = np.unique(np.round(fn), return_counts=True)
    return seconds, [float(b) for b, c in zip(bins, counts, strict=True) if c >= 20]


def sdypy_lscf(u, y, fs):
    try:
        from sdypy import EMA
    except ImportError:
        return None
    est = frf_estimate(u, y, fs, resolution_hz=3.125, window="boxcar")
    keep = est.frequency_hz > 0
    quiet = io.StringIO()
    t = time.process_time()
    with contextlib.redirect_stderr(quiet), contextlib.redirect_stdout(quiet):
        model = EMA.Model(frf=est.siso().frf[None, keep], freq=est.frequency_hz[keep],
                          lower=BAND[0], upper=BAND[1], pol_order_high=60)
        model.get_poles(show_progress=False)
        model.select_closest_poles(list(PHYSICAL_HZ))
    return time.process_time() - t, list(np.asarray(model.nat_freq))


def main() -> None:
    for k in range(1, 6):
        log = read_log(DATA / f"impact_test_{k}.tsv", columns=COLUMNS)
        u, y, fs = log.voltage_v, log.tip_accel_m_s2, log.sample_rate_hz
        for name, run in (("flexarm ssi", flexarm_ssi), ("pyOMA2 SSI-IOcov", pyoma_ssi),
                          ("sdypy-EMA LSCF", sdypy_lscf)):
            got = run(u, y, fs)
            if got is None:
                print(f"hit {k} {name}: not installed")
                continue
            seconds, poles = got
            print(f"hit {k} {name:17s} {seconds:6.2f} s CPU: "
                  + ", ".join(f"{f:.2f}" for f in poles))


if __name__ == "__main__":
    main()
