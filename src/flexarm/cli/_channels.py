"""``identify``'s channel options: inputs and response channels named by column, each read
with its own unit or sensor sensitivity and, for the comparison with the arm model, its
position on the arm (``--input``, ``--output``, ``--sensitivity``, ``--position``, or the
header lines of docs/log-format.md).

:func:`channel_reader_options` says which columns the reader must read;
:func:`resolve_channels` turns each record's raw channels into physical units, saying for
each channel how it was read and whether that was assumed.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.cli._reader import accel_unit_option, column_mapping
from flexarm.errors import LogFormatError, ParameterError
from flexarm.identify.records import (
    ACCEL_UNITS,
    G_M_S2,
    channel_names,
    check_values,
    parse_position,
    parse_sensitivity,
    stated_unit,
    unit_key,
)

if TYPE_CHECKING:
    from flexarm.identify.records import Log
    from flexarm.parameters import ArmParameters

__all__ = ["Channel", "add_channel_arguments", "channel_reader_options", "resolve_channels"]


@dataclass(frozen=True)
class Channel:
    """How one channel was read: ``role`` ``input`` or ``output``; ``unit`` after reading
    (``m/s^2``, ``N``, ``V``); ``read_as`` the sentence saying how; ``assumed`` whether
    anything about it was assumed; ``sensitivity`` as given (or None) and where from;
    ``position`` (link, x [m]) or None, and where from."""

    name: str
    role: str
    unit: str
    read_as: str
    assumed: bool
    sensitivity: str | None = None
    sensitivity_source: str | None = None
    position: tuple[int, float] | None = None
    position_source: str | None = None

    def to_dict(self) -> dict:
        return {"name": self.name, "role": self.role, "unit": self.unit,
                "read_as": self.read_as, "assumed": self.assumed,
                "sensitivity": self.sensitivity, "sensitivity_source": self.sensitivity_source,
                "position": None if self.position is None else
                {"link": self.position[0], "x_m": self.position[1]},
                "position_source": self.position_source}


def _names(text: str) -> list[str]:
    names = channel_names(text)
    if not all(names):
        raise argparse.ArgumentTypeError(f"{text!r}: expected column names, comma-separated, "
                                         "none empty")
    return names


def _column_value(check, split, example: str):
    """An argparse type for ``COLUMN=VALUE``: (column, value), the value checked by
    ``check`` (its ValueError becomes the option's error); ``split`` is ``str.partition``
    or ``str.rpartition`` (which ``=`` separates the two)."""
    def parse(text: str) -> tuple[str, str]:
        column, sep, value = split(text, "=")
        if not sep or not column:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {example}")
        try:
            check(value)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return column, value.strip()
    return parse


_sensitivity_arg = _column_value(parse_sensitivity, str.rpartition, "COLUMN=SENSITIVITY, e.g. "
                                 "tip_accel=100mV/g or force=2.25mV/N")
_position_arg = _column_value(parse_position, str.partition,
                              "COLUMN=linkN:X, e.g. elbow_accel=link1:0.5")


def add_channel_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the "channels" option group."""
    group = parser.add_argument_group(
        "channels", "several response channels (accelerometers) and their sensors; each "
                    "option may also be a header line (docs/log-format.md)")
    group.add_argument("--input", type=_names, action="append", default=[], metavar="COLUMN",
                       help="the input column (a voltage, or a force with its sensitivity in "
                            "V/N); two inputs as A,B or given twice (default: the header's "
                            "input line, else the voltage column by its name)")
    group.add_argument("--output", type=_names, action="append", default=[],
                       metavar="COLUMN",
                       help="a response column; repeatable or a comma list. The first is the "
                            "one the peaks, fit and comparison are of; with several, the FRF "
                            "matrix and the mode shapes at the sensors (common poles, a "
                            "residue per channel) are added (default: the header's outputs "
                            "line, else the acceleration column by its name)")
    group.add_argument("--sensitivity", type=_sensitivity_arg, action="append", default=[],
                       metavar="COLUMN=S",
                       help="sensor sensitivity of a channel recorded in volts, e.g. "
                            "tip=100mV/g, mid=10.2mV/(m/s^2), force=2.25mV/N: the channel is "
                            "divided by it (repeatable)")
    group.add_argument("--position", type=_position_arg, action="append", default=[],
                       metavar="COLUMN=linkN:X",
                       help="sensor position: X metres along link N (1 or 2) from its root, "
                            "up to the link's length plus its tip offset (a point on the tip "
                            "body); with the elbow angle and K_P, the mode shapes are set "
                            "against the model's at the positions (MAC) (repeatable)")


def _flat(lists: list[list[str]]) -> list[str]:
    return [name for names in lists for name in names]


def channel_reader_options(args: argparse.Namespace) -> tuple[dict[str, str], list[str] | None]:
    """(column mapping, output channels or None) for the reader from ``--input`` and
    ``--output``; refuses a duplicate channel, an output that is also an input, two inputs
    given with ``--column`` as well, more than two inputs."""
    inputs, outputs = _flat(args.input), _flat(args.output)
    if len(inputs) > 2:
        raise ParameterError(f"--input {','.join(inputs)}: at most two inputs")
    for names, option in ((inputs, "--input"), (outputs, "--output")):
        for k, name in enumerate(names):
            if name in names[:k]:
                raise ParameterError(f"{option} {name}: channel given twice")
    for name in outputs:
        if name in inputs:
            raise ParameterError(f"--output {name}: is also the input (--input {name})")
    columns = column_mapping(args)
    for canonical, name in zip(("voltage_v", "voltage2_v"), inputs, strict=False):
        if canonical in columns and columns[canonical] != name:
            raise ParameterError(f"--input {name}: {canonical} is already "
                                 f"--column {canonical}={columns[canonical]}")
        columns[canonical] = name
    for name in outputs:
        if name in columns.values():
            canonical = next(c for c, f in columns.items() if f == name)
            raise ParameterError(f"--output {name}: is also --column {canonical}={name}")
    return columns, (outputs or None)


def _given(path: str, option: list[tuple[str, str]], metadata: dict, kind: str,
           names: list[str], option_name: str) -> dict[str, tuple[str, str]]:
    """Column -> (value, source) from the options and the ``kind.COLUMN`` header lines;
    refuses a column that is not a channel and an option and a header line that disagree."""
    found: dict[str, tuple[str, str]] = {}
    for key, value in metadata.items():
        head, dot, column = key.partition(".")
        if head == kind and dot and column in names:
            found[column] = (str(value).strip(), f"header {key}")
    seen: set[str] = set()
    for column, value in option:
        if column not in names:
            raise ParameterError(f"{option_name} {column}={value}: {column!r} is not one of "
                                 f"the channels ({', '.join(names)}; response channels are "
                                 "named with --output or the header's outputs line)")
        if column in seen:
            raise ParameterError(f"{option_name} {column}=...: given twice")
        seen.add(column)
        if column in found and found[column][0].replace(" ", "") != value.replace(" ", ""):
            raise LogFormatError(f"{path}: {option_name} {column}={value} disagrees with "
                                 f"{found[column][1]}: {found[column][0]}")
        found[column] = (value, f"option {option_name}")
    return found


def _volt_scale(path: str, name: str, stated: str | None) -> tuple[float, str, bool]:
    """(factor to V, how, assumed) of a channel read through a sensitivity."""
    if stated is None:
        return 1.0, "in V (its name states no unit)", True
    if stated.strip().lower() == "v":
        return 1.0, "in V, as its name states", False
    if stated.strip().lower() == "mv":
        return 1e-3, "in mV, as its name states", False
    raise LogFormatError(f"{path}: column {name!r} states unit {stated!r}, but a sensitivity "
                         "converts a channel recorded in V or mV")


def _accel_unit(path: str, name: str, stated: dict[str, str]) -> tuple[float, str, bool]:
    """(factor to m/s^2, how, assumed) of an acceleration channel without a sensitivity."""
    words = {source: ("g" if unit.strip().lower() == "g" else unit) for source, unit in
             stated.items()}
    bad = {s: u for s, u in words.items() if unit_key(u) not in ACCEL_UNITS}
    if bad:
        source, unit = next(iter(bad.items()))
        hint = (f" (a voltage: give its sensitivity, --sensitivity {name}=100mV/g)"
                if unit.strip().lower() in ("v", "mv") else "")
        raise LogFormatError(f"{path}: channel {name!r}: {source} says unit {unit!r}, not an "
                             f"acceleration unit (g, m/s^2){hint}")
    factors = {s: ACCEL_UNITS[unit_key(u)] for s, u in words.items()}
    if len(set(factors.values())) > 1:
        raise LogFormatError(f"{path}: channel {name!r}: unit stated differently: "
                             + ", ".join(f"{s} says {u}" for s, u in words.items()))
    if not factors:
        return 1.0, "in m/s^2: neither its name, the header nor an option states a unit", True
    factor = next(iter(factors.values()))
    word = "g" if factor == G_M_S2 else "m/s^2"
    return factor, f"in {word}, as {', '.join(words)} states", False


def resolve_channels(logs: list[Log], args: argparse.Namespace, params: ArmParameters | None
                     ) -> tuple[list[Log], list[Channel], dict[str, np.ndarray] | None]:
    """The records with their input and first response channel in physical units, the
    channels' descriptions, and per record the response matrix ``y`` (n, n_outputs) in m/s^2
    (None when the records have no channels of their own: the single-channel path).

    ``params`` (for the link lengths) is needed only when a position is given.
    """
    log = logs[0]
    path = str(log.source)
    outputs = list(log.channels)
    input_names = [log.input_name] + ([log.input2_name] if log.input2_name else [])
    all_names = input_names + outputs
    sens = _given(path, args.sensitivity, log.metadata, "sensitivity", all_names,
                  "--sensitivity")
    pos = _given(path, args.position, log.metadata, "position", all_names, "--position")
    for name, (_, source) in pos.items():
        if name in input_names:
            raise ParameterError(f"{source} {name}: the input has no sensor position")
    if not outputs:  # no channels: the reader's single-channel path, untouched
        if sens or pos:
            name = next(iter({**sens, **pos}))
            raise ParameterError(f"{name}: --sensitivity and --position apply to channels "
                                 "named with --output (or the header's outputs line)")
        return logs, [], None
    for name, (text, source) in pos.items():
        link, x = parse_position(text)
        if params is None:
            continue
        spec = params.link1 if link == 1 else params.link2
        top = spec.length + spec.tip_offset
        if x > top:
            raise ParameterError(f"{source} {name}={text}: {x:g} m is beyond link {link} "
                                 f"({spec.length:g} m and its tip offset {spec.tip_offset:g} m)")
    described: list[Channel] = []
    input_scale = []
    for k, name in enumerate(input_names):
        canonical = "voltage_v" if k == 0 else "voltage2_v"
        if name in sens:
            text, source = sens[name]
            v_per_unit, quantity, _ = parse_sensitivity(text)
            if quantity != "force":
                raise ParameterError(f"{source} {name}={text}: the input's sensitivity is "
                                     "per N (a force sensor), e.g. 2.25mV/N")
            factor, how, assumed = _volt_scale(path, name, stated_unit(name))
            # the reader has already read mV as V for the input columns
            input_scale.append((canonical, 1.0 / v_per_unit))
            described.append(Channel(name, "input", "N", f"{how.replace('mV', 'V')}, "
                                     f"divided by {text}", assumed, text, source))
        else:
            stated = stated_unit(name)
            unit = "V" if stated is None or stated.lower() in ("v", "mv") else stated
            described.append(Channel(name, "input", unit,
                                     "in V (its name states no unit)" if stated is None
                                     else f"in {stated}, as its name states", stated is None))
    header_unit = log.metadata.get("accel_unit")
    out_scale: dict[str, float] = {}
    for name in outputs:
        stated = log.channel_units.get(name)
        if name in sens:
            text, source = sens[name]
            v_per_unit, quantity, _ = parse_sensitivity(text)
            if quantity != "acceleration":
                raise ParameterError(f"{source} {name}={text}: an output's sensitivity is per "
                                     "g or m/s^2 (an accelerometer)")
            factor, how, assumed = _volt_scale(path, name, stated)
            out_scale[name] = factor / v_per_unit
            described.append(Channel(name, "output", "m/s^2", f"{how}, divided by {text}",
                                     assumed, text, source))
        else:
            says: dict[str, str] = {}
            if stated is not None:
                says[f"its name {name!r}"] = stated
            if f"unit.{name}" in log.metadata:
                says[f"header unit.{name}"] = str(log.metadata[f"unit.{name}"])
            elif header_unit is not None:
                says["header accel_unit"] = str(header_unit)
            if args.accel_unit is not None:
                says["option --accel-unit"] = accel_unit_option(args)
            if says and all(unit_key(u) == "strain" for u in says.values()):
                out_scale[name] = 1.0  # a strain gauge: dimensionless, read as it is
                described.append(Channel(name, "output", "strain",
                                         f"strain, as {', '.join(says)} states", False))
                continue
            factor, how, assumed = _accel_unit(path, name, says)
            out_scale[name] = factor
            described.append(Channel(name, "output", "m/s^2", how, assumed))
    described = [dataclasses.replace(c, position=parse_position(pos[c.name][0]),
                                     position_source=pos[c.name][1])
                 if c.name in pos else c for c in described]
    converted, responses = [], {}
    # a voltage divided by a sensitivity per N is the hammer's force: the Log says so
    input_unit = {"input_unit": "N"} if any(c == "voltage_v" for c, _ in input_scale) else {}
    for entry in logs:
        if list(entry.channels) != outputs:
            raise LogFormatError(f"{entry.source}: not the configuration of {log.source}: "
                                 f"channels {', '.join(entry.channels)}, {log.source} "
                                 f"{', '.join(outputs)}; averaged records must agree")
        y = np.column_stack([entry.channels[name] * out_scale[name] for name in outputs])
        data = entry.data.copy()
        for canonical, scale in input_scale:
            data[canonical] = data[canonical] * scale
        # the reader's bounds again, on the values in SI units: a sensitivity can push a
        # channel past what the spectra can square (or below where squares underflow)
        where = Path(str(entry.source))
        for name, column in [*zip(outputs, y.T, strict=True),
                             *((c, data[c].to_numpy()) for c, _ in input_scale)]:
            label = f"{name} (in SI units after its sensitivity or unit)"
            check_values(where, 1, label, np.asarray(column, dtype=float), True, "sample")
        data["tip_accel_m_s2"] = y[:, 0]
        converted.append(dataclasses.replace(entry, data=data, output_name=outputs[0],
                                             accel_unit="m/s^2", **input_unit))
        responses[str(entry.source)] = y
    return converted, described, responses
