"""The header of a simulated log: every setting of the model, the DAQ and the seed.

The header makes a log reproducible and readable on its own: the elbow angle as the caller
wrote it, the rates, the gains, the seed, the model's mode count (and the rule that chose it),
the anti-alias stage, a digest of the parameters (:func:`flexarm.parameters.parameters_digest`)
and the flexarm version; with further accelerometers their positions and units, so that
``flexarm identify`` reads them from the file (``docs/log-format.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from flexarm._version import __version__
from flexarm.errors import ModelError
from flexarm.parameters import ArmParameters, parameters_digest

__all__: list[str] = []


def display_degrees(theta2: float, given_deg: float | None) -> float | int:
    """The elbow angle for the header: the degrees given, else degrees(theta2) to 12 digits.

    A whole number of degrees is written without a fraction (``30``, not ``30.0``).
    """
    exact = math.degrees(theta2)
    if given_deg is None:
        value = float(f"{exact:.12g}")
    else:
        value = float(given_deg)
        if not math.isfinite(value) or abs(value - exact) > 1e-9 * max(1.0, abs(exact)):
            raise ModelError(f"theta2_deg = {given_deg!r} is not theta2 = {theta2!r} rad "
                             f"({exact!r} deg)")
    return int(value) if value.is_integer() and abs(value) < 1e15 else value


def experiment_header(params: ArmParameters, theta2: float, *, theta2_deg: float | None,
                      sample_rate_hz: float, kp: float, kp2: float | None, excite: str,
                      seed: int, n_modes: int, internal_rate_hz: float,
                      servo_rate_hz: float | None, noise_rms_v: float,
                      band_hz: tuple[float, float], accel_noise_rms: float,
                      quantisation_lsb: float | None, damping_ratio: float, anti_alias: str,
                      mode_rule: str | None, sensors: Mapping[str, tuple[int, float]],
                      signal_names: Sequence[str]) -> dict[str, Any]:
    """The header of a simulated log, in the order it is written.

    ``n_modes`` is the model's (half its state count), ``anti_alias`` the DAQ's line
    (:func:`flexarm.simulate.daq.anti_alias_label`), ``mode_rule`` the rule that chose
    ``n_modes`` when the caller did not (None: given); the rest as
    :func:`flexarm.simulate.simulate_experiment` takes them.
    """
    metadata: dict[str, Any] = {
        "elbow_angle_deg": display_degrees(theta2, theta2_deg),
        "sample_rate_hz": sample_rate_hz,
        "kp_v_per_rad": float(kp),
        **({} if kp2 is None else {"kp2_v_per_rad": float(kp2), "excite": excite}),
        "seed": int(seed),
        "n_modes": int(n_modes),
        "internal_rate_hz": internal_rate_hz,
        "servo_rate_hz": "continuous" if servo_rate_hz is None else float(servo_rate_hz),
        "noise_rms_v": float(noise_rms_v),
        "band_hz": f"{float(band_hz[0]):g}:{float(band_hz[1]):g}",
        "accel_noise_rms_m_s2": accel_noise_rms,
        "quantisation_lsb_m_s2": "none" if quantisation_lsb is None else quantisation_lsb,
        "damping_ratio": float(damping_ratio),
        "anti_alias": anti_alias,
        "model": ("flexarm.statespace.closed_loop (free-hub system modes, servo A1-A2)"
                  if kp2 is None else "flexarm.statespace.closed_loop (both joints "
                  "servo-driven: free-free system modes, servos A1-A2 at both joints)"),
        "params_sha256": parameters_digest(params),
        "flexarm_version": __version__,
    }
    if mode_rule is not None:
        metadata["n_modes_rule"] = mode_rule
    metadata.update(sensor_header(params, sensors))
    if signal_names:
        metadata["signals"] = ", ".join(signal_names)
    return metadata


def sensor_header(params: ArmParameters, sensors: Mapping[str, tuple[int, float]]
                  ) -> dict[str, Any]:
    """The header lines of further accelerometers: ``outputs``, and a position for each
    (the tip's too) and a unit where the name states none."""
    if not sensors:
        return {}
    from flexarm.identify.records import stated_unit

    tip = params.link2.length + params.link2.tip_offset
    header: dict[str, Any] = {"outputs": ", ".join(["tip_accel_m_s2", *sensors]),
                              "position.tip_accel_m_s2": f"link2:{tip!r}"}
    for name, (link, x) in sensors.items():
        header[f"position.{name}"] = f"link{link}:{x!r}"
        if stated_unit(name) is None:
            header[f"unit.{name}"] = "m/s^2"
    return header
