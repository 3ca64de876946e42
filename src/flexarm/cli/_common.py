"""Argument types and output helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flexarm import paper, validation
from flexarm.formatting import finite_json, plural

__all__ = [
    "add_loop_arguments",
    "add_overwrite_argument",
    "add_params_argument",
    "angle_list",
    "bounded_float",
    "bounded_int",
    "display_number",
    "elbow_angle",
    "emit_json",
    "finite_float",
    "frequency_band",
    "held_progress",
    "join_negative_values",
    "mode_count",
    "nonnegative_float",
    "output_file",
    "plural",
    "positive_float",
    "positive_int",
    "positive_servo_gain",
    "print_csv",
    "progress",
    "progress_by_tenths",
    "servo_gain",
]

#: A number, a list of numbers (``-30,0``) or a range (``-30:30:15``) that starts with a minus
#: sign: argparse would take it for an option. Digits only after the sign, so ``-h`` and
#: ``--theta2`` never match.
_NEGATIVE_VALUE = re.compile(
    r"-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?([,:][+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?)*")


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """Join ``--opt -30:30:15`` into ``--opt=-30:30:15`` so that argparse takes the value.

    argparse reads a token that starts with ``-`` as an option unless it is a plain negative
    number, so ``--theta2 -30,0`` and ``--theta2 -30:30:15`` fail with "expected one
    argument". A long option without ``=`` that is followed by a negative number, number
    list or range gets the value attached; everything else (and anything after ``--``) is
    left as it is.

    Examples
    --------
    >>> join_negative_values(["modes", "--theta2", "-30:30:15", "--n-modes", "2"])
    ['modes', '--theta2=-30:30:15', '--n-modes', '2']
    >>> join_negative_values(["modes", "--theta2", "-x"])
    ['modes', '--theta2', '-x']
    """
    out: list[str] = []
    tokens = list(argv)
    i = 0
    while i < len(tokens):
        token = tokens[i]
        if token == "--":
            out.extend(tokens[i:])
            break
        following = tokens[i + 1] if i + 1 < len(tokens) else None
        if (token.startswith("--") and len(token) > 2 and "=" not in token
                and following is not None and _NEGATIVE_VALUE.fullmatch(following)):
            out.append(f"{token}={following}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def display_number(value: float, digits: int = 12) -> float:
    """``value`` rounded to ``digits`` significant figures, for tables and JSON only.

    Degrees computed from radians (or a range built by repeated steps) carry round-off such as
    ``29.999999999999996``; shown to 12 significant figures it is 30. The computation keeps
    the exact value; this is for the edge where numbers meet people. Non-finite values pass.

    Examples
    --------
    >>> display_number(29.999999999999996)
    30.0
    """
    value = float(value)
    if not math.isfinite(value) or value == 0:
        return value
    return float(f"{value:.{digits}g}")


#: The most angles one list or range may hold: far more than any sweep needs (a 0.01 deg step
#: over 0..90 is 9001), and few enough that a typo such as 0:90:1e-9 is refused at once instead
#: of allocating and solving 9e10 configurations.
MAX_ANGLES = 100_000
#: Largest elbow angle magnitude [deg]: one turn either way (the model is periodic in it; a
#: larger number is a typo, or radians given twice over).
MAX_ANGLE_DEG = 360.0


def angle_list(text: str) -> np.ndarray:
    """Parse ``0,30,90`` or ``0:90:15`` (start:stop:step, stop included) in degrees."""
    text = text.strip()
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if not all(math.isfinite(v) for v in parts):
                raise argparse.ArgumentTypeError(f"{text!r}: angles must be finite numbers")
            if step <= 0 or stop < start:
                raise argparse.ArgumentTypeError(
                    f"{text!r}: a range is start:stop:step with step > 0 and stop >= start")
            span = (stop - start) / step
            if not span < MAX_ANGLES:
                raise argparse.ArgumentTypeError(
                    f"{text!r}: a range of more than {MAX_ANGLES} angles; use a larger step")
            count = math.floor(span + 1e-9) + 1
            values = start + step * np.arange(count)
        else:
            items = text.split(",")
            if len(items) > MAX_ANGLES:
                raise argparse.ArgumentTypeError(
                    f"{text[:40]!r}...: a list of more than {MAX_ANGLES} angles")
            values = np.array([float(p) for p in items])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected angles in degrees as a list (0,30,90) or a range (0:90:15)"
        ) from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r}: angles must be finite numbers")
    if np.max(np.abs(values)) > MAX_ANGLE_DEG:
        raise argparse.ArgumentTypeError(f"{text[:40]!r}: angles must be within "
                                         f"-{MAX_ANGLE_DEG:g} to {MAX_ANGLE_DEG:g} deg")
    return values


def output_file(text: str) -> Path:
    """An output file of the user's: a non-empty name in a folder that exists.

    Folders are not created for a file named on the command line: a mistyped folder name
    would otherwise silently create a new tree. (``reproduce --out DIR`` creates its folder.)
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty file name; give the name of a file")
    path = Path(text)
    folder = path.parent
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise argparse.ArgumentTypeError(f"{text!r}: the folder {str(folder)!r} {what}")
    return path


