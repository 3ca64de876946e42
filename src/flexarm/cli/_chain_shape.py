"""``flexarm shape --params FILE`` for an arm of N links, a servo per joint.

The two-link path stays in :mod:`flexarm.cli.shape`; a parameter file with ``links = N``
(N != 2), ``--kps`` or ``--theta3`` ... takes this one: a shaper per ``--theta2`` on the
N-link closed loop's poles (:func:`flexarm.shaping_chain.chain_scheduled_shaper`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from flexarm.chain_parameters import MAX_LINKS, load_chain_parameters
from flexarm.cli._chain_model import _gains
from flexarm.cli._chain_modes import add_angle_arguments, check_joint_count, fixed_joint_angles
from flexarm.cli._common import display_number
from flexarm.errors import ParameterError


def add_chain_arguments(p: argparse.ArgumentParser) -> None:
    """--theta3 ... --thetaN (one value each) and --kps."""
    add_angle_arguments(p, "joint angles theta3 ... thetaN [deg] of an arm of N links "
                           "(parameter file with links = N), one value each; default 0")
    p.add_argument("--kps", default=None, metavar="K1,...,KN",
                   help="servo gains K_P [V/rad] of every joint of an N-link arm, one per "
                        "joint from the shoulder (one link: --kp is enough)")


def requested(args: argparse.Namespace) -> bool:
    """True when the request is for the N-link closed loop."""
    if args.kps is not None or any(getattr(args, f"theta{j}") is not None
                                   for j in range(3, MAX_LINKS + 1)):
        return True
    return args.params is not None and load_chain_parameters(args.params).n_links != 2


def chain_rows(args: argparse.Namespace, errors) -> tuple[list[dict], str]:
    """The rows of ``flexarm shape``'s table (one per --theta2) and the parameter source."""
    from flexarm.shaping import sensitivity
    from flexarm.shaping_chain import chain_scheduled_shaper

    if args.from_log is not None:
        raise ParameterError("--from-log with an N-link arm: the shaper comes from the logs' "
                             "frequencies; give --params with --theta2 instead")
    if args.kp2 is not None:
        raise ParameterError("--kp2: for an N-link arm give every joint's gain with --kps")
    params = load_chain_parameters(args.params)
    n = params.n_links
    check_joint_count(args, params)
    rest = fixed_joint_angles(args, n, "one angle (the sweep is over --theta2)")
    gains = _gains(args, n)
    sweep = list(args.theta2) if n > 1 else [0.0]
    note = (f"N-link closed loop ({n} link{'s' if n > 1 else ''}): K_P = "
            + ", ".join(f"{g:g}" for g in gains) + " V/rad"
            + "".join(f", theta{j} = {a:g} deg" for j, a in enumerate(rest, start=3))
            + ("; one link: --theta2 is not used" if n == 1 else ""))
    rows = []
    for deg in sweep:
        angles = [] if n == 1 else [math.radians(deg), *np.radians(rest)]
        shaper = chain_scheduled_shaper(params, angles, gains, args.modes, args.shaper,
                                        n_modes=max(args.n_modes, n),
                                        damping_ratio=args.damping_ratio,
                                        vibration_tolerance=args.tolerance)
        shaper = dataclasses.replace(shaper, notes=(*shaper.notes, note))
        rows.append({"theta2_deg": display_number(deg), "source": "model", "shaper": shaper,
                     "sensitivity": sensitivity(shaper, errors), "guaranteed": None})
    args.kp = gains[0]
    args.kp2 = gains[1] if n == 2 else None
    return rows, params.source
