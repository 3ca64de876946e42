"""The plot convention of docs/api.md: ``plot(ax=None) -> Axes``, on a figure of its own (no
pyplot state) or on the axes given, for the identified mode shapes and the model's frequency
response (a Bode plot: magnitude on the axes returned, the phase below it)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from flexarm import closed_loop, default_parameters
from flexarm.identify.shapes import ModeShapes
from flexarm.response import model_frf


def _no_pyplot_figure():
    import sys

    pyplot = sys.modules.get("matplotlib.pyplot")
    return pyplot is None or not pyplot.get_fignums()


def test_mode_shapes_plot_draws_each_mode_over_the_sensors():
    shapes = ModeShapes(np.array([1.0, 3.0]), np.array([0.01, 0.02]),
                        np.array([-0.06 + 6.28j, -0.4 + 18.8j]),
                        np.array([[0.6, 0.8], [0.8, -0.6]]))
    ax = shapes.plot()
    assert isinstance(ax, Axes) and _no_pyplot_figure()
    lines = [line for line in ax.get_lines() if not line.get_label().startswith("_")]
    assert [line.get_label() for line in lines] == ["mode 1, 1 Hz", "mode 2, 3 Hz"]
    np.testing.assert_array_equal(lines[1].get_ydata(), [0.8, -0.6])   # the real parts
    given = Figure().subplots()
    assert shapes.plot(given) is given


def test_frequency_response_plot_returns_the_magnitude_axes():
    response = model_frf(closed_loop(default_parameters(), 0.5, kp=8.7, n_modes=3),
                         np.linspace(0.05, 10.0, 200))
    ax = response.plot(label="tip")
    assert isinstance(ax, Axes) and _no_pyplot_figure()
    magnitude, phase = ax.figure.axes
    assert magnitude is ax and ax.get_yscale() == "log"
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), np.abs(response.response))
    np.testing.assert_allclose(phase.get_lines()[0].get_ydata(),
                               np.degrees(np.angle(response.response)))
    alone = Figure().subplots()
    assert response.plot(alone) is alone and len(alone.figure.axes) == 1  # no phase asked
