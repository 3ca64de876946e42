"""flexarm.validation: one check per kind of argument, one error type per kind of mistake."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm import validation
from flexarm.errors import ParameterError


@pytest.mark.parametrize(("call", "expected"), [
    (lambda: validation.positive("x", 2), 2.0),
    (lambda: validation.positive("x", np.float32(0.5)), 0.5),
    (lambda: validation.positive("x", math.inf, allow_inf=True), math.inf),
    (lambda: validation.nonnegative("x", 0), 0.0),
    (lambda: validation.finite("x", -3.5), -3.5),
    (lambda: validation.within("x", 0.5, 0, 1), 0.5),
    (lambda: validation.count("n", np.int64(3)), 3),
], ids=["int", "float32", "inf-allowed", "zero", "negative-finite", "within", "numpy-int"])
def test_accepted_values_come_back_as_plain_numbers(call, expected):
    out = call()
    assert out == expected and type(out) in (float, int)


@pytest.mark.parametrize(("call", "pattern"), [
    (lambda: validation.positive("length", 0.0, "m"), r"^length = 0\.0: must be positive \[m\]$"),
    (lambda: validation.positive("length", math.inf), r"length = inf: must be finite"),
    (lambda: validation.positive("k", -math.inf, allow_inf=True),
     r"k = -inf: must be finite or \+inf"),
    (lambda: validation.nonnegative("c", -1.0, where="f"), r"^f: c = -1\.0: must not be negative$"),
    (lambda: validation.finite("t", math.nan), r"t = nan: must be finite"),
    (lambda: validation.number("x", True), r"x = True: not a number"),
    (lambda: validation.number("x", "1.0"), r"x = '1\.0': not a number"),
    (lambda: validation.number("x", 10**400), r"too large for a floating-point number"),
    (lambda: validation.number("x", [[[[[[1]]]]]]), r"x = \[\[\[\.\.\.\]\]\]: not a number"),
    (lambda: validation.within("x", 2.0, 0, 1), r"x = 2\.0: must lie in \[0, 1\]"),
    (lambda: validation.count("n_modes", 0), r"^n_modes = 0: must be a whole number >= 1$"),
    (lambda: validation.count("n_modes", 2.0), r"n_modes = 2\.0: must be a whole number"),
    (lambda: validation.count("n_modes", True), r"n_modes = True"),
    (lambda: validation.count("n", 9, hi=8), r"n = 9: must be a whole number <= 8"),
], ids=["zero", "inf", "minus-inf", "negative", "nan", "bool", "text", "huge-int",
        "nested", "outside", "count-0", "count-float", "count-bool", "count-high"])
def test_refusals_are_parameter_errors_naming_the_value(call, pattern):
    with pytest.raises(ParameterError, match=pattern):
        call()


def test_the_same_bad_n_modes_is_the_same_error_everywhere():
    """Issue 9: n_modes = 0 was a ParameterError in modes and a ModelError in statespace."""
    from flexarm import default_parameters, fem, modes, statespace

    p = default_parameters()
    calls = [lambda: modes.eigenfrequencies(p, 0.0, 0), lambda: modes.system_modes(p, 0.0, 0),
             lambda: fem.fe_modes(p, 0.0, 0), lambda: statespace.closed_loop(p, 0.0, 8.7,
                                                                             n_modes=0)]
    for call in calls:
        with pytest.raises(ParameterError, match=r"n_modes = 0: must be a whole number >= 1"):
            call()
