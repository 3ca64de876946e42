"""flexarm: exact configuration-dependent modes, servo-in-the-loop simulation and
identification of a two-link flexible manipulator (Milford & Asokanthan, JSV 1999).

The names a user needs are here, imported on first use (PEP 562), so ``import flexarm`` stays
cheap and does not import python-control, pandas or matplotlib:

>>> import flexarm
>>> params = flexarm.default_parameters()
>>> result = flexarm.eigenfrequencies(params, theta2=0.0, n_modes=2)
>>> result.frequency_hz.shape
(1, 2)

Two names are both a subpackage and its entry point: ``flexarm.identify`` is the
identification package and, called, its arrays-in :func:`flexarm.identify.identify`;
``flexarm.calibrate`` likewise calls :func:`flexarm.calibrate.calibrate`
(:func:`flexarm._lazy.callable_module`).

See ``docs/api.md`` for each concept and the module that is its single home.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from flexarm._lazy import lazy_exports
from flexarm._version import __version__ as __version__

#: Public name -> the module that defines it (its single home).
_HOMES = {
    # parameters
    "ArmParameters": "flexarm.parameters",
    "default_parameters": "flexarm.parameters",
    "load_parameters": "flexarm.parameters",
    # exact modes
    "eigenfrequencies": "flexarm.modes",
    "system_modes": "flexarm.modes",
    # closed loop
    "closed_loop": "flexarm.statespace",
    "closed_loop_poles": "flexarm.statespace",
    # virtual experiment, logs, identification, comparison, studies
    "simulate_experiment": "flexarm.simulate",
    "read_log": "flexarm.identify.records",
    "read_measurement": "flexarm.identify.records",
    "frf_estimate": "flexarm.identify",
    "identify": "flexarm.identify",  # the package, callable as its arrays-in function
    "identify_log": "flexarm.identify",
    "lscf": "flexarm.identify.lscf",
    "compare_identification": "flexarm.compare",
    "calibrate": "flexarm.calibrate",  # the module, callable as its function
    "reproduce": "flexarm.experiments.reproduce",
    # vibration suppression
    "scheduled_shaper": "flexarm.shaping",
    "simulate_move": "flexarm.move",
    # errors
    "FlexarmError": "flexarm.errors",
    "IdentificationError": "flexarm.errors",
    "LogFormatError": "flexarm.errors",
    "ModelError": "flexarm.errors",
    "OutputError": "flexarm.errors",
    "ParameterError": "flexarm.errors",
    "SolverError": "flexarm.errors",
}

__all__ = [
    "ArmParameters",
    "FlexarmError",
    "IdentificationError",
    "LogFormatError",
    "ModelError",
    "OutputError",
    "ParameterError",
    "SolverError",
    "calibrate",
    "closed_loop",
    "closed_loop_poles",
    "compare_identification",
    "default_parameters",
    "eigenfrequencies",
    "frf_estimate",
    "identify",
    "identify_log",
    "load_parameters",
    "lscf",
    "read_log",
    "read_measurement",
    "reproduce",
    "scheduled_shaper",
    "simulate_experiment",
    "simulate_move",
    "system_modes",
]

if TYPE_CHECKING:  # for type checkers and IDEs; at run time the names come from __getattr__
    import flexarm.calibrate as calibrate
    import flexarm.identify as identify
    from flexarm.compare import compare_identification
    from flexarm.errors import (
        FlexarmError,
        IdentificationError,
        LogFormatError,
        ModelError,
        OutputError,
        ParameterError,
        SolverError,
    )
    from flexarm.experiments.reproduce import reproduce
    from flexarm.identify import frf_estimate, identify_log
    from flexarm.identify.lscf import lscf
    from flexarm.identify.records import read_log, read_measurement
    from flexarm.modes import eigenfrequencies, system_modes
    from flexarm.move import simulate_move
    from flexarm.parameters import ArmParameters, default_parameters, load_parameters
    from flexarm.shaping import scheduled_shaper
    from flexarm.simulate import simulate_experiment
    from flexarm.statespace import closed_loop, closed_loop_poles


#: Import a public name from its home module on first access (PEP 562).
__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
