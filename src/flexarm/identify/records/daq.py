"""Measurement files of data-acquisition systems, read into the same
:class:`~flexarm.identify.records.Log`.

Besides the CSV/TSV logs of :func:`flexarm.identify.records.read_log`, a lab's DAQ exports

- NI TDMS (LabVIEW, DAQmx), read with npTDMS: one channel per TDMS channel, named by the
  channel (``group/channel`` when the file has several groups); the unit from the channel's
  ``unit_string`` property, the sample rate from its ``wf_increment``; the file's properties
  are the metadata;
- Universal File Format data-set 58 (ASCII) or 58b (binary), read with pyuff: one channel per
  time-response data-set (function type 1), named by its ``id1`` line; the unit from its
  ordinate axis label, the sample rate from its abscissa increment;
- MATLAB .mat files, read with :func:`scipy.io.loadmat` (versions 4 to 7.2) or, for the
  HDF5-based version 7.3, with h5py: one channel per vector variable, named by the variable;
  scalars and strings are the metadata;
- HDF5 files, read with h5py: one channel per one-dimensional dataset, named by its path
  (``sensors/tip``); its ``unit`` (or ``units``) attribute is its unit; the root group's
  attributes, and scalar or string datasets, are the metadata.

Every reader hands its channels to the checks of :func:`flexarm.identify.records.read_log` (the same
code): mapping by name with ``columns`` and the aliases, ``ignore_columns`` for the rest,
units (``g``, ``ms``, ``mV``), values beyond the numerics, silent (constant) channels, the
time column's uniformity, sample rates stated twice that disagree, and the sample-rate bounds.
Messages name the file and locate a row as ``sample N`` (1-based) and a key as its property,
attribute or variable. A file that its library cannot parse (truncated, not of its kind)
raises :class:`~flexarm.errors.LogFormatError` with one line naming the file.

:func:`read_measurement` picks the reader by the file's suffix. Files of measured FRFs
(UFF FRF data-sets, FRF CSV files) are read by :mod:`flexarm.identify.records.frffile`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import re
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexarm.errors import LogFormatError
from flexarm.identify.records.assemble import build_log, check_options
from flexarm.identify.records.columns import split_name
from flexarm.identify.records.header import METADATA_KEY, TEXT_KEYS, check_metadata, parse_value
from flexarm.identify.records.log import MAX_COLUMNS, Log
from flexarm.identify.records.messages import show
from flexarm.identify.records.text import read_log
from flexarm.tools import check_input_file, note_input

__all__ = ["SUFFIXES", "open_record", "parsing", "read_hdf5", "read_mat", "read_measurement",
           "read_tdms", "read_uff", "read_uff_sets"]

#: File suffix (lower case) -> format read by :func:`read_measurement`.
SUFFIXES = {
    ".csv": "csv", ".tsv": "csv", ".txt": "csv",
    ".tdms": "tdms",
    ".uff": "uff", ".unv": "uff",
    ".mat": "mat",
    ".h5": "hdf5", ".hdf5": "hdf5", ".hdf": "hdf5",
}

# UFF data-set 58 function types of a time response, an FRF and a coherence, and the abscissa
# spacing "even".
UFF_TIME_RESPONSE = 1
UFF_FRF = 4
UFF_COHERENCE = 6
UFF_EVEN = 1


@dataclass
class _Channels:
    """What a format reader found: channels by name, units, metadata and where each is."""

    kind: str  # "TDMS channels", for messages locating the channel list
    names: list[str] = field(default_factory=list)
    arrays: list[np.ndarray | None] = field(default_factory=list)  # None: not a channel
    problems: list[str | None] = field(default_factory=list)  # why a name is not a channel
    units: list[str | None] = field(default_factory=list)
    metadata: dict[str, object] = field(default_factory=dict)
    where: dict[str, str] = field(default_factory=dict)
    free: list[str] = field(default_factory=list)
    nonfinite: list[tuple[str, str, float]] = field(default_factory=list)  # NaN, inf keys

    def add(self, name: str, array: np.ndarray | None, unit: str | None = None,
            problem: str | None = None) -> None:
        self.names.append(name)
        self.arrays.append(array)
        self.units.append(unit or None)
        self.problems.append(problem)

    def meta(self, key: str, value: object, where: str) -> None:
        # Text keys (accel_unit, params_sha256) stay text, as read_log keeps them.
        raw = value
        value = _plain(value, text=key in TEXT_KEYS)
        if value is None:
            if _is_nonfinite(raw) and METADATA_KEY.match(key):  # stated, but not a number: refused
                self.nonfinite.append((key, where, float(np.asarray(raw).reshape(-1)[0])))
            return
        if not METADATA_KEY.match(key) or key in self.metadata:
            self.free.append(f"{key}: {value}")
            return
        self.metadata[key] = value
        self.where[key] = where


def _is_nonfinite(value: object) -> bool:
    """Whether ``value`` is one real number that is NaN or infinite."""
    try:
        array = np.asarray(value)
        return (array.size == 1 and array.dtype.kind == "f"
                and not bool(np.isfinite(array.reshape(-1)[0])))
    except (TypeError, ValueError):
        return False


def _plain(value: object, text: bool = False) -> object:
    """A metadata value as int, float or str (None for what cannot be one)."""
    if isinstance(value, bytes | np.bytes_):
        value = bytes(value).decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray):
        if value.size != 1:
            return None
        value = value.reshape(()).item()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, str):
        stripped = value.strip()
        if not stripped:
            return None
        # A string that states a number is that number, as in a CSV header.
        return stripped if text else parse_value(stripped)
    return str(value)


class _Collect(logging.Handler):
    """The warnings a library logs (npTDMS logs a truncated file and reads on)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def parsing(path: Path, what: str, logger: str | None = None) -> Iterator[None]:
    """Turn whatever a third-party parser raises on a corrupted file into one LogFormatError.

    npTDMS, pyuff, scipy.io and h5py raise many types (pyuff raises bare ``Exception``) on a
    truncated or foreign file, and some only warn and return part of the data: here a
    warning is an error too, so nothing is read from a file its library doubts; so is a
    warning of the library's ``logger``.

    Parameters
    ----------
    path : Path
        The file parsed, for the message.
    what : str
        Its format, for the message (``"TDMS"``, ``"UFF"``).
    logger : str, optional
        The name of the library's logger whose warnings count as errors too.

    Yields
    ------
    None

    Raises
    ------
    LogFormatError
        ``{path}: not a readable {what} file ({detail})``.

    Examples
    --------
    >>> with parsing(Path("hit.uff"), "UFF"):
    ...     raise Exception("bad header")
    Traceback (most recent call last):
    ...
    flexarm.errors.LogFormatError: hit.uff: not a readable UFF file (bad header)
    """
    collect = _Collect()
    log = logging.getLogger(logger) if logger else None
    if log is not None:
        log.addHandler(collect)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            yield
        if collect.messages:
            raise RuntimeError(collect.messages[0])
    except LogFormatError:
        raise
    except Exception as exc:  # any parser failure refuses the file
        detail = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise LogFormatError(f"{path}: not a readable {what} file ({detail})") from None
    finally:
        if log is not None:
            log.removeHandler(collect)


