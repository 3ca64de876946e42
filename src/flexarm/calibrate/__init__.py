"""Calibration: physical parameters of the arm from identified frequencies across configurations.

Given natural frequencies identified at several elbow angles (and, optionally, several shoulder
servo gains), :func:`calibrate` estimates chosen parameters of the consistent model by weighted
nonlinear least squares on the exact model (or on the damped closed-loop poles when the gain is
known):

    minimise  chi^2(x) = sum_i ((f_model,i(p(x)) - f_i) / sigma_i)^2,    p_j = p_start,j exp(x_j)

The parameters are fitted as logarithms: they stay positive, and every column of the Jacobian
is a relative sensitivity, so the singular values of the weighted Jacobian compare parameters
of different units on one scale. docs/calibration.md explains the method, the mode matching,
the identifiability check and which parameters each mode is sensitive to.

Mode matching is part of the problem: each measured frequency carries a model mode number or
none; a missing mode is simply absent; a frequency that matches no model mode within
``k_sigma`` standard errors plus a relative window is *spurious*: rejected from the fit and
reported. The matching (:func:`flexarm.compare.match_modes`) is redone after every fit until
the accepted set no longer changes.

The names below are imported from their modules on first use. The package, one job per
module:

* :mod:`~flexarm.calibrate.names`: the calibratable parameters and their place in
  ArmParameters;
* :mod:`~flexarm.calibrate.model`: the choice of model, its frequencies at the table's
  configurations, their sensitivities;
* :mod:`~flexarm.calibrate.tables`: frequency tables (CSV, identifications, logs);
* :mod:`~flexarm.calibrate.identifiability`: which parameter combinations the data determine;
* :mod:`~flexarm.calibrate.fit`: the least-squares fit, the chi-square test, the widening of a
  rejected fit's intervals;
* :mod:`~flexarm.calibrate.diagnosis`: which parameter not freed explains the residuals;
* :mod:`~flexarm.calibrate.result`: :class:`CalibrationResult`;
* :mod:`~flexarm.calibrate.parameter_file`: the calibrated parameter file (TOML);
* :mod:`~flexarm.calibrate.figures`: the calibration and sensitivity figures.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", J. Sound Vib. 222(2), 191-207, 1999.
   https://doi.org/10.1006/jsvi.1998.2020
.. [2] Y. Bard, *Nonlinear Parameter Estimation*, Academic Press, 1974 (weighted least
   squares, linearised covariance, chi-square test of fit).
.. [3] M. I. Friswell and J. E. Mottershead, *Finite Element Model Updating in Structural
   Dynamics*, Kluwer, 1995 (sensitivity-based updating, mode pairing, ill-conditioning).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from flexarm._lazy import callable_module, lazy_exports

#: Public name -> the module of this package that defines it.
_HOMES = {
    "Diagnosis": "flexarm.calibrate.diagnosis",
    "SENSITIVITY_NAMES": "flexarm.calibrate.figures",
    "plot_calibration": "flexarm.calibrate.figures",
    "plot_sensitivity": "flexarm.calibrate.figures",
    "calibrate": "flexarm.calibrate.fit",
    "MODELS": "flexarm.calibrate.model",
    "choose_model": "flexarm.calibrate.model",
    "closed_loop_from_headers": "flexarm.calibrate.model",
    "model_frequencies_hz": "flexarm.calibrate.model",
    "sensitivity": "flexarm.calibrate.model",
    "DAMPING": "flexarm.calibrate.names",
    "DEFAULT_FREE": "flexarm.calibrate.names",
    "parameter_label": "flexarm.calibrate.names",
    "resolve_parameter": "flexarm.calibrate.names",
    "CalibrationResult": "flexarm.calibrate.result",
    "TABLE_COLUMNS": "flexarm.calibrate.tables",
    "frequency_table_from_identifications": "flexarm.calibrate.tables",
    "frequency_table_from_logs": "flexarm.calibrate.tables",
    "read_frequency_table": "flexarm.calibrate.tables",
}

__all__ = [
    "DAMPING",
    "DEFAULT_FREE",
    "MODELS",
    "SENSITIVITY_NAMES",
    "TABLE_COLUMNS",
    "CalibrationResult",
    "Diagnosis",
    "calibrate",
    "choose_model",
    "closed_loop_from_headers",
    "frequency_table_from_identifications",
    "frequency_table_from_logs",
    "model_frequencies_hz",
    "parameter_label",
    "plot_calibration",
    "plot_sensitivity",
    "read_frequency_table",
    "resolve_parameter",
    "sensitivity",
]

if TYPE_CHECKING:  # the names as static analysers see them
    from flexarm.calibrate.diagnosis import (
        Diagnosis,
    )
    from flexarm.calibrate.figures import (
        SENSITIVITY_NAMES,
        plot_calibration,
        plot_sensitivity,
    )
    from flexarm.calibrate.fit import (
        calibrate,
    )
    from flexarm.calibrate.model import (
        MODELS,
        choose_model,
        closed_loop_from_headers,
        model_frequencies_hz,
        sensitivity,
    )
    from flexarm.calibrate.names import (
        DAMPING,
        DEFAULT_FREE,
        parameter_label,
        resolve_parameter,
    )
    from flexarm.calibrate.result import (
        CalibrationResult,
    )
    from flexarm.calibrate.tables import (
        TABLE_COLUMNS,
        frequency_table_from_identifications,
        frequency_table_from_logs,
        read_frequency_table,
    )


# imported on first access (PEP 562): importing the light flexarm.calibrate.names (the
# command line does, for its defaults) loads no fit
__getattr__, __dir__ = lazy_exports(__name__, _HOMES)


callable_module(__name__, "calibrate")  # flexarm.calibrate(table, ...) on the front door
