"""``flexarm model``: closed-loop poles of the arm with the shoulder servo (eqs. A1-A3), or
with both joint servos (``--kp2``, docs/model.md "Both joints servo-driven")."""

from __future__ import annotations

import argparse
import math

import numpy as np

from flexarm import servo
from flexarm.cli import COMMAND_HELP, _chain_model
from flexarm.cli._common import (
    add_elbow_servo_argument,
    add_loop_arguments,
    add_overwrite_argument,
    add_params_argument,
    display_number,
    emit_json,
    plural,
    positive_float,
    progress,
)
from flexarm.cli._response import (
    TABLE_MODES,
    add_response_arguments,
    print_response,
    response_modes,
    run_response,
)
from flexarm.errors import ModelError, ParameterError
from flexarm.modes import eigenfrequencies
from flexarm.parameters import load_parameters
from flexarm.sensors import SENSOR_MODE_FACTOR
from flexarm.statespace import closed_loop, closed_loop_poles, continued_poles
from flexarm.tools import check_outputs, note_input


def _pole_list(poles) -> list[dict[str, float]]:
    """The oscillatory poles of a :class:`~flexarm.poles.Poles` as JSON rows."""
    return [{"frequency_hz": f, "damping_ratio": z}
            for f, z in zip(poles.frequency_hz, poles.damping_ratio, strict=True)]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "model", help=COMMAND_HELP["model"],
        description="Closed-loop poles (natural frequency [Hz], damping ratio) of the arm's "
                    "free-hub modal model under the proportional shoulder servo (A1-A2), "
                    "next to the exact undamped eigenfrequencies with a clamped and with a "
                    "spring-hinged shoulder (k = N_g K_m K_P / R_a, A3).")
    add_loop_arguments(p, n_modes=None, n_modes_default=(
        f"{TABLE_MODES}; for --frf-csv, --plot and --ss every mode below "
        f"{SENSOR_MODE_FACTOR:g} x the top of --band"))
    add_elbow_servo_argument(p)
    p.add_argument("--servo-rate", type=positive_float, default=None, metavar="HZ",
                   help="sampled (zero-order-hold) controller at this rate [Hz], at least "
                        "twice the fastest pole of the continuous loop (default: continuous)")
    _chain_model.add_chain_arguments(p)  # an arm of N links (parameter file: links = N)
    add_params_argument(p)
    add_response_arguments(p)
    add_overwrite_argument(p, "replace the --frf-csv, --plot or --ss file if it exists")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="table for people (default) or json for machines")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if _chain_model.requested(args):  # links != 2, --kps or --theta3 ...
        return _chain_model.run_chain_model(args)
    _chain_model.check_theta2(args, 2)
    if args.params is not None:
        note_input(args.params)  # before the outputs are checked: none may be an input
    check_outputs([("--frf-csv", args.frf_csv), ("--plot", args.plot), ("--ss", args.ss)],
                  overwrite=args.overwrite)
    params = load_parameters(args.params)
    theta2 = math.radians(args.theta2)
    args.n_modes = response_modes(args, params, theta2)
    if args.servo_rate is not None:
        _check_servo_rate(args, params, theta2)
    if args.kp2 is not None:
        return _run_two_servo(args, params, theta2)
    response = run_response(args, params, theta2)
    system = closed_loop(params, theta2, args.kp, n_modes=args.n_modes,
                         damping_ratio=args.damping_ratio, servo_rate_hz=args.servo_rate)
    poles = closed_loop_poles(system)
    k = servo.servo_stiffness(params.motor1, args.kp)
    branches = _branches(args, params, theta2, args.kp)
    n_exact = max(branches.undamped_hz.size, 1)
    clamped = eigenfrequencies(params, np.array([theta2]), n_exact,
                               shoulder_stiffness=math.inf).frequency_hz[0]
    hinged = eigenfrequencies(params, np.array([theta2]), n_exact,
                              shoulder_stiffness=k).frequency_hz[0]
    rows = _mode_rows(branches, hinged, clamped)
    if args.format == "json":
        emit_json({
            "theta2_deg": display_number(args.theta2),
            "kp_v_per_rad": args.kp,
            "n_modes": args.n_modes,
            "servo_rate_hz": args.servo_rate,
            "servo_stiffness_n_m_per_rad": k,
            "servo_damping_n_m_s_per_rad": servo.servo_damping(params.motor1),
            "poles": _pole_list(poles),
            "real_poles": poles.real_poles,
            "exact_clamped_hz": clamped,
            "exact_spring_hinged_hz": hinged,
            "modes": rows,
            "parameters": params.source,
            **response,
        })
        return 0
    print(f"# theta2 = {args.theta2:g} deg, K_P = {args.kp:g} V/rad, k = {k:.6g} N m/rad, "
          f"c = {servo.servo_damping(params.motor1):.6g} N m s/rad, "
          f"{plural(args.n_modes, 'mode')}, "
          + ("continuous" if args.servo_rate is None else f"sampled at {args.servo_rate:g} Hz"))
    print(_PAIRING)
    print(f"{'#':>3} {'pole f [Hz]':>12} {'zeta [-]':>10} {'clamped [Hz]':>13} "
          f"{'spring-hinged [Hz]':>19}")
    for row in rows:
        print(f"{row['mode']:>3} {_pole_cells(row)} {_cell(row['exact_clamped_hz'], 13)} "
              f"{_cell(row['exact_spring_hinged_hz'], 19)}")
    if poles.real_poles.size:
        print("real poles [1/s]: " + ", ".join(f"{r:.6g}" for r in poles.real_poles))
    print_response(response)
    return 0


