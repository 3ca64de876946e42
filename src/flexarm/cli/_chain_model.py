"""``flexarm model`` for an arm of N links with a servo per joint (--kps, --theta3 ...).

The two-link path of ``flexarm model`` stays in :mod:`flexarm.cli.model`; a parameter file
with ``links = N`` (N != 2), ``--kps`` or ``--theta3`` ... takes this one, which closes every
joint's servo loop (:func:`flexarm.chain_statespace.servo_chain_model`).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from flexarm import servo
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import MAX_LINKS, load_chain_parameters
from flexarm.chain_statespace import servo_chain_model
from flexarm.cli._chain_modes import add_angle_arguments, check_joint_count, fixed_joint_angles
from flexarm.cli._common import display_number, emit_json, plural
from flexarm.errors import ParameterError
from flexarm.statespace import closed_loop_poles


def add_chain_arguments(p: argparse.ArgumentParser) -> None:
    """--theta3 ... --thetaN (one value each) and --kps."""
    add_angle_arguments(p, "joint angles theta3 ... thetaN [deg] of an arm of N links "
                           "(parameter file with links = N), one value each; default 0")
    p.add_argument("--kps", default=None, metavar="K1,...,KN",
                   help="servo gains K_P [V/rad] of every joint of an N-link arm, one per "
                        "joint from the shoulder: every joint servo-driven (eqs. A1-A3 with "
                        "its motor's values)")
    p.add_argument("--sensor", action="append", type=_gauge, default=[],
                   metavar="NAME=linkN:X:strain",
                   help="N-link servo model: a strain gauge X metres along link N, an output "
                        "strain_NAME = -c w''(X), c half the link's thickness (repeatable)")


def _gauge(text: str) -> tuple[str, tuple[int, float]]:
    """``NAME=linkN:X:strain`` as (name, (link, x))."""
    from flexarm.simulate_chain import parse_chain_sensor

    try:
        name, sensor = parse_chain_sensor(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if sensor.kind != "strain":
        raise argparse.ArgumentTypeError(
            f"{text!r}: the model's outputs take strain gauges (NAME=linkN:X:strain); an "
            "accelerometer along a link is flexarm simulate's --sensor")
    return name, (sensor.link, sensor.x)


def requested(args: argparse.Namespace) -> bool:
    """True when the request is for the N-link servo model."""
    if args.sensor:
        return True
    if args.kps is not None or any(getattr(args, f"theta{j}") is not None
                                   for j in range(3, MAX_LINKS + 1)):
        return True
    return args.params is not None and load_chain_parameters(args.params).n_links != 2


def check_theta2(args: argparse.Namespace, n_links: int, source: str = "") -> None:
    """``--theta2`` as the arm needs it: required for two or more links, refused for one
    (a single link has no joint angle; nothing given is silently left unused)."""
    where = f"the arm of {source}" if source else "the arm"
    if n_links == 1 and args.theta2 is not None:
        raise ParameterError(f"--theta2: {where} has a single link, no joint angle; leave "
                             "--theta2 out")
    if n_links >= 2 and args.theta2 is None:
        raise ParameterError(f"--theta2: required, the elbow angle [deg] of {where} "
                             f"({n_links} links)")


def _gains(args: argparse.Namespace, n: int) -> list[float]:
    if args.kps is None:
        if n == 1:
            return [args.kp]
        raise ParameterError(f"--kps: an arm of {n} links needs one servo gain per joint "
                             f"(--kps K1,...,K{n} [V/rad])")
    try:
        gains = [float(text) for text in args.kps.split(",")]
    except ValueError:
        raise ParameterError(f"--kps {args.kps}: expected gains K1,...,K{n} [V/rad]") from None
    if len(gains) != n or not all(math.isfinite(g) and g >= 0 for g in gains):
        raise ParameterError(f"--kps {args.kps}: expected {n} finite gains >= 0 [V/rad], one "
                             "per joint")
    return gains


def run_chain_model(args: argparse.Namespace) -> int:
    """``flexarm model`` for the N-link arm of ``args.params``, a servo per joint."""
    params = load_chain_parameters(args.params)
    n = params.n_links
    if args.kp2 is not None or args.servo_rate is not None:
        option = "--kp2" if args.kp2 is not None else "--servo-rate"
        raise ParameterError(f"{option}: not available for the N-link servo model; give "
                             "every joint's gain with --kps (continuous time)")
    notes = []
    check_joint_count(args, params)
    check_theta2(args, n, params.source)
    angles_deg = [] if n == 1 else [args.theta2, *fixed_joint_angles(
        args, n, "the model is of one configuration; give one angle")]
    gains = _gains(args, n)
    if args.n_modes is None:  # the model table's default (a response is of two links only)
        from flexarm.cli._response import TABLE_MODES

        args.n_modes = TABLE_MODES
    gauges = {}
    for name, (link, x) in args.sensor:
        if name in gauges:
            raise ParameterError(f"--sensor {name}: given twice")
        from flexarm.simulate_chain import ChainSensor

        ChainSensor(link, x, "strain").check(params, name)
        gauges[name] = (link, x)
    model = servo_chain_model(params, np.radians(angles_deg), gains, n_modes=args.n_modes,
                              damping_ratio=args.damping_ratio, strain_gauges=gauges)
    poles = closed_loop_poles(model.to_statespace())
    stiffness = [servo.servo_stiffness(params.motor(j + 1), g) for j, g in enumerate(gains)]
    n_exact = max(poles.frequency_hz.size, 1)
    hinged = chain_eigenfrequencies(params, np.radians([angles_deg]).reshape(1, n - 1),
                                    n_exact, joint_stiffness=stiffness).frequency_hz[0]
    names = [f"theta{j}_deg" for j in range(2, n + 1)]
    if args.format == "json":
        emit_json({
            "n_links": n, "joint_angle_names": names,
            "joint_angles_deg": [display_number(a) for a in angles_deg],
            "kp_v_per_rad": gains, "n_modes": args.n_modes,
            "servo_stiffness_n_m_per_rad": stiffness,
            "servo_damping_n_m_s_per_rad": [servo.servo_damping(m) for m in params.motors],
            "poles": [{"frequency_hz": f, "damping_ratio": z}
                      for f, z in zip(poles.frequency_hz, poles.damping_ratio, strict=True)],
            "real_poles": poles.real_poles, "exact_spring_hinged_hz": hinged,
            "inputs": list(model.input_labels), "outputs": list(model.output_labels),
            "strain_gauges": [{"name": name, "link": link, "x_m": x,
                               "half_thickness_m": 0.5 * params.link(link).thickness}
                              for name, (link, x) in gauges.items()],
            "parameters": params.source, "notes": notes})
        return 0
    shown = ", ".join(f"{name[:-4]} = {a:g} deg" for name, a in zip(names, angles_deg))
    print(f"# {plural(n, 'link')}{', ' + shown if shown else ''}; K_P = "
          + ", ".join(f"{g:g}" for g in gains) + f" V/rad; {args.n_modes} free modes; "
          f"parameters {params.source}")
    for note in notes:
        print(f"# note: {note}")
    print(f"{'#':>3} {'pole f [Hz]':>12} {'zeta [-]':>10} {'spring-hinged [Hz]':>19}")
    for i in range(n_exact):
        f = f"{poles.frequency_hz[i]:12.6f}" if i < poles.frequency_hz.size else f"{'':12}"
        z = f"{poles.damping_ratio[i]:10.6f}" if i < poles.damping_ratio.size else f"{'':10}"
        print(f"{i + 1:>3} {f} {z} {hinged[i]:19.6f}")
    if poles.real_poles.size:
        print("real poles [1/s]: " + ", ".join(f"{r:.6g}" for r in poles.real_poles))
    return 0
