"""Tests of flexarm.logs: round trip, reader variants, and the malformed-log corpus."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flexarm.errors import LogFormatError
from flexarm.logs import G_M_S2, read_log, write_log, write_log_frame

DATA = Path(__file__).resolve().parent / "data"
MALFORMED = DATA / "malformed"
IMPACT = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"


def _signals(n=200, fs=100.0, seed=0):
    rng = np.random.default_rng(seed)
    return np.arange(n) / fs, rng.standard_normal(n), 1e-3 * rng.standard_normal(n)


def test_write_read_round_trip_is_bit_exact(tmp_path):
    t, v, a = _signals()
    meta = {"elbow_angle_deg": 45, "sample_rate_hz": 100.0, "kp_v_per_rad": 2.5, "seed": 7,
            "note": "white noise"}
    path = write_log(tmp_path / "sub" / "log.csv", t, v, a, meta)
    text = path.read_text()
    assert text.startswith("# elbow_angle_deg: 45\n# sample_rate_hz: 100.0\n")
    assert "time_s,voltage_v,tip_accel_m_s2\n" in text
    log = read_log(path)
    # repr-precision floats: the round trip is exact, no tolerance.
    np.testing.assert_array_equal(log.tip_accel_m_s2, a)
    np.testing.assert_array_equal(log.voltage_v, v)
    np.testing.assert_array_equal(log.time_s, t)
    assert log.metadata == meta
    assert log.elbow_angle_deg == 45.0
    # fs = (n-1)/(t_last - t_0): exact up to float rounding of t, hence rel 1e-12.
    assert log.sample_rate_hz == pytest.approx(100.0, rel=1e-12)
    assert log.jitter < 1e-9  # float rounding of i/fs only


def test_write_log_frame_and_refusals(tmp_path):
    t, v, a = _signals(20)
    frame = pd.DataFrame({"tip_accel_m_s2": a, "time_s": t, "voltage_v": v})
    path = write_log_frame(tmp_path / "f.csv", frame, {"seed": 1})
    assert path.read_text().splitlines()[1] == "time_s,voltage_v,tip_accel_m_s2"
    with pytest.raises(LogFormatError, match=r"frame columns .*unknown \['extra'\]"):
        write_log_frame(tmp_path / "g.csv", frame.assign(extra=1.0), {})
    with pytest.raises(LogFormatError, match=r"metadata key 'a:b'"):
        write_log(tmp_path / "h.csv", t, v, a, {"a:b": 1})
    with pytest.raises(LogFormatError, match=r"different lengths"):
        write_log(tmp_path / "i.csv", t, v[:-1], a, {})
    assert not (tmp_path / "g.csv").exists() and not (tmp_path / "h.csv").exists()


@pytest.mark.parametrize(("sep", "decimal"), [(",", "."), (";", "."), ("\t", "."), (";", ","),
                                              ("\t", ","), (" ", ".")],
                         ids=["comma", "semicolon", "tab", "semicolon-decimal-comma",
                              "tab-decimal-comma", "whitespace"])
def test_separators_and_decimal_marks_are_detected(tmp_path, sep, decimal):
    t, v, a = _signals(50)
    lines = ["# sample_rate_hz: 100", sep.join(["time", "voltage", "accel"])]
    for row in zip(t, v, a, strict=True):
        lines.append(sep.join(repr(float(x)).replace(".", decimal) for x in row))
    path = tmp_path / "log.txt"
    path.write_text("\n".join(lines) + "\n")
    log = read_log(path)
    # repr text, decimal mark swapped back by the C parser: exact.
    np.testing.assert_array_equal(log.voltage_v, v)
    np.testing.assert_array_equal(log.tip_accel_m_s2, a)


@pytest.mark.parametrize(("header", "meta", "option", "factor"), [
    ("time_s,voltage_v,accel (g)", [], None, G_M_S2),
    ("time_s,voltage_v,accel [m/s^2]", [], None, 1.0),
    ("time_s,voltage_v,tip_accel_m_s2", ["# accel_unit: g"], None, G_M_S2),
    ("time_s,voltage_v,tip_accel_m_s2", [], "g", G_M_S2),
    ("t (ms),u,acceleration", [], None, 1.0),
], ids=["unit-in-name-g", "unit-in-name-si", "header-g", "option-g", "time-in-ms"])
def test_acceleration_and_time_units(tmp_path, header, meta, option, factor):
    t, v, a = _signals(30)
    scale_t = 1e3 if "(ms)" in header else 1.0
    body = [f"{float(x * scale_t)!r},{float(y)!r},{float(z)!r}"
            for x, y, z in zip(t, v, a, strict=True)]
    path = tmp_path / "log.csv"
    path.write_text("\n".join([*meta, header, *body]) + "\n")
    log = read_log(path, accel_unit=option)
    # One multiplication by the unit factor: rounding only.
    np.testing.assert_allclose(log.tip_accel_m_s2, a * factor, rtol=1e-15)
    assert log.sample_rate_hz == pytest.approx(100.0, rel=1e-9)  # ms->s rounding
    assert log.accel_unit == ("g" if factor != 1.0 else "m/s^2")


def test_sample_rate_instead_of_time_column(tmp_path):
    _, v, a = _signals(40)
    path = tmp_path / "log.csv"
    path.write_text("voltage_v,tip_accel_m_s2\n"
                    + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in zip(v, a, strict=True)))
    log = read_log(path, sample_rate_hz=50.0)
    assert log.time_source == "sample_rate"
    np.testing.assert_array_equal(log.time_s, np.arange(40) / 50.0)
    path.write_text("# sample_rate_hz: 25\n" + path.read_text())
    assert read_log(path).sample_rate_hz == 25.0


def test_trailing_blank_lines_and_crlf_are_accepted(tmp_path):
    t, v, a = _signals(20)
    body = "".join(f"{float(x)!r},{float(y)!r},{float(z)!r}\r\n"
                   for x, y, z in zip(t, v, a, strict=True))
    path = tmp_path / "log.csv"
    path.write_text("time_s,voltage_v,tip_accel_m_s2\r\n" + body + "\r\n\r\n", newline="")
    assert read_log(path).n_samples == 20


def test_impact_test_read_with_mapping_alone():
    log = read_log(IMPACT, columns={"time_s": "X_Value", "voltage_v": "Force (N)",
                                    "tip_accel_m_s2": "Acceleration (m/s^2)"})
    assert log.n_samples == 25600
    # Timestamps are written with 8 decimals: 1/25600 s is rounded by up to 5e-9 s.
    assert log.sample_rate_hz == pytest.approx(25600.0, rel=1e-6)
    assert log.jitter < 1e-3
    assert log.input_name == "Force (N)" and log.output_name == "Acceleration (m/s^2)"
    assert any("25.6 kHz" in c for c in log.comments)


def test_unmapped_impact_columns_are_refused():
    with pytest.raises(LogFormatError, match=r"impact_test_1\.tsv: line 3: column 1 'X_Value' "
                                             r"is unknown"):
        read_log(IMPACT)


def test_jitter_is_reported_and_tolerance_honoured():
    path = MALFORMED / "jittered_time.csv"
    log = read_log(path, time_tolerance=0.5)  # 0.3 ms on a 10 ms step is a 3% deviation
    assert log.jitter == pytest.approx(0.03, rel=1e-6)  # rounding of the decimal times


# (file, regex after the file name) -- each must name the line or column and the fault.
MALFORMED_CASES = {
    "empty.csv": r"empty file, no header line",
    "header_only.csv": r"line 2: header only, no data rows",
    "comments_only.csv": r"only comment lines, no header line",
    "non_numeric_cell.csv": r"line 6, column 'voltage_v': 'abc' is not a number",
    "nan_value.csv": r"line 8, column 'tip_accel_m_s2': nan is not finite",
    "inf_value.csv": r"line 5, column 'voltage_v': inf is not finite",
    "non_monotonic_time.csv": r"line 8, column 'time_s': time 0\.04 decreases from 0\.05 on "
                              r"line 7",
    "duplicate_timestamp.csv": r"line 9, column 'time_s': time 0\.06 repeats 0\.06 on line 8",
    "jittered_time.csv": r"line 10, column 'time_s': time step .* deviates from the median",
    "time_gap.csv": r"line 12, column 'time_s': gap of 0\.06 s after line 11",
    "missing_column.csv": r"line 1: no tip_accel_m_s2 column",
    "unknown_column.csv": r"line 1: column 3 'strain_gauge' is unknown",
    "ragged_row_short.csv": r"line 4: 2 fields, the header has 3",
    "ragged_row_long.csv": r"line 4: 4 fields, the header has 3",
    "no_time_no_rate.csv": r"line 1: no time column and no sample rate",
    "too_few_samples.csv": r"lines 2-4: too few samples \(3, need at least 8\)",
    "bad_metadata_value.csv": r"line 1: metadata sample_rate_hz: 'fast' is not a positive "
                              r"number",
    "negative_sample_rate.csv": r"line 1: metadata sample_rate_hz: -100 is not a positive",
    "duplicate_column.csv": r"line 1: column 3 'voltage_v' duplicates column 2",
    "two_time_columns.csv": r"line 1: columns 1 'time' and 2 't' both give time_s",
    "duplicate_metadata_key.csv": r"line 2: metadata key 'sample_rate_hz' repeats line 1",
    "bad_accel_unit.csv": r"line 1: metadata accel_unit: 'furlong' is not one of g, m/s\^2",
    "conflicting_accel_unit.csv": r"acceleration unit stated differently: line 1 accel_unit "
                                  r"says g, column 'accel \(m/s\^2\)' says m/s\^2",
    "conflicting_sample_rate.csv": r"sample rate stated differently: line 1 sample_rate_hz 50 "
                                   r"Hz, time column 100 Hz",
    "blank_line_inside.csv": r"line 6: empty line inside the data",
    "bad_column_unit.csv": r"line 1: column 'time \(h\)': unit 'h' is not one of",
    "comment_inside_data.csv": r"line 7: comment line inside the data",
}


def test_corpus_is_complete():
    on_disk = {p.name for p in MALFORMED.glob("*.csv")}
    assert on_disk == set(MALFORMED_CASES)
    assert len(on_disk) >= 15


@pytest.mark.parametrize("name", sorted(MALFORMED_CASES), ids=lambda n: n.removesuffix(".csv"))
def test_malformed_log_is_refused_with_location(name):
    path = MALFORMED / name
    with pytest.raises(LogFormatError) as info:
        read_log(path)
    message = str(info.value)
    assert "\n" not in message
    assert re.match(re.escape(str(path)) + ": " + MALFORMED_CASES[name], message), message


@pytest.mark.parametrize(("options", "pattern"), [
    ({"columns": {"time": "time_s"}}, r"column mapping time=time_s: 'time' is not one of"),
    ({"columns": {"time_s": "clock"}}, r"line 2: column mapping time_s=clock: no column"),
    ({"accel_unit": "furlong"}, r"accel_unit 'furlong' is not one of g, m/s\^2"),
    ({"sample_rate_hz": -1.0}, r"sample_rate_hz -1\.0 is not a positive number"),
    ({"decimal": ","}, r"decimal mark and separator are both ','"),
], ids=["unknown-canonical-name", "mapped-column-absent", "bad-unit-option", "bad-rate-option",
        "decimal-equals-separator"])
def test_bad_options_are_refused(options, pattern):
    path = MALFORMED / "conflicting_sample_rate.csv"
    with pytest.raises(LogFormatError, match=re.escape(str(path)) + ": " + pattern):
        read_log(path, **options)


def test_missing_file_is_a_log_format_error(tmp_path):
    with pytest.raises(LogFormatError, match=r"nope\.csv: cannot read"):
        read_log(tmp_path / "nope.csv")