def frequency_band(text: str) -> tuple[float, float]:
    """Parse a frequency band ``LO:HI`` [Hz] with 0 <= LO < HI (the one syntax of every command).

    The space-separated form ``LO HI`` is not accepted; the message says how to write it.
    """
    parts = text.split(":")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a band LO:HI in Hz, e.g. --band 0:20") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise argparse.ArgumentTypeError(f"{text!r}: expected 0 <= LO < HI in Hz")
    return lo, hi


def _argument(text: str, kind: str, check: Callable[[str, Any], Any], cast=float):
    """``check`` (a :mod:`flexarm.validation` function) on ``cast(text)``, for argparse.

    The check is the library's own, so the CLI and the API accept and refuse the same
    values; its :class:`~flexarm.errors.ParameterError` (a ValueError) becomes argparse's
    ArgumentTypeError, which argparse prints after the option's name.
    """
    try:
        return check("value", cast(text))
    except ValueError:  # not a number, or refused by the check (ParameterError)
        raise argparse.ArgumentTypeError(f"{text!r}: expected {kind}") from None


def finite_float(text: str) -> float:
    """An argparse type: any finite number."""
    return _argument(text, "a finite number", validation.finite)


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    return _argument(text, "a positive number", validation.positive)


def nonnegative_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    return _argument(text, "a number >= 0", validation.nonnegative)


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    return _argument(text, "a positive whole number", validation.count, int)


# Stated ranges of the options (docs/log-format.md, "Outputs and bounds"): checked by argparse
# before any work, the bound in the message.

#: Most modes of a closed-loop model, a fit or a plan: the Euler-Bernoulli model is far past
#: its validity there (mode 10 of Table 2 is above 1 kHz), and a 100-mode closed loop takes
#: about a minute to build.
MAX_MODES = 100
#: Most modes per angle of ``flexarm modes`` (the exact solver: 1000 modes in about 2 s).
MAX_EXACT_MODES = 1000
#: Most elements per link of ``modes --method fem``: at 1000 the FE model is ill-conditioned
#: (a round-off estimate of 0.6 %) after two minutes and 0.9 GB.
MAX_N_ELEMENTS = 400
#: Largest servo gain K_P [V/rad]: above it the shoulder is clamped to six digits (the
#: paper's gain is 8.7 V/rad); at 1e300 the closed loop's matrices overflow.
MAX_KP_V_PER_RAD = 1e6
#: Largest structural modal damping ratio: a flexible mode is underdamped (zeta < 1).
MAX_DAMPING_RATIO = 1.0


def bounded_int(lo: int, hi: int, why: str = "") -> Callable[[str], int]:
    """An argparse type: a whole number in [lo, hi], the range in the refusal.

    Examples
    --------
    >>> bounded_int(1, 100)("30")
    30
    >>> try:
    ...     bounded_int(1, 100, "the model's validity")("30000")
    ... except argparse.ArgumentTypeError as exc:
    ...     print(exc)
    '30000': expected a whole number from 1 to 100 (the model's validity)
    """
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or not lo <= value <= hi:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected a whole number from {lo} to {hi}"
                + (f" ({why})" if why else ""))
        return value
    return parse


