"""What a log's input is: a voltage (``voltage_v`` [V]) or an impact hammer's force
(``force_n`` [N]). A hammer record reads, writes and identifies with its input named force_n;
a header or a column name that says the other quantity is refused with one line; the shipped
hammer records still read as before through their --column mapping to voltage_v."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from flexarm.cli import main
from flexarm.errors import LogFormatError
from flexarm.identify.records import (
    FORCE_COLUMNS,
    INPUTS,
    read_log,
    read_measurement,
    write_log,
    write_log_frame,
)

IMPACT = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"
LEGACY = {"time_s": "X_Value", "voltage_v": "Force (N)", "tip_accel_m_s2": "Acceleration (m/s^2)"}


def _raw_impact():
    """The impact record's columns read by numpy alone (an independent reader)."""
    return np.loadtxt(IMPACT, delimiter="\t", skiprows=3)


def _hammer(tmp_path: Path, header: str, metadata: str = "", scale: float = 1.0) -> Path:
    """A hit: time, the force (``scale`` x a decaying pulse), then sines for every further
    column of ``header``."""
    t = np.arange(64) / 1000.0
    columns = [t, scale * np.exp(-t / 0.005)]
    columns += [np.sin(300 * (k + 1) * t) for k in range(header.count(",") - 1)]
    rows = [",".join(repr(float(v)) for v in row) for row in zip(*columns, strict=True)]
    path = tmp_path / "hit.csv"
    path.write_text(metadata + header + "\n" + "\n".join(rows) + "\n")
    return path


def _refused(path, pattern, **options):
    with pytest.raises(LogFormatError) as info:
        read_log(path, **options)
    message = str(info.value)
    assert "\n" not in message
    assert re.match(re.escape(str(path)) + ": " + pattern, message), message


def test_the_schema_names_two_inputs():
    assert INPUTS == {"voltage_v": ("voltage", "V"), "force_n": ("force", "N")}
    assert FORCE_COLUMNS == ("time_s", "force_n", "tip_accel_m_s2")


def test_a_hammer_record_round_trips_with_its_input_named_force_n(tmp_path):
    t = np.arange(200) / 1000.0
    force, accel = 80.0 * np.exp(-t / 0.003), np.sin(2 * np.pi * 120 * t)
    path = write_log(tmp_path / "hit.csv", t, force, accel, {"sample_rate_hz": 1000.0},
                     input_column="force_n")
    assert path.read_text().splitlines()[1] == "time_s,force_n,tip_accel_m_s2"
    log = read_log(path)
    assert (log.input_column, log.input_unit, log.input_name) == ("force_n", "N", "force_n")
    assert list(log.data.columns) == list(FORCE_COLUMNS)
    assert np.array_equal(log.input, force) and np.array_equal(log.force_n, force)
    assert log.notes == ()  # the names and the header state everything
    with pytest.raises(LogFormatError, match=r"hit\.csv: the input is force_n \[N\], not a "
                                             r"voltage \(Log\.input gives it\)"):
        _ = log.voltage_v
    # a voltage record has no force, and its input is its voltage
    volts = read_log(write_log(tmp_path / "v.csv", t, force, accel))
    assert volts.force_n is None and np.array_equal(volts.input, volts.voltage_v)
    assert (volts.input_column, volts.input_unit) == ("voltage_v", "V")
    # the frame writer takes the same schema from the frame's columns
    frame = log.data.copy()
    again = read_log(write_log_frame(tmp_path / "frame.csv", frame))
    assert again.input_column == "force_n" and np.array_equal(again.input, force)


def test_the_writer_refuses_what_is_not_one_input(tmp_path):
    t = np.arange(10.0)
    with pytest.raises(LogFormatError, match=r"input_column 'force' is not one of voltage_v, "
                                             "force_n"):
        write_log(tmp_path / "x.csv", t, t, t, input_column="force")
    with pytest.raises(LogFormatError, match="voltage2_v given with a hammer's force_n"):
        write_log(tmp_path / "x.csv", t, t, t, input_column="force_n", voltage2_v=t)
    assert list(tmp_path.iterdir()) == []


