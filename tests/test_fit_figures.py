"""The pictures that judge a fit: what each figure must show, read back from its artists."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm.errors import OutputError
from flexarm.identify.figures import plot_channel_shapes
from flexarm.identify.lscf import lscf
from flexarm.plan import PlanConfig, PlanResult

F_N = np.array([0.5, 2.0, 8.0])      # three modes over more than a decade [Hz]
ZETA = 0.02


def _frf(f: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * f
    h = sum(1.0 / (s**2 + 2 * ZETA * (2 * np.pi * fn) * s + (2 * np.pi * fn) ** 2)
            for fn in F_N)
    return (s**2 * h)[:, None, None]


@pytest.mark.parametrize("band, scale", [((0.2, 12.0), "log"), ((1.0, 9.0), "linear")],
                         ids=["decade-log", "narrow-linear"])
def test_stabilisation_diagram_is_logarithmic_over_a_decade(band, scale):
    f = np.linspace(0.01, 15.0, 3000)
    result = lscf(f, _frf(f), range(6, 19, 4), band=band)
    assert result.plot().get_xscale() == scale


def _plan(p95: dict) -> PlanResult:
    config = PlanConfig(theta2_deg=(0.0, 90.0), durations_s=(50.0, 100.0),
                        resolutions_hz=(0.098,), n_seeds=1)
    rows = [{"mode": 1, "theta2_deg": theta, "resolution_hz": 0.098, "duration_s": d,
             "p95": p95[(theta, d)]} for theta in (0.0, 90.0) for d in (50.0, 100.0)]
    return PlanResult(config=config, rows=rows, shortest=[])


def test_plan_figure_marks_missing_points_and_separates_equal_curves():
    # the two angles give the same numbers: their curves coincide; one point has no estimate
    ax = _plan({(0.0, 50.0): math.nan, (0.0, 100.0): 0.01,
                (90.0, 50.0): math.nan, (90.0, 100.0): 0.01}).plot()
    assert ax.figure.axes == [ax]
    lines = ax.get_lines()
    curves = [line for line in lines if "°" in str(line.get_label())]
    assert len(curves) == 2
    assert curves[0].get_marker() != curves[1].get_marker()
    assert curves[0].get_markersize() != curves[1].get_markersize()
    missing = [line for line in lines if line.get_marker() == "x"]
    assert len(missing) == 2 and all(line.get_xdata()[0] == 50.0 for line in missing)
    assert "no estimate (mode not found)" in ax.get_legend_handles_labels()[1]


def test_calibration_ticks_are_plain_numbers():
    from matplotlib.figure import Figure

    from flexarm.calibrate.figures import readable_log_ticks

    ax = Figure().add_subplot()
    ax.set_yscale("log")
    ax.set_ylim(0.15, 6.0)
    readable_log_ticks(ax)
    ticks = ax.get_yticks()
    np.testing.assert_allclose(ticks, [0.2, 0.5, 1.0, 2.0, 5.0])
    labels = ax.yaxis.get_major_formatter().format_ticks(ticks)
    assert labels == ["0.2", "0.5", "1", "2", "5"]


def _part():
    shape = [{"channel": "tip", "re": 0.9, "im": 0.01}, {"channel": "mid", "re": 0.43,
                                                          "im": -0.02}]
    model = [{"channel": "tip", "re": 0.91, "im": 0.0}, {"channel": "mid", "re": 0.41,
                                                          "im": 0.0}]
    return {"modes": [{"mode": 1, "frequency_hz": 0.18, "shape": shape, "mac": 0.998,
                       "model_shape": model, "model_frequency_hz": 0.1834, "model_mode": 1}]}


def test_mode_shape_figure(tmp_path):
    path = plot_channel_shapes(_part(), {"tip": (2, 0.56), "mid": (1, 0.25)},
                               tmp_path / "shapes.png", title="t")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(OutputError, match="png, pdf, svg"):
        plot_channel_shapes(_part(), {"tip": None, "mid": None}, tmp_path / "shapes.txt")
    assert not (tmp_path / "shapes.txt").exists()
