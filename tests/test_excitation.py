"""Tests of flexarm.excitation: band-limited Gaussian noise voltage."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from flexarm.errors import ModelError, ParameterError
from flexarm.excitation import NoiseSource, band_limited_noise

RATE = 1000.0  # internal rate [Hz]
N = 400_000    # 400 s at 1 kHz


@pytest.mark.parametrize("band", [(0.0, 20.0), (5.0, 20.0), (2.0, 500.0), (0.0, 500.0)],
                         ids=["lowpass-0-20", "bandpass-5-20", "highpass-2", "white"])
def test_rms_and_band(band):
    v = band_limited_noise(N, RATE, rms_v=2.0, band_hz=band, seed=11)
    lo, hi = band
    width = min(hi, RATE / 2) - lo
    # statistical scaling: relative standard error sqrt(f_s / (2 B N)) (module notes), at
    # most 0.8 % here; 4 % is five standard errors
    assert np.sqrt(np.mean(v**2)) == pytest.approx(2.0, rel=max(0.04, 5 * np.sqrt(
        RATE / (2 * width * N))))
    frequency_hz, psd = signal.welch(v, fs=RATE, nperseg=4096)
    df = frequency_hz[1]
    total = np.sum(psd) * df
    inside = np.sum(psd[(frequency_hz >= lo) & (frequency_hz <= hi)]) * df
    # the band edges are the Butterworth -3 dB points: ~5 % of the power lies just beyond
    assert inside / total > 0.9
    if hi < RATE / 2:
        # 8th order: -48 dB/octave, so above twice the edge the power is below 1e-4
        assert np.sum(psd[frequency_hz > 2 * hi]) * df / total < 1e-4


def test_reproducible_for_a_seed():
    a = band_limited_noise(10_000, RATE, rms_v=1.0, band_hz=(0.0, 20.0), seed=5)
    b = band_limited_noise(10_000, RATE, rms_v=1.0, band_hz=(0.0, 20.0), seed=5)
    c = band_limited_noise(10_000, RATE, rms_v=1.0, band_hz=(0.0, 20.0), seed=6)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


@pytest.mark.parametrize("chunks", [[1, 9_999], [4096] * 2 + [1808], [3] * 3333 + [1]],
                         ids=["one-and-rest", "blocks", "tiny-chunks"])
def test_chunks_equal_one_shot(chunks):
    whole = band_limited_noise(10_000, RATE, rms_v=1.0, band_hz=(5.0, 20.0), seed=2)
    source = NoiseSource(RATE, rms_v=1.0, band_hz=(5.0, 20.0), seed=2)
    parts = np.concatenate([source.draw(n) for n in chunks])
    # the same random draws through the same filter state: identical to the last bit
    # except for the order of floating operations in sosfilt (none differs in practice)
    np.testing.assert_allclose(parts, whole, rtol=0, atol=1e-14)


# A bad argument value is a ParameterError (flexarm.validation's rule); valid arguments that
# do not fit together (a band above the Nyquist frequency of the rate) are a ModelError.
@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"band_hz": (20.0, 5.0)}, ParameterError, r"0 <= low < high"),
    ({"band_hz": (600.0, 700.0)}, ModelError, r"above the Nyquist"),
    ({"rms_v": -1.0}, ParameterError, r"rms_v = -1\.0"),
    ({"seed": -3}, ParameterError, r"seed = -3"),
    ({"seed": 1.5}, ParameterError, r"seed = 1\.5"),
    ({"sample_rate_hz": 0.0}, ParameterError, r"sample_rate_hz = 0\.0"),
], ids=["reversed-band", "band-above-nyquist", "negative-rms", "negative-seed",
        "float-seed", "zero-rate"])
def test_bad_arguments_refused(kwargs, error, match):
    args = {"sample_rate_hz": RATE, "rms_v": 1.0, "band_hz": (0.0, 20.0), "seed": 0}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        band_limited_noise(10, args.pop("sample_rate_hz"), **args)
