"""``flexarm modes`` for an arm of N links: the options --theta3 ... --thetaN and --joint.

The two-link path of ``flexarm modes`` stays in :mod:`flexarm.cli.modes`; a parameter file
with ``links = N`` (N != 2), or any of the options added here, takes this one, which solves
:func:`flexarm.chain.chain_eigenfrequencies` over the product of the joint-angle lists.
"""

from __future__ import annotations

import argparse
import itertools
import math

import numpy as np

from flexarm import fem, servo
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import MAX_LINKS, ChainParameters, load_chain_parameters
from flexarm.cli._common import angle_list, display_number, emit_json, print_csv, progress
from flexarm.errors import ModelError, ParameterError

#: Largest number of configurations of one sweep (the product of the angle lists). Why: the
#: solver holds a few (3 N)^2 matrices per configuration and mode; 100 000 configurations of a
#: five-link arm are about 1 GB of them, more than a laptop spares.
MAX_CONFIGURATIONS = 20_000


def add_chain_arguments(p: argparse.ArgumentParser) -> None:
    """--theta3 ... --theta20 and the repeatable --joint J:SPEC."""
    add_angle_arguments(p)
    p.add_argument("--joint", action="append", default=None, metavar="J:SPEC",
                   help="condition of joint J >= 2 of an N-link arm: locked (default), free, "
                        "k=K (spring-hinged, K [N m/rad]) or kp=K_P (servo-driven, eq. A3 "
                        "with motor J's values [V/rad]); repeat for several joints")


_SWEEP_HELP = ("joint angles theta3 ... thetaN [deg] of an arm of N links (parameter file "
               "with links = N), each a value, a list or a range as --theta2; the sweep is "
               "over their product; default 0")


def add_angle_arguments(p: argparse.ArgumentParser, help_text: str = _SWEEP_HELP) -> None:
    """--theta3 ... --theta20 (only --theta3 shown in --help)."""
    for j in range(3, MAX_LINKS + 1):
        p.add_argument(f"--theta{j}", type=angle_list, default=None, metavar="DEG",
                       help=help_text if j == 3 else argparse.SUPPRESS)


def requested(args: argparse.Namespace) -> bool:
    """True when the request is for the N-link solver."""
    if args.joint or any(getattr(args, f"theta{j}") is not None
                         for j in range(3, MAX_LINKS + 1)):
        return True
    return args.params is not None and load_chain_parameters(args.params).n_links != 2


def _joint_conditions(args: argparse.Namespace, params: ChainParameters,
                      ) -> tuple[list[float], list[str]]:
    n = params.n_links
    stiffness = [math.inf] * n
    labels = ["clamped"] + ["locked"] * (n - 1)
    if args.kp is not None:
        stiffness[0] = servo.servo_stiffness(params.motor(1), args.kp)
        labels[0] = f"K_P = {args.kp} V/rad"
    elif args.shoulder_stiffness is not None:
        stiffness[0], labels[0] = args.shoulder_stiffness, f"k = {args.shoulder_stiffness} N m/rad"
    elif args.shoulder == "free":
        stiffness[0], labels[0] = 0.0, "free"
    elbow = [(name, getattr(args, name)) for name in ("elbow_stiffness", "elbow_kp")
             if getattr(args, name) is not None]
    specs = [(f"--{name.replace('_', '-')} {value}",
              f"2:{'k' if 'stiffness' in name else 'kp'}={value}") for name, value in elbow]
    specs += [(f"--joint {text}", text) for text in (args.joint or [])]
    seen: dict[int, str] = {}
    for given, text in specs:
        joint, value, label = _joint_spec(given, text, params)
        if joint in seen:
            raise ParameterError(f"{given}: joint {joint} is already given by {seen[joint]}")
        seen[joint] = given
        stiffness[joint - 1], labels[joint - 1] = value, label
    return stiffness, labels


def _joint_spec(given: str, text: str, params: ChainParameters) -> tuple[int, float, str]:
    """Joint number, stiffness [N m/rad] and label of ``text`` (J:SPEC), as ``given``."""
    joint_text, sep, spec = text.partition(":")
    try:
        joint = int(joint_text)
    except ValueError:
        joint = -1
    if not sep or joint < 2:
        raise ParameterError(f"{given}: expected J:SPEC with a joint J >= 2, e.g. "
                             "3:kp=40 or 2:free")
    if joint > params.n_links:
        raise ParameterError(f"{given}: the arm of {params.source} has "
                             f"{params.n_links} joint{'s' if params.n_links > 1 else ''}")
    if spec == "locked":
        return joint, math.inf, "locked"
    if spec == "free":
        return joint, 0.0, "free"
    kind, sep, number = spec.partition("=")
    try:
        value = float(number)
    except ValueError:
        value = math.nan
    if kind not in ("k", "kp") or not sep or not math.isfinite(value) or value < 0:
        raise ParameterError(f"{given}: SPEC is locked, free, k=K [N m/rad] or "
                             "kp=K_P [V/rad], with a finite K >= 0")
    if kind == "kp":
        return joint, servo.servo_stiffness(params.motor(joint), value), f"K_P = {value} V/rad"
    return joint, value, f"k = {value} N m/rad"