def open_record(path: str | Path) -> Path:
    """``path`` as a Path, noted as an input of this run, after checking it is a regular file
    (not a FIFO or a device, which are refused before they are opened).

    Parameters
    ----------
    path : str or Path
        The record's file.

    Returns
    -------
    Path
        ``path``, checked.

    Raises
    ------
    LogFormatError
        No such file, or not a regular file.

    Examples
    --------
    >>> open_record("no/such/record.tdms")
    Traceback (most recent call last):
    ...
    flexarm.errors.LogFormatError: no/such/record.tdms: no such file
    """
    path = Path(path)
    note_input(path)
    check_input_file(path)
    if not path.is_file():
        raise LogFormatError(f"{path}: {'not a regular file' if path.exists() else 'no such file'}")
    return path


def _rate_from_increment(found: _Channels, path: Path, increments: dict[str, float],
                         what: str, tolerance: float) -> None:
    """Put the sample rate 1/increment of the channels into the metadata (checked against a
    rate the file states elsewhere)."""
    if not increments:
        return
    (first, step), *rest = increments.items()
    for name, other in rest:
        if not math.isclose(other, step, rel_tol=tolerance):
            raise LogFormatError(f"{path}: channel {show(first)} has {what} {step:.9g} s, "
                                 f"channel {show(name)} {other:.9g} s: one record has "
                                 "one sample rate")
    if not (math.isfinite(step) and step > 0):
        raise LogFormatError(f"{path}: channel {show(first)}: {what} {step!r} is not a "
                             "positive time step")
    rate = 1.0 / step
    origin = f"{what} of channel {show(first)}, read as"
    stated = found.metadata.get("sample_rate_hz")
    if isinstance(stated, int | float) and not math.isclose(stated, rate, rel_tol=tolerance):
        raise LogFormatError(f"{path}: sample rate stated differently: "
                             f"{found.where['sample_rate_hz']} sample_rate_hz {stated:.9g} Hz, "
                             f"{what} of channel {show(first)} {step:.9g} s "
                             f"({rate:.9g} Hz)")
    if "sample_rate_hz" not in found.metadata:
        found.metadata["sample_rate_hz"] = rate
        found.where["sample_rate_hz"] = origin


