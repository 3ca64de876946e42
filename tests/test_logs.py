"""Tests of the log reader and writer (flexarm.identify.records): round trip, reader variants,
and the malformed-log corpus."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flexarm.errors import LogFormatError
from flexarm.identify.records import G_M_S2, read_log, write_log, write_log_frame

DATA = Path(__file__).resolve().parent / "data"
MALFORMED = DATA / "malformed"
IMPACT = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"


def _signals(n=200, sample_rate_hz=100.0, seed=0):
    rng = np.random.default_rng(seed)
    return np.arange(n) / sample_rate_hz, rng.standard_normal(n), 1e-3 * rng.standard_normal(n)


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
    assert log.theta2_deg == 45.0
    # sample_rate_hz = (n-1)/(t_last - t_0): exact up to float rounding of t, hence rel 1e-12.
    assert log.sample_rate_hz == pytest.approx(100.0, rel=1e-12)
    assert log.jitter < 1e-9  # float rounding of i/sample_rate_hz only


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


# ---------------------------------------------------------------------------------------------
# Robustness, bounds, notes, time_unit, ignore_columns (issue 8)
# ---------------------------------------------------------------------------------------------

def _rows(n=40, sample_rate_hz=100.0, time_scale=1.0, extra=None):
    """CSV rows time,voltage,accel[,extra] of a seeded noise record; times x time_scale."""
    t, v, a = _signals(n, sample_rate_hz)
    rows = []
    for x, y, z in zip(t, v, a, strict=True):
        cells = [repr(float(x * time_scale)), repr(float(y)), repr(float(z))]
        rows.append(",".join(cells + ([extra] if extra is not None else [])))
    return rows, (t, v, a)


def _write(tmp_path, header, rows, meta=(), name="log.csv"):
    path = tmp_path / name
    path.write_text("\n".join([*meta, header, *rows]) + "\n")
    return path


def _refused(path, pattern, **options):
    with pytest.raises(LogFormatError) as info:
        read_log(path, **options)
    message = str(info.value)
    assert "\n" not in message
    assert re.match(re.escape(str(path)) + ": " + pattern, message), message
    return message


def test_canonical_log_has_no_notes(tmp_path):
    t, v, a = _signals()
    log = read_log(write_log(tmp_path / "log.csv", t, v, a, {"sample_rate_hz": 100.0}))
    assert log.notes == ()
    assert log.sample_rate_note.startswith("sample rate 100 Hz from column 'time_s'")


def test_notes_say_every_assumption(tmp_path):
    rows, _ = _rows()
    log = read_log(_write(tmp_path, "time,u,accel", rows))
    assert len(log.notes) == 3, log.notes
    assert re.fullmatch(r"acceleration column 'accel' read in m/s\^2: neither its name nor the "
                        r"header states a unit \(if it is in g use --accel-unit g\)",
                        log.notes[0])
    assert log.notes[1] == "input column 'u' read in V: its name states no unit"
    assert re.fullmatch(r"sample rate 100(\.\d*)? Hz inferred from column 'time' read as seconds "
                        r"\(its name states no unit; if it is in ms use --time-unit ms\); no "
                        r"sample_rate_hz header or option states it", log.notes[2])
    # A header rate that agrees confirms seconds: no note on the time then.
    log = read_log(_write(tmp_path, "time,u,accel", rows, ["# sample_rate_hz: 100"]))
    assert not any("sample rate" in n for n in log.notes)


@pytest.mark.parametrize("header", ["time_s,voltage_v,accel_g", "time_s,voltage_v,accel (g)",
                                    "time_s,voltage_v,Tip-Accel_G"],
                         ids=["suffix", "brackets", "mixed-case-suffix"])
def test_acceleration_in_g_by_name_is_converted_and_noted(tmp_path, header):
    rows, (_, _, a) = _rows()
    log = read_log(_write(tmp_path, header, rows, ["# sample_rate_hz: 100"]))
    np.testing.assert_allclose(log.tip_accel_m_s2, a * G_M_S2, rtol=1e-15)  # one product
    assert log.accel_unit == "g"
    assert log.notes == (f"acceleration column {header.split(',')[2]!r} read in g, as its "
                         f"name states (x {G_M_S2} m/s^2)",)


def test_mapped_column_with_g_suffix_is_read_in_g(tmp_path):
    rows, (_, _, a) = _rows()
    path = _write(tmp_path, "time_s,voltage_v,sensor_g", rows, ["# sample_rate_hz: 100"])
    log = read_log(path, columns={"tip_accel_m_s2": "sensor_g"})
    np.testing.assert_allclose(log.tip_accel_m_s2, a * G_M_S2, rtol=1e-15)
    assert any("read in g" in n for n in log.notes)


@pytest.mark.parametrize(("header", "option"), [("time,u,accel", "ms"), ("time_ms,u,accel", None),
                                                ("t (ms),u,accel", None)],
                         ids=["option", "suffix", "brackets"])
def test_time_in_ms(tmp_path, header, option):
    rows, (t, _, _) = _rows(time_scale=1e3)
    log = read_log(_write(tmp_path, header, rows), time_unit=option)
    np.testing.assert_allclose(log.time_s, t, rtol=1e-12, atol=1e-15)  # x 1e-3 rounding
    assert log.time_unit == "ms"
    assert log.sample_rate_hz == pytest.approx(100.0, rel=1e-9)
    assert "read as milliseconds" in log.sample_rate_note


def test_time_in_ms_read_as_seconds_names_the_inferred_rate(tmp_path):
    rows, _ = _rows(time_scale=1e3)  # 10 ms steps read as 10 s: 0.1 Hz
    path = _write(tmp_path, "time,u,accel", rows, ["# sample_rate_hz: 100"])
    _refused(path, r"sample rate stated differently: line 1 sample_rate_hz 100 Hz, time "
                   r"column 0\.1 Hz \(column 'time' read as seconds \(its name states no "
                   r"unit; if it is in ms use --time-unit ms\)\)")
    log = read_log(_write(tmp_path, "time,u,accel", rows, name="nometa.csv"))
    assert log.sample_rate_hz == pytest.approx(0.1, rel=1e-9)
    assert log.sample_rate_note.startswith("sample rate 0.1 Hz inferred from column 'time' "
                                           "read as seconds")
    assert "use --time-unit ms" in log.sample_rate_note


def test_time_unit_conflicts_and_misuse_are_refused(tmp_path):
    rows, _ = _rows(time_scale=1e3)
    path = _write(tmp_path, "time_ms,u,accel", rows)
    _refused(path, r"time unit stated differently: option time_unit says s, column "
                   r"'time_ms' says ms", time_unit="s")
    _refused(path, r"time_unit 'h' is not one of s, ms, us", time_unit="h")
    no_time = _write(tmp_path, "u,accel", [r.split(",", 1)[1] for r in rows], name="nt.csv")
    _refused(no_time, r"line 1: time_unit 'ms' given but the file has no time column",
             time_unit="ms", sample_rate_hz=100.0)


def test_ignore_columns(tmp_path):
    rows, (_, v, _) = _rows(extra="21.5 C")  # text in an ignored column is not read
    path = _write(tmp_path, "time_s,voltage_v,tip_accel_m_s2,temperature", rows,
                  ["# sample_rate_hz: 100"])
    message = _refused(path, r"line 2: column 4 'temperature' is unknown .*; leave it out "
                             r"with --ignore-column temperature$")
    assert "--column" not in message  # all three quantities are found: nothing to map
    log = read_log(path, ignore_columns=["temperature"])
    np.testing.assert_array_equal(log.voltage_v, v)
    assert log.ignored_columns == ("temperature",)
    assert read_log(path, ignore_columns="temperature").n_samples == 40
    _refused(path, r"line 2: ignored column 'humidity' is not in the header",
             ignore_columns=["temperature", "humidity"])
    _refused(path, r"line 2: column 'temperature' is both mapped to voltage_v and ignored",
             columns={"voltage_v": "temperature"}, ignore_columns=["temperature"])
    # A row with too many or too few fields is still refused when a column is ignored.
    rows[5] += ",1"
    rows[9] = rows[9].rsplit(",", 1)[0]
    path = _write(tmp_path, "time_s,voltage_v,tip_accel_m_s2,temperature", rows,
                  ["# sample_rate_hz: 100"], name="ragged.csv")
    _refused(path, r"line 8: 5 fields, the header has 4", ignore_columns=["temperature"])


def test_unknown_column_hint_names_the_missing_target_in_cli_syntax(tmp_path):
    rows, _ = _rows()
    path = _write(tmp_path, "time,Motor voltage (V),accel", rows)
    _refused(path, r"line 1: column 2 'Motor voltage \(V\)' is unknown \(expected time_s, "
                   r"voltage_v, tip_accel_m_s2 or an alias\); read it with --column "
                   r"'voltage_v=Motor voltage \(V\)' or leave it out with --ignore-column "
                   r"'Motor voltage \(V\)'$")
    path = _write(tmp_path, "time,voltage,sensor", rows, name="s.csv")
    _refused(path, r"line 1: column 3 'sensor' is unknown .*; read it with --column "
                   r"tip_accel_m_s2=sensor or leave")
    path = _write(tmp_path, "time,volt_in,sensor", rows, name="two.csv")
    _refused(path, r"line 1: column 2 'volt_in' is unknown .*--column NAME=volt_in \(NAME one "
                   r"of voltage_v, tip_accel_m_s2\)")


@pytest.mark.parametrize(("column", "value"), [(1, "0"), (2, "0"), (2, "1.5")],
                         ids=["voltage-zero", "accel-zero", "accel-constant"])
def test_constant_channel_is_refused_by_name(tmp_path, column, value):
    rows, _ = _rows()
    rows = [",".join(value if i == column else c for i, c in enumerate(r.split(",")))
            for r in rows]
    name = ("voltage_v", "tip_accel_m_s2")[column - 1]
    path = _write(tmp_path, "time_s,voltage_v,tip_accel_m_s2", rows)
    _refused(path, rf"column '{name}' is constant \({value} on all 40 data lines\): a silent "
                   r"channel")


@pytest.mark.parametrize(("cell", "pattern"), [
    ("1e154", r"line 7, column 'tip_accel_m_s2': 1e\+154 \(in SI units\) is beyond \+-1e\+100"),
    ("-1.7e308", r"line 7, column 'tip_accel_m_s2': -1\.7e\+308 .* is beyond"),
    ("1e400", r"line 7, column 'tip_accel_m_s2': '1e400' is not finite"),
    ("\u00b0", r"line 7, column 'tip_accel_m_s2': '°' is not a number"),
    ("\u0661", r"line 7, column 'tip_accel_m_s2': '١' is not a number"),
    ("\u00a01.0", r"line 7, column 'tip_accel_m_s2': '\\xa01\.0' is not a number"),
    ("1_0", r"line 7, column 'tip_accel_m_s2': '1_0' is not a number"),
    ("1\x00", r"line 7, column 'tip_accel_m_s2': '1\\x00' is not a number"),
    ("", r"line 7, column 'tip_accel_m_s2': is empty"),
    ("NA", r"line 7, column 'tip_accel_m_s2': 'NA' is not a number"),
    ("1" * 140_000, r"line 7, column 'tip_accel_m_s2': '1{60}'\.\.\. \(140000 characters\) is "
                    r"not finite"),
], ids=["huge", "max-float", "overflow", "degree", "arabic-digit", "nbsp", "underscore", "nul",
        "empty", "NA", "long-field"])
def test_bad_cells_are_located(tmp_path, cell, pattern):
    rows, _ = _rows()
    rows[5] = rows[5].rsplit(",", 1)[0] + "," + cell
    path = tmp_path / "log.csv"
    path.write_text("time_s,voltage_v,tip_accel_m_s2\n" + "\n".join(rows) + "\n",
                    encoding="utf-8")
    _refused(path, pattern)


def test_latin1_byte_after_the_first_row_is_located(tmp_path):
    rows, _ = _rows()
    body = "\n".join(["time_s,voltage_v,tip_accel_m_s2", *rows]).encode()
    lines = body.split(b"\n")
    lines[30] += "°".encode("latin-1")
    path = tmp_path / "latin1.csv"
    path.write_bytes(b"\n".join(lines) + b"\n")
    _refused(path, r"line 31: byte 0xb0 at position \d+ is not UTF-8 text \(save the log as "
                   r"UTF-8\)$")
    path.write_bytes("# note: 25 °C\n".encode("latin-1") + body)
    _refused(path, r"line 1: byte 0xb0 at position 12 is not UTF-8 text")


def test_tiny_signal_and_absurd_rates_are_refused(tmp_path):
    rows, _ = _rows()
    tiny = [",".join([*r.split(",")[:2], f"{float(r.split(',')[2]) * 1e-160!r}"])
            for r in rows]
    path = _write(tmp_path, "time_s,voltage_v,tip_accel_m_s2", tiny)
    _refused(path, r"column 'tip_accel_m_s2': its largest magnitude .* is below 1e-100")
    path = _write(tmp_path, "time_s,voltage_v,tip_accel_m_s2", rows,
                  ["# sample_rate_hz: 1e308"], name="fast.csv")
    _refused(path, r"line 1: metadata sample_rate_hz: 1e\+308 is not a sample rate in "
                   r"\[1e-09, 1e\+09\] Hz")
    _refused(path, r"sample rate 1e\+10 Hz given as option sample_rate_hz is outside",
             sample_rate_hz=1e10)
    fine = [",".join([f"{i * 1e-12!r}", *r.split(",")[1:]]) for i, r in enumerate(rows)]
    path = _write(tmp_path, "time_s,voltage_v,tip_accel_m_s2", fine, name="ps.csv")
    _refused(path, r"sample rate 1e\+12 Hz inferred from column 'time_s' read as seconds is "
                   r"outside \[1e-09, 1e\+09\] Hz")


@pytest.mark.parametrize(("line", "pattern"), [
    ("# elbow_angle_deg: 1e300", r"line 1: metadata elbow_angle_deg: 1e\+300 is not an angle"),
    ("# kp_v_per_rad: -2", r"line 1: metadata kp_v_per_rad: -2 is not a gain in \[0, 1e6\]"),
    ("# n_modes: 2.5", r"line 1: metadata n_modes: 2\.5 is not a whole number in \[1, 1000\]"),
    ("# seed: -1", r"line 1: metadata seed: -1 is not a whole number in \[0, 2\^128-1\]"),
    ("# servo_rate_hz: 0", r"line 1: metadata servo_rate_hz: 0 is not a positive number"),
    ("# params_sha256: abc", r"line 1: metadata params_sha256: 'abc' is not 64 hexadecimal"),
    ("# sample_rate_hz: \u0661\u0660\u0660", r"line 1: metadata sample_rate_hz: '١٠٠' is not a "
                                             r"positive number"),
], ids=["angle", "kp", "n-modes", "seed", "servo-rate", "digest", "arabic-digits"])
def test_header_metadata_is_checked(tmp_path, line, pattern):
    rows, _ = _rows()
    _refused(_write(tmp_path, "time_s,voltage_v,tip_accel_m_s2", rows, [line]), pattern)


def test_simulator_header_keys_are_read(tmp_path):
    t, v, a = _signals()
    digest = "0123456789abcdef" * 4
    meta = {"elbow_angle_deg": 30.0, "sample_rate_hz": 100.0, "kp_v_per_rad": 8.7,
            "n_modes": 5, "servo_rate_hz": "continuous", "seed": 3, "params_sha256": digest,
            "accel_unit": "m/s^2", "huge": "1" * 5000}
    log = read_log(write_log(tmp_path / "log.csv", t, v, a, meta))
    assert log.metadata["params_sha256"] == digest and log.metadata["n_modes"] == 5
    assert log.metadata["huge"] == "1" * 5000  # kept as text: as a float it would be inf
    assert log.notes == ()


def test_lone_cr_line_ends_and_trailing_blank_lines(tmp_path):
    rows, (_, v, _) = _rows()
    path = tmp_path / "cr.csv"
    path.write_bytes(("time_s,voltage_v,tip_accel_m_s2\r" + "\r".join(rows) + "\r \r\t\r\r")
                     .encode())
    log = read_log(path)
    np.testing.assert_array_equal(log.voltage_v, v)
    rows.insert(10, " ")
    path.write_text("time_s,voltage_v,tip_accel_m_s2\n" + "\n".join(rows) + "\n")
    _refused(path, r"line 12: empty line inside the data")


def test_not_a_regular_file_is_refused(tmp_path):
    _refused(tmp_path, r"not a regular file")
