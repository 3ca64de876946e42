"""Measured FRFs as input: the file readers, the identification of FRFs, the command line.

The real data: tests/data/frf/hammer_frf3.uff, three measured accelerance FRFs (three hammer
hits of pyFRF's laboratory structure, one UFF 58b file; provenance in its README). The
independent fit is sdypy-EMA's LSCF and LSFD (sdypy-EMA 0.31.0, MIT), run once on the same
file and recorded below, because CI does not install it: importing it takes 4-5.5 s here and
imports matplotlib.pyplot, tqdm and pyuff at import, too heavy for a test extra. How it was run::

    m = sdypy.EMA.Model(frf=H.T, freq=f, lower=600, upper=3100, pol_order_high=100,
                        frf_type="accelerance")
    m.get_poles(method="lscf")
    # per mode, the pole nearest it at every order 30-100: median and 10-90 % range
    m.select_closest_poles([810.31, 823.46, 851.58, 899.98, 1518.13, 2066.4, 2640.26,
                            3007.58, 3035.30])
    H, A = m.get_constants(whose_poles="own", FRF_ind="all")   # LSFD: the shapes A[:, k]
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from flexarm.cli import main
from flexarm.errors import IdentificationError, LogFormatError

HAMMER = Path(__file__).resolve().parent / "data" / "frf" / "hammer_frf3.uff"

# sdypy-EMA LSCF on hammer_frf3.uff (600-3100 Hz, orders 30-100): for each strong mode the
# median over orders of the pole nearest it and its 10 % and 90 % points [Hz]. Its poles scatter
# by 0.2-2 Hz over the orders on these single-average FRFs.
SDYPY_POLES_HZ = {
    810: (810.297, 809.906, 810.504),
    851: (851.324, 850.365, 852.458),
    900: (900.032, 899.962, 900.308),
    2640: (2640.219, 2640.111, 2640.354),
    3008: (3007.241, 3006.288, 3008.630),
    3035: (3035.347, 3034.244, 3036.459),
}
# sdypy-EMA LSFD shapes over the three FRFs (its modal constants A[:, k] at its poles of order
# 100: 810.326, 851.007, 900.043, 2640.131, 3006.920, 3035.241 Hz), unit norm, largest entry
# real and positive.
SDYPY_SHAPES = {
    810: [0.58510 + 0j, 0.57217 + 0.00519j, 0.57465 + 0.00552j],
    851: [0.52941 - 0.04033j, 0.58327 - 0.00784j, 0.61468 + 0j],
    900: [0.56995 + 0.00595j, 0.57996 + 0.00311j, 0.58202 + 0j],
    2640: [0.56919 + 0.00252j, 0.57820 + 0.00168j, 0.58455 + 0j],
    3008: [0.59501 + 0j, 0.56594 - 0.00189j, 0.57067 + 0.00104j],
    3035: [0.58410 + 0j, 0.56820 - 0.00675j, 0.57953 - 0.00859j],
}
# The command of docs/identification.md: the eight most prominent peaks of the summed |H| in
# 600-3100 Hz (above 3100 Hz the FRFs of hit 1 are noise near an antiresonance).
COMMAND = ["identify", str(HAMMER), "--n-peaks", "8", "--band", "600:3100"]


@pytest.fixture(scope="module")
def hammer_json(tmp_path_factory):
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main([*COMMAND, "--format", "json"]) == 0
    return json.loads(out.getvalue())


def _nearest(fits, f0):
    return min(fits, key=lambda fit: abs(fit["frequency_hz"] - f0))


# --- reading ---------------------------------------------------------------------------------

def test_read_frf_of_the_measured_uff_file():
    from flexarm.identify.records import is_frf_file, read_frf

    frf = read_frf(HAMMER)
    assert frf.frf.shape == (2701, 3, 1)
    assert frf.output_names == ("hit 1", "hit 2", "hit 3")
    assert frf.unit == "m/s^2/N" and frf.n_averages == 1 and frf.resolution_hz == 1.0
    assert np.all(np.isnan(frf.coherence))  # the file gives none: not known
    assert frf.frequency_hz[0] == 500.0 and frf.frequency_hz[-1] == 3200.0
    assert is_frf_file(HAMMER)


def test_the_time_reader_points_to_the_frf_reader():
    from flexarm.identify.records import read_uff

    with pytest.raises(LogFormatError, match=r"function type 4 \(an FRF: read the file with "
                                             r"flexarm\.identify\.records\.read_frf"):
        read_uff(HAMMER)


# --- the command line on three measured FRFs ------------------------------------------------

def test_six_strong_modes_from_the_command_line_against_sdypy_ema(hammer_json):
    """Each strong mode: inside the range of sdypy-EMA's own poles over its orders, and within
    0.05 Hz of their median for the four where they are stable to a few tenths (810, 900,
    2640, 3035 Hz: measured 0.010, 0.049, 0.042, 0.047 Hz). At 851 and 3008 Hz sdypy's poles
    spread over 2.1 and 2.3 Hz and the median differs by 0.25 and 0.34 Hz (at 851 Hz the
    whole-record fit of hit 1's time record gives 851.602 Hz)."""
    fits = hammer_json["fit"]
    assert len(fits) == 8 and hammer_json["input"] == "frf"
    for f0, (median, low, high) in SDYPY_POLES_HZ.items():
        fit = _nearest(fits, f0)
        assert low <= fit["frequency_hz"] <= high, (f0, fit["frequency_hz"])
        if f0 in (810, 900, 2640, 3035):
            assert abs(fit["frequency_hz"] - median) <= 0.05, (f0, fit["frequency_hz"])
        assert fit["at_bound"] is None
        lo, hi = fit["ci95_hz"]
        # the interval holds the fit and is narrow: a bin is 1 Hz, the fit resolves 0.1 Hz
        assert lo < fit["frequency_hz"] < hi and hi - lo < 0.2


def test_shapes_over_the_three_frfs_against_sdypy_ema_lsfd(hammer_json):
    """MAC >= 0.999 for five strong modes (measured 0.99986 to 0.999995); at 851 Hz sdypy's
    shape is taken at its order-100 pole 851.007 Hz, 0.3 Hz off its own median and 0.57 Hz
    off this fit, and the MAC is 0.9957. The shapes of three hits at one point are nearly
    uniform (MAC >= 0.9989 against (1, 1, 1)), so the complex entries are compared too: each
    within 0.012 of sdypy's in absolute value (unit-norm shapes) for those five modes."""
    from flexarm.identify.shapes import mac

    for f0, reference in SDYPY_SHAPES.items():
        fit = _nearest(hammer_json["fit"], f0)
        shape = np.array([s["re"] + 1j * s["im"] for s in fit["shape"]])
        value = float(mac(shape, np.array(reference)))
        if f0 == 851:
            assert value >= 0.99, value
            continue
        assert value >= 0.999, (f0, value)
        assert np.max(np.abs(shape - np.array(reference))) < 0.012, (f0, shape)


def test_lscf_on_the_measured_frfs_selects_the_six_strong_modes():
    """--method lscf --band 600:3100 --orders 2:60:2 (unit weights: one average, no
    coherence): the diagram selects eight poles, the six strong modes among them, and their
    fits meet the same checks against sdypy-EMA as the peaks' (measured 0.023, 0.049, 0.042,
    0.047 Hz from sdypy's median at 810, 900, 2640, 3035 Hz). With the default orders (2-40)
    or over 600-3200 Hz it misses 851 Hz (docs/identification.md, section 11)."""
    from flexarm.identify import identify_frf
    from flexarm.identify.records import read_frf

    result = identify_frf(read_frf(HAMMER), method="lscf", band=(600.0, 3100.0),
                          orders=range(2, 61, 2))
    fits = [{"frequency_hz": fit.frequency_hz} for fit in result.fits]
    assert result.lscf is not None and len(result.lscf.poles) == len(fits) == 8
    for f0, (median, low, high) in SDYPY_POLES_HZ.items():
        fit = _nearest(fits, f0)["frequency_hz"]
        assert low <= fit <= high, (f0, fit)
        if f0 in (810, 900, 2640, 3035):
            assert abs(fit - median) <= 0.05, (f0, fit)


def test_the_library_does_what_the_command_does(hammer_json):
    from flexarm.identify import identify_frf
    from flexarm.identify.records import read_frf

    result = identify_frf(read_frf(HAMMER), n_peaks=8, band=(600.0, 3100.0))
    assert [fit.frequency_hz for fit in result.fits] == pytest.approx(
        [fit["frequency_hz"] for fit in hammer_json["fit"]], rel=1e-12)
    assert result.shapes.mode_shape.shape == (8, 3)


def test_frf_csv_files_as_channels_give_the_same_identification(tmp_path, hammer_json):
    """The three FRFs written as three CSV files in the layout of --frf-csv (repr numbers:
    exact) and given together: three channels, the same fits as the UFF file."""
    from flexarm.identify.records import FRF_CSV_COLUMNS, read_frf

    frf = read_frf(HAMMER)
    paths = []
    for o, name in enumerate(("hit1", "hit2", "hit3")):
        path = tmp_path / f"{name}.csv"
        with open(path, "w", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(FRF_CSV_COLUMNS)
            for f, h in zip(frf.frequency_hz.tolist(), frf.frf[:, o, 0].tolist(), strict=True):
                writer.writerow([repr(f), repr(h.real), repr(h.imag), repr(abs(h)),
                                 repr(float(np.degrees(np.angle(h)))), "nan", 1])
        paths.append(path)
    out = tmp_path / "result.json"
    import contextlib

    with open(out, "w") as handle, contextlib.redirect_stdout(handle):
        status = main(["identify", *map(str, paths), "--n-peaks", "8", "--band", "600:3100",
                       "--format", "json", "--shapes-csv", str(tmp_path / "shapes.csv")])
    assert status == 0
    fits = json.loads(out.read_text())["fit"]
    assert [x["frequency_hz"] for x in fits] == pytest.approx(
        [x["frequency_hz"] for x in hammer_json["fit"]], rel=1e-12)
    rows = list(csv.DictReader(open(tmp_path / "shapes.csv")))
    assert len(rows) == 8 * 3 and {r["channel"] for r in rows} == {"hit1", "hit2", "hit3"}
    assert read_frf(*paths).output_names == ("hit1", "hit2", "hit3")


# --- the estimators on FRFs of a system written here -----------------------------------------

def _three_frfs(noise: float = 0.0, seed: int = 0):
    """Accelerances of a 3-mode system at three points (modal superposition written here),
    1-400 Hz at 0.5 Hz, optional complex noise relative to each FRF's RMS."""
    from flexarm.identify import FRF

    f = np.arange(1.0, 400.5, 0.5)
    iw = 2j * np.pi * f
    modes = [(60.0, 0.02, [1.0, 0.6, -0.4]), (150.0, 0.01, [0.5, -1.0, 0.8]),
             (280.0, 0.015, [0.9, 0.3, 1.0])]
    h = np.zeros((f.size, 3), complex)
    for fn, zeta, phi in modes:
        s = 2 * np.pi * fn * (-zeta + 1j * np.sqrt(1 - zeta**2))
        r = np.array(phi) * 1j * 50.0
        h += iw[:, None] ** 2 * (r / (iw[:, None] - s) + np.conj(r) / (iw[:, None] - np.conj(s)))
    if noise:
        rng = np.random.default_rng(seed)
        scale = np.sqrt(np.mean(np.abs(h) ** 2, axis=0))
        h += noise * scale * (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape))
    return FRF(f, h[:, :, None], np.full(h.shape, np.nan), None, 0.5,
                     output_names=("a", "b", "c")), modes


@pytest.mark.parametrize("method", ["peaks", "lscf"])
def test_exact_frfs_give_the_poles_and_shapes(method):
    from flexarm.identify import identify_frf
    from flexarm.identify.shapes import mac

    frf, modes = _three_frfs()
    result = identify_frf(frf, method=method, n_peaks=3)
    assert len(result.fits) == 3
    for fit, shape, (fn, zeta, phi) in zip(result.fits, result.shapes.mode_shape, modes,
                                           strict=True):
        # exact data: the residue model holds up to the cubic background, to 1e-5 relative
        assert fit.frequency_hz == pytest.approx(fn, rel=1e-5)
        assert fit.damping_ratio == pytest.approx(zeta, rel=1e-3)
        assert float(mac(shape, np.array(phi, complex))) > 0.99999


def test_noisy_frfs_intervals_cover_the_truth_and_are_narrow():
    """1 % complex noise on each FRF (the three most prominent peaks in 20-400 Hz; below,
    the noise is above the accelerance): over 20 noise draws (seeds 100-119, not used elsewhere),
    the 95 % frequency interval of the 150 Hz mode covers the truth in at least 16 (binomial
    P(X <= 15 | 20, 0.95) = 0.016; measured 18) and is narrower than 0.05 Hz (a tenth of a
    bin)."""
    from flexarm.identify import identify_frf

    covered = 0
    for seed in range(100, 120):
        frf, _ = _three_frfs(noise=0.01, seed=seed)
        fit = identify_frf(frf, n_peaks=3, band=(20.0, 400.0)).fits[1]
        lo, hi = fit.ci95_hz
        covered += lo <= 150.0 <= hi
        assert hi - lo < 0.05  # measured 0.010-0.013 Hz
    assert covered >= 16


# --- refusals --------------------------------------------------------------------------------

def test_records_and_frfs_together_are_refused(capsys):
    impact = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"
    assert main(["identify", str(HAMMER), str(impact)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a time record given with the measured FRFs" in err[0]


def test_record_options_are_refused_for_frfs(capsys):
    assert main(["identify", str(HAMMER), "--trigger", "5"]) == 2
    assert "--trigger: applies to time records, not to a file of measured FRFs" in \
        capsys.readouterr().err


def test_frf_csv_whose_abs_disagrees_is_refused_with_its_line(tmp_path):
    from flexarm.identify.records import FRF_CSV_COLUMNS, read_frf

    path = tmp_path / "bad.csv"
    path.write_text(",".join(FRF_CSV_COLUMNS) + "\n1.0,1.0,0.0,1.0,0.0,0.9,4\n"
                    "2.0,1.0,1.0,1.0,45.0,0.9,4\n")
    with pytest.raises(LogFormatError, match=r"bad\.csv: line 3: abs 1\.0 is not \|re \+ i im\|"):
        read_frf(path)


def test_frfs_on_other_frequencies_are_refused(tmp_path):
    from flexarm.identify.records import FRF_CSV_COLUMNS, read_frf

    paths = []
    for name, step in (("a", 1.0), ("b", 2.0)):
        path = tmp_path / f"{name}.csv"
        rows = [f"{k * step!r},1.0,0.0,1.0,0.0,nan,1" for k in range(1, 20)]
        path.write_text(",".join(FRF_CSV_COLUMNS) + "\n" + "\n".join(rows) + "\n")
        paths.append(path)
    with pytest.raises(LogFormatError, match=r"b\.csv: FRF 'b' is on other frequencies"):
        read_frf(*paths)


def test_frfs_of_two_inputs_are_refused():
    from flexarm.identify import FRF, identify_frf

    f = np.arange(1.0, 50.0)
    frf = FRF(f, np.ones((f.size, 2, 2), complex), np.full((f.size, 2), np.nan), None, 1.0)
    with pytest.raises(IdentificationError, match=r"2 inputs"):
        identify_frf(frf)


def test_auto_mac_tells_apart_what_the_sensors_can(hammer_json):
    """Three points of the system written here: the shapes differ (AutoMAC off the diagonal
    equal to that of the true shapes, to 1e-6); three hits at one point: every shape is the
    same, and a note says that these FRFs cannot tell the shapes apart."""
    from flexarm.identify import identify_frf
    from flexarm.identify.shapes import mac

    frf, modes = _three_frfs()
    auto = identify_frf(frf, n_peaks=3).auto_mac()
    phi = np.array([m[2] for m in modes], dtype=complex)
    np.testing.assert_allclose(auto, mac(phi[:, None, :], phi[None, :, :]), atol=1e-6)
    assert np.max(np.array(hammer_json["auto_mac"]) - np.eye(8)) > 0.99
    assert any("do not tell the modes' shapes apart" in n for n in hammer_json["notes"])


# --- an independent fit of the same FRFs ---------------------------------------------------

#: Bands around the six strong modes for the reference fit, each holding no other mode of the
#: file (the weak 823 Hz mode is outside 795-818 Hz); 3008 and 3035 Hz are fitted together.
REFERENCE_BANDS = (((810.3,), (795.0, 818.0)), ((851.6,), (840.0, 862.0)),
                   ((900.0,), (890.0, 912.0)), ((2640.3,), (2625.0, 2655.0)),
                   ((3007.6, 3035.3), (2990.0, 3050.0)))


def _reference_fit(frequency_hz, frf, starts_hz, band):
    """An independent modal fit written here: common poles of the FRFs in one band by
    variable projection (the poles by scipy's Levenberg-Marquardt, and for each trial the
    residues of every FRF and a quadratic residual term by linear least squares), unit weights.
    A different model of the out-of-band modes (quadratic, against flexarm's cubic
    background), other bands (fixed here, against f_n +- 8 zeta f_n) and another solver from
    those of flexarm.identify.fit_modes_frf. Returns frequencies [Hz] and unit shapes."""
    from scipy import optimize

    inside = (frequency_hz >= band[0]) & (frequency_hz <= band[1])
    w, h = 2j * np.pi * frequency_hz[inside], frf[inside]

    def solve(p):
        cols = []
        for fn, zeta in np.reshape(p, (-1, 2)):
            wn = 2 * np.pi * fn
            s = wn * (-zeta + 1j * np.sqrt(1 - zeta**2))
            cols += [1 / (w - s), 1 / (w - np.conj(s))]
        a = np.column_stack([*cols, np.ones_like(w), w, w**2])
        x = np.linalg.lstsq(a, h, rcond=None)[0]
        r = a @ x - h
        return np.concatenate([r.real.ravel(), r.imag.ravel()]), x

    p0 = np.ravel([[f0, 1.3e-3] for f0 in starts_hz])
    p = optimize.least_squares(lambda q: solve(q)[0], p0, method="lm",
                               x_scale=np.ravel([[1.0, 1e-3]] * len(starts_hz))).x
    residues = solve(p)[1]
    return p[0::2], [residues[2 * k] / np.linalg.norm(residues[2 * k])
                     for k in range(len(starts_hz))]


def test_six_strong_modes_against_an_independent_fit(hammer_json):
    """The command's six strong modes within 0.05 Hz of an independent fit of the same three
    FRFs (measured 0.001-0.025 Hz: 810.2996, 851.5739, 899.9582, 2640.2618, 3007.5735,
    3035.2983 Hz) and its shapes with MAC >= 0.999 (measured 0.99993 to 1.0). The three FRFs
    are of one point, so the shapes are nearly uniform: the complex entries are compared as
    well, within 0.02 (unit-norm shapes; measured at most 0.0066)."""
    import pyuff

    from flexarm.identify.shapes import mac

    sets = [s for s in pyuff.UFF(str(HAMMER)).read_sets() if s.get("func_type") == 4]
    frequency_hz = np.asarray(sets[0]["x"], dtype=float)
    frf = np.column_stack([np.asarray(s["data"]) for s in sets])
    for starts, band in REFERENCE_BANDS:
        reference_hz, reference_shapes = _reference_fit(frequency_hz, frf, starts, band)
        for f_ref, shape_ref in zip(reference_hz, reference_shapes, strict=True):
            fit = _nearest(hammer_json["fit"], f_ref)
            assert abs(fit["frequency_hz"] - f_ref) < 0.05, (fit["frequency_hz"], f_ref)
            shape = np.array([s["re"] + 1j * s["im"] for s in fit["shape"]])
            assert float(mac(shape, shape_ref)) >= 0.999, (f_ref, shape, shape_ref)
            aligned = shape_ref * np.exp(1j * np.angle(np.vdot(shape_ref, shape)))
            assert np.max(np.abs(shape - aligned)) < 0.02, (f_ref, shape, aligned)