#: How the table's rows are made, printed above it.
_PAIRING = ("# one row per mode: the spring-hinged mode (servo damping c = 0), the closed-loop "
            "pole it moves to at the servo's damping, and the clamped mode it ends at as c "
            "grows on (the joint held); overdamped: the mode's pole became real")


def _branches(args: argparse.Namespace, params, theta2: float, kp):
    """The loop's poles followed along the servo damping (the rows of the table)."""
    progress("flexarm model: following each pole along the servo damping (a few seconds)")
    return continued_poles(params, theta2, kp, n_modes=args.n_modes,
                           damping_ratio=args.damping_ratio, servo_rate_hz=args.servo_rate)


def _mode_rows(branches, hinged_hz: np.ndarray, clamped_hz: np.ndarray,
               locked=None) -> list[dict]:
    """One row per branch: its exact spring-hinged mode (same order as the modal model's),
    the closed-loop pole, the exact clamped mode nearest to where it ends (within a factor
    1.5), and, with ``locked`` branches, the locked-elbow loop's pole that ends at the same
    clamped mode."""
    from flexarm.compare import match_modes

    ends = np.nan_to_num(branches.clamped_hz, nan=-1.0)   # a branch ending real: no match
    of = match_modes(ends, clamped_hz)
    clamped_of = {i: j for j, i in enumerate(of) if i is not None}
    locked_of: dict[int, int] = {}
    if locked is not None:
        mine = match_modes(ends, clamped_hz)
        theirs = match_modes(np.nan_to_num(locked.clamped_hz, nan=-1.0), clamped_hz)
        locked_of = {i: t for i, t in zip(mine, theirs, strict=True)
                     if i is not None and t is not None}
    rows = []
    for i in range(branches.undamped_hz.size):
        oscillatory = bool(branches.oscillatory[i])
        j = clamped_of.get(i)
        row = {"mode": i + 1,
               "exact_spring_hinged_hz": (float(hinged_hz[i]) if i < hinged_hz.size
                                          else None),
               "closed_loop_hz": float(branches.frequency_hz[i]) if oscillatory else None,
               "closed_loop_damping_ratio": (float(branches.damping_ratio[i]) if oscillatory
                                             else None),
               "overdamped": not oscillatory,
               "exact_clamped_hz": None if j is None else float(clamped_hz[j]),
               "clamped_mode": None if j is None else j + 1}
        if locked is not None:
            t = locked_of.get(i)
            real = t is None or not locked.oscillatory[t]
            row["locked_elbow_hz"] = None if real else float(locked.frequency_hz[t])
            row["locked_elbow_damping_ratio"] = (None if real
                                                 else float(locked.damping_ratio[t]))
        rows.append(row)
    return rows


def _cell(value, width: int, fmt: str = ".6f") -> str:
    return f"{'-':>{width}}" if value is None or value != value else f"{value:{width}{fmt}}"


def _pole_cells(row: dict) -> str:
    if row["overdamped"]:
        return f"{'overdamped':>12} {'-':>10}"
    return f"{row['closed_loop_hz']:12.6f} {row['closed_loop_damping_ratio']:10.6f}"


#: A sampled loop must hold its fastest pole below the Nyquist frequency of the servo rate.
_NYQUIST_FACTOR = 2.0


def _check_servo_rate(args: argparse.Namespace, params, theta2: float) -> None:
    """Refuse a servo rate that cannot represent the loop it samples.

    The discrete poles are mapped back by s = ln(z) / dt, which is unique only for
    |Im s| < pi / dt: a pole faster than half the servo rate is reported at an aliased
    frequency (at 1 Hz the Table 2 loop shows six "modes" below 1 Hz), and at an absurd rate
    (5e-324 Hz) the discretisation itself fails. The bound is twice the fastest pole
    |s| / (2 pi) of the continuous loop, real poles included (a time constant shorter than
    the sampling step is not resolved either).
    """
    kp = args.kp if args.kp2 is None else (args.kp, args.kp2)
    continuous = closed_loop_poles(closed_loop(params, theta2, kp, n_modes=args.n_modes,
                                               damping_ratio=args.damping_ratio))
    fastest_hz = float(np.max(np.abs(continuous.poles), initial=0.0)) / (2 * math.pi)
    minimum_hz = _NYQUIST_FACTOR * fastest_hz
    if args.servo_rate < minimum_hz:
        raise ParameterError(
            f"--servo-rate {_shown(args.servo_rate)}: below twice the fastest pole of the "
            f"continuous loop ({fastest_hz:.4g} Hz with {plural(args.n_modes, 'mode')}); "
            f"the sampled poles would alias: use at least {minimum_hz:.4g} Hz")


