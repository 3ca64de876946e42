"""``flexarm simulate``: write a simulated log of the virtual experiment (section 4.2)."""

from __future__ import annotations

import argparse
import math
import time

from flexarm.cli._common import nonnegative_float, positive_float, positive_int, progress
from flexarm.cli.model import finite_float
from flexarm.errors import ModelError
from flexarm.parameters import load_parameters
from flexarm.simulate import DEFAULTS, simulate_experiment

#: Records whose simulation may take long enough to deserve progress lines [s].
_PROGRESS_FROM_S = 3600.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help="simulate the noise-excitation experiment and write a log",
        description="Band-limited white-noise voltage into the shoulder servo, tip "
                    "accelerometer out, through an exact ZOH model of the closed loop and a "
                    "DAQ stage (anti-alias lowpass, decimation, sensor noise); writes the "
                    "CSV log of MODEL.md with a metadata header.")
    p.add_argument("--theta2", type=finite_float, required=True, metavar="DEG",
                   help="elbow angle [deg]")
    p.add_argument("--kp", type=nonnegative_float, default=DEFAULTS["kp"], metavar="K_P",
                   help="shoulder servo gain K_P [V/rad] (default 8.7)")
    p.add_argument("--duration", type=positive_float, required=True, metavar="S",
                   help="record length [s]")
    p.add_argument("--fs", type=positive_float, default=DEFAULTS["fs_hz"], metavar="HZ",
                   help="logging rate [Hz] (default 100)")
    p.add_argument("--seed", type=int, required=True, metavar="N",
                   help="seed of the excitation and sensor noise (whole number >= 0)")
    p.add_argument("--out", required=True, metavar="LOG.csv", help="output log file")
    p.add_argument("--n-modes", type=positive_int, default=DEFAULTS["n_modes"], metavar="N",
                   help="free-hub system modes, rigid-body mode included (5)")
    p.add_argument("--internal-rate", type=positive_float,
                   default=DEFAULTS["internal_rate_hz"], metavar="HZ",
                   help="internal simulation rate [Hz], a multiple of --fs (1000)")
    p.add_argument("--noise-rms", type=nonnegative_float, default=DEFAULTS["noise_rms_v"],
                   metavar="V", help="injected voltage RMS [V] (1)")
    p.add_argument("--band", type=positive_float, nargs=2, default=None,
                   metavar=("LO", "HI"), help="excitation band [Hz] (default 0 20)")
    p.add_argument("--accel-noise", type=nonnegative_float,
                   default=DEFAULTS["accel_noise_rms"], metavar="RMS",
                   help="accelerometer noise RMS [m/s^2] (0.001)")
    p.add_argument("--lsb", type=positive_float, default=None, metavar="LSB",
                   help="acceleration quantisation step [m/s^2] (none)")
    p.add_argument("--damping-ratio", type=nonnegative_float, default=0.0, metavar="ZETA",
                   help="structural modal damping of the flexible modes (0)")
    p.add_argument("--params", metavar="FILE", help="TOML file overriding Table 2 key by key")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ModelError(f"--seed {args.seed}: must be a whole number >= 0")
    params = load_parameters(args.params)
    band = DEFAULTS["band_hz"] if args.band is None else tuple(args.band)
    start = time.monotonic()
    last = [-1]

    def report(fraction: float) -> None:
        percent = int(100 * fraction)
        if percent // 10 > last[0]:
            last[0] = percent // 10
            progress(f"flexarm simulate: {percent:3d}% ({time.monotonic() - start:.1f} s)")

    experiment = simulate_experiment(
        params, math.radians(args.theta2), args.kp, args.duration, args.fs, seed=args.seed,
        n_modes=args.n_modes, internal_rate_hz=args.internal_rate, noise_rms_v=args.noise_rms,
        band_hz=band, accel_noise_rms=args.accel_noise, quantisation_lsb=args.lsb,
        damping_ratio=args.damping_ratio,
        progress=report if args.duration >= _PROGRESS_FROM_S else None)
    path = experiment.to_log(args.out)
    progress(f"flexarm simulate: wrote {len(experiment.data)} samples to {path}")
    return 0
