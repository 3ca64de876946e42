"""Write the small DAQ-format files of tests/data/daq with each format's own library.

Run from anywhere: ``python tests/data/daq/make_files.py``. Every file holds the same
synthetic hammer record (:func:`record`): a half-sine force pulse and the acceleration of two
damped modes, 1024 samples at 2048 Hz, with the metadata ``sample_rate_hz`` and
``elbow_angle_deg``. The tests derive their expected values from :func:`record`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SAMPLE_RATE_HZ = 2048.0
N_SAMPLES = 1024
ELBOW_ANGLE_DEG = 30.0
G_M_S2 = 9.80665


def record() -> dict[str, np.ndarray]:
    """time [s], force [N] (half sine 400 N, 2 ms, from 10 ms) and acceleration [m/s²]."""
    t = np.arange(N_SAMPLES) / SAMPLE_RATE_HZ
    pulse = (t >= 0.010) & (t < 0.012)
    force = np.where(pulse, 400.0 * np.sin(np.pi * (t - 0.010) / 0.002), 0.0)
    tau = np.clip(t - 0.010, 0.0, None)
    accel = sum(a * np.exp(-z * 2 * np.pi * f * tau) * np.sin(2 * np.pi * f * tau)
                for a, f, z in ((30.0, 95.0, 0.02), (12.0, 310.0, 0.01)))
    return {"time_s": t, "force": force, "accel": accel}


def write_tdms(path: Path) -> None:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    r = record()
    step = 1.0 / SAMPLE_RATE_HZ
    with TdmsWriter(path) as writer:
        writer.write_segment([
            RootObject(properties={"elbow_angle_deg": ELBOW_ANGLE_DEG, "title": "hammer"}),
            GroupObject("hammer test"),
            ChannelObject("hammer test", "force", r["force"],
                          properties={"unit_string": "N", "wf_increment": step}),
            ChannelObject("hammer test", "accel", r["accel"],
                          properties={"unit_string": "m/s^2", "wf_increment": step}),
        ])


def write_uff(path: Path, binary: bool) -> None:
    import pyuff

    r = record()
    sets = []
    for node, (name, unit) in enumerate((("force", "N"), ("accel", "m/s^2")), start=1):
        sets.append(pyuff.prepare_58(
            binary=int(binary), id1=name, id2="hammer", func_type=1, rsp_node=node, rsp_dir=1,
            ref_node=1, ref_dir=1, ord_data_type=4, num_pts=N_SAMPLES, abscissa_spacing=1,
            abscissa_min=0.0, abscissa_inc=1.0 / SAMPLE_RATE_HZ, abscissa_spec_data_type=17,
            abscissa_axis_units_lab="s", ordinate_spec_data_type=13 if node == 1 else 12,
            ordinate_axis_units_lab=unit, orddenom_spec_data_type=0,
            orddenom_axis_units_lab="", data=r[name], x=r["time_s"]))
    if path.exists():
        path.unlink()
    pyuff.UFF(str(path)).write_sets(sets, mode="add")


def write_mat_v5(path: Path) -> None:
    import scipy.io

    r = record()
    scipy.io.savemat(path, {"force": r["force"][:, None], "accel": r["accel"][:, None],
                            "sample_rate_hz": SAMPLE_RATE_HZ,
                            "elbow_angle_deg": ELBOW_ANGLE_DEG, "accel_unit": "m/s^2"},
                     do_compression=True)


def write_mat_v73(path: Path) -> None:
    """A version 7.3 MAT-file as MATLAB lays it out: a 512-byte header, then HDF5."""
    import h5py

    r = record()
    with h5py.File(path, "w", userblock_size=512) as handle:
        for name in ("force", "accel"):
            data = handle.create_dataset(name, data=r[name][None, :])  # MATLAB: 1 x n
            data.attrs["MATLAB_class"] = np.bytes_("double")
        for name, value in (("sample_rate_hz", SAMPLE_RATE_HZ),
                            ("elbow_angle_deg", ELBOW_ANGLE_DEG)):
            data = handle.create_dataset(name, data=np.array([[value]]))
            data.attrs["MATLAB_class"] = np.bytes_("double")
        text = handle.create_dataset("accel_unit",
                                     data=np.array([[ord(c)] for c in "m/s^2"], np.uint16))
        text.attrs["MATLAB_class"] = np.bytes_("char")
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created by: flexarm tests HDF5 schema 1.00 ."
    header = header.ljust(116) + b"\x00" * 8 + b"\x00\x02" + b"IM"
    with open(path, "r+b") as handle:
        handle.write(header.ljust(512, b"\x00"))


def write_hdf5(path: Path) -> None:
    import h5py

    r = record()
    with h5py.File(path, "w") as handle:
        handle.attrs["sample_rate_hz"] = SAMPLE_RATE_HZ
        handle.attrs["elbow_angle_deg"] = ELBOW_ANGLE_DEG
        handle.create_dataset("hammer/force", data=r["force"]).attrs["unit"] = "N"
        # The tip accelerometer's channel in g: the reader scales it to m/s².
        handle.create_dataset("sensors/tip", data=r["accel"] / G_M_S2).attrs["unit"] = "g"


def main() -> None:
    write_tdms(HERE / "hammer.tdms")
    write_uff(HERE / "hammer.uff", binary=False)
    write_uff(HERE / "hammer_58b.uff", binary=True)
    write_mat_v5(HERE / "hammer_v5.mat")
    write_mat_v73(HERE / "hammer_v73.mat")
    write_hdf5(HERE / "hammer.h5")
    for path in sorted(HERE.iterdir()):
        if path.suffix != ".py":
            print(f"{path.name}: {path.stat().st_size} bytes")


if __name__ == "__main__":
    main()