def bounded_float(lo: float, hi: float, *, open_lo: bool = False, open_hi: bool = False,
                  unit: str = "", why: str = "") -> Callable[[str], float]:
    """An argparse type: a finite number in the range lo..hi (ends open or closed), the range
    in the refusal.

    Examples
    --------
    >>> bounded_float(0, 1, open_lo=True, open_hi=True)("0.05")
    0.05
    >>> try:
    ...     bounded_float(0, 1, open_lo=True, open_hi=True)("5")
    ... except argparse.ArgumentTypeError as exc:
    ...     print(exc)
    '5': expected a number > 0 and < 1
    """
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        ok = (math.isfinite(value) and (value > lo if open_lo else value >= lo)
              and (value < hi if open_hi else value <= hi))
        if not ok:
            units = f" {unit}" if unit else ""
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected a number {'>' if open_lo else '>='} {lo:g}{units} and "
                f"{'<' if open_hi else '<='} {hi:g}{units}" + (f" ({why})" if why else ""))
        return value
    return parse


#: ``--theta2`` [deg]: one angle, -MAX_ANGLE_DEG to MAX_ANGLE_DEG.
elbow_angle = bounded_float(-MAX_ANGLE_DEG, MAX_ANGLE_DEG, unit="deg",
                            why="one turn either way")
#: ``--kp`` and ``--kp2`` [V/rad]: 0 (no servo) to MAX_KP_V_PER_RAD.
servo_gain = bounded_float(0.0, MAX_KP_V_PER_RAD, unit="V/rad",
                           why="above it the joint is as good as clamped (six digits)")
#: ``identify --kp`` [V/rad]: a servo gain > 0, at most MAX_KP_V_PER_RAD.
positive_servo_gain = bounded_float(0.0, MAX_KP_V_PER_RAD, open_lo=True, unit="V/rad",
                                    why="above it the joint is as good as clamped (six digits)")
#: ``--n-modes`` of the closed-loop model (and the fits): 1 to MAX_MODES.
mode_count = bounded_int(1, MAX_MODES, "more modes are far past the beam model's validity")


def add_loop_arguments(p: argparse.ArgumentParser, n_modes: int | None,
                       n_modes_default: str | None = None) -> None:
    """``--theta2``, ``--kp``, ``--n-modes``, ``--damping-ratio``: the servo loop's model.

    The options of ``flexarm model`` and ``flexarm simulate``, which build the same
    closed loop (:func:`flexarm.statespace.closed_loop`). ``n_modes`` None leaves the
    default to the command, ``n_modes_default`` saying what it is.
    """
    kp = paper.SHOULDER_KP_V_PER_RAD
    p.add_argument("--theta2", type=elbow_angle, metavar="DEG",
                   help=f"elbow angle [deg], -{MAX_ANGLE_DEG:g} to {MAX_ANGLE_DEG:g} (required "
                        "for an arm of two or more links; a single link has none)")
    p.add_argument("--kp", type=servo_gain, default=kp, metavar="K_P",
                   help=f"shoulder servo gain K_P [V/rad], 0 to {MAX_KP_V_PER_RAD:g} "
                        f"(default {kp:g}, the paper's)")
    p.add_argument("--n-modes", type=mode_count, default=n_modes, metavar="N",
                   help=f"free-hub system modes in the model, rigid-body mode included, 1 to "
                        f"{MAX_MODES} (default "
                        f"{n_modes if n_modes_default is None else n_modes_default})")
    p.add_argument("--damping-ratio", default=0.0, metavar="ZETA",
                   type=bounded_float(0.0, MAX_DAMPING_RATIO, open_hi=True,
                                      why="a flexible mode is underdamped"),
                   help="structural modal damping ratio of the flexible modes, 0 <= ZETA < 1 "
                        "(default 0)")


def add_elbow_servo_argument(p: argparse.ArgumentParser, effect: str = "") -> None:
    """``--kp2``: close the elbow's servo loop too (``flexarm model``, ``flexarm simulate``).

    ``effect`` is what else the option changes for the command, appended to its help (e.g.
    ``", and the log gains a voltage2_v column"``).
    """
    p.add_argument("--kp2", type=servo_gain, default=None, metavar="K_P2",
                   help="close the elbow loop too, with this elbow servo gain K_P2 [V/rad] "
                        f"(the paper's is {paper.ELBOW_KP_V_PER_RAD:g}); the model then uses "
                        "modes with both joints free, --n-modes counting both rigid-body "
                        f"modes{effect} (default: elbow locked)")