def _build(path: Path, found: _Channels, *, columns: Mapping[str, str] | None,
           ignore_columns: str | Sequence[str], accel_unit: str | None,
           time_unit: str | None, sample_rate_hz: float | None, time_tolerance: float,
           gap_factor: float, min_samples: int, channels: Sequence[str] | None = None) -> Log:
    """The channels through :func:`flexarm.identify.records.read_log`'s own checks."""
    ignore = (ignore_columns,) if isinstance(ignore_columns, str) else tuple(ignore_columns)
    for key, where, value in found.nonfinite:
        raise LogFormatError(f"{path}: {where} {key} = {value!r}: not a finite number (a "
                             "value that is not known is left out, not written as NaN)")
    check_metadata(path, found.metadata, found.where)
    if not found.names:
        raise LogFormatError(f"{path}: {found.kind}: none found")
    if len(found.names) > MAX_COLUMNS:
        raise LogFormatError(f"{path}: {len(found.names)} {found.kind}; a log has at most "
                             f"{MAX_COLUMNS}")
    unit_names = []
    for name, unit in zip(found.names, found.units):
        has_bracket = split_name(name)[1] is not None
        unit_names.append(f"{name} ({unit})" if unit and not has_bracket else name)

    def read_values(used: list[int]) -> np.ndarray:
        arrays = []
        for i in used:
            if found.arrays[i] is None:
                raise LogFormatError(f"{path}: {found.kind}: {show(found.names[i])} "
                                     f"{found.problems[i] or 'is not a channel'}")
            arrays.append(found.arrays[i])
        sizes = {a.size for a in arrays}
        if len(sizes) > 1:
            raise LogFormatError(
                f"{path}: channels have different lengths: "
                + ", ".join(f"{show(found.names[i])} {a.size}"
                            for i, a in zip(used, arrays)))
        return np.column_stack(arrays) if arrays else np.empty((0, 0))

    has_rows = all(a is None or a.size > 0 for a in found.arrays)
    return build_log(
        path, list(found.names), read_values, has_rows=has_rows, columns=columns,
        ignore=ignore, metadata=found.metadata, meta_where=found.where, free=tuple(found.free),
        accel_unit=accel_unit, time_unit=time_unit, sample_rate_hz=sample_rate_hz,
        time_tolerance=time_tolerance, gap_factor=gap_factor, min_samples=min_samples,
        header_where=found.kind, row="sample", first_row=1, unit_names=unit_names,
        channels=channels)


def _vector(value: np.ndarray) -> tuple[np.ndarray | None, str | None]:
    """(float64 samples, None) of a numeric array with one non-singleton axis, or (None, why)."""
    if value.dtype.kind not in "biuf":
        return None, f"is of type {value.dtype}, not real numbers"
    if sum(1 for n in value.shape if n != 1) > 1:
        shape = "x".join(str(n) for n in value.shape)
        return None, f"is a {shape} array; a channel is one-dimensional"
    return np.asarray(value, dtype=np.float64).ravel(), None


# --- TDMS -----------------------------------------------------------------------------------

