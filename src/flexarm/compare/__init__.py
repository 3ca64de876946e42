"""The arm-specific layer above identification: what flexarm identifies from records set
beside what the arm model predicts at the same configuration.

* :mod:`~flexarm.compare.frequencies`: identified resonances against the model's clamped,
  spring-hinged and closed-loop frequencies (:func:`compare_identification`);
* :mod:`~flexarm.compare.matching`: the one home of mode matching, identified frequencies
  paired with model modes (:func:`match_modes`);
* :mod:`~flexarm.compare.shapes`: the closed loop's mode shapes at sensor positions
  (:func:`model_shapes_at`), to set beside the identified ones with
  :func:`flexarm.identify.shapes.mac`.

The identification package (:mod:`flexarm.identify`) knows nothing of the arm; everything
that needs the model to judge an identified mode lives here.
"""

from __future__ import annotations

from flexarm.compare.frequencies import (
    Comparison,
    LogModel,
    ModelFrequencies,
    compare_identification,
    model_frequencies,
)
from flexarm.compare.matching import MATCH_RULES, match_modes
from flexarm.compare.shapes import model_shapes_at

__all__ = [
    "MATCH_RULES",
    "Comparison",
    "LogModel",
    "ModelFrequencies",
    "compare_identification",
    "match_modes",
    "model_frequencies",
    "model_shapes_at",
]
