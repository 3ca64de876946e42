"""``flexarm model --frf-csv/--plot/--ss`` and the servo margins, against the independent FE
model of tests/fe_frf.py (Hermite beams with the servo's spring, damper and torque closed on
the hub; no code shared with the modal state space under test).

Tolerance: 0.5 % (the issue's) on the complex FRF away from antiresonances, which are left
out within 3 % in frequency of each local minimum of the FE |H| (there the relative error of
either model is unbounded: the response goes through zero). Measured at theta2 = 45 deg,
K_P = 8.7 V/rad, 0.05-20 Hz at the payload: largest error 0.003 % with the default model for
that band (13 modes, every free-hub mode below 120 Hz); mid-link 1 over 0.1-15 Hz (11 modes)
0.11 %. With 5 modes (the pole table's default, which stop at 8.9 Hz) the tip's is 162 %,
which is why a response picks its modes from the band.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pandas as pd
import pytest
from fe_frf import fe_accelerance, fe_hub_plant

from flexarm import default_parameters
from flexarm.cli import main

THETA2_DEG = 45.0


def _run(argv: list[str]) -> dict:
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main([*argv, "--format", "json"]) == 0
    return json.loads(buffer.getvalue())


def _away_from_antiresonances(f: np.ndarray, magnitude: np.ndarray) -> np.ndarray:
    minima = np.flatnonzero((magnitude[1:-1] < magnitude[:-2])
                            & (magnitude[1:-1] < magnitude[2:])) + 1
    keep = np.ones(f.size, dtype=bool)
    for k in minima:
        keep &= np.abs(f - f[k]) > 0.03 * f[k]
    return keep


@pytest.fixture(scope="module")
def response(tmp_path_factory):
    folder = tmp_path_factory.mktemp("response")
    paths = {k: folder / name for k, name in
             (("csv", "frf.csv"), ("plot", "bode.png"), ("ss", "loop.npz"))}
    payload = _run(["model", "--theta2", f"{THETA2_DEG:g}", "--frf-csv", str(paths["csv"]),
                    "--band", "0.05:20", "--points", "600", "--plot", str(paths["plot"]),
                    "--ss", str(paths["ss"])])
    return payload, paths


def test_frf_csv_agrees_with_the_fe_closed_loop(response):
    payload, paths = response
    table = pd.read_csv(paths["csv"])
    assert list(table.columns) == ["frequency_hz", "re", "im", "abs", "phase_deg"]
    assert payload["frf"]["n_modes"] == 13 and payload["frf"]["unit"] == "(m/s^2)/V"
    f = table["frequency_hz"].to_numpy()
    assert f.size == 600 and f[0] == pytest.approx(0.05) and f[-1] == pytest.approx(20.0)
    model = table["re"].to_numpy() + 1j * table["im"].to_numpy()
    np.testing.assert_allclose(table["abs"], np.abs(model), rtol=1e-12)
    np.testing.assert_allclose(table["phase_deg"], np.degrees(np.angle(model)), atol=1e-9)
    fe = fe_accelerance(default_parameters(), math.radians(THETA2_DEG), 8.7, f, [("tip",)])[0]
    keep = _away_from_antiresonances(f, np.abs(fe))
    assert keep.sum() > 500
    error = np.abs(model - fe) / np.abs(fe)
    assert error[keep].max() < 0.005, error[keep].max()


def test_accelerometer_output_agrees_with_fe(tmp_path):
    path = tmp_path / "mid.csv"
    _run(["model", "--theta2", f"{THETA2_DEG:g}", "--frf-csv", str(path), "--band", "0.1:15",
          "--points", "300", "--frf-output", "link1:0.25"])
    table = pd.read_csv(path)
    f = table["frequency_hz"].to_numpy()
    model = table["re"].to_numpy() + 1j * table["im"].to_numpy()
    fe = fe_accelerance(default_parameters(), math.radians(THETA2_DEG), 8.7, f, [(1, 24)])[0]
    keep = _away_from_antiresonances(f, np.abs(fe))
    error = np.abs(model - fe) / np.abs(fe)
    assert error[keep].max() < 0.005, error[keep].max()


def test_margins_agree_with_the_fe_loop(response):
    """The phase margin is 180 deg + the phase of L = K_P P at |L| = 1, with P the FE hub
    angle per armature volt: the reported crossover must have |L_FE| = 1 within 1 % and the
    reported margin the FE phase within 0.5 deg (the margin is read off a 20 000-point grid
    from 1 mHz to 1 kHz, about 0.07 % apart)."""
    payload, _ = response
    (shoulder,) = payload["margins"]
    f_gc = shoulder["gain_crossover_hz"]
    loop = 8.7 * fe_hub_plant(default_parameters(), math.radians(THETA2_DEG), [f_gc])[0]
    assert abs(abs(loop) - 1) < 0.01
    assert shoulder["phase_margin_deg"] == pytest.approx(180 + np.degrees(np.angle(loop)),
                                                         abs=0.5)
    assert 10 < shoulder["phase_margin_deg"] < 60          # a lightly damped servo
    assert shoulder["gain_margin"] is None                  # inf: the phase never hits -180


def test_state_space_file_and_plot(response):
    payload, paths = response
    with np.load(paths["ss"]) as data:
        assert data["A"].shape == (26, 26) and data["B"].shape == (26, 2)
        assert list(data["inputs"]) == ["theta_d", "v_n"] and float(data["dt"]) == 0.0
    assert payload["state_space"]["n_states"] == 26
    assert paths["plot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_response_needs_a_band(tmp_path, capsys):
    assert main(["model", "--theta2", "0", "--frf-csv", str(tmp_path / "x.csv")]) == 2
    assert "--band" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
