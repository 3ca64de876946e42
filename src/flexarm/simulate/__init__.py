"""The virtual experiment of the paper's section 4.2: noise into the servo, tip acceleration out.

One module per job:

* :mod:`~flexarm.simulate.experiment`: :func:`simulate_experiment` (the request checked, the
  model built, the record run chunk by chunk) and its :data:`DEFAULTS`;
* :mod:`~flexarm.simulate.engine`: the LTI engine, exact zero-order-hold discretisation
  (:func:`zoh_discretise`) and the blocked :class:`DiscreteSimulator`;
* :mod:`~flexarm.simulate.daq`: the DAQ emulation (anti-alias lowpass, decimation, sensor
  noise, quantisation);
* :mod:`~flexarm.simulate.budget`: the disk and memory budget of a record
  (:func:`estimate_log_bytes`, :func:`check_log_fits`);
* :mod:`~flexarm.simulate.header`: the log's header (the model, the DAQ, the seed);
* :mod:`~flexarm.simulate.result`: the :class:`Experiment` it returns, in memory or written.
"""

from __future__ import annotations

from flexarm.simulate.budget import check_log_fits, estimate_log_bytes
from flexarm.simulate.engine import DiscreteSimulator, zoh_discretise
from flexarm.simulate.experiment import DEFAULTS, simulate_experiment
from flexarm.simulate.result import Experiment

__all__ = [
    "DEFAULTS",
    "DiscreteSimulator",
    "Experiment",
    "check_log_fits",
    "estimate_log_bytes",
    "simulate_experiment",
    "zoh_discretise",
]
