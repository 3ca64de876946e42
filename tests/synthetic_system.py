"""A seeded synthetic structure with known poles, for the identification tests.

Three acceleration-type modes ``g s² / (s² + 2 ζ ω s + ω²)`` in parallel, driven by white
noise held constant over each sample (so ``cont2discrete(..., "zoh")`` is exact), plus white
output noise. The poles of the discrete system are ``exp(p T)`` of the continuous ones, so
the identified natural frequencies and damping ratios must be those of MODES.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

SAMPLE_RATE_HZ = 100.0
DURATION_S = 600.0
# (natural frequency [Hz], damping ratio [-], gain [-]): a weak, well-damped mode near 0.2 Hz on
# the flank of a heavily damped mode near 2 Hz, and a lightly damped mode near 7 Hz.
MODES = ((0.21, 0.10, 0.3), (1.9, 0.30, 1.0), (7.3, 0.005, 0.3))
NOISE_RATIO = 0.01  # output noise std / output std


def simulate(seed: int, duration_s: float = DURATION_S, sample_rate_hz: float = SAMPLE_RATE_HZ,
             modes=MODES, noise_ratio: float = NOISE_RATIO):
    """(u [V], y [m/s²], sample_rate_hz [Hz]) of one seeded record."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * sample_rate_hz)
    u = rng.standard_normal(n)
    y = np.zeros(n)
    for f_n, zeta, gain in modes:
        omega = 2 * np.pi * f_n
        b, a, _ = signal.cont2discrete(([gain, 0.0, 0.0], [1.0, 2 * zeta * omega, omega**2]),
                                       1 / sample_rate_hz, method="zoh")
        y += signal.lfilter(b.ravel(), a, u)
    y += noise_ratio * np.std(y) * rng.standard_normal(n)
    return u, y, sample_rate_hz
