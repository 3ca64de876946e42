"""``flexarm modes``: exact eigenfrequencies over elbow angles."""

from __future__ import annotations

import argparse
import math

import numpy as np

from flexarm import fem, servo
from flexarm.cli import COMMAND_HELP, _chain_modes
from flexarm.cli._common import (
    MAX_EXACT_MODES,
    MAX_N_ELEMENTS,
    add_params_argument,
    angle_list,
    bounded_int,
    display_number,
    emit_json,
    nonnegative_float,
    print_csv,
    servo_gain,
)
from flexarm.errors import ModelError, ParameterError
from flexarm.modes import eigenfrequencies
from flexarm.parameters import load_parameters


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "modes", help=COMMAND_HELP["modes"],
        description="Natural frequencies [Hz] and eigenvalues lambda (eq. 23, L = L1 + L2) of "
                    "the two-link arm with a locked (or spring-hinged) elbow.")
    p.add_argument("--theta2", type=angle_list, default=angle_list("0:90:15"), metavar="DEG",
                   help="elbow angles [deg]: a list 0,30,90 or a range start:stop:step, "
                        "stop included; negative angles too (-30:30:15); default 0:90:15")
    p.add_argument("--n-modes", type=bounded_int(1, MAX_EXACT_MODES), default=3, metavar="N",
                   help=f"modes per angle, rigid-body modes included, 1 to {MAX_EXACT_MODES} "
                        "(default 3)")
    sh = p.add_mutually_exclusive_group()
    sh.add_argument("--shoulder", choices=("clamped", "free"), default=None,
                    help="clamped shoulder (default) or free hub (k1 = 0)")
    sh.add_argument("--shoulder-stiffness", type=nonnegative_float, metavar="K",
                    help="spring-hinged shoulder, k1 [N m/rad]")
    sh.add_argument("--kp", type=servo_gain, metavar="K_P",
                    help="spring-hinged shoulder from the servo gain K_P [V/rad] (eq. A3)")
    el = p.add_mutually_exclusive_group()
    el.add_argument("--elbow", choices=("locked",), default=None,
                    help="locked elbow (default, as in the paper)")
    el.add_argument("--elbow-stiffness", type=nonnegative_float, metavar="K",
                    help="spring-hinged elbow, k2 [N m/rad]")
    el.add_argument("--elbow-kp", type=servo_gain, metavar="K_P",
                    help="spring-hinged elbow from the elbow servo gain K_P [V/rad] (eq. A3)")
    _chain_modes.add_chain_arguments(p)  # an arm of N links (parameter file: links = N)
    add_params_argument(p)
    p.add_argument("--method", choices=("exact", "fem"), default="exact",
                   help="exact: the dynamic-stiffness solver (default); fem: the independent "
                        "finite-element model, a cross-check")
    p.add_argument("--n-elements", default=None, metavar="N",
                   type=bounded_int(1, MAX_N_ELEMENTS, "the FE model is ill-conditioned "
                                    "beyond a few hundred; --method exact is exact"),
                   help=f"elements per link of the finite-element model, 1 to "
                        f"{MAX_N_ELEMENTS}, with --method fem "
                        f"only (default {fem.DEFAULT_N_ELEMENTS}; 4 DOFs per element, so "
                        f"--n-modes must not exceed about 4 N)")
    p.add_argument("--format", choices=("table", "csv", "json"), default="table",
                   help="table for people (default), csv, or json for machines")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if _chain_modes.requested(args):  # links != 2, --theta3 ... or --joint
        return _chain_modes.run_chain_modes(args)
    params = load_parameters(args.params)
    if args.kp is not None:
        k1, shoulder = servo.servo_stiffness(params.motor1, args.kp), f"K_P = {args.kp} V/rad"
    elif args.shoulder_stiffness is not None:
        k1, shoulder = args.shoulder_stiffness, f"k1 = {args.shoulder_stiffness} N m/rad"
    elif args.shoulder == "free":
        k1, shoulder = 0.0, "free"
    else:
        k1, shoulder = math.inf, "clamped"
    if args.elbow_kp is not None:
        k2, elbow = servo.servo_stiffness(params.motor2, args.elbow_kp), (
            f"K_P = {args.elbow_kp} V/rad")
    elif args.elbow_stiffness is not None:
        k2, elbow = args.elbow_stiffness, f"k2 = {args.elbow_stiffness} N m/rad"
    else:
        k2, elbow = math.inf, "locked"
    n_elements = _check_mesh(args, params, k1, k2)
    if args.method == "fem":  # the dispatch lives here, not in the exact solver's module
        try:
            result = fem.fe_eigenfrequencies(params, np.radians(args.theta2), args.n_modes,
                                             shoulder_stiffness=k1, elbow_stiffness=k2,
                                             n_elements=n_elements)
        except ModelError as exc:  # the model's limit, told in the options that change it
            raise ModelError(f"--method fem --n-elements {n_elements}: {exc}; try fewer "
                             f"--n-elements, or --method exact") from None
    else:
        result = eigenfrequencies(params, np.radians(args.theta2), args.n_modes,
                                  shoulder_stiffness=k1, elbow_stiffness=k2)
    theta2_deg = [display_number(t) for t in args.theta2]
    if args.format == "json":
        emit_json({
            "theta2_deg": theta2_deg,
            "frequency_hz": result.frequency_hz,
            "lambda": result.lam,
            "rigid_body": result.rigid_body,
            "shoulder": shoulder,
            "shoulder_stiffness_n_m_per_rad": None if math.isinf(k1) else k1,
            "elbow": elbow,
            "elbow_stiffness_n_m_per_rad": None if math.isinf(k2) else k2,
            "method": args.method,
            "n_elements": n_elements,
            "parameters": params.source,
        })
        return 0
    header = ["theta2_deg"] + [f"f{i + 1}_hz" for i in range(args.n_modes)] + [
        f"lambda{i + 1}" for i in range(args.n_modes)]
    rows = [[t, *f, *lam] for t, f, lam in zip(theta2_deg, result.frequency_hz, result.lam)]
    if args.format == "csv":
        print_csv(header, rows)
        return 0
    mesh = "" if n_elements is None else f" ({n_elements} elements per link)"
    print(f"# shoulder {shoulder}, elbow {elbow}, method {args.method}{mesh}, "
          f"parameters {params.source}")
    print("  ".join(f"{h:>12}" for h in header))
    for row in rows:
        print("  ".join([f"{row[0]:>12.3f}"] + [f"{v:>12.6f}" for v in row[1:]]))
    return 0


def _check_mesh(args: argparse.Namespace, params, k1: float, k2: float) -> int | None:
    """Elements per link for ``--method fem`` (None for the exact solver), checked up front.

    The FE model has a fixed number of degrees of freedom; asking for more modes than it has
    is refused here in the CLI's own terms (``--n-elements``), before any solve.
    """
    if args.method != "fem":
        if args.n_elements is not None:
            raise ParameterError(f"--n-elements {args.n_elements}: applies to --method fem "
                                 "only (the exact solver has no mesh)")
        return None
    n_elements = fem.DEFAULT_N_ELEMENTS if args.n_elements is None else args.n_elements
    n_dofs = fem.fe_matrices(params, float(np.radians(args.theta2[0])), shoulder_stiffness=k1,
                             elbow_stiffness=k2, n_elements=n_elements).n_dofs
    if args.n_modes > n_dofs:
        needed = math.ceil(n_elements * args.n_modes / n_dofs)
        raise ParameterError(
            f"--n-modes {args.n_modes}: the finite-element model with --n-elements "
            f"{n_elements} has only {n_dofs} degrees of freedom; use --n-elements "
            f"{needed} or more, or --method exact")
    return n_elements