def _shown(value: float) -> str:
    """A number as the user would have typed it: 50 not 50.0, 5e-324 not 4.94066e-324."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _run_two_servo(args: argparse.Namespace, params, theta2: float) -> int:
    """Both loops closed: the damped poles, beside the exact undamped spring-hinged
    frequencies (k1, k2 from A3) and the locked-elbow loop's poles."""
    if args.n_modes < 2:
        raise ParameterError(f"--n-modes {args.n_modes}: with --kp2 the model needs both "
                             "rigid-body modes of the free-free arm (at least 2)")
    try:
        system = closed_loop(params, theta2, (args.kp, args.kp2), n_modes=args.n_modes,
                             damping_ratio=args.damping_ratio, servo_rate_hz=args.servo_rate)
    except ModelError as error:
        raise ModelError(f"--kp2 {args.kp2:g}: {error}") from None
    response = run_response(args, params, theta2)
    poles = closed_loop_poles(system)
    locked = closed_loop_poles(closed_loop(params, theta2, args.kp, n_modes=args.n_modes,
                                           damping_ratio=args.damping_ratio,
                                           servo_rate_hz=args.servo_rate))
    k1 = servo.servo_stiffness(params.motor1, args.kp)
    k2 = servo.servo_stiffness(params.motor2, args.kp2)
    c1, c2 = servo.servo_damping(params.motor1), servo.servo_damping(params.motor2)
    branches = _branches(args, params, theta2, (args.kp, args.kp2))
    locked_branches = continued_poles(params, theta2, args.kp, n_modes=args.n_modes,
                                      damping_ratio=args.damping_ratio,
                                      servo_rate_hz=args.servo_rate)
    n_exact = max(branches.undamped_hz.size, 1)
    hinged = eigenfrequencies(params, np.array([theta2]), n_exact, shoulder_stiffness=k1,
                              elbow_stiffness=k2)
    hinged_hz = hinged.frequency_hz[0][~hinged.rigid_body[0]]
    clamped = eigenfrequencies(params, np.array([theta2]), n_exact,
                               shoulder_stiffness=math.inf).frequency_hz[0]
    rows = _mode_rows(branches, hinged_hz, clamped, locked=locked_branches)
    if args.format == "json":
        emit_json({
            "theta2_deg": display_number(args.theta2),
            "kp_v_per_rad": args.kp,
            "kp2_v_per_rad": args.kp2,
            "n_modes": args.n_modes,
            "servo_rate_hz": args.servo_rate,
            "servo_stiffness_n_m_per_rad": k1,
            "servo_damping_n_m_s_per_rad": c1,
            "elbow_servo_stiffness_n_m_per_rad": k2,
            "elbow_servo_damping_n_m_s_per_rad": c2,
            "poles": _pole_list(poles),
            "real_poles": poles.real_poles,
            "locked_elbow_poles": _pole_list(locked),
            "exact_spring_hinged_hz": hinged_hz,
            "exact_clamped_hz": clamped,
            "modes": rows,
            "parameters": params.source,
            **response,
        })
        return 0
    print(f"# theta2 = {args.theta2:g} deg, K_P1 = {args.kp:g} V/rad (k1 = {k1:.6g} N m/rad, "
          f"c1 = {c1:.6g} N m s/rad), K_P2 = {args.kp2:g} V/rad (k2 = {k2:.6g} N m/rad, "
          f"c2 = {c2:.6g} N m s/rad), {plural(args.n_modes, 'free-free mode')}, "
          + ("continuous" if args.servo_rate is None else f"sampled at {args.servo_rate:g} Hz"))
    print(_PAIRING + "; the locked-elbow pole is the one that ends at the same clamped mode")
    print(f"{'#':>3} {'pole f [Hz]':>12} {'zeta [-]':>10} {'locked f [Hz]':>14} "
          f"{'locked zeta':>12} {'spring-hinged [Hz]':>19} {'clamped [Hz]':>13}")
    for row in rows:
        print(f"{row['mode']:>3} {_pole_cells(row)} {_cell(row['locked_elbow_hz'], 14)} "
              f"{_cell(row['locked_elbow_damping_ratio'], 12)} "
              f"{_cell(row['exact_spring_hinged_hz'], 19)} "
              f"{_cell(row['exact_clamped_hz'], 13)}")
    if poles.real_poles.size:
        print("real poles [1/s]: " + ", ".join(f"{r:.6g}" for r in poles.real_poles))
    print_response(response)
    return 0
