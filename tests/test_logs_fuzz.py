"""Mutated logs through read_log: only LogFormatError may escape, each read is quick.

The mutations are those that found defects in the reader: truncation, byte flips, random
unicode (incl. digits and spaces of other scripts), invalid UTF-8 (a latin-1 degree sign),
huge and tiny numbers, NUL bytes, long lines and fields, wide headers.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexarm.errors import FlexarmError, LogFormatError
from flexarm.identify.records import MAX_ABS_VALUE, read_log

# Each read of these small files takes milliseconds; 2 s is a bound that only a super-linear
# path (the quadratic duplicate check, a retry loop) would reach.
QUICK_S = 2.0


def _base_log(n=40) -> bytes:
    rng = np.random.default_rng(3)
    lines = ["# elbow_angle_deg: 45", "# sample_rate_hz: 100", "time_s,voltage_v,accel"]
    for i, (v, a) in enumerate(zip(rng.standard_normal(n), rng.standard_normal(n),
                                   strict=True)):
        lines.append(f"{i / 100:.2f},{v:.5f},{1e-3 * a:.6f}")
    return ("\n".join(lines) + "\n").encode()


BASE = _base_log()

_inserts = st.one_of(
    st.text(min_size=1, max_size=20).map(str.encode),
    st.sampled_from([b"\x00", b"\xb0", b"\xff\xfe", "\u0661\u0662".encode(),
                     "\u00a0".encode(), "\u2003".encode(), b"\r", b"\n\n", b",", b";",
                     b"\t", b"#", b"nan", b"inf", b"1e308", b"1e-320", b"-", b"e", b'"',
                     b"\xef\xbb\xbf", b"1" * 140_000, b"9e99999"]),
)


@st.composite
def mutated_logs(draw) -> bytes:
    data = bytearray(BASE)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "number"]))
        if not data:
            break
        at = draw(st.integers(0, len(data) - 1))
        if kind == "truncate":
            del data[at:]
        elif kind == "flip":
            data[at] = draw(st.integers(0, 255))
        elif kind == "insert":
            data[at:at] = draw(_inserts)
        elif kind == "delete":
            del data[at:at + draw(st.integers(1, 30))]
        else:  # replace a line's accel by a huge or tiny number
            lines = bytes(data).split(b"\n")
            row = draw(st.integers(0, len(lines) - 1))
            value = draw(st.sampled_from(["1e154", "-1.8e308", "1e-160", "5e-324", "1e101"]))
            lines[row] = lines[row].rsplit(b",", 1)[0] + b"," + value.encode()
            data = bytearray(b"\n".join(lines))
    return bytes(data)


def _read(path, **options):
    start = time.perf_counter()
    try:
        log = read_log(path, **options)
    except LogFormatError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(str(path))
        assert "cannot be read as numbers" not in message, message  # parsers disagree
        log = None
    elapsed = time.perf_counter() - start
    assert elapsed < QUICK_S, f"{elapsed:.2f} s"
    return log


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(data=mutated_logs())
def test_mutated_logs_are_read_or_refused(tmp_path, data):
    path = tmp_path / "mutant.csv"
    path.write_bytes(data)
    log = _read(path)
    if log is not None:
        values = log.data.to_numpy()
        assert np.isfinite(values).all()
        assert np.abs(values).max() <= MAX_ABS_VALUE
        assert log.n_samples >= 8


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=300))
def test_random_unicode_files(tmp_path, text):
    path = tmp_path / "text.csv"
    path.write_text(text, encoding="utf-8")
    _read(path)


@pytest.mark.parametrize("width", [10**5, 10**6], ids=["1e5-columns", "1e6-columns"])
def test_wide_header_is_refused_quickly(tmp_path, width):
    path = tmp_path / "wide.csv"
    path.write_text(",".join(f"c{i}" for i in range(width)) + "\n"
                    + ",".join(["1"] * width) + "\n")
    start = time.perf_counter()
    with pytest.raises(LogFormatError, match=rf"wide\.csv: line 1: {width} columns \(','-"
                                             r"separated\); a log has at most 1024"):
        read_log(path)
    # 0.3 s measured at 1e6 columns (splitting the line); 49 s at 1e5 when it was quadratic.
    assert time.perf_counter() - start < 5.0


@pytest.mark.parametrize("kind", ["unknown", "duplicate"])
def test_widest_accepted_header_is_checked_in_one_pass(tmp_path, kind):
    names = ["time_s", "voltage_v", "tip_accel_m_s2"] + [f"c{i}" for i in range(1021)]
    if kind == "duplicate":
        names[-1] = "c3"
    path = tmp_path / "wide.csv"
    path.write_text(",".join(names) + "\n" + ",".join(["1"] * len(names)) + "\n")
    start = time.perf_counter()
    with pytest.raises(LogFormatError) as info:
        read_log(path)
    assert time.perf_counter() - start < QUICK_S
    assert len(str(info.value)) < 500  # the header is not pasted whole into the message
    pattern = ("column 1024 'c3' duplicates column 7" if kind == "duplicate"
               else "column 4 'c0' is unknown")
    assert pattern in str(info.value)


def test_only_flexarm_errors_escape_read_options(tmp_path):
    path = tmp_path / "log.csv"
    path.write_bytes(BASE)
    for options in ({"sample_rate_hz": float("nan")}, {"sample_rate_hz": 1e308},
                    {"separator": "\n"}, {"decimal": "x"}, {"time_unit": "h"},
                    {"min_samples": 0}, {"time_tolerance": -1.0}, {"ignore_columns": ["x"]},
                    {"columns": {"time_s": "nope"}}):
        with pytest.raises(FlexarmError):
            read_log(path, **options)
