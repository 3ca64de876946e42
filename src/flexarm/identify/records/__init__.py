"""Records of measurements and their files: the log schema, its CSV/TSV reader and writer, and
the readers of the other formats a lab's acquisition writes (TDMS, UFF 58, MATLAB .mat, HDF5)
and of files of measured FRFs.

Every reader gives a :class:`~flexarm.identify.records.logs.Log` (or, for a file of FRFs, an
:class:`~flexarm.identify.spectra.FRF`) whose channels carry their names, units and the
header's metadata; nothing here knows of the arm.
"""

from __future__ import annotations

from flexarm.identify.records.daq import (
    SUFFIXES,
    is_frf_file,
    read_frf,
    read_hdf5,
    read_mat,
    read_measurement,
    read_tdms,
    read_uff,
)
from flexarm.identify.records.logs import (
    COLUMNS,
    EXCITE,
    G_M_S2,
    SIGNAL_COLUMNS,
    TWO_INPUT_COLUMNS,
    Log,
    LogWriter,
    log_writer,
    read_log,
    write_log,
    write_log_frame,
)

__all__ = ["COLUMNS", "EXCITE", "G_M_S2", "SIGNAL_COLUMNS", "SUFFIXES", "TWO_INPUT_COLUMNS",
           "Log", "LogWriter", "is_frf_file", "log_writer", "read_frf", "read_hdf5", "read_log",
           "read_mat", "read_measurement", "read_tdms", "read_uff", "write_log",
           "write_log_frame"]