def _tdms_channels(path: Path, tolerance: float) -> _Channels:
    from nptdms import TdmsFile

    # Read from an open file: given a path, npTDMS takes the metadata from NAME.tdms_index
    # when one lies beside the file, even one left by another recording (its sample rate
    # and properties then describe that recording). The file itself is the truth.
    with parsing(path, "TDMS", logger="nptdms"), open(path, "rb") as handle:
        tdms = TdmsFile.read(handle)
        groups = tdms.groups()
        found = _Channels("TDMS channels")
        for key, value in tdms.properties.items():
            found.meta(str(key), value, "file property")
        increments = {}
        for group in groups:
            for channel in group.channels():
                name = channel.name if len(groups) == 1 else f"{group.name}/{channel.name}"
                data = channel[:]
                array, problem = _vector(np.asarray(data))
                found.add(name, array, channel.properties.get("unit_string"), problem)
                if "wf_increment" in channel.properties:
                    increments[name] = float(channel.properties["wf_increment"])
    _rate_from_increment(found, path, increments, "wf_increment", tolerance)
    return found


# --- UFF 58 ---------------------------------------------------------------------------------

def read_uff_sets(path: Path) -> list[dict]:
    """The data-sets of a Universal File, as pyuff reads them (a dict each).

    Parameters
    ----------
    path : Path
        The ``.uff``/``.unv`` file.

    Returns
    -------
    list of dict
        Every data-set of the file, in its order.

    Raises
    ------
    LogFormatError
        One line naming the file: cut short (not ending with a data-set delimiter), or not
        readable by pyuff (or pyuff warns).

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "cut.uff"
    >>> _ = path.write_text("    -1\\n    58\\n")
    >>> read_uff_sets(path)
    Traceback (most recent call last):
    ...
    flexarm.errors.LogFormatError: ...cut.uff: not a readable UFF file (it does not end with ...
    """
    import pyuff

    with open(path, "rb") as handle:
        handle.seek(max(0, path.stat().st_size - 16))
        end = handle.read().rstrip()
    # Every data-set, 58b too, ends with a line "    -1": a file cut short does not.
    if not re.search(rb"(^|\s)-1$", end):
        raise LogFormatError(f"{path}: not a readable UFF file (it does not end with a "
                             "data-set delimiter '-1': truncated?)")
    with parsing(path, "UFF"):
        uff = pyuff.UFF(str(path))
        sets = uff.read_sets() if list(uff.get_set_types()) else []
    return [sets] if isinstance(sets, dict) else list(sets)


def _uff_channels(path: Path, tolerance: float) -> _Channels:
    sets = read_uff_sets(path)
    if not sets:
        raise LogFormatError(f"{path}: not a readable UFF file (no data-set found)")
    found = _Channels("UFF data-sets")
    increments = {}
    for number, dataset in enumerate(sets, start=1):
        if dataset.get("type") != 58:
            continue  # header (151), units (164), geometry: no samples
        name = str(dataset.get("id1", "")).strip()
        func_type = dataset.get("func_type")
        if func_type != UFF_TIME_RESPONSE:
            what = (" (an FRF: read the file with flexarm.identify.records.read_frf; "
                    "flexarm identify reads a file of FRFs as FRFs)"
                    if func_type == UFF_FRF else "")
            raise LogFormatError(f"{path}: data-set {number} {show(name)} has function "
                                 f"type {func_type}{what}, not a time response "
                                 f"({UFF_TIME_RESPONSE})")
        if dataset.get("abscissa_spacing") != UFF_EVEN:
            raise LogFormatError(f"{path}: data-set {number} {show(name)}: uneven "
                                 "abscissa; a record is uniformly sampled")
        array, problem = _vector(np.asarray(dataset["data"]))
        declared = dataset.get("num_pts")
        if array is not None and declared != array.size:
            raise LogFormatError(f"{path}: data-set {number} {show(name)} has "
                                 f"{array.size} values, its header declares {declared} "
                                 "(truncated?)")
        found.add(name, array, str(dataset.get("ordinate_axis_units_lab", "")).strip(), problem)
        increments[name] = float(dataset["abscissa_inc"])
    if not found.names:
        raise LogFormatError(f"{path}: no data-set 58 (a measured function) in the file")
    _rate_from_increment(found, path, increments, "abscissa increment", tolerance)
    return found


