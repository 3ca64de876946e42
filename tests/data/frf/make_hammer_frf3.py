"""Write hammer_frf3.uff: three measured accelerance FRFs in one UFF data-set 58b file.

The source is pyFRF's public hammer measurement (https://github.com/ladisk/pyFRF, files
``data/measurements_1.npy`` ... ``measurements_3.npy`` as the repository held them from 2016 to
2019; arrays of time [s], force [N] and acceleration [m/s^2], 25 600 samples at 25.6 kHz). Each
FRF is one hit: H = A / F of the DFTs of the whole 1 s record (boxcar, one average, 1 Hz bins),
kept from 500 to 3200 Hz, rounded to single precision (7 digits, as an analyser stores it) and
written as double-precision complex numbers (ordinate data type 6, what pyuff writes).

Usage: python make_hammer_frf3.py MEASUREMENTS_DIR OUTPUT.uff
"""

import sys
from pathlib import Path

import numpy as np
import pyuff

LOW_HZ, HIGH_HZ = 500.0, 3200.0


def main(folder: Path, output: Path) -> None:
    sets = []
    for hit in (1, 2, 3):
        time_s, force_n, accel = np.load(folder / f"measurements_{hit}.npy")
        frequency_hz = np.fft.rfftfreq(time_s.size, np.mean(np.diff(time_s)))
        frf = np.fft.rfft(accel) / np.fft.rfft(force_n)
        keep = (frequency_hz >= LOW_HZ - 1e-6) & (frequency_hz <= HIGH_HZ + 1e-6)
        f = frequency_hz[keep]
        sets.append(pyuff.prepare_58(
            binary=1, func_type=4, id1=f"hit {hit}",
            id2=f"pyFRF hammer hit {hit}: accelerance A/F of the whole 1 s record, boxcar",
            id3="n_averages 1",
            id4="input Force (N)", id5="output Acceleration (m/s^2)",
            rsp_node=1, rsp_dir=3, ref_node=1, ref_dir=3, load_case_id=hit,
            ord_data_type=5, num_pts=f.size, abscissa_spacing=1,
            abscissa_min=float(f[0]), abscissa_inc=float(f[1] - f[0]),
            abscissa_spec_data_type=18, abscissa_axis_units_lab="Hz",
            ordinate_spec_data_type=12, ordinate_axis_units_lab="m/s^2",
            orddenom_spec_data_type=13, orddenom_axis_units_lab="N",
            data=frf[keep].astype(np.complex64).astype(complex), x=f))
    output.unlink(missing_ok=True)
    pyuff.UFF(str(output)).write_sets(sets, mode="add")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