def add_overwrite_argument(p: argparse.ArgumentParser,
                           what: str = "replace output files that exist") -> None:
    """``--overwrite``: the one switch that lets a command replace an existing output.

    Without it every command refuses an output that exists, before any work
    (:func:`flexarm.tools.check_outputs`); :func:`flexarm.cli.main` reads ``args.overwrite``.
    """
    p.add_argument("--overwrite", action="store_true",
                   help=f"{what} (default: an output that exists is refused before any work)")


def add_params_argument(p: argparse.ArgumentParser, note: str = "") -> None:
    """``--params FILE``: a TOML file over Table 2 (one help text for every command)."""
    p.add_argument("--params", metavar="FILE",
                   help="TOML file overriding Table 2 key by key, in the layout of the "
                        "built-in flexarm/data/table2.toml ([link1] length = 0.5, ...)"
                        + note)


def emit_json(payload: Any) -> None:
    """Write ``payload`` as JSON on stdout: the one JSON writer of every command.

    numpy arrays and scalars are converted; a non-finite number (NaN, inf) is never written
    (it is not JSON) but becomes ``null``. When ``payload`` is a dict with a ``notes`` list,
    a note names the fields that were replaced; the writer itself refuses NaN
    (``allow_nan=False``), so nothing invalid can slip through.
    """
    converted, replaced = finite_json(payload)
    if replaced and isinstance(converted, dict) and isinstance(converted.get("notes"), list):
        shown = ", ".join(replaced[:5]) + (f" and {len(replaced) - 5} more"
                                           if len(replaced) > 5 else "")
        converted["notes"].append(f"not a finite number, written as null: {shown}")
    sys.stdout.write(json.dumps(converted, indent=2, allow_nan=False))
    sys.stdout.write("\n")


def print_csv(header: Sequence[str], rows: Sequence[Sequence[float]]) -> None:
    """Write a table of numbers as CSV on stdout (``--format csv``), each to 12 digits."""
    writer = csv.writer(sys.stdout, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[f"{v:.12g}" for v in row] for row in rows])


#: Progress lines of a command's first seconds are held back this long [s]: a refusal in
#: that time is then the command's one line on stderr, not the last of several.
PROGRESS_HOLD_S = 2.0
_held: list[str] | None = None
_held_lock = threading.Lock()


def _release_held() -> None:
    global _held
    with _held_lock:
        lines, _held = _held, None
        for line in lines or ():
            print(line, file=sys.stderr, flush=True)


@contextlib.contextmanager
def held_progress(seconds: float = PROGRESS_HOLD_S) -> Iterator[None]:
    """Hold the :func:`progress` lines of the block's first ``seconds``: printed when that
    time is up or the block succeeds, dropped when it fails (its refusal stands alone)."""
    global _held
    with _held_lock:
        _held = []
    timer = threading.Timer(seconds, _release_held)
    timer.daemon = True
    timer.start()
    try:
        yield
    except BaseException:
        with _held_lock:
            _held = None
        raise
    finally:
        timer.cancel()
        _release_held()


def progress(message: str) -> None:
    """One progress line on stderr (held back in a command's first seconds, see
    :func:`held_progress`)."""
    with _held_lock:
        if _held is not None:
            _held.append(message)
            return
    print(message, file=sys.stderr, flush=True)


def progress_by_tenths(command: str, after_s: float = 2.0) -> Callable[[float], None]:
    """A ``progress(fraction)`` callback for a long run: a :func:`progress` line at each tenth
    done (``flexarm simulate:  40% (3.1 s)``) once the run, timed from this call, has taken
    ``after_s`` [s of wall time]; none at the end (fraction 1)."""
    start = time.monotonic()
    last = [-1]

    def report(fraction: float) -> None:
        elapsed = time.monotonic() - start
        percent = int(100 * fraction)
        if elapsed >= after_s and percent // 10 > last[0] and fraction < 1:
            last[0] = percent // 10
            progress(f"{command}: {percent:3d}% ({elapsed:.1f} s)")

    return report