# --- MATLAB ---------------------------------------------------------------------------------

def _mat_channels(path: Path) -> _Channels:
    import scipy.io

    with open(path, "rb") as handle:
        header = handle.read(128)
    # Bytes 124-125 are the version: 0x0200 (in either byte order) for 7.3, HDF5 inside.
    if len(header) == 128 and header[124:126] in (b"\x00\x02", b"\x02\x00"):
        return _mat73_channels(path)
    with parsing(path, "MAT"):
        variables = scipy.io.loadmat(path, squeeze_me=False, chars_as_strings=True)
    found = _Channels("MAT variables")
    for name, value in variables.items():
        if name.startswith("__"):
            continue  # __header__, __version__, __globals__
        _mat_variable(found, name, np.asarray(value), "variable")
    return found


def _mat_variable(found: _Channels, name: str, value: np.ndarray, where: str) -> None:
    if value.dtype.kind == "U":
        found.meta(name, "".join(value.ravel().tolist()), where)
    elif value.dtype.kind in "biuf" and value.size == 1:
        found.meta(name, value, where)
    else:
        array, problem = _vector(value)
        found.add(name, array, None, problem)


def _mat73_channels(path: Path) -> _Channels:
    """A version 7.3 MAT-file: HDF5 with a 512-byte MATLAB header; each root dataset a
    variable, its ``MATLAB_class`` attribute its class (``char`` is UTF-16 code units)."""
    import h5py

    found = _Channels("MAT variables")
    with parsing(path, "MAT (v7.3, HDF5)"), h5py.File(path, "r") as handle:
        for name, item in handle.items():
            if name.startswith("#"):
                continue  # "#refs#", "#subsystem#": MATLAB's own
            if not isinstance(item, h5py.Dataset):
                found.add(name, None, None, "is a struct or group, not a vector")
                continue
            matlab_class = _plain(item.attrs.get("MATLAB_class", b""))
            value = np.asarray(item[()])
            if matlab_class == "char":
                text = "".join(chr(c) for c in value.ravel().tolist())
                found.meta(name, text, "variable")
            else:
                _mat_variable(found, name, value, "variable")
    return found


# --- HDF5 -----------------------------------------------------------------------------------

def _hdf5_channels(path: Path) -> _Channels:
    import h5py

    found = _Channels("HDF5 datasets")
    with parsing(path, "HDF5"), h5py.File(path, "r") as handle:
        for key, value in handle.attrs.items():
            found.meta(key, value, "root attribute")
        datasets: list[tuple[str, h5py.Dataset]] = []
        handle.visititems(lambda name, item: datasets.append((name, item))
                          if isinstance(item, h5py.Dataset) else None)
        for name, item in datasets:
            value = np.asarray(item[()])
            if value.dtype.kind in "SUO" or (value.dtype.kind in "biuf" and value.size == 1):
                found.meta(name, value, "dataset")
                continue
            unit = item.attrs.get("unit", item.attrs.get("units"))
            array, problem = _vector(value)
            found.add(name, array, None if unit is None else str(_plain(unit)), problem)
    return found


# --- public readers -------------------------------------------------------------------------

def _read(path: str | Path, channels: Callable[[Path, float], _Channels],
          columns: Mapping[str, str] | None, ignore_columns: str | Sequence[str],
          accel_unit: str | None, time_unit: str | None, sample_rate_hz: float | None,
          time_tolerance: float, gap_factor: float, min_samples: int,
          output_channels: Sequence[str] | None = None) -> Log:
    """What every reader does: open, check the options, read the channels (``channels(path,
    time_tolerance)``) and build the Log; the arguments in the order of the readers'."""
    path = open_record(path)
    check_options(path, None, None, accel_unit, time_unit, sample_rate_hz,
                        time_tolerance, gap_factor, min_samples)
    log = _build(path, channels(path, time_tolerance), columns=columns,
                 ignore_columns=ignore_columns, accel_unit=accel_unit, time_unit=time_unit,
                 sample_rate_hz=sample_rate_hz, time_tolerance=time_tolerance,
                 gap_factor=gap_factor, min_samples=min_samples, channels=output_channels)
    index = Path(f"{path}_index")
    if path.suffix.lower() == ".tdms" and index.exists():
        log = dataclasses.replace(log, notes=(*log.notes, (
            f"{index.name} beside the file was not used: the channels and properties are "
            "read from the TDMS file itself (an index may be left by another recording)")))
    return log


