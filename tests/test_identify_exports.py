"""Tests of flexarm.identify.exports and the figure options: files read back by independent
readers (csv, pandas, pyuff) against systems whose FRF is known in closed form."""

from __future__ import annotations

import csv
import functools
import math

import numpy as np
import pandas as pd
import pytest
import pyuff
from scipy import signal

from flexarm.errors import OutputError, ParameterError
from flexarm.identify import frf_estimate, frf_estimate_records, identify
from flexarm.identify.exports import (
    FRF_CSV_COLUMNS,
    channel_unit,
    write_frf_csv,
    write_shapes_csv,
    write_uff58,
)
from flexarm.identify.figures import frf_axis_label, plot_identification

RATE_HZ = 100.0


@pytest.fixture(scope="module")
def gain_estimate():
    """y = -3 u: H = -3 at every bin (|H| 3, phase 180 deg), coherence 1."""
    u = np.random.default_rng(0).standard_normal(8192)
    return frf_estimate(u, -3.0 * u, RATE_HZ, nperseg=512)


def test_frf_csv_columns_and_a_known_gain(tmp_path, gain_estimate):
    path = write_frf_csv(gain_estimate, tmp_path / "frf.csv")
    table = pd.read_csv(path)
    assert tuple(table.columns) == FRF_CSV_COLUMNS
    np.testing.assert_array_equal(table["frequency_hz"], np.arange(257) * RATE_HZ / 512)
    # a pure gain, computed in floating point: 1e-12
    np.testing.assert_allclose(table["re"], -3.0, rtol=1e-12)
    np.testing.assert_allclose(table["im"], 0.0, atol=1e-11)
    np.testing.assert_allclose(table["abs"], 3.0, rtol=1e-12)
    np.testing.assert_allclose(np.abs(table["phase_deg"]), 180.0, atol=1e-9)
    np.testing.assert_allclose(table["coherence"], 1.0, rtol=1e-12)
    # 8192 samples, 512-point segments, 256 overlap: (8192 - 512) / 256 + 1 = 31
    assert set(table["n_averages"]) == {31}


def test_frf_csv_reads_back_exactly(tmp_path):
    rng = np.random.default_rng(2)
    u = rng.standard_normal(4096)
    y = signal.lfilter([0.2, 0.1], [1.0, -1.6, 0.8], u) + 0.1 * rng.standard_normal(u.size)
    est = frf_estimate(u, y, RATE_HZ, nperseg=256)
    path = write_frf_csv(est, tmp_path / "frf.csv")
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == est.frequency_hz.size
    # repr: bit-exact
    h, coherence = est.siso()
    assert [float(r["re"]) for r in rows] == h.real.tolist()
    assert [float(r["im"]) for r in rows] == h.imag.tolist()
    assert [float(r["coherence"]) for r in rows] == coherence.tolist()


def test_uff58_states_n_averages_and_records(tmp_path):
    rng = np.random.default_rng(0)
    records = [(u, 2.0 * u) for u in rng.standard_normal((3, 4096))]
    est = frf_estimate_records(records, RATE_HZ, nperseg=256)
    path = write_uff58(est, tmp_path / "frf.uff", input_name="Force (N)",
                       output_name="Acceleration (m/s^2)")
    frf_set, coherence_set = pyuff.UFF(str(path)).read_sets()
    # 3 records of (4096 - 256) / 128 + 1 = 31 segments: 93 averages (no field in 58: ID 3)
    for record in (frf_set, coherence_set):
        assert "n_averages 93" in record["id3"] and "3 records" in record["id3"]
    assert frf_set["orddenom_axis_units_lab"] == "N"
    assert frf_set["orddenom_spec_data_type"] == 13  # excitation force
    assert frf_set["ordinate_axis_units_lab"] == "m/s^2"
    np.testing.assert_allclose(frf_set["data"], 2.0, rtol=1e-10)


@functools.cache
def _one_mode(seed=1):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(40_000)
    z = np.exp(2 * np.pi * 5.0 * (-0.02 + 1j * math.sqrt(1 - 0.02**2)) / RATE_HZ)
    y = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    return identify(u, y, RATE_HZ, n_peaks=1, band=(1.0, 20.0), input_name="Force (N)",
                    output_name="Acceleration (m/s^2)")


def test_shapes_csv_one_row_per_mode_and_channel(tmp_path):
    result = _one_mode()
    path = write_shapes_csv(result, tmp_path / "shapes.csv")
    table = pd.read_csv(path)
    assert len(table) == 1
    row = table.iloc[0]
    assert row["mode"] == 1 and row["channel"] == "Acceleration (m/s^2)"
    assert row["unit"] == "(m/s^2)*rad/s/N"
    # the mode of the system: 5 Hz, 2 %; the fit's bias on this record is far below 0.1 %
    assert row["frequency_hz"] == pytest.approx(5.0, rel=1e-3)
    assert row["damping_ratio"] == pytest.approx(0.02, rel=0.02)
    residue = complex(result.fits[0].residue)
    assert (row["residue_re"], row["residue_im"]) == (residue.real, residue.imag)
    assert row["residue_abs"] == pytest.approx(math.hypot(row["residue_re"], row["residue_im"]),
                                               rel=1e-15)
    assert row["residue_phase_deg"] == pytest.approx(
        math.degrees(math.atan2(row["residue_im"], row["residue_re"])), abs=1e-12)


@pytest.mark.parametrize(("input_name", "output_name", "label"), [
    ("voltage_v", "tip_accel_m_s2", "|H| [(m/s^2)/V]"),
    ("Force (N)", "Acceleration (m/s^2)", "|H| [(m/s^2)/N]"),
    ("force [N]", "velocity [m/s]", "|H| [(m/s)/N]"),
    ("hammer", "accel", "|H| [(m/s^2)/V]"),
], ids=["canonical", "parenthesised", "bracketed", "no-unit"])
def test_axis_label_has_units_not_names(input_name, output_name, label):
    assert frf_axis_label(input_name, output_name) == label
    assert channel_unit(output_name, "m/s^2") in label


@pytest.mark.parametrize("options", [
    {"phase_unwrap": True}, {"xscale": "log"}, {"yscale": "linear"},
    {"phase_unwrap": True, "xscale": "log", "yscale": "linear"}],
    ids=["unwrap", "xlog", "ylinear", "all"])
def test_figure_options(tmp_path, options):
    path = plot_identification(_one_mode(), tmp_path / "frf.svg", **options)
    assert path.read_bytes()[:5] == b"<?xml"


@pytest.mark.parametrize("options", [{"xscale": "dB"}, {"yscale": "symlog"}],
                         ids=["xscale", "yscale"])
def test_figure_refuses_an_unknown_scale_and_writes_nothing(tmp_path, options):
    with pytest.raises(ParameterError, match=next(iter(options))):
        plot_identification(_one_mode(), tmp_path / "frf.png", **options)
    assert list(tmp_path.iterdir()) == []


def test_export_onto_a_folder_is_refused(tmp_path, gain_estimate):
    (tmp_path / "out.csv").mkdir()
    with pytest.raises(OutputError):
        write_frf_csv(gain_estimate, tmp_path / "out.csv")