def test_the_shipped_hammer_record_reads_the_same_three_ways():
    raw = _raw_impact()
    legacy = read_log(IMPACT, columns=LEGACY)  # the force mapped to voltage_v, as before
    assert (legacy.input_column, legacy.input_unit) == ("voltage_v", "N")
    assert "input column 'Force (N)' kept in its own unit N (mapped to voltage_v)" in legacy.notes
    mapped = read_log(IMPACT, columns={**{k: v for k, v in LEGACY.items() if k != "voltage_v"},
                                       "force_n": "Force (N)"})
    named = read_log(IMPACT, columns={"time_s": "X_Value"})  # 'Force (N)' is a force by name
    for log in (mapped, named):
        assert (log.input_column, log.input_unit, log.input_name) == ("force_n", "N",
                                                                      "Force (N)")
        assert not any("input column" in note for note in log.notes)  # N stated by the name
    for log in (legacy, mapped, named):
        assert np.array_equal(log.input, raw[:, 1])
        assert np.array_equal(log.tip_accel_m_s2, raw[:, 2])
        assert log.sample_rate_hz == legacy.sample_rate_hz


def test_force_units_are_read_from_the_name_or_the_header(tmp_path):
    path = _hammer(tmp_path, "time_s,hammer (kN),tip_accel_m_s2", scale=0.05)
    log = read_log(path)
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    assert log.input_column == "force_n" and log.input_unit == "N"
    assert np.allclose(log.input, 1e3 * raw[:, 1], rtol=1e-15, atol=0)  # kN -> N exactly
    assert "input column 'hammer (kN)' read in kN, as its name states" in log.notes
    stated = read_log(_hammer(tmp_path, "time_s,force_n,tip_accel_m_s2", "# input_unit: kN\n"))
    assert np.allclose(stated.input, 1e3 * raw[:, 1] / 0.05, rtol=1e-15, atol=0)
    assert "input column 'force_n' read in kN, as the header's input_unit states" in stated.notes
    # a bare 'hammer' may be a raw signal in volts: a force only when mapped as one
    bare = _hammer(tmp_path, "time_s,hammer,tip_accel_m_s2")
    _refused(bare, r"line 1: column 2 'hammer' is unknown .*--column voltage_v=hammer")
    assumed = read_log(bare, columns={"force_n": "hammer"})
    assert "input column 'hammer' read in N: its name states no unit" in assumed.notes


@pytest.mark.parametrize(("header", "metadata", "pattern"), [
    ("time_s,force_n,tip_accel_m_s2", "# input_unit: V\n",
     r"line 1: metadata input_unit: V is a voltage, but the input column 'force_n' is a "
     r"force; name a voltage's column voltage_v \(--column voltage_v=COLUMN\)$"),
    ("time_s,voltage_v,tip_accel_m_s2", "# input_unit: N\n",
     r"line 1: metadata input_unit: N is a force, but the input column 'voltage_v' is a "
     r"voltage; name a force's column force_n \(--column force_n=COLUMN\)$"),
    ("time_s,u,tip_accel_m_s2", "# input_unit: kN\n",
     r"line 1: metadata input_unit: kN is a force, but the input column 'u' \(voltage_v\) is "
     r"a voltage"),
    ("time_s,force (mV),tip_accel_m_s2", "",
     r"line 1: column 'force \(mV\)' is the input force_n \[N\], but its name states mV, a "
     r"voltage: map it to voltage_v \(--column 'voltage_v=force \(mV\)'\)$"),
    ("time_s,hammer_v,tip_accel_m_s2", "",  # mapped with columns={"force_n": "hammer_v"}
     r"line 1: column 'hammer_v' is the input force_n \[N\], but its name states V"),
    ("time_s,voltage,force_n,tip_accel_m_s2", "",
     r"line 1: columns 2 'voltage' \(voltage_v\) and 3 'force_n' \(force_n\) are both an "
     r"input: a record is driven by a voltage or by a hammer's force \(leave one out with "
     r"--ignore-column force_n\)$"),
    ("time_s,force_n,tip_accel_m_s2", "# input_unit: lbf\n",
     r"line 1: metadata input_unit: 'lbf' is not one of V, mV \(a voltage\), N, kN"),
    ("time_s,force (N),tip_accel_m_s2", "# input_unit: kN\n",
     r"input unit stated differently: column 'force \(N\)' says N, line 1 input_unit says kN$"),
], ids=["force-header-volts", "voltage-header-newtons", "alias-header-kn", "force-named-mv",
        "force-suffix-v", "voltage-and-force", "unknown-input-unit", "n-and-kn"])