def read_tdms(path: str | Path, *, columns: Mapping[str, str] | None = None,
              ignore_columns: str | Sequence[str] = (), accel_unit: str | None = None,
              time_unit: str | None = None, sample_rate_hz: float | None = None,
              time_tolerance: float = 1e-3, gap_factor: float = 1.5,
              min_samples: int = 8, channels: Sequence[str] | None = None) -> Log:
    """Read an NI TDMS file (npTDMS) into a :class:`~flexarm.identify.records.Log`.

    Parameters
    ----------
    path : str or Path
        The ``.tdms`` file.
    columns, ignore_columns, accel_unit, time_unit, sample_rate_hz : optional
        As in :func:`flexarm.identify.records.read_log`, with TDMS channel names (``group/channel``
        when the file has several groups) for column names.
    time_tolerance, gap_factor, min_samples, channels : optional
        As in :func:`flexarm.identify.records.read_log`.

    Returns
    -------
    Log
        Its sample rate from the channels' ``wf_increment`` [s] (which must agree with each
        other and with a ``sample_rate_hz`` file property) or a time channel.

    Raises
    ------
    LogFormatError
        One line naming the file: not TDMS, truncated, a channel missing or refused by the
        checks of :func:`flexarm.identify.records.read_log`.

    Examples
    --------
    >>> import tempfile
    >>> from nptdms import ChannelObject, TdmsWriter
    >>> path = Path(tempfile.mkdtemp()) / "hit.tdms"
    >>> t = np.arange(64) / 1000.0
    >>> channels = [("force", np.exp(-t / 0.005), "N"), ("accel", np.sin(300 * t), "g")]
    >>> with TdmsWriter(path) as writer:
    ...     writer.write_segment([ChannelObject("test", name, data, properties={
    ...         "unit_string": unit, "wf_increment": 1e-3}) for name, data, unit in channels])
    >>> log = read_tdms(path, columns={"voltage_v": "force", "tip_accel_m_s2": "accel"})
    >>> log.sample_rate_hz, log.accel_unit
    (1000.0, 'g')
    """
    return _read(path, _tdms_channels, columns, ignore_columns, accel_unit, time_unit,
                 sample_rate_hz, time_tolerance, gap_factor, min_samples, channels)


def read_uff(path: str | Path, *, columns: Mapping[str, str] | None = None,
             ignore_columns: str | Sequence[str] = (), accel_unit: str | None = None,
             time_unit: str | None = None, sample_rate_hz: float | None = None,
             time_tolerance: float = 1e-3, gap_factor: float = 1.5,
             min_samples: int = 8, channels: Sequence[str] | None = None) -> Log:
    """Read the time-response data-sets 58/58b of a Universal File (pyuff) into a Log.

    Parameters
    ----------
    path : str or Path
        The ``.uff`` or ``.unv`` file.
    columns, ignore_columns, accel_unit, time_unit, sample_rate_hz : optional
        As in :func:`flexarm.identify.records.read_log`, with each data-set's ``id1`` line as its
    name. time_tolerance, gap_factor, min_samples, channels : optional
        As in :func:`flexarm.identify.records.read_log`.

    Returns
    -------
    Log
        Its sample rate from the data-sets' abscissa increment [s] (equal in all of them).

    Raises
    ------
    LogFormatError
        One line naming the file: not UFF, truncated, a data-set 58 that is not a time
        response (function type 1) or not evenly sampled, a channel missing or refused by the
        checks of :func:`flexarm.identify.records.read_log`.

    Examples
    --------
    >>> import tempfile
    >>> import pyuff
    >>> path = Path(tempfile.mkdtemp()) / "hit.uff"
    >>> t = np.arange(64) / 1000.0
    >>> sets = [pyuff.prepare_58(
    ...     binary=1, id1=name, func_type=1, rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1,
    ...     ord_data_type=4, num_pts=64, abscissa_spacing=1, abscissa_min=0.0,
    ...     abscissa_inc=1e-3, abscissa_spec_data_type=17, ordinate_spec_data_type=0,
    ...     ordinate_axis_units_lab=unit, orddenom_spec_data_type=0, data=data, x=t)
    ...     for name, data, unit in [("force", np.exp(-t / 0.005), "N"),
    ...                              ("accel", np.sin(300 * t), "m/s^2")]]
    >>> pyuff.UFF(str(path)).write_sets(sets, mode="add")
    >>> log = read_uff(path, columns={"voltage_v": "force", "tip_accel_m_s2": "accel"})
    >>> log.n_samples, log.input_name
    (64, 'force')
    """
    return _read(path, _uff_channels, columns, ignore_columns, accel_unit, time_unit,
                 sample_rate_hz, time_tolerance, gap_factor, min_samples, channels)