def check_joint_count(args: argparse.Namespace, params) -> None:
    """Refuse a ``--thetaJ`` beyond the arm's N links, in one line."""
    n = params.n_links
    given = [j for j in range(3, MAX_LINKS + 1) if getattr(args, f"theta{j}") is not None]
    if given and max(given) > n:
        raise ParameterError(f"--theta{max(given)}: the arm of {params.source} has {n} "
                             f"link{'s' if n > 1 else ''} (joint angles theta2..theta{n})")


def fixed_joint_angles(args: argparse.Namespace, n: int, why: str) -> list[float]:
    """``--theta3`` ... ``--thetaN`` [deg], one value each (0 where not given); ``why``
    completes the refusal of a list ("a record is of one configuration; give one angle")."""
    angles = []
    for j in range(3, n + 1):
        value = getattr(args, f"theta{j}")
        value = np.array([0.0]) if value is None else np.asarray(value, float)
        if value.size != 1:
            raise ParameterError(f"--theta{j}: {why}")
        angles.append(float(value[0]))
    return angles


def run_chain_modes(args: argparse.Namespace) -> int:
    """``flexarm modes`` for the N-link arm of ``args.params``."""
    params = load_chain_parameters(args.params)
    n = params.n_links
    notes = []
    check_joint_count(args, params)
    stiffness, labels = _joint_conditions(args, params)
    if n == 1:
        angle_lists: list[np.ndarray] = []
        notes.append("a single link has no joint angle: --theta2 is not used")
    else:
        angle_lists = [np.asarray(args.theta2, float)] + [
            np.asarray(getattr(args, f"theta{j}") if getattr(args, f"theta{j}") is not None
                       else [0.0], float) for j in range(3, n + 1)]
    count = math.prod(a.size for a in angle_lists)
    if count > MAX_CONFIGURATIONS:
        raise ParameterError(f"--theta2 ... --theta{n}: {count} configurations in the "
                             f"product of the angle lists, more than {MAX_CONFIGURATIONS}; "
                             "use larger steps")
    angles_deg = np.array(list(itertools.product(*angle_lists)), float).reshape(count, n - 1)
    n_elements = None
    if args.method == "fem":
        n_elements = fem.DEFAULT_N_ELEMENTS if args.n_elements is None else args.n_elements
        if count > 20:
            progress(f"flexarm modes: {count} configurations by finite elements ...")
        try:
            frequency_hz = fem.fe_chain_eigenfrequencies(
                params, np.radians(angles_deg), args.n_modes, joint_stiffness=stiffness,
                n_elements=n_elements)
        except ModelError as exc:
            raise ModelError(f"--method fem --n-elements {n_elements}: {exc}; try fewer "
                             "--n-elements, or --method exact") from None
        first = params.link(1)
        lam = params.total_length * ((2 * np.pi * frequency_hz) ** 2 * first.mass_per_length
                                     / first.flexural_rigidity) ** 0.25
        rigid = frequency_hz == 0.0
    else:
        if args.n_elements is not None:
            raise ParameterError(f"--n-elements {args.n_elements}: applies to --method fem "
                                 "only (the exact solver has no mesh)")
        result = chain_eigenfrequencies(params, np.radians(angles_deg), args.n_modes,
                                        joint_stiffness=stiffness)
        frequency_hz, lam, rigid = result.frequency_hz, result.lam, result.rigid_body
    names = [f"theta{j}_deg" for j in range(2, n + 1)]
    shown = [[display_number(v) for v in row] for row in angles_deg]
    if args.format == "json":
        emit_json({
            "n_links": n, "joint_angle_names": names, "joint_angles_deg": shown,
            "frequency_hz": frequency_hz, "lambda": lam, "rigid_body": rigid,
            "joints": labels,
            "joint_stiffness_n_m_per_rad": [None if math.isinf(k) else k for k in stiffness],
            "method": args.method, "n_elements": n_elements, "parameters": params.source,
            "notes": notes})
        return 0
    header = names + [f"f{i + 1}_hz" for i in range(args.n_modes)] + [
        f"lambda{i + 1}" for i in range(args.n_modes)]
    rows = [[*a, *f, *lm] for a, f, lm in zip(shown, frequency_hz, lam)]
    if args.format == "csv":
        print_csv(header, rows)
        return 0
    mesh = "" if n_elements is None else f" ({n_elements} elements per link)"
    joints = ", ".join(f"joint {j + 1} {label}" for j, label in enumerate(labels))
    print(f"# {n} links: {joints}; method {args.method}{mesh}, parameters {params.source}")
    for note in notes:
        print(f"# note: {note}")
    print("  ".join(f"{h:>12}" for h in header))
    width = n - 1
    for row in rows:
        print("  ".join([f"{v:>12.3f}" for v in row[:width]]
                        + [f"{v:>12.6f}" for v in row[width:]]))
    return 0
