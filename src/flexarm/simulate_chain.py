"""The virtual experiment on an arm of N >= 1 links: noise into the servos, sensors out.

The N-link counterpart of :func:`flexarm.simulate.simulate_experiment`, with the same engine
and log format: band-limited white-noise voltages (:class:`flexarm.excitation.NoiseSource`)
into the chosen servos of :func:`flexarm.chain_statespace.servo_chain_model`, the closed
loop discretised exactly for the zero-order hold (:func:`flexarm.simulate.zoh_discretise`)
and run by :class:`flexarm.simulate.DiscreteSimulator`, then the DAQ stage of the two-link
simulator (one Butterworth anti-alias lowpass on every channel, decimation to the logging
rate, white sensor noise) and the log written chunk by chunk
(:func:`flexarm.identify.records.log_writer`), in bounded memory.

Sensors (:class:`ChainSensor`, ``--sensor NAME=linkN:X[:strain]`` at the CLI):

* an accelerometer at x on link l reads the absolute transverse acceleration of that point,
  sum_i phi_l,i(x) q_i'' (on the tip body, x > L_l: w(L_l) + (x - L_l) w'(L_l));
* a strain gauge at x on link l reads epsilon = -c w_l''(x), c = h_l / 2 the half-thickness
  (the link's ``thickness`` key), the surface strain on the side of positive deflection;
* the encoders (``hub_angle``: ``hub_angle_rad`` for joint 1, ``jointJ_angle_rad`` for the
  others) and the armature currents (``motor_current``: ``motor_current_a``,
  ``motorJ_current_a``) are recorded signals, logged without sensor noise.

The log's columns are ``time_s, voltage_v, tip_accel_m_s2``, then ``voltageJ_v`` for every
further servo, the sensors and the signals; the header's ``outputs`` line names the tip and
the sensors, ``position.NAME`` where each is, and ``unit.NAME`` its unit (``strain`` for a
gauge, dimensionless), so that ``flexarm identify LOG --output NAME`` reads the channel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexarm import validation
from flexarm._version import __version__
from flexarm.chain import chain_mode_count
from flexarm.chain_parameters import ChainParameters
from flexarm.chain_statespace import ServoChainModel, servo_chain_model
from flexarm.errors import ModelError, ParameterError
from flexarm.excitation import NoiseSource
from flexarm.identify.records import log_writer
from flexarm.sensors import SENSOR_MODE_FACTOR
from flexarm.simulate import (
    DEFAULTS,
    DiscreteSimulator,
    Experiment,
    check_log_fits,
    zoh_discretise,
)

__all__ = [
    "CHAIN_SIGNALS",
    "STRAIN_NOISE_RMS",
    "ChainSensor",
    "chain_sensor_rows",
    "chain_signal_columns",
    "parse_chain_sensor",
    "simulate_chain_experiment",
]

#: Default strain-gauge noise RMS [-] (0.1 microstrain): a quarter-bridge gauge on a
#: 24-bit bridge amplifier resolves about that over a 40 Hz band. An example value, stated
#: in the header (``strain_noise_rms``); give the rig's own.
STRAIN_NOISE_RMS = 1e-7

#: Recorded signals of the N-link log: name -> the column of joint j (1-based).
CHAIN_SIGNALS: dict[str, Callable[[int], str]] = {
    "hub_angle": lambda j: "hub_angle_rad" if j == 1 else f"joint{j}_angle_rad",
    "motor_current": lambda j: "motor_current_a" if j == 1 else f"motor{j}_current_a",
}

_KINDS = ("accel", "strain")
_MIN_EXTRA_MODES = 4  # flexible modes kept at least, beyond the N rigid-body ones


@dataclass(frozen=True)
class ChainSensor:
    """A sensor on link ``link`` at ``x`` [m] from its root.

    Attributes
    ----------
    link : int
        1 to N.
    x : float
        Distance from the link's root [m]: up to L_l + o_tl (the tip body) for an
        accelerometer, up to L_l for a strain gauge (on the beam).
    kind : {"accel", "strain"}
        An accelerometer [m/s^2] or a strain gauge [-].
    """

    link: int
    x: float
    kind: str = "accel"

    def check(self, params: ChainParameters, name: str) -> ChainSensor:
        """This sensor, refused with one line naming ``name`` when it is not on the arm."""
        n = params.n_links
        if isinstance(self.link, bool) or not isinstance(self.link, int) or not (
                1 <= self.link <= n):
            raise ParameterError(f"sensor {name}: link {self.link!r}: the arm of "
                                 f"{params.source} has links 1 to {n}")
        if self.kind not in _KINDS:
            raise ParameterError(f"sensor {name}: kind {self.kind!r}: one of "
                                 f"{', '.join(_KINDS)}")
        link = params.link(self.link)
        top = link.length + (link.tip_offset if self.kind == "accel" else 0.0)
        if not (math.isfinite(self.x) and 0.0 <= self.x <= top * (1 + 1e-12)):
            where = ("the link's length plus its tip offset" if self.kind == "accel"
                     else "the beam's length (a gauge sits on the beam)")
            raise ParameterError(f"sensor {name}: x = {self.x!r} m on link {self.link}: "
                                 f"must lie in [0, {top:g}] m, {where}")
        return self

    @property
    def column_unit(self) -> str:
        """The unit of its log column: ``m/s^2`` or ``strain``."""
        return "m/s^2" if self.kind == "accel" else "strain"


def parse_chain_sensor(text: str) -> tuple[str, ChainSensor]:
    """``NAME=linkN:X`` (an accelerometer) or ``NAME=linkN:X:strain`` (a strain gauge).

    Raises
    ------
    ParameterError
        Not of that form (one line naming the text and the form).

    Examples
    --------
    >>> parse_chain_sensor("root=link1:0.01:strain")
    ('root', ChainSensor(link=1, x=0.01, kind='strain'))
    """
    name, equals, where = text.partition("=")
    parts = [p.strip() for p in where.split(":")]
    form = "NAME=linkN:X or NAME=linkN:X:strain, e.g. root_strain=link1:0.01:strain"
    if not equals or not name.strip() or len(parts) not in (2, 3):
        raise ParameterError(f"{text!r}: give {form}")
    kind = parts[2].lower() if len(parts) == 3 else "accel"
    if kind not in _KINDS:
        raise ParameterError(f"{text!r}: sensor kind {parts[2]!r}: accel or strain ({form})")
    link_text = parts[0].lower()
    try:
        if not link_text.startswith("link"):
            raise ValueError
        link, x = int(link_text[4:]), float(parts[1])
    except ValueError:
        raise ParameterError(f"{text!r}: give {form}") from None
    if not math.isfinite(x) or x < 0:
        raise ParameterError(f"{text!r}: X must be a finite distance >= 0 [m]")
    return name.strip(), ChainSensor(link, x, kind)


def _check_sensors(params: ChainParameters, sensors: Mapping[str, Any] | None
                   ) -> dict[str, ChainSensor]:
    out: dict[str, ChainSensor] = {}
    for name, spec in (sensors or {}).items():
        if not isinstance(name, str) or not name or name in ("time_s", "voltage_v",
                                                              "tip_accel_m_s2"):
            raise ParameterError(f"sensor {name!r}: a column name other than the log's own")
        if not isinstance(spec, ChainSensor):
            try:
                spec = ChainSensor(*spec)
            except TypeError:
                raise ParameterError(f"sensor {name}: {spec!r}: expected (link, x[, kind])"
                                     ) from None
        out[name] = spec.check(params, name)
    return out


def chain_sensor_rows(model: ServoChainModel, params: ChainParameters,
                      sensors: Mapping[str, ChainSensor]) -> tuple[np.ndarray, np.ndarray]:
    """Output rows (C, D) of the sensors on the closed loop ``model`` (x = (q1, q1', ...)).

    Parameters
    ----------
    model : ServoChainModel
    params : ChainParameters
        The arm ``model`` was built for (the links' lengths and thicknesses).
    sensors : mapping of str to ChainSensor

    Returns
    -------
    c : ndarray, shape (n_sensors, n_states)
    d : ndarray, shape (n_sensors, n_inputs)
    """
    modes = model.modes
    n = modes.n_modes
    c = np.zeros((len(sensors), 2 * n))
    d = np.zeros((len(sensors), model.b.shape[1]))
    for row, (name, s) in enumerate(sensors.items()):
        s.check(params, name)
        if s.kind == "strain":
            c[row, 0::2] = modes.strain(s.link, s.x)
            continue
        length = params.link(s.link).length
        on_beam = min(s.x, length)
        phi = np.array([float(modes.shape(i, s.link, np.array(on_beam))) for i in range(n)])
        if s.x > length:  # on the tip body, turning with the beam's tip slope
            slope = np.array([float(modes.shape(i, s.link, np.array(length), 1))
                              for i in range(n)])
            phi = phi + (s.x - length) * slope
        c[row] = phi @ model.a[1::2]
        d[row] = phi @ model.b[1::2]
    return c, d


def chain_signal_columns(signals: Sequence[str], n_links: int) -> list[tuple[str, str, int]]:
    """(column, signal, joint) of each recorded signal, joint by joint."""
    out = []
    for name in dict.fromkeys(signals):
        if name not in CHAIN_SIGNALS:
            raise ParameterError(f"signal {name!r}: one of {', '.join(CHAIN_SIGNALS)}")
        out += [(CHAIN_SIGNALS[name](j), name, j) for j in range(1, n_links + 1)]
    return out


def _mode_count(params, angles, band_hz, n_modes) -> tuple[int, str | None]:
    n = params.n_links
    if n_modes is not None:
        return validation.count("n_modes", n_modes), None
    top = SENSOR_MODE_FACTOR * float(band_hz[1])
    count = chain_mode_count(params, angles, 2 * math.pi * top, joint_stiffness=[0.0] * n)
    count = max(count, n + _MIN_EXTRA_MODES)
    return count, (f"every free mode below {top:g} Hz ({SENSOR_MODE_FACTOR:g} x the band's "
                   f"top), at least {n + _MIN_EXTRA_MODES}")


@dataclass
class _Run:
    n_log: int
    factor: int
    sample_rate_hz: float
    plant: DiscreteSimulator
    sources: list[NoiseSource | None]
    noise: list[tuple[float, np.random.Generator | None]]  # per output: (rms, stream)
    anti_alias: np.ndarray
    columns: tuple[str, ...]
    metadata: dict[str, Any]
    model: ServoChainModel


def _prepare(params, joint_angles, kp, duration_s, sample_rate_hz, *, seed, n_modes,
             internal_rate_hz, noise_rms_v, band_hz, accel_noise_rms, strain_noise_rms,
             damping_ratio, excite, sensors, signals, anti_alias_order) -> _Run:
    from scipy import signal

    from flexarm.parameters import parameters_digest

    n = params.n_links
    angles = np.asarray(joint_angles, dtype=float).reshape(-1)
    if angles.size != n - 1:
        raise ParameterError(f"joint_angles: {angles.size} angles for {n} links (give "
                             f"theta2..theta{n}, {n - 1} of them)")
    if not np.all(np.isfinite(angles)) or np.any(np.abs(angles) > math.pi):
        raise ParameterError("joint_angles: each finite and within +-pi rad")
    duration_s = validation.positive("duration_s", duration_s, "s")
    sample_rate_hz = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    internal_rate_hz = validation.positive("internal_rate_hz", internal_rate_hz, "Hz")
    accel_noise_rms = validation.nonnegative("accel_noise_rms", accel_noise_rms, "m/s^2")
    strain_noise_rms = validation.nonnegative("strain_noise_rms", strain_noise_rms)
    validation.count("seed", seed, lo=0)
    factor = round(internal_rate_hz / sample_rate_hz)
    if factor < 1 or abs(factor * sample_rate_hz - internal_rate_hz) > 1e-9 * internal_rate_hz:
        raise ModelError(f"internal_rate_hz = {internal_rate_hz:g}: must be a whole multiple "
                         f"of sample_rate_hz = {sample_rate_hz:g}")
    lo, hi = (float(v) for v in band_hz)
    if not (0 <= lo < hi <= 0.5 * internal_rate_hz):
        raise ParameterError(f"band_hz = {band_hz!r}: need 0 <= low < high <= the internal "
                             f"Nyquist frequency {0.5 * internal_rate_hz:g} Hz")
    excite = tuple(sorted(set(int(j) for j in excite)))
    if not excite or any(not 1 <= j <= n for j in excite):
        raise ParameterError(f"excite = {excite!r}: joints from 1 to {n}")
    if 1 not in excite:
        raise ParameterError(f"excite = {excite!r}: the log's input voltage_v is joint 1's "
                             "and identification needs it excited; include joint 1")
    n_log = math.floor(duration_s * sample_rate_hz + 1e-9)
    if n_log < 8:
        raise ParameterError(f"duration_s = {duration_s:g}: fewer than 8 samples")
    sensors = _check_sensors(params, sensors)
    recorded = chain_signal_columns(signals, n)
    n_modes, rule = _mode_count(params, angles, (lo, hi), n_modes)
    gauges = {name: (s.link, s.x) for name, s in sensors.items() if s.kind == "strain"}
    model = servo_chain_model(params, angles, kp, n_modes=n_modes,
                              damping_ratio=damping_ratio, strain_gauges=None)
    c_s, d_s = chain_sensor_rows(model, params, sensors)
    labels = model.output_labels
    rows = [labels.index("tip_accel")]
    for _, sig, j in recorded:
        rows.append(labels.index(f"joint{j}_angle" if sig == "hub_angle" else f"i{j}"))
    c = np.vstack([model.c[rows[:1]], c_s, model.c[rows[1:]]])
    d = np.vstack([model.d[rows[:1]], d_s, model.d[rows[1:]]])
    a, b = zoh_discretise(model.a, model.b, 1.0 / internal_rate_hz)
    seeds = np.random.SeedSequence(int(seed)).spawn(2 * n + len(sensors) + 1)

    def rng(k: int) -> np.random.Generator:
        return np.random.default_rng(seeds[k])

    sources = [NoiseSource(internal_rate_hz, rms_v=noise_rms_v, band_hz=(lo, hi),
                           seed=seeds[j - 1]) if j in excite else None
               for j in range(1, n + 1)]
    noise = [(accel_noise_rms, rng(n))]
    noise += [(accel_noise_rms if s.kind == "accel" else strain_noise_rms, rng(n + 1 + k))
              for k, s in enumerate(sensors.values())]
    noise += [(0.0, None)] * len(recorded)
    anti_alias = signal.butter(anti_alias_order, DEFAULTS["anti_alias_fraction"]
                               * sample_rate_hz, btype="lowpass", fs=internal_rate_hz,
                               output="sos")
    columns = ("time_s", "voltage_v", "tip_accel_m_s2",
               *(f"voltage{j}_v" for j in range(2, n + 1)), *sensors,
               *(col for col, _, _ in recorded))
    taken = [name for name in sensors if columns.count(name) > 1]
    if taken:
        raise ParameterError(f"sensor {taken[0]}: a column the log has already (its "
                             "voltages and recorded signals); choose another name")
    tip = params.link(n)
    metadata: dict[str, Any] = {
        "links": n,
        **({"joint_angles_deg": ", ".join(f"{np.degrees(t):.12g}" for t in angles)}
           if n > 1 else {}),
        **({"elbow_angle_deg": float(f"{np.degrees(angles[0]):.12g}")} if n == 2 else {}),
        "sample_rate_hz": sample_rate_hz,
        "kp_v_per_rad": float(kp[0]),
        "kps_v_per_rad": ", ".join(f"{float(k)!r}" for k in kp),
        # two links: the keys of the two-link reader and comparison (both servos closed)
        **({"kp2_v_per_rad": float(kp[1]),
            "excite": {(1,): "shoulder", (1, 2): "both"}[excite]} if n == 2 else {}),
        "excite_joints": ", ".join(str(j) for j in excite),
        "seed": int(seed),
        "n_modes": int(n_modes),
        **({"n_modes_rule": rule} if rule else {}),
        "internal_rate_hz": internal_rate_hz,
        "servo_rate_hz": "continuous",
        "noise_rms_v": float(noise_rms_v),
        "band_hz": f"{lo:g}:{hi:g}",
        "accel_noise_rms_m_s2": accel_noise_rms,
        "strain_noise_rms": strain_noise_rms,
        "damping_ratio": float(damping_ratio),
        "anti_alias": f"butterworth order {anti_alias_order} at "
                      f"{DEFAULTS['anti_alias_fraction'] * sample_rate_hz:g} Hz",
        "model": (f"flexarm.chain_statespace.servo_chain_model ({n} link"
                  f"{'s' if n > 1 else ''}, free modes, a servo A1-A2 per joint)"),
        "params_sha256": _digest(params, parameters_digest),
        "flexarm_version": __version__,
        # the reader takes one or two inputs (voltage_v, and voltage2_v by its name): the
        # voltages of joints 3..N are logged as recorded signals, which it leaves out
        "input": "voltage_v",
        "outputs": ", ".join(["tip_accel_m_s2", *sensors]),
    }
    # the reader's positions are on links 1 and 2; a point on link 3.. is chain_position.
    places = {"tip_accel_m_s2": (n, tip.length + tip.tip_offset),
              **{name: (s.link, s.x) for name, s in sensors.items()}}
    for name, (link, x) in places.items():
        metadata[f"{'position' if link <= 2 else 'chain_position'}.{name}"] = f"link{link}:{x!r}"
        if name in sensors:
            metadata[f"unit.{name}"] = sensors[name].column_unit
    extra = [f"voltage{j}_v" for j in range(3, n + 1)] + [col for col, _, _ in recorded]
    if extra:
        metadata["signals"] = ", ".join(extra)
    if gauges:
        metadata["strain_gauges"] = ", ".join(
            f"{name} at link{link}:{x!r} m, c = {0.5 * params.link(link).thickness!r} m"
            for name, (link, x) in gauges.items())
    return _Run(n_log, factor, sample_rate_hz, DiscreteSimulator(a, b, c, d), sources, noise,
                anti_alias, columns, metadata, model)


def _digest(params: ChainParameters, digest) -> str:
    if params.n_links == 2:
        return digest(params.to_arm())
    import hashlib
    import json

    text = json.dumps(params.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _chunks(run: _Run, chunk_log: int, progress) -> Iterator[tuple[np.ndarray, ...]]:
    from scipy import signal

    n_in = len(run.sources)
    n_out = len(run.noise)
    zi = np.zeros((run.anti_alias.shape[0], n_in + n_out, 2))
    done = 0
    while done < run.n_log:
        count = min(chunk_log, run.n_log - done)
        n_int = count * run.factor
        v = np.vstack([np.zeros(n_int) if s is None else s.draw(n_int) for s in run.sources])
        y = run.plant.run(v)
        filtered, zi = signal.sosfilt(run.anti_alias, np.vstack([v, y]), axis=-1, zi=zi)
        kept = filtered[:, ::run.factor]
        outputs = []
        for k, (rms, stream) in enumerate(run.noise):
            values = kept[n_in + k]
            if rms > 0 and stream is not None:
                values = values + rms * stream.standard_normal(count)
            outputs.append(values)
        yield (np.arange(done, done + count) / run.sample_rate_hz, kept[0], outputs[0],
               *kept[1:n_in], *outputs[1:])
        done += count
        if progress is not None:
            progress(done / run.n_log)


def simulate_chain_experiment(params: ChainParameters, joint_angles: Sequence[float],
                              kp: Sequence[float], duration_s: float,
                              sample_rate_hz: float = DEFAULTS["sample_rate_hz"], *,
                              seed: int, n_modes: int | None = None,
                              internal_rate_hz: float = DEFAULTS["internal_rate_hz"],
                              noise_rms_v: float = DEFAULTS["noise_rms_v"],
                              band_hz: tuple[float, float] = DEFAULTS["band_hz"],
                              accel_noise_rms: float = DEFAULTS["accel_noise_rms"],
                              strain_noise_rms: float = STRAIN_NOISE_RMS,
                              damping_ratio: float = 0.0, excite: Sequence[int] = (1,),
                              sensors: Mapping[str, ChainSensor | tuple] | None = None,
                              signals: Sequence[str] = (),
                              anti_alias_order: int = DEFAULTS["anti_alias_order"],
                              chunk_s: float = 300.0, out: str | Path | None = None,
                              progress: Callable[[float], None] | None = None,
                              ) -> Experiment:
    """Simulate white-noise voltages into the servos of an N-link arm; log its sensors.

    Parameters
    ----------
    params : ChainParameters
        The arm; motor j drives joint j.
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad] (empty for one link).
    kp : sequence of N floats
        Servo gains K_P1 ... K_PN [V/rad] (eq. A2), every joint servo-driven.
    duration_s : float
        Record length [s].
    sample_rate_hz : float
        Logging rate [Hz]; ``internal_rate_hz`` a whole multiple of it.
    seed : int
        Seed of the voltages and the sensor noise (independent streams spawned from it:
        0..N-1 the servos' voltages, N the tip accelerometer, N+1... the sensors).
    n_modes : int, optional
        Free modes kept, the N rigid-body modes included. None: every free mode below
        :data:`flexarm.sensors.SENSOR_MODE_FACTOR` times the band's top, at least N + 4
        (the header's ``n_modes_rule`` says so).
    internal_rate_hz, noise_rms_v, band_hz, accel_noise_rms, damping_ratio, anti_alias_order
        As in :func:`flexarm.simulate.simulate_experiment`.
    strain_noise_rms : float
        RMS of white noise added to each strain gauge at the logging rate [-]
        (default :data:`STRAIN_NOISE_RMS`).
    excite : sequence of int
        The joints whose servo input carries noise (each an independent stream of the same
        RMS and band), joint 1 among them (the log's input ``voltage_v``, which
        identification reads); the others are held at zero and logged as zeros.
    sensors : mapping of str to ChainSensor or (link, x[, kind])
        Further channels: column name -> sensor.
    signals : sequence of str
        ``"hub_angle"`` (every joint's encoder) and/or ``"motor_current"``
        (:data:`CHAIN_SIGNALS`), logged through the anti-alias stage without noise.
    chunk_s : float
        Length of the chunks processed at a time [s].
    out : str or Path, optional
        Stream the log to this file (atomically); None: keep it in memory.
    progress : callable, optional
        Called with the fraction done after each chunk.

    Returns
    -------
    flexarm.simulate.Experiment
        ``system`` is the continuous closed loop's ``control.StateSpace``; with ``out``,
        ``path`` is the log written and ``data`` is None.

    Examples
    --------
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> arm = load_chain_parameters()  # Table 2's two links
    >>> run = simulate_chain_experiment(arm, [0.0], [8.7, 43.9], 10.0, seed=1, n_modes=5,
    ...                                 sensors={"root": (1, 0.01, "strain")})
    >>> list(run.data.columns)
    ['time_s', 'voltage_v', 'tip_accel_m_s2', 'voltage2_v', 'root']
    """
    gains = [validation.nonnegative(f"kp[{j}]", k, "V/rad") for j, k in enumerate(kp)]
    run = _prepare(params, joint_angles, gains, duration_s, sample_rate_hz, seed=seed,
                   n_modes=n_modes, internal_rate_hz=internal_rate_hz,
                   noise_rms_v=noise_rms_v, band_hz=band_hz,
                   accel_noise_rms=accel_noise_rms, strain_noise_rms=strain_noise_rms,
                   damping_ratio=damping_ratio, excite=excite, sensors=sensors,
                   signals=signals, anti_alias_order=anti_alias_order)
    chunk_log = max(1, int(validation.positive("chunk_s", chunk_s, "s") * run.sample_rate_hz))
    system = run.model.to_statespace()
    if out is not None:
        path = Path(out)
        check_log_fits(path, run.n_log, run.sample_rate_hz, n_signals=len(run.columns) - 1)
        with log_writer(path, run.metadata, columns=run.columns) as log:
            for rows in _chunks(run, chunk_log, progress):
                log.write_columns(*rows)
        return Experiment(data=None, metadata=run.metadata, system=system, path=path,
                          n_samples=log.n_rows)
    import pandas as pd

    parts = list(_chunks(run, chunk_log, progress))
    data = pd.DataFrame({name: np.concatenate([p[k] for p in parts])
                         for k, name in enumerate(run.columns)})
    return Experiment(data=data, metadata=run.metadata, system=system)
