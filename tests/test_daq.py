"""The DAQ-format readers (flexarm.identify.records.daq): the same record from every format,
and clean refusals.

The files in tests/data/daq were written by tests/data/daq/make_files.py with each format's
own library (npTDMS, pyuff, scipy.io, h5py); the expected samples are its closed-form
:func:`record`, recomputed here, not read back from a reader.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from flexarm.errors import LogFormatError
from flexarm.identify.records import daq, read_log, write_log

DATA = Path(__file__).parent / "data" / "daq"
_spec = importlib.util.spec_from_file_location("make_files", DATA / "make_files.py")
make_files = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_files)

NAMES = {"voltage_v": "force", "tip_accel_m_s2": "accel"}
H5_NAMES = {"voltage_v": "hammer/force", "tip_accel_m_s2": "sensors/tip"}
FILES = {  # file -> (mapping, relative tolerance of the samples, of the sample rate)
    # binary float64 formats store the samples exactly
    "hammer.tdms": (NAMES, 0.0, 0.0),
    "hammer_v5.mat": (NAMES, 0.0, 0.0),
    "hammer_v73.mat": (NAMES, 0.0, 0.0),
    # the tip channel stored in g: one rounding in the division and one in the product
    "hammer.h5": (H5_NAMES, 4e-16, 0.0),
    # UFF 58 (ASCII or binary 58b) writes its header's abscissa increment as E13.5 (6
    # digits): 1/2048 s = 4.8828125e-4 s becomes 4.88281E-04, 1.05e-6 off (relative)
    "hammer_58b.uff": (NAMES, 0.0, 1.1e-6),
    # ASCII 58 writes the ordinates with 12 significant digits: rounding <= 5e-12 relative
    "hammer.uff": (NAMES, 5e-12, 1.1e-6),
}


def _one_line(exc: pytest.ExceptionInfo, path: Path) -> str:
    message = str(exc.value)
    assert "\n" not in message
    assert message.startswith(str(path)), message
    return message


@pytest.mark.parametrize("name", FILES)
def test_every_format_gives_the_generated_record(name):
    mapping, rtol, rate_rtol = FILES[name]
    expected = make_files.record()
    log = daq.read_measurement(DATA / name, columns=mapping)
    assert log.n_samples == make_files.N_SAMPLES
    assert log.sample_rate_hz == pytest.approx(make_files.SAMPLE_RATE_HZ, rel=rate_rtol, abs=0)
    np.testing.assert_allclose(log.voltage_v, expected["force"], rtol=rtol, atol=0)
    # acceleration: absolute tolerance of rtol at the channel's peak (rounding near zero);
    # at least 4 eps of it, as the record is recomputed here with numpy's exp and sin, whose
    # SIMD paths differ by an ulp between CPUs (AVX2 against AVX-512: 3.6e-15 at a peak of 33
    # seen between the machine that wrote the files and another)
    peak = np.max(np.abs(expected["accel"]))
    np.testing.assert_allclose(log.tip_accel_m_s2, expected["accel"], rtol=0,
                               atol=max(rtol, np.finfo(float).eps) * peak * 4)
    np.testing.assert_allclose(log.time_s, np.arange(log.n_samples) / log.sample_rate_hz)
    assert log.source == DATA / name
    assert log.input_name == mapping["voltage_v"]


@pytest.mark.parametrize("name", ["hammer.tdms", "hammer_v5.mat", "hammer_v73.mat",
                                  "hammer.h5"])
def test_metadata_from_properties_attributes_and_variables(name):
    log = daq.read_measurement(DATA / name, columns=FILES[name][0])
    assert log.theta2_deg == make_files.ELBOW_ANGLE_DEG


def test_units_stated_by_the_file():
    h5 = daq.read_hdf5(DATA / "hammer.h5", columns=H5_NAMES)
    assert h5.accel_unit == "g"  # the 'unit' attribute; data scaled by g to m/s^2
    assert any("read in g" in note for note in h5.notes)
    tdms = daq.read_tdms(DATA / "hammer.tdms", columns=NAMES)
    assert tdms.accel_unit == "m/s^2"
    assert any("kept in its own unit N" in note for note in tdms.notes)


def test_the_same_record_through_read_log(tmp_path):
    """A CSV of the record and the TDMS file give the same Log data (one validation)."""
    from nptdms import TdmsFile

    # the TDMS file's own samples (recomputing the record could differ by an ulp: see above)
    group = TdmsFile.read(DATA / "hammer.tdms")["hammer test"]
    r = {"time_s": make_files.record()["time_s"], "force": group["force"][:],
         "accel": group["accel"][:]}
    csv = write_log(tmp_path / "hammer.csv", r["time_s"], r["force"], r["accel"],
                    {"sample_rate_hz": make_files.SAMPLE_RATE_HZ})
    a = daq.read_measurement(csv)
    b = daq.read_measurement(DATA / "hammer.tdms", columns=NAMES)
    np.testing.assert_array_equal(a.data.to_numpy(), b.data.to_numpy())


def test_generated_files_are_small():
    for path in DATA.iterdir():
        assert path.stat().st_size < 100_000, path.name


# --- refusals -------------------------------------------------------------------------------

def _corrupt(name: str, raw: bytes, how: str) -> bytes:
    if how == "truncated":
        return raw[: int(len(raw) * 0.9)]
    # wrong magic: the bytes each format identifies itself by
    if name.endswith((".tdms", ".h5")):
        return b"XXXX" + raw[4:]  # 'TDSm' lead-in, HDF5 signature
    if name.endswith("v5.mat"):
        return raw[:124] + b"\x07\x07XX" + raw[128:]  # version and endian indicator
    if name.endswith("v73.mat"):
        return raw[:512] + b"XXXX" + raw[516:]  # the HDF5 signature after MATLAB's 512 bytes
    return raw.replace(b"-1", b"XX", 1)  # UFF: the first data-set delimiter


READABLE = {  # how each corrupted file is refused
    "hammer.tdms": {"truncated": "not a readable TDMS file", "magic": "not a readable TDMS"},
    "hammer.uff": {"truncated": "not a readable UFF file", "magic": "no data-set 58"},
    "hammer_58b.uff": {"truncated": "not a readable UFF file", "magic": "no data-set 58"},
    "hammer_v5.mat": {"truncated": "not a readable MAT file", "magic": "not a readable MAT"},
    "hammer_v73.mat": {"truncated": "not a readable MAT", "magic": "not a readable MAT"},
    "hammer.h5": {"truncated": "not a readable HDF5", "magic": "not a readable HDF5"},
}


@pytest.mark.parametrize("how", ["truncated", "magic"])
@pytest.mark.parametrize("name", FILES)
def test_corrupted_file_is_refused_in_one_line(name, how, tmp_path):
    path = tmp_path / name
    path.write_bytes(_corrupt(name, (DATA / name).read_bytes(), how))
    with pytest.raises(LogFormatError) as exc:
        daq.read_measurement(path, columns=FILES[name][0])
    assert READABLE[name][how] in _one_line(exc, path)


@pytest.mark.parametrize("name", FILES)
def test_missing_channel_is_refused_by_name(name):
    mapping = {**FILES[name][0], "voltage_v": "hammer_force_2"}
    with pytest.raises(LogFormatError, match=r"no column 'hammer_force_2' in the header"
                       ) as exc:
        daq.read_measurement(DATA / name, columns=mapping)
    _one_line(exc, DATA / name)


@pytest.mark.parametrize("name", FILES)
def test_unmapped_channels_are_refused_as_in_csv(name):
    with pytest.raises(LogFormatError, match=r"is unknown .*--column") as exc:
        daq.read_measurement(DATA / name)
    _one_line(exc, DATA / name)


@pytest.mark.parametrize("name", FILES)
def test_empty_file_is_refused(name, tmp_path):
    path = tmp_path / name
    path.write_bytes(b"")
    with pytest.raises(LogFormatError) as exc:
        daq.read_measurement(path, columns=FILES[name][0])
    _one_line(exc, path)


def _h5(path: Path, **attrs) -> Path:
    import h5py

    r = make_files.record()
    with h5py.File(path, "w") as handle:
        for key, value in attrs.items():
            handle.attrs[key] = value
        handle.create_dataset("force", data=r["force"])
        handle.create_dataset("accel", data=r["accel"])
    return path


def test_the_checks_of_read_log_apply(tmp_path):
    """Sample-rate bounds, a header value out of range, a constant channel: read_log's own
    messages, located by attribute or channel instead of line."""
    with pytest.raises(LogFormatError, match=r"root attribute: metadata sample_rate_hz: "
                                             r"-5\.0 is not a positive number"):
        daq.read_hdf5(_h5(tmp_path / "a.h5", sample_rate_hz=-5.0), columns=NAMES)
    with pytest.raises(LogFormatError, match=r"metadata elbow_angle_deg: 400\.0 is not an "
                                             r"angle"):
        daq.read_hdf5(_h5(tmp_path / "b.h5", sample_rate_hz=100.0, elbow_angle_deg=400.0),
                      columns=NAMES)
    with pytest.raises(LogFormatError, match=r"no time column and no sample rate"):
        daq.read_hdf5(_h5(tmp_path / "c.h5"), columns=NAMES)
    with pytest.raises(LogFormatError, match=r"sample rate stated differently"):
        daq.read_hdf5(_h5(tmp_path / "d.h5", sample_rate_hz=100.0), columns=NAMES,
                      sample_rate_hz=200.0)
    import h5py

    path = _h5(tmp_path / "e.h5", sample_rate_hz=100.0)
    with h5py.File(path, "a") as handle:
        del handle["accel"]
        handle.create_dataset("accel", data=np.full(make_files.N_SAMPLES, 0.5))
    with pytest.raises(LogFormatError, match=r"column 'accel' is constant"):
        daq.read_hdf5(path, columns=NAMES)


def test_a_time_channel_is_checked_for_uniform_sampling(tmp_path):
    import scipy.io

    r = make_files.record()
    t = r["time_s"].copy()
    t[500] = t[499]  # a repeated time stamp
    path = tmp_path / "t.mat"
    scipy.io.savemat(path, {"time": t, "force": r["force"], "accel": r["accel"]})
    with pytest.raises(LogFormatError, match=r"sample 501, column 'time': time .* repeats"):
        daq.read_mat(path, columns=NAMES)
    scipy.io.savemat(path, {"time": r["time_s"], "force": r["force"], "accel": r["accel"],
                            "sample_rate_hz": make_files.SAMPLE_RATE_HZ})
    assert daq.read_mat(path, columns=NAMES).sample_rate_hz == pytest.approx(
        make_files.SAMPLE_RATE_HZ, rel=1e-12)


def test_channels_of_different_lengths_and_matrices_are_refused(tmp_path):
    import scipy.io

    r = make_files.record()
    path = tmp_path / "m.mat"
    scipy.io.savemat(path, {"force": r["force"][:-3], "accel": r["accel"],
                            "sample_rate_hz": 2048.0})
    with pytest.raises(LogFormatError, match=r"different lengths: 'force' 1021, 'accel' 1024"):
        daq.read_mat(path, columns=NAMES)
    scipy.io.savemat(path, {"force": np.ones((4, 3)), "accel": r["accel"],
                            "sample_rate_hz": 2048.0})
    with pytest.raises(LogFormatError, match=r"'force' is a 4x3 array"):
        daq.read_mat(path, columns=NAMES)


def test_tdms_increments_that_disagree_are_refused(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    r = make_files.record()
    path = tmp_path / "two_rates.tdms"
    with TdmsWriter(path) as writer:
        writer.write_segment([
            ChannelObject("g", "force", r["force"], properties={"wf_increment": 1e-3}),
            ChannelObject("g", "accel", r["accel"], properties={"wf_increment": 2e-3})])
    with pytest.raises(LogFormatError, match=r"one record has one sample rate"):
        daq.read_tdms(path, columns=NAMES)


def test_uff_other_than_a_time_response_is_refused(tmp_path):
    import pyuff

    path = tmp_path / "frf.uff"
    frf = pyuff.prepare_58(
        binary=0, id1="H", func_type=4, rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1,
        ord_data_type=5, num_pts=16, abscissa_spacing=1, abscissa_min=0.0, abscissa_inc=1.0,
        abscissa_spec_data_type=18, ordinate_spec_data_type=12,
        orddenom_spec_data_type=13, data=np.ones(16, complex), x=np.arange(16.0))
    pyuff.UFF(str(path)).write_sets([frf], mode="add")
    with pytest.raises(LogFormatError, match=r"data-set 1 'H' has function type 4 \(an FRF: "
                                             r"read the file with "
                                             r"flexarm\.identify\.records\.read_frf.*\), "
                                             r"not a time response"):
        daq.read_uff(path)


def test_read_measurement_dispatch_and_options(tmp_path):
    with pytest.raises(LogFormatError, match=r"unknown measurement format '\.wav'"):
        daq.read_measurement(tmp_path / "x.wav")
    with pytest.raises(LogFormatError, match=r"no such file"):
        daq.read_measurement(tmp_path / "x.h5")
    with pytest.raises(LogFormatError, match=r"separator applies to CSV logs only"):
        daq.read_measurement(DATA / "hammer.h5", columns=H5_NAMES, separator=";")
    with pytest.raises(LogFormatError, match=r"time_unit 'min' is not one of"):
        daq.read_measurement(DATA / "hammer.h5", columns=H5_NAMES, time_unit="min")
    # the suffix's case does not matter; .tsv goes to read_log
    upper = tmp_path / "HAMMER.H5"
    upper.write_bytes((DATA / "hammer.h5").read_bytes())
    assert daq.read_measurement(upper, columns=H5_NAMES).n_samples == make_files.N_SAMPLES
    impact = Path(__file__).parents[1] / "data" / "impact_test_1.tsv"
    columns = {"time_s": "X_Value", "voltage_v": "Force (N)",
               "tip_accel_m_s2": "Acceleration (m/s^2)"}
    a = daq.read_measurement(impact, columns=columns)
    b = read_log(impact, columns=columns)
    np.testing.assert_array_equal(a.data.to_numpy(), b.data.to_numpy())


def test_messages_locate_samples_not_lines(tmp_path):
    import h5py

    path = _h5(tmp_path / "big.h5", sample_rate_hz=100.0)
    with h5py.File(path, "a") as handle:
        data = handle["accel"][()]
        data[7] = 1e200
        handle["accel"][...] = data
    with pytest.raises(LogFormatError) as exc:
        daq.read_hdf5(path, columns=NAMES)
    assert re.search(r"sample 8, column 'accel': 1e\+200", str(exc.value)), exc.value


def test_tdms_groups_name_channels_and_a_time_channel_in_ms(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    r = make_files.record()
    path = tmp_path / "groups.tdms"
    with TdmsWriter(path) as writer:
        writer.write_segment([
            ChannelObject("hammer", "force", r["force"], properties={"unit_string": "N"}),
            ChannelObject("sensors", "tip", r["accel"] / 9.80665,
                          properties={"unit_string": "g"}),
            ChannelObject("sensors", "time", 1e3 * r["time_s"],
                          properties={"unit_string": "ms"})])
    log = daq.read_tdms(path, columns={"voltage_v": "hammer/force",
                                       "tip_accel_m_s2": "sensors/tip",
                                       "time_s": "sensors/time"})
    # the time channel in ms, read through read_log's unit rules: 2048 Hz, times in s
    assert log.time_unit == "ms" and log.accel_unit == "g"
    assert log.sample_rate_hz == pytest.approx(make_files.SAMPLE_RATE_HZ, rel=1e-12)
    np.testing.assert_allclose(log.time_s, r["time_s"], rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose(log.tip_accel_m_s2, r["accel"], rtol=0, atol=1e-13)


def test_text_metadata_keys_stay_text(tmp_path):
    path = _h5(tmp_path / "sha.h5", sample_rate_hz=100.0, params_sha256="1" * 64)
    log = daq.read_hdf5(path, columns=NAMES)
    assert log.metadata["params_sha256"] == "1" * 64
