"""The header of a log: its ``# key: value`` lines, written, parsed and checked.

A header states what a record is (``sample_rate_hz``, ``elbow_angle_deg``, ``kp_v_per_rad``,
``seed``, ...), which columns are what (``input``, ``outputs``, ``signals``) and, per channel,
its unit, sensor sensitivity and position (``unit.COLUMN``, ``sensitivity.COLUMN``,
``position.COLUMN``). Every reader checks its metadata here, whatever the file format.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from flexarm.errors import LogFormatError
from flexarm.identify.records.log import EXCITE, SAMPLE_RATE_BOUNDS_HZ
from flexarm.identify.records.messages import show
from flexarm.identify.records.units import (
    ACCEL_UNITS,
    input_quantity,
    parse_sensitivity,
    unit_key,
)

__all__ = ["TEXT_KEYS", "channel_names", "metadata_lines", "parse_position"]

def metadata_lines(metadata: Mapping[str, object], path: Path) -> list[str]:
    """The ``# key: value`` lines a writer puts before the header row.

    Parameters
    ----------
    metadata : mapping of str to object
        Keys and values, in the order written; floats with ``repr`` (they read back exactly).
    path : Path
        The file written, for messages.

    Returns
    -------
    list of str
        One line each, with its newline.

    Raises
    ------
    LogFormatError
        A key or a value that would not read back (empty, ``:`` or a newline in it).

    Examples
    --------
    >>> metadata_lines({"sample_rate_hz": 100.0, "seed": 3}, Path("log.csv"))
    ['# sample_rate_hz: 100.0\\n', '# seed: 3\\n']
    """
    lines = []
    for key, value in metadata.items():
        key = str(key)
        if isinstance(value, float | np.floating):
            text = repr(float(value))
        elif isinstance(value, np.integer):
            text = str(int(value))
        else:
            text = str(value)
        if not key or key != key.strip() or ":" in key or any(c in key for c in "\r\n"):
            raise LogFormatError(f"{path}: metadata key {key!r} must be non-empty, without "
                                 "':', newlines or surrounding spaces")
        if any(c in text for c in "\r\n"):
            raise LogFormatError(f"{path}: metadata value of {key!r} contains a newline")
        lines.append(f"# {key}: {text}\n")
    return lines


#: What a metadata key is: a name of letters, digits, ``_``, ``.`` and ``-``.
METADATA_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_INT = re.compile(r"[+-]?[0-9]+", re.ASCII)
_FLOAT = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)


def parse_value(text: str) -> object:
    """A metadata value as int, finite float or (stripped) str; ASCII digits only."""
    if _INT.fullmatch(text) and len(text) <= 4000:
        return int(text)
    if _FLOAT.fullmatch(text):
        value = float(text)
        if math.isfinite(value):
            return value
    return text


def number_or_none(value: object) -> float | None:
    """``value`` as a float when it is an int or a float (not a bool), else None."""
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else None


# Header keys that the reader checks: key -> (test of the number, what it must be). The
# bounds are those the model and the identification can take (see SAMPLE_RATE_BOUNDS_HZ).
_LO, _HI = SAMPLE_RATE_BOUNDS_HZ
_METADATA_CHECKS = {
    "sample_rate_hz": (lambda v: _LO <= v <= _HI, f"a sample rate in [{_LO:g}, {_HI:g}] Hz"),
    "servo_rate_hz": (lambda v: _LO <= v <= _HI, f"a rate in [{_LO:g}, {_HI:g}] Hz"),
    # One turn either way: beyond it an angle is a typing error, not an arm configuration.
    "elbow_angle_deg": (lambda v: abs(v) <= 360, "an angle in [-360, 360] deg"),
    # A servo gain of a MV per radian drives no real servo; the model's poles stay finite.
    "kp_v_per_rad": (lambda v: 0 <= v <= 1e6, "a gain in [0, 1e6] V/rad"),
    "kp2_v_per_rad": (lambda v: 0 <= v <= 1e6, "a gain in [0, 1e6] V/rad"),
}
_METADATA_INTS = {"n_modes": (1, 1000), "seed": (0, 2**128 - 1)}
#: Header keys whose values stay text (a number-like value is not parsed).
TEXT_KEYS = ("accel_unit", "params_sha256", "input", "input_unit", "outputs", "signals")
#: Prefixes of the per-channel header keys, ``unit.COLUMN``, ``sensitivity.COLUMN`` and
#: ``position.COLUMN`` (their values are kept as text and checked).
_CHANNEL_KEYS = ("unit", "sensitivity", "position")
_POSITION = re.compile(r"link\s*(?P<link>[0-9]+)\s*:\s*(?P<x>\S+)", re.ASCII | re.IGNORECASE)


def parse_position(text: str) -> tuple[int, float]:
    """A sensor position ``link2:0.5`` (link 1 or 2, metres from the link's root) as
    (link, x).

    Parameters
    ----------
    text : str
        The position as a ``position.COLUMN`` header line or the command line writes it.

    Returns
    -------
    link : int
        1 or 2.
    x : float
        Distance from the link's root [m].

    Raises
    ------
    ValueError
        Not ``linkN:X``, a link other than 1 or 2, or X negative or not finite (the caller
        names the file and the line).

    Examples
    --------
    >>> parse_position("link2: 0.5")
    (2, 0.5)
    """
    match = _POSITION.fullmatch(text.strip())
    x = None
    if match is not None and _FLOAT.fullmatch(match["x"]):
        x = float(match["x"])
    if match is None or x is None:
        raise ValueError(f"{text!r} is not a position linkN:X (N 1 or 2, X metres from the "
                         "link's root), e.g. link2:0.5")
    link = int(match["link"])
    if link not in (1, 2):
        raise ValueError(f"{text!r}: the arm has links 1 and 2, not {link}")
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"{text!r}: the distance along the link must be a finite number >= 0")
    return link, x


def channel_names(text: str) -> list[str]:
    """Column names of a comma list (``outputs`` header, ``--output a,b``), stripped.

    Parameters
    ----------
    text : str
        The list as written.

    Returns
    -------
    list of str
        The names, an empty string where the list has an empty entry.

    Examples
    --------
    >>> channel_names("tip, mid ,root")
    ['tip', 'mid', 'root']
    """
    return [part.strip() for part in text.split(",")]


def read_metadata(path: Path, comments: list[tuple[int, str]]
                  ) -> tuple[dict[str, object], dict[str, int], tuple[str, ...]]:
    """(metadata, line of each key, free comments) of a header's comment lines (line number,
    text after ``#``), checked by :func:`check_metadata`."""
    metadata: dict[str, object] = {}
    lines: dict[str, int] = {}
    free = []
    for number, text in comments:
        key, colon, value = text.partition(":")
        key = key.strip()
        if not colon or not METADATA_KEY.match(key):
            free.append(text)
            continue
        if key in metadata:
            raise LogFormatError(f"{path}: line {number}: metadata "
                                 f"key {key!r} repeats line {lines[key]}")
        value = value.strip()
        text_key = key in TEXT_KEYS or key.partition(".")[0] in _CHANNEL_KEYS
        metadata[key] = value if text_key else parse_value(value)
        lines[key] = number
    check_metadata(path, metadata, {key: f"line {number}" for key, number in lines.items()})
    return metadata, lines, tuple(free)


def check_metadata(path: Path, metadata: Mapping[str, object],
                   where: Mapping[str, str]) -> None:
    """Refuse metadata values out of their range; ``where[key]`` locates a key ("line 3")."""
    for key, (test, need) in _METADATA_CHECKS.items():
        if key == "servo_rate_hz" and metadata.get(key) == "continuous":
            continue  # the simulator's word for a continuous-time servo
        if key in metadata:
            number = number_or_none(metadata[key])
            shown = show(metadata[key]) if number is None else repr(metadata[key])
            if key.endswith("_hz") and (number is None or number <= 0):
                need = "a positive number"
            if number is None or not test(number):
                raise LogFormatError(f"{path}: {where[key]}: metadata {key}: {shown} "
                                     f"is not {need}")
    for key, (lo, hi) in _METADATA_INTS.items():
        if key in metadata:
            value = metadata[key]
            if not (isinstance(value, int) and lo <= value <= hi):
                shown = show(value) if isinstance(value, str) else repr(value)
                raise LogFormatError(f"{path}: {where[key]}: metadata {key}: "
                                     f"{shown} is not a whole number in "
                                     f"[{lo}, {hi if hi < 1e6 else f'2^{hi.bit_length()}-1'}]")
    if "accel_unit" in metadata:
        unit = str(metadata["accel_unit"]).lower()
        if unit not in ACCEL_UNITS:
            raise LogFormatError(f"{path}: {where['accel_unit']}: metadata accel_unit: "
                                 f"{show(str(metadata['accel_unit']))} is not one of g, "
                                 "m/s^2")
    if "input_unit" in metadata and input_quantity(str(metadata["input_unit"])) is None:
        raise LogFormatError(f"{path}: {where['input_unit']}: metadata input_unit: "
                             f"{show(str(metadata['input_unit']))} is not one of V, mV (a "
                             "voltage), N, kN (a hammer's force)")
    if "excite" in metadata and metadata["excite"] not in EXCITE:
        raise LogFormatError(f"{path}: {where['excite']}: metadata excite: "
                             f"{show(str(metadata['excite']))} is not one of "
                             f"{', '.join(EXCITE)}")
    for key, value in metadata.items():
        kind, dot, column = key.partition(".")
        if not (dot and column and kind in _CHANNEL_KEYS):
            continue
        text = str(value)
        try:
            if kind == "sensitivity":
                parse_sensitivity(text)
            elif kind == "position":
                parse_position(text)
            elif unit_key(text) not in ACCEL_UNITS and unit_key(text) != "strain":
                raise ValueError(f"{show(text)} is not one of g, m/s^2, strain")
        except ValueError as exc:
            raise LogFormatError(f"{path}: {where[key]}: metadata {key}: {exc}") from None
    for key in ("input", "outputs", "signals"):
        if key in metadata and not all(channel_names(str(metadata[key]))):
            raise LogFormatError(f"{path}: {where[key]}: metadata {key}: "
                                 f"{show(str(metadata[key]))} has an empty column name")
    if "params_sha256" in metadata:
        if not re.fullmatch(r"[0-9a-fA-F]{64}", str(metadata["params_sha256"])):
            raise LogFormatError(f"{path}: {where['params_sha256']}: metadata "
                                 f"params_sha256: {show(str(metadata['params_sha256']))} is "
                                 "not 64 hexadecimal digits")