def test_contradictions_of_the_input_are_refused_with_one_line(tmp_path, header, metadata,
                                                              pattern):
    columns = {"force_n": "hammer_v"} if "hammer_v" in header else None
    _refused(_hammer(tmp_path, header, metadata), pattern, columns=columns)


def test_a_daq_file_maps_its_hammer_channel_to_force_n(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    path = tmp_path / "hit.tdms"
    t = np.arange(64) / 1000.0
    force, accel = 40.0 * np.exp(-t / 0.005), np.sin(300 * t)
    with TdmsWriter(path) as writer:
        writer.write_segment([ChannelObject("test", name, data, properties={
            "unit_string": unit, "wf_increment": 1e-3})
            for name, data, unit in (("hammer", force, "N"), ("accel", accel, "m/s^2"))])
    log = read_measurement(path, columns={"force_n": "hammer", "tip_accel_m_s2": "accel"})
    assert (log.input_column, log.input_unit) == ("force_n", "N")
    assert np.array_equal(log.input, force)


def _identify(capsys, args):
    status = main(args)
    out, err = capsys.readouterr()
    return status, out, err


def test_a_hammer_record_identifies_with_a_force_input(tmp_path, capsys):
    """The shipped hit 1 with its columns named as the schema names them: the same peaks as
    through the legacy mapping (test_cli_identify), an FRF in (m/s^2)/N."""
    lines = IMPACT.read_text().splitlines()
    hammer = tmp_path / "hammer.tsv"
    hammer.write_text("\n".join([*lines[:2], "time_s\tforce_n\ttip_accel_m_s2", *lines[3:]])
                      + "\n")
    uff = tmp_path / "frf.uff"
    options = ["--resolution", "4", "--window", "boxcar", "--band", "700:1000", "--select",
               "prominent", "--format", "json"]
    status, out, err = _identify(capsys, ["identify", str(hammer), *options, "--uff", str(uff)])
    assert status == 0, err
    result = json.loads(out)
    assert result["input_name"] == "force_n"
    peaks = [p["frequency_hz"] for p in result["peaks"]]
    # 3.125 Hz bins; the resonances near 810, 850, 900 Hz, as the legacy mapping finds them
    assert peaks == pytest.approx([809.375, 850.0, 900.0], abs=1e-3)
    from flexarm.identify.figures import frf_axis_label
    from flexarm.identify.records import read_frf

    assert read_frf(uff).unit == "m/s^2/N"
    assert frf_axis_label("force_n", "tip_accel_m_s2") == "|H| [(m/s^2)/N]"
    # the CLI maps a column to force_n as it maps one to voltage_v
    status, out, err = _identify(capsys, [
        "identify", str(IMPACT), "--column", "time_s=X_Value", "--column", "force_n=Force (N)",
        "--column", "tip_accel_m_s2=Acceleration (m/s^2)", *options])
    assert status == 0, err
    assert [p["frequency_hz"] for p in json.loads(out)["peaks"]] == pytest.approx(peaks,
                                                                                  abs=1e-9)


def test_the_cli_refuses_a_force_column_stating_volts_in_one_line(tmp_path, capsys):
    path = _hammer(tmp_path, "time_s,force (V),tip_accel_m_s2")
    status, out, err = _identify(capsys, ["identify", str(path)])
    assert status == 2 and out == ""
    assert len(err.splitlines()) == 1
    assert "column 'force (V)' is the input force_n [N], but its name states V" in err


def test_a_hammer_logged_in_volts_becomes_a_force_through_its_sensitivity(tmp_path):
    """The CLI's channel path divides a voltage input by its sensitivity per N: the record's
    input is then a force, and its Log says N (the samples are checked against the division
    done here)."""
    import argparse

    from flexarm.cli._channels import resolve_channels

    path = _hammer(tmp_path, "time_s,hammer,tip,mid",
                   "# input: hammer\n# outputs: tip, mid\n# sensitivity.hammer: 2.25 mV/N\n"
                   "# accel_unit: m/s^2\n")
    log = read_log(path)
    assert (log.input_column, log.input_unit) == ("voltage_v", "V")  # volts as logged
    args = argparse.Namespace(sensitivity=[], position=[], accel_unit=None)
    converted, channels, _ = resolve_channels([log], args, None)
    raw = np.loadtxt(path, delimiter=",", skiprows=5)
    assert converted[0].input_unit == "N"
    assert np.allclose(converted[0].input, raw[:, 1] / 2.25e-3, rtol=1e-15, atol=0)
    assert channels[0].unit == "N"
