"""The DAQ emulation: what the data-acquisition system does to the internal-rate signals.

Both channels (every excitation voltage and every accelerometer, and the recorded servo
signals) pass the same anti-alias Butterworth lowpass at :data:`ANTI_ALIAS_FRACTION` of the
logging rate (its state carried from chunk to chunk), every R-th sample is kept (R = internal
rate / logging rate), and the accelerometers get white Gaussian noise at the logging rate and
an optional quantisation. The recorded servo signals get neither.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import ModelError

signal = lazy_module("scipy.signal")

__all__: list[str] = []

#: Corner of the DAQ's anti-alias lowpass as a fraction of the logging rate [-].
ANTI_ALIAS_FRACTION = 0.4


def decimation_factor(internal_rate_hz: float, sample_rate_hz: float) -> int:
    """R = internal rate / logging rate: the DAQ keeps every R-th sample; refused unless whole."""
    ratio = internal_rate_hz / sample_rate_hz
    if not math.isfinite(ratio):
        raise ModelError(f"internal_rate_hz = {internal_rate_hz:g} over sample_rate_hz = "
                         f"{sample_rate_hz:g} overflows")
    factor = round(ratio)
    if factor < 1 or abs(ratio - factor) > 1e-9 * ratio:
        raise ModelError(f"internal_rate_hz = {internal_rate_hz:g} must be a whole multiple of "
                         f"the logging rate sample_rate_hz = {sample_rate_hz:g}")
    return int(factor)


def anti_alias_filter(order: int, sample_rate_hz: float, internal_rate_hz: float) -> np.ndarray:
    """The DAQ's anti-alias lowpass: Butterworth of ``order`` at :data:`ANTI_ALIAS_FRACTION`
    of the logging rate ``sample_rate_hz``, at the internal rate, as second-order sections."""
    return signal.butter(order, ANTI_ALIAS_FRACTION * sample_rate_hz, btype="lowpass",
                         fs=internal_rate_hz, output="sos")


def anti_alias_label(order: int, sample_rate_hz: float) -> str:
    """The header's ``anti_alias`` line (read back by
    :func:`flexarm.identify.anti_alias_from_metadata`)."""
    return f"butterworth order {order} at {ANTI_ALIAS_FRACTION * sample_rate_hz:g} Hz"


class DAQStage:
    """The DAQ of one record: filter, decimate, add sensor noise and quantise, chunk by chunk.

    Parameters
    ----------
    sos : numpy.ndarray
        The anti-alias lowpass (:func:`anti_alias_filter`).
    factor : int
        Decimation R: every R-th filtered sample is logged.
    n_inputs, n_accels, n_signals : int
        Excitation voltages, accelerometers (the tip first) and recorded servo signals.
    accel_noise_rms : float
        RMS of the accelerometers' white Gaussian noise [m/s^2] (0: none).
    quantisation_lsb : float or None
        Acceleration quantisation step [m/s^2]; None for none.
    noise_rngs : sequence of numpy.random.Generator
        One noise stream per accelerometer. ``Generator.standard_normal(n)`` drawn in pieces
        gives the numbers of one call, so the record does not depend on the chunk length
        through the noise.
    """

    def __init__(self, sos: np.ndarray, factor: int, *, n_inputs: int, n_accels: int,
                 n_signals: int, accel_noise_rms: float, quantisation_lsb: float | None,
                 noise_rngs: Sequence[np.random.Generator]) -> None:
        if len(noise_rngs) != n_accels:
            raise ModelError(f"DAQStage: {len(noise_rngs)} noise streams for {n_accels} "
                             "accelerometers")
        self.sos, self.factor = sos, factor
        self.n_accels, self.n_signals = n_accels, n_signals
        self.accel_noise_rms, self.quantisation_lsb = accel_noise_rms, quantisation_lsb
        self._rngs = tuple(noise_rngs)
        # filter state (sections, channels, 2); the channels are (v1, outputs..., v2)
        self._zi = np.zeros((sos.shape[0], n_inputs + n_accels + n_signals, 2))

    def sample(self, inputs: np.ndarray, outputs: np.ndarray
               ) -> tuple[tuple[np.ndarray, ...], list[np.ndarray], np.ndarray]:
        """Log one chunk of internal-rate samples.

        Parameters
        ----------
        inputs : numpy.ndarray, shape (n_inputs, N)
            Excitation voltages [V], N a multiple of ``factor``.
        outputs : numpy.ndarray, shape (n_accels + n_signals, N)
            Accelerations [m/s^2] (the tip first), then the recorded signals.

        Returns
        -------
        (tuple of numpy.ndarray, list of numpy.ndarray, numpy.ndarray)
            At the logging rate: the voltages as logged, the accelerations as logged (noise
            and quantisation added), the recorded signals (n_signals, N / factor).
        """
        filtered, self._zi = signal.sosfilt(self.sos,
                                            np.vstack([inputs[0], outputs, *inputs[1:]]),
                                            axis=-1, zi=self._zi)
        logged = filtered[:, ::self.factor]
        count = logged.shape[1]
        n_out = self.n_accels + self.n_signals
        voltages = (logged[0], *logged[n_out + 1:])
        # the tip and every further accelerometer: the same sensor noise and quantisation,
        # each from its own stream (the tip's is the record's without further sensors)
        accels = [logged[1 + k] for k in range(self.n_accels)]
        for accel, rng in zip(accels, self._rngs, strict=True):
            if self.accel_noise_rms > 0:
                accel += self.accel_noise_rms * rng.standard_normal(count)
        if self.quantisation_lsb is not None:
            lsb = self.quantisation_lsb
            accels = [lsb * np.round(a / lsb) for a in accels]
        return voltages, accels, logged[1 + self.n_accels:n_out + 1]