def read_mat(path: str | Path, *, columns: Mapping[str, str] | None = None,
             ignore_columns: str | Sequence[str] = (), accel_unit: str | None = None,
             time_unit: str | None = None, sample_rate_hz: float | None = None,
             time_tolerance: float = 1e-3, gap_factor: float = 1.5,
             min_samples: int = 8, channels: Sequence[str] | None = None) -> Log:
    """Read a MATLAB .mat file (scipy.io; version 7.3 with h5py) into a Log.

    Parameters
    ----------
    path : str or Path
        The ``.mat`` file. Vector variables are channels; scalar and text variables are the
        metadata (``sample_rate_hz``, ``elbow_angle_deg``, ``accel_unit``).
    columns, ignore_columns, accel_unit, time_unit, sample_rate_hz : optional
        As in :func:`flexarm.identify.records.read_log`, with variable names for column names.
    time_tolerance, gap_factor, min_samples, channels : optional
        As in :func:`flexarm.identify.records.read_log`.

    Returns
    -------
    Log

    Raises
    ------
    LogFormatError
        One line naming the file: not a MAT-file, truncated, a matrix or struct where a
        channel is wanted, a channel missing or refused by the checks of
        :func:`flexarm.identify.records.read_log`.

    Examples
    --------
    >>> import tempfile
    >>> import scipy.io
    >>> path = Path(tempfile.mkdtemp()) / "hit.mat"
    >>> t = np.arange(64) / 1000.0
    >>> scipy.io.savemat(path, {"force": np.exp(-t / 0.005), "accel": np.sin(300 * t),
    ...                         "sample_rate_hz": 1000.0, "elbow_angle_deg": 30.0})
    >>> log = read_mat(path, columns={"voltage_v": "force", "tip_accel_m_s2": "accel"})
    >>> log.sample_rate_hz, log.theta2_deg
    (1000.0, 30.0)
    """
    return _read(path, lambda file, _: _mat_channels(file), columns, ignore_columns, accel_unit,
                 time_unit, sample_rate_hz, time_tolerance, gap_factor, min_samples, channels)


def read_hdf5(path: str | Path, *, columns: Mapping[str, str] | None = None,
              ignore_columns: str | Sequence[str] = (), accel_unit: str | None = None,
              time_unit: str | None = None, sample_rate_hz: float | None = None,
              time_tolerance: float = 1e-3, gap_factor: float = 1.5,
              min_samples: int = 8, channels: Sequence[str] | None = None) -> Log:
    """Read an HDF5 file (h5py) into a Log: datasets by path, attributes as metadata.

    Parameters
    ----------
    path : str or Path
        The ``.h5``/``.hdf5`` file. One-dimensional numeric datasets are channels, named by
        their path without the leading ``/`` (``sensors/tip``), their unit the ``unit`` or
        ``units`` attribute; the root's attributes and scalar or text datasets are metadata.
    columns, ignore_columns, accel_unit, time_unit, sample_rate_hz : optional
        As in :func:`flexarm.identify.records.read_log`, with dataset paths for column names.
    time_tolerance, gap_factor, min_samples, channels : optional
        As in :func:`flexarm.identify.records.read_log`.

    Returns
    -------
    Log

    Raises
    ------
    LogFormatError
        One line naming the file: not HDF5, truncated, a channel missing or refused by the
        checks of :func:`flexarm.identify.records.read_log`.

    Examples
    --------
    >>> import tempfile
    >>> import h5py
    >>> path = Path(tempfile.mkdtemp()) / "hit.h5"
    >>> t = np.arange(64) / 1000.0
    >>> with h5py.File(path, "w") as handle:
    ...     handle.attrs["sample_rate_hz"] = 1000.0
    ...     handle.create_dataset("hammer/force", data=np.exp(-t / 0.005)).attrs["unit"] = "N"
    ...     handle.create_dataset("sensors/tip", data=np.sin(300 * t)).attrs["unit"] = "g"
    >>> log = read_hdf5(path, columns={"voltage_v": "hammer/force",
    ...                                "tip_accel_m_s2": "sensors/tip"})
    >>> float(log.tip_accel_m_s2.max()) == float(np.sin(300 * t).max()) * 9.80665
    True
    """
    return _read(path, lambda file, _: _hdf5_channels(file), columns, ignore_columns, accel_unit,
                 time_unit, sample_rate_hz, time_tolerance, gap_factor, min_samples, channels)


