"""Records of measurements and their files: the log schema, its CSV/TSV reader and writer, and
the readers of the other formats a lab's acquisition writes (TDMS, UFF 58, MATLAB .mat, HDF5)
and of files of measured FRFs.

Every reader gives a :class:`Log` (or, for a file of FRFs, an
:class:`~flexarm.identify.spectra.FRF`) whose channels carry their names, units and the
header's metadata; nothing here knows of the arm. Import the names from here; the modules
inside are, bottom up:

- ``log``: the :class:`Log` type and the schema (:data:`COLUMNS`, :data:`INPUTS`, bounds);
- ``units``: unit spellings, factors to SI, sensor sensitivities;
- ``messages``: how messages quote names;
- ``header``: the ``# key: value`` lines, written, parsed and checked;
- ``columns``: what a column name says (aliases, stated units) and the column assignment;
- ``assemble``: named channels to a checked :class:`Log`, shared by every reader;
- ``text``: the CSV/TSV reader :func:`read_log` and its dialects;
- ``writer``: :func:`write_log`, :func:`write_log_frame`, :func:`log_writer`;
- ``daq``: TDMS, UFF 58 time data, .mat, HDF5 and :func:`read_measurement`;
- ``frffile``: files of measured FRFs, :func:`read_frf` and :func:`is_frf_file`.
"""

from __future__ import annotations

from flexarm.identify.records.assemble import check_values
from flexarm.identify.records.columns import stated_unit
from flexarm.identify.records.daq import (
    SUFFIXES,
    read_hdf5,
    read_mat,
    read_measurement,
    read_tdms,
    read_uff,
)
from flexarm.identify.records.frffile import FRF_CSV_COLUMNS, is_frf_file, read_frf
from flexarm.identify.records.header import channel_names, parse_position
from flexarm.identify.records.log import (
    COLUMNS,
    EXCITE,
    FORCE_COLUMNS,
    INPUTS,
    MAX_ABS_VALUE,
    MAX_COLUMNS,
    MIN_SIGNAL_PEAK,
    SAMPLE_RATE_BOUNDS_HZ,
    SIGNAL_COLUMNS,
    TWO_INPUT_COLUMNS,
    Log,
)
from flexarm.identify.records.text import read_log
from flexarm.identify.records.units import (
    ACCEL_UNITS,
    G_M_S2,
    TIME_UNITS,
    parse_sensitivity,
    unit_key,
)
from flexarm.identify.records.writer import LogWriter, log_writer, write_log, write_log_frame

__all__ = ["ACCEL_UNITS", "COLUMNS", "EXCITE", "FORCE_COLUMNS", "FRF_CSV_COLUMNS", "G_M_S2",
           "INPUTS", "MAX_ABS_VALUE",
           "MAX_COLUMNS", "MIN_SIGNAL_PEAK", "SAMPLE_RATE_BOUNDS_HZ", "SIGNAL_COLUMNS",
           "SUFFIXES", "TIME_UNITS", "TWO_INPUT_COLUMNS", "Log", "LogWriter", "channel_names",
           "check_values", "is_frf_file", "log_writer", "parse_position", "parse_sensitivity",
           "read_frf", "read_hdf5", "read_log", "read_mat", "read_measurement", "read_tdms",
           "read_uff", "stated_unit", "unit_key", "write_log", "write_log_frame"]
