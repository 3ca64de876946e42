"""Argument types and output helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flexarm import paper, validation

__all__ = [
    "add_loop_arguments",
    "add_params_argument",
    "angle_list",
    "display_number",
    "emit_json",
    "finite_float",
    "finite_json",
    "frequency_band",
    "join_negative_values",
    "nonnegative_float",
    "output_file",
    "plural",
    "positive_float",
    "positive_int",
    "progress",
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


def plural(count: int, noun: str, plural_form: str | None = None) -> str:
    """``"1 mode"``, ``"3 modes"``.

    Examples
    --------
    >>> plural(1, "mode"), plural(2, "mode")
    ('1 mode', '2 modes')
    """
    return f"{count} {noun if count == 1 else (plural_form or noun + 's')}"


#: The most angles one list or range may hold: far more than any sweep needs (a 0.01 deg step
#: over 0..90 is 9001), and few enough that a typo such as 0:90:1e-9 is refused at once instead
#: of allocating and solving 9e10 configurations.
MAX_ANGLES = 100_000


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


def add_loop_arguments(p: argparse.ArgumentParser, n_modes: int | None,
                       n_modes_default: str | None = None) -> None:
    """``--theta2``, ``--kp``, ``--n-modes``, ``--damping-ratio``: the servo loop's model.

    The options of ``flexarm model`` and ``flexarm simulate``, which build the same
    closed loop (:func:`flexarm.statespace.closed_loop`). ``n_modes`` None leaves the
    default to the command, ``n_modes_default`` saying what it is.
    """
    kp = paper.SHOULDER_KP_V_PER_RAD
    p.add_argument("--theta2", type=finite_float, required=True, metavar="DEG",
                   help="elbow angle [deg]")
    p.add_argument("--kp", type=nonnegative_float, default=kp, metavar="K_P",
                   help=f"shoulder servo gain K_P [V/rad] (default {kp:g}, the paper's)")
    p.add_argument("--n-modes", type=positive_int, default=n_modes, metavar="N",
                   help=f"free-hub system modes in the model, rigid-body mode included "
                        f"(default {n_modes if n_modes_default is None else n_modes_default})")
    p.add_argument("--damping-ratio", type=nonnegative_float, default=0.0, metavar="ZETA",
                   help="structural modal damping ratio of the flexible modes (default 0)")


def add_params_argument(p: argparse.ArgumentParser, note: str = "") -> None:
    """``--params FILE``: a TOML file over Table 2 (one help text for every command)."""
    p.add_argument("--params", metavar="FILE",
                   help="TOML file overriding Table 2 key by key, in the layout of the "
                        "built-in flexarm/data/table2.toml ([link1] length = 0.5, ...)"
                        + note)


def finite_json(payload: Any) -> tuple[Any, list[str]]:
    """``payload`` with numpy values converted and every NaN/inf float replaced by None.

    Returns the converted payload and the paths (``poles[2].damping_ratio``) of the values
    that were replaced, so the caller can say so.
    """
    replaced: list[str] = []

    def walk(obj: Any, path: str) -> Any:
        if isinstance(obj, np.ndarray):
            obj = obj.tolist()
        elif isinstance(obj, np.generic):
            obj = obj.item()
        if isinstance(obj, dict):
            return {key: walk(value, f"{path}.{key}" if path else str(key))
                    for key, value in obj.items()}
        if isinstance(obj, list | tuple):
            return [walk(value, f"{path}[{i}]") for i, value in enumerate(obj)]
        if isinstance(obj, float) and not math.isfinite(obj):
            replaced.append(path or "value")
            return None
        if obj is None or isinstance(obj, str | bool | int | float):
            return obj
        raise TypeError(f"{path or 'value'}: cannot serialise {type(obj).__name__} as JSON")

    return walk(payload, ""), replaced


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


def progress(message: str) -> None:
    """One progress line on stderr."""
    print(message, file=sys.stderr, flush=True)
