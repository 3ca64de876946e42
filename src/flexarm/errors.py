"""Exception types of flexarm.

Every refusal of bad input raises a subclass of :class:`FlexarmError` whose message is one
line naming the file (where there is one), the line, column or field, and what is wrong. The
command-line tool prints that line and exits with status 2.
"""


class FlexarmError(Exception):
    """Base class of every error that flexarm raises for bad input."""


class ParameterError(FlexarmError, ValueError):
    """A parameter set (a TOML file or keyword values) is missing, unknown or out of range."""


class SolverError(FlexarmError, RuntimeError):
    """The eigenvalue search could not meet its guarantee (should not happen; report it)."""


class LogFormatError(FlexarmError, ValueError):
    """A measurement or simulated log cannot be read as the log format of docs/log-format.md."""


class IdentificationError(FlexarmError, ValueError):
    """An identification request cannot be met by the data (too short, no peak, ...)."""


class ModelError(FlexarmError, ValueError):
    """A state-space model or simulation request is inconsistent (bad rate, gain, ...)."""


class OutputError(FlexarmError, OSError):
    """An output cannot be written where asked: it would replace an input, it is a device, a
    FIFO or a folder, or the operating system refused it (read-only, missing folder, disk
    full, over quota). Nothing is left half-written."""
