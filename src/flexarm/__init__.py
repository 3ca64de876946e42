"""flexarm: exact configuration-dependent modes, servo-in-the-loop simulation and
identification of a two-link flexible manipulator (Milford & Asokanthan, JSV 1999)."""

from flexarm.errors import (
    FlexarmError,
    IdentificationError,
    LogFormatError,
    ModelError,
    ParameterError,
    SolverError,
)
from flexarm.parameters import ArmParameters, default_parameters, load_parameters

__version__ = "0.1.0"

__all__ = [
    "ArmParameters",
    "FlexarmError",
    "IdentificationError",
    "LogFormatError",
    "ModelError",
    "ParameterError",
    "SolverError",
    "default_parameters",
    "load_parameters",
]
