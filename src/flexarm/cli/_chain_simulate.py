"""``flexarm simulate`` for an arm of N links, a servo per joint, with strain gauges.

The two-link path of ``flexarm simulate`` stays in :mod:`flexarm.cli.simulate`; a parameter
file with ``links = N`` (N != 2), ``--kps``, ``--theta3`` ... or a strain gauge
(``--sensor NAME=linkN:X:strain``) takes this one, which runs
:func:`flexarm.simulate_chain.simulate_chain_experiment`.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from flexarm.chain_parameters import MAX_LINKS, load_chain_parameters
from flexarm.cli._chain_model import _gains, check_theta2
from flexarm.cli._chain_modes import add_angle_arguments, check_joint_count, fixed_joint_angles
from flexarm.cli._common import emit_json, progress, progress_by_tenths
from flexarm.errors import ParameterError
from flexarm.simulate_chain import STRAIN_NOISE_RMS, ChainSensor, parse_chain_sensor

_PROGRESS_AFTER_S = 2.0


def sensor_type(two_link):
    """The ``--sensor`` option's type: ``NAME=linkN:X`` as ``two_link`` reads it (links 1
    and 2), ``NAME=linkN:X:KIND`` (KIND ``strain`` or ``accel``, any link: the N-link path)
    as a :class:`~flexarm.simulate_chain.ChainSensor`."""

    def parse(text: str):
        if text.partition("=")[2].count(":") != 2:
            return two_link(text)
        try:
            return parse_chain_sensor(text)
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def add_chain_arguments(p: argparse.ArgumentParser) -> None:
    """--kps, --theta3 ... --thetaN, --excite-joints and --strain-noise."""
    add_angle_arguments(p, "joint angles theta3 ... thetaN [deg] of an arm of N links "
                           "(parameter file with links = N), one value each; default 0")
    p.add_argument("--kps", default=None, metavar="K1,...,KN",
                   help="servo gains K_P [V/rad] of every joint of an N-link arm, one per "
                        "joint from the shoulder (one link: --kp is enough)")
    p.add_argument("--excite-joints", default=None, metavar="J,...",
                   help="N-link arm: the joints whose servo input carries noise, by "
                        "independent streams (default 1, the shoulder)")
    p.add_argument("--strain-noise", type=float, default=None, metavar="RMS",
                   help=f"strain-gauge noise RMS [-] (default {STRAIN_NOISE_RMS:g}, 0.1 "
                        "microstrain, an example bridge amplifier's)")


def requested(args: argparse.Namespace) -> bool:
    """True when the request is for the N-link simulator."""
    if (args.kps is not None or args.excite_joints is not None
            or args.strain_noise is not None
            or any(isinstance(s, ChainSensor) for _, s in args.sensor)
            or any(getattr(args, f"theta{j}") is not None for j in range(3, MAX_LINKS + 1))):
        return True
    return args.params is not None and load_chain_parameters(args.params).n_links != 2


def _excite(args: argparse.Namespace, n: int) -> list[int]:
    if args.excite is not None:
        raise ParameterError("--excite: for an N-link arm name the joints with "
                             "--excite-joints J,...")
    if args.excite_joints is None:
        return [1]
    try:
        joints = [int(t) for t in args.excite_joints.split(",")]
    except ValueError:
        raise ParameterError(f"--excite-joints {args.excite_joints}: expected joint numbers "
                             f"1..{n}, e.g. 1,2") from None
    if not joints or any(not 1 <= j <= n for j in joints):
        raise ParameterError(f"--excite-joints {args.excite_joints}: joints 1..{n}")
    return joints


def _sensors(args: argparse.Namespace) -> dict[str, ChainSensor]:
    sensors: dict[str, ChainSensor] = {}
    for name, spec in args.sensor:
        if name in sensors:
            raise ParameterError(f"--sensor {name}: given twice")
        sensors[name] = spec if isinstance(spec, ChainSensor) else ChainSensor(*spec)
    return sensors


def _strain_noise(args: argparse.Namespace) -> float:
    value = STRAIN_NOISE_RMS if args.strain_noise is None else args.strain_noise
    if not (math.isfinite(value) and 0 <= value <= 1.0):
        raise ParameterError(f"--strain-noise {value:g}: a strain RMS in [0, 1]")
    return value


def run_chain_simulate(args: argparse.Namespace) -> int:
    """``flexarm simulate`` for the N-link arm of ``args.params``."""
    from flexarm.simulate_chain import simulate_chain_experiment
    from flexarm.tools import check_outputs, commit_outputs

    params = load_chain_parameters(args.params)
    n = params.n_links
    for option, value in (("--kp2", args.kp2), ("--servo-rate", args.servo_rate),
                          ("--lsb", args.lsb), ("--move", getattr(args, "move", None)),
                          ("--shaper", getattr(args, "shaper", None))):
        if value is not None:
            raise ParameterError(f"{option}: not available for the N-link simulator; give "
                                 "every joint's gain with --kps (continuous servos)")
    check_joint_count(args, params)
    notes = []
    check_theta2(args, n, params.source)
    angles_deg = [] if n == 1 else [args.theta2, *fixed_joint_angles(
        args, n, "a record is of one configuration; give one angle")]
    gains = _gains(args, n)
    sensors = _sensors(args)
    internal = 1000.0 if args.internal_rate is None else args.internal_rate
    if args.band[1] > 0.5 * internal:
        raise ParameterError(f"--band {args.band[0]:g}:{args.band[1]:g}: above the internal "
                             f"rate's Nyquist frequency {0.5 * internal:g} Hz (--internal-rate)")
    check_outputs([("--out", args.out)], overwrite=args.overwrite)
    report = progress_by_tenths("flexarm simulate", _PROGRESS_AFTER_S)
    written = simulate_chain_experiment(
        params, np.radians(angles_deg), gains, args.duration, args.sample_rate,
        seed=args.seed, n_modes=args.n_modes,
        internal_rate_hz=internal,
        noise_rms_v=args.noise_rms, band_hz=args.band, accel_noise_rms=args.accel_noise,
        strain_noise_rms=_strain_noise(args), damping_ratio=args.damping_ratio,
        excite=_excite(args, n), sensors=sensors, signals=sorted(set(args.record)),
        out=args.out, progress=report)
    commit_outputs()
    if args.format == "json":
        emit_json({"path": str(written.path), "samples": written.n_samples,
                   "duration_s": written.duration_s, "header": written.metadata,
                   "notes": notes})
    else:
        progress(f"flexarm simulate: wrote {written.n_samples} samples "
                 f"({written.duration_s:g} s) of a {n}-link arm to {written.path}")
        rule = written.metadata.get("n_modes_rule")
        if rule is not None:
            progress(f"flexarm simulate: note: {written.metadata['n_modes']} modes: {rule} "
                     "(--n-modes N to choose)")
        for note in notes:
            progress(f"flexarm simulate: note: {note}")
    return 0