_READERS = {"tdms": read_tdms, "uff": read_uff, "mat": read_mat, "hdf5": read_hdf5}


def read_measurement(path: str | Path, *, columns: Mapping[str, str] | None = None,
                     ignore_columns: str | Sequence[str] = (), separator: str | None = None,
                     decimal: str | None = None, accel_unit: str | None = None,
                     time_unit: str | None = None, sample_rate_hz: float | None = None,
                     time_tolerance: float = 1e-3, gap_factor: float = 1.5,
                     min_samples: int = 8, channels: Sequence[str] | None = None) -> Log:
    """Read a measurement file of any supported format, chosen by its suffix.

    Parameters
    ----------
    path : str or Path
        ``.csv``, ``.tsv``, ``.txt`` (:func:`flexarm.identify.records.read_log`), ``.tdms``
        (:func:`read_tdms`), ``.uff``, ``.unv`` (:func:`read_uff`), ``.mat``
        (:func:`read_mat`), ``.h5``, ``.hdf5``, ``.hdf`` (:func:`read_hdf5`); case is ignored.
    separator, decimal : str, optional
        CSV only (see :func:`flexarm.identify.records.read_log`); refused for the other formats.
    columns, ignore_columns, accel_unit, time_unit, sample_rate_hz : optional
        As in :func:`flexarm.identify.records.read_log`.
    time_tolerance, gap_factor, min_samples, channels : optional
        As in :func:`flexarm.identify.records.read_log`.

    Returns
    -------
    Log

    Raises
    ------
    LogFormatError
        One line naming the file: an unknown suffix, or whatever its reader refuses.

    Examples
    --------
    >>> import tempfile
    >>> from flexarm.identify.records import write_log
    >>> path = Path(tempfile.mkdtemp()) / "hit.csv"
    >>> t = np.arange(64) / 1000.0
    >>> _ = write_log(path, t, np.exp(-t / 0.005), np.sin(300 * t))
    >>> read_measurement(path).sample_rate_hz
    1000.0
    >>> read_measurement("record.xyz")
    Traceback (most recent call last):
    ...
    flexarm.errors.LogFormatError: record.xyz: unknown measurement format '.xyz' (known: ...)
    """
    path = Path(path)
    kind = SUFFIXES.get(path.suffix.lower())
    if kind is None:
        raise LogFormatError(f"{path}: unknown measurement format {path.suffix!r} (known: "
                             f"{', '.join(SUFFIXES)})")
    common = dict(columns=columns, ignore_columns=ignore_columns, accel_unit=accel_unit,
                  time_unit=time_unit, sample_rate_hz=sample_rate_hz,
                  time_tolerance=time_tolerance, gap_factor=gap_factor, min_samples=min_samples,
                  channels=channels)
    if kind == "csv":
        return read_log(path, separator=separator, decimal=decimal, **common)
    for name, value in (("separator", separator), ("decimal", decimal)):
        if value is not None:
            raise LogFormatError(f"{path}: {name} applies to CSV logs only, not to a "
                                 f"{path.suffix} file")
    return _READERS[kind](path, **common)
