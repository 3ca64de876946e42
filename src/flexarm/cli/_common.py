"""Argument types and output helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

__all__ = [
    "angle_list",
    "emit_json",
    "frequency_band",
    "nonnegative_float",
    "positive_float",
    "positive_int",
    "progress",
]


def angle_list(text: str) -> np.ndarray:
    """Parse ``0,30,90`` or ``0:90:15`` (start:stop:step, stop included) in degrees."""
    text = text.strip()
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if step <= 0 or stop < start:
                raise argparse.ArgumentTypeError(
                    f"{text!r}: a range is start:stop:step with step > 0 and stop >= start")
            count = math.floor((stop - start) / step + 1e-9) + 1
            values = start + step * np.arange(count)
        else:
            values = np.array([float(p) for p in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected angles in degrees as a list (0,30,90) or a range (0:90:15)"
        ) from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r}: angles must be finite numbers")
    return values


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


def _number(text: str, kind: str, test, cast=float):
    try:
        value = cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected {kind}") from None
    if not (math.isfinite(value) and test(value)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected {kind}")
    return value


def positive_float(text: str) -> float:
    return _number(text, "a positive number", lambda v: v > 0)


def nonnegative_float(text: str) -> float:
    return _number(text, "a number >= 0", lambda v: v >= 0)


def positive_int(text: str) -> int:
    return _number(text, "a positive whole number", lambda v: v > 0, int)


def emit_json(payload: Any) -> None:
    """Write ``payload`` as JSON on stdout (numpy arrays and scalars converted)."""

    def convert(obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        if isinstance(obj, np.generic):
            return obj.item()
        raise TypeError(f"cannot serialise {type(obj).__name__}")

    json.dump(payload, sys.stdout, default=convert, indent=2)
    sys.stdout.write("\n")


def progress(message: str) -> None:
    """One progress line on stderr."""
    print(message, file=sys.stderr, flush=True)
