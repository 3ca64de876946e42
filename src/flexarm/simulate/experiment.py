"""The virtual experiment of the paper's section 4.2: noise into the servo, tip acceleration out.

The data flow, chunk by chunk so that the memory stays bounded for records of any length:

1. :class:`flexarm.excitation.NoiseSource` draws the band-limited noise voltage v_n at the
   internal rate (held between samples);
2. the closed loop of :func:`flexarm.statespace.closed_loop` (input v_n, output the payload's
   absolute acceleration), discretised *exactly* for that zero-order hold
   (:func:`~flexarm.simulate.engine.zoh_discretise`), is run by
   :class:`~flexarm.simulate.engine.DiscreteSimulator`;
3. the DAQ stage (:mod:`flexarm.simulate.daq`) filters both channels with the same
   anti-alias Butterworth lowpass (state carried across chunks), keeps every R-th sample
   (R = internal rate / logging rate) and adds accelerometer noise (white, Gaussian, at the
   logging rate) and an optional quantisation to the acceleration.

The internal-rate signals exist one chunk at a time. :func:`simulate_experiment` keeps the
logging-rate record in memory, or, given ``out``, writes each chunk to the log file as it is
made, so its memory does not grow with the duration, and refuses up front a record that would
not fit on the disk (:mod:`flexarm.simulate.budget`). Both give an
:class:`~flexarm.simulate.result.Experiment` and the same numbers: the log of one is byte for
byte the log of the other; its header is :mod:`flexarm.simulate.header`'s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexarm import paper, validation
from flexarm._lazy import lazy_module
from flexarm.errors import ModelError, ParameterError
from flexarm.excitation import NoiseSource
from flexarm.identify.records import COLUMNS, EXCITE, TWO_INPUT_COLUMNS, log_writer
from flexarm.parameters import ArmParameters
from flexarm.sensors import (
    SENSOR_MODE_FACTOR,
    SIGNALS,
    check_sensors,
    check_signals,
    modes_below,
    sensor_rows,
    signal_rows,
)
from flexarm.simulate.budget import check_log_fits, check_memory_fits, sample_count
from flexarm.simulate.daq import (
    ANTI_ALIAS_FRACTION,
    DAQStage,
    anti_alias_filter,
    anti_alias_label,
    decimation_factor,
)
from flexarm.simulate.engine import DiscreteSimulator, zoh_discretise
from flexarm.simulate.header import experiment_header
from flexarm.simulate.result import Experiment
from flexarm.statespace import ModalModel, closed_loop

control = lazy_module("control")  # imported on first use: start-up time (issue 14)
pd = lazy_module("pandas")

__all__ = ["DEFAULTS", "simulate_experiment"]

#: Defaults that reproduce the paper's experiment (section 4.2): 100 Hz logging, white noise
#: up to 20 Hz into the shoulder servo, the Appendix's K_P (:mod:`flexarm.paper`).
DEFAULTS: dict[str, Any] = {
    "kp": paper.SHOULDER_KP_V_PER_RAD,  # K_P [V/rad] of the shoulder servo (Appendix)
    "sample_rate_hz": 100.0,      # logging rate [Hz]
    "internal_rate_hz": 1000.0,   # rate of the held voltage and of the exact ZOH model [Hz]
    "n_modes": 5,                 # free-hub system modes kept, rigid-body mode included
    "noise_rms_v": 1.0,           # injected voltage RMS [V]
    "band_hz": (0.0, 20.0),       # injected voltage band [Hz]
    "accel_noise_rms": 1e-3,      # accelerometer noise RMS [m/s^2]
    "anti_alias_order": 8,        # Butterworth order of the DAQ's anti-alias lowpass
    "anti_alias_fraction": ANTI_ALIAS_FRACTION,  # its cutoff as a fraction of the logging rate
}

ProgressCallback = Callable[[float], None]

# ``excite`` is one of flexarm.identify.records.EXCITE: the noise drives the shoulder v1, the
# elbow v2, or both with independent streams; anything but the shoulder needs the elbow gain
# ``kp2``.


@dataclass(frozen=True)
class _Run:
    """A checked request: the model to run, its DAQ stage and the header to write."""

    n_log: int
    sample_rate_hz: float
    factor: int
    plant: DiscreteSimulator
    sources: tuple[NoiseSource | None, ...]     # one per plant input; None: held at zero
    daq: DAQStage
    chunk_log: int
    system: control.StateSpace
    metadata: dict[str, Any]
    sensors: tuple[str, ...] = ()               # further accelerometers' columns
    signals: tuple[str, ...] = ()               # recorded signals' columns (angles, currents)

    @property
    def columns(self) -> tuple[str, ...]:
        """The log's columns: :data:`~flexarm.identify.records.COLUMNS`, or with ``voltage2_v``;
        then the further accelerometers and the recorded signals."""
        base = COLUMNS if len(self.sources) == 1 else TWO_INPUT_COLUMNS
        return (*base, *self.sensors, *self.signals)


def _checked(duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms, quantisation_lsb,
             chunk_s, seed, servo_rate_hz) -> tuple[float, float, float, float, float | None,
                                                    float, int, int]:
    """The request's numbers checked (before any model is built)."""
    duration_s = validation.positive("duration_s", duration_s, "s")
    sample_rate_hz = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    internal_rate_hz = validation.positive("internal_rate_hz", internal_rate_hz, "Hz")
    accel_noise_rms = validation.nonnegative("accel_noise_rms", accel_noise_rms, "m/s^2")
    if quantisation_lsb is not None:
        quantisation_lsb = validation.positive("quantisation_lsb", quantisation_lsb, "m/s^2")
    chunk_s = validation.positive("chunk_s", chunk_s, "s")
    validation.count("seed", seed, lo=0)
    factor = decimation_factor(internal_rate_hz, sample_rate_hz)
    if servo_rate_hz is not None and \
            abs(servo_rate_hz - internal_rate_hz) > 1e-9 * sample_rate_hz:
        raise ModelError(f"servo_rate_hz = {servo_rate_hz!r}: a sampled controller must run "
                         f"at the internal rate {internal_rate_hz:g} Hz")
    n_log = sample_count(duration_s, sample_rate_hz, factor)
    return (duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms, quantisation_lsb,
            chunk_s, factor, n_log)


def _checked_excite(kp2: float | None, excite: str) -> float | None:
    """``kp2`` checked (finite, >= 0) and ``excite`` one of :data:`EXCITE` that it allows."""
    if excite not in EXCITE:
        raise ParameterError(f"excite = {excite!r}: must be one of {', '.join(EXCITE)}")
    if kp2 is None:
        if excite != "shoulder":
            raise ParameterError(f"excite = {excite!r} needs kp2, the elbow servo's gain "
                                 "[V/rad] (without it the elbow is locked and has no input)")
        return None
    return validation.nonnegative("kp2", kp2, "V/rad")


def _build(params, theta2, kp, sample_rate_hz, internal_rate_hz, factor, n_log, *, seed,
           n_modes, noise_rms_v, band_hz, accel_noise_rms, quantisation_lsb, damping_ratio,
           servo_rate_hz, anti_alias_order, chunk_s, modes, theta2_deg, kp2,
           excite, sensors=None, signals=()) -> _Run:
    """The closed loop, its exact discretisation, the noise streams and the header.

    The seed's streams are SeedSequence children: 0 the shoulder voltage, 1 the
    accelerometer noise (the single-servo record uses only these two), 2 the elbow voltage,
    3, 4, ... the further accelerometers' noise, one each.
    """
    sensors = sensors or {}
    n_modes, mode_rule = _mode_count(params, theta2, n_modes, band_hz, sensors, kp2, modes)
    if sensors and modes is None:
        from flexarm.modes import system_modes  # a separate layer

        modes = system_modes(params, theta2, validation.count("n_modes", n_modes),
                             shoulder_stiffness=0.0,
                             elbow_stiffness=math.inf if kp2 is None else 0.0)
    if kp2 is None:
        system = closed_loop(params, theta2, kp, n_modes=n_modes, damping_ratio=damping_ratio,
                             servo_rate_hz=servo_rate_hz, modes=modes)
        inputs = ["v_n"]
    else:
        try:
            system = closed_loop(params, theta2, (kp, kp2), n_modes=n_modes,
                                 damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                                 modes=modes)
        except ModelError as error:
            raise ModelError(f"kp2 = {kp2:g}: {error}") from None
        inputs = ["v1", "v2"]
    inp = [system.input_labels.index(name) for name in inputs]
    out = system.output_labels.index("tip_accel")
    a = np.asarray(system.A, dtype=float)
    b = np.asarray(system.B, dtype=float)[:, inp]
    c = np.asarray(system.C, dtype=float)[[out], :]
    d = np.asarray(system.D, dtype=float)[[out]][:, inp]
    if sensors:
        c_s, d_s = sensor_rows(system, modes, list(sensors.values()), params,
                               damping_ratio=damping_ratio)
        c, d = np.vstack([c, c_s]), np.vstack([d, d_s[:, inp]])
    signal_names, c_r, d_r = signal_rows(system, params, signals)
    c, d = np.vstack([c, c_r]), np.vstack([d, d_r[:, inp]])
    if servo_rate_hz is None:
        a, b = zoh_discretise(a, b, 1.0 / internal_rate_hz)
    seeds = np.random.SeedSequence(int(seed)).spawn(3 + len(sensors))

    def source(child: int) -> NoiseSource:
        return NoiseSource(internal_rate_hz, rms_v=noise_rms_v, band_hz=band_hz,
                           seed=seeds[child])

    if kp2 is None:
        sources: tuple[NoiseSource | None, ...] = (source(0),)
    else:
        sources = (source(0) if excite in ("shoulder", "both") else None,
                   source(2) if excite in ("elbow", "both") else None)
    sensor_rngs = [np.random.default_rng(s) for s in (seeds[1], *seeds[3:])]
    daq = DAQStage(anti_alias_filter(anti_alias_order, sample_rate_hz, internal_rate_hz),
                   factor, n_inputs=len(sources), n_accels=1 + len(sensors),
                   n_signals=len(signal_names), accel_noise_rms=accel_noise_rms,
                   quantisation_lsb=quantisation_lsb, noise_rngs=sensor_rngs)
    metadata = experiment_header(
        params, theta2, theta2_deg=theta2_deg, sample_rate_hz=sample_rate_hz, kp=kp,
        kp2=kp2, excite=excite, seed=seed, n_modes=system.nstates // 2,
        internal_rate_hz=internal_rate_hz, servo_rate_hz=servo_rate_hz,
        noise_rms_v=noise_rms_v, band_hz=band_hz, accel_noise_rms=accel_noise_rms,
        quantisation_lsb=quantisation_lsb, damping_ratio=damping_ratio,
        anti_alias=anti_alias_label(anti_alias_order, sample_rate_hz), mode_rule=mode_rule,
        sensors=sensors, signal_names=signal_names)
    return _Run(n_log=n_log, sample_rate_hz=sample_rate_hz, factor=factor,
                plant=DiscreteSimulator(a, b, c, d), sources=sources, daq=daq,
                chunk_log=max(1, int(chunk_s * sample_rate_hz)),
                system=system, metadata=metadata, sensors=tuple(sensors),
                signals=tuple(signal_names))


def _mode_count(params, theta2, n_modes, band_hz, sensors, kp2, modes
                ) -> tuple[int, str | None]:
    """``n_modes``, or the default: 5 for the tip alone, else every mode below
    :data:`~flexarm.sensors.SENSOR_MODE_FACTOR` times the band's top, with the rule (for the
    header's ``n_modes_rule``)."""
    if n_modes is not None or modes is not None:
        return (DEFAULTS["n_modes"] if n_modes is None else n_modes), None
    if not sensors:
        return DEFAULTS["n_modes"], None
    top = SENSOR_MODE_FACTOR * float(band_hz[1])
    count = modes_below(params, theta2, top, elbow_free=kp2 is not None,
                        minimum=DEFAULTS["n_modes"])
    kind = "free-hub" if kp2 is None else "free-free"
    return count, (f"every {kind} mode below {top:g} Hz ({SENSOR_MODE_FACTOR:g} x the band's "
                   f"top), for the accelerometers along the links")


def _chunks(run: _Run, progress: ProgressCallback | None
            ) -> Iterator[tuple[np.ndarray, ...]]:
    """(time, voltage, acceleration[, voltage2], further accelerations, recorded signals) at
    the logging rate, one chunk at a time, through the run's DAQ stage
    (:class:`~flexarm.simulate.daq.DAQStage`); an input without a source is held at zero."""
    done = 0
    while done < run.n_log:
        count = min(run.chunk_log, run.n_log - done)
        n_int = count * run.factor
        v_int = np.vstack([np.zeros(n_int) if src is None else src.draw(n_int)
                           for src in run.sources])
        voltages, accels, recorded = run.daq.sample(v_int, run.plant.run(v_int))
        rows = (np.arange(done, done + count) / run.sample_rate_hz, voltages[0], accels[0],
                *voltages[1:], *accels[1:], *recorded)
        yield rows
        done += count
        if progress is not None:
            progress(done / run.n_log)


def _prepare(params, theta2, kp, duration_s, sample_rate_hz, *, seed, n_modes,
             internal_rate_hz, noise_rms_v, band_hz, accel_noise_rms, quantisation_lsb,
             damping_ratio, servo_rate_hz, anti_alias_order, chunk_s, modes, theta2_deg,
             kp2, excite, admit: Callable[[float, int, float, int], None], sensors=None,
             signals=()) -> _Run:
    """Check the request, let ``admit(duration_s, n_log, sample_rate_hz, n_signals)`` refuse
    its size (memory or disk) before anything is built, then build the run."""
    kp2 = _checked_excite(kp2, excite)
    theta2 = validation.finite("theta2", theta2, "rad")
    if abs(theta2) > math.pi and theta2_deg is not None:   # given in degrees (the CLI)
        raise ParameterError(f"elbow angle {theta2_deg} deg is beyond +-180 deg")
    if abs(theta2) > math.pi:
        raise ParameterError(f"theta2 = {theta2!r} rad is beyond +-pi: the angle is in "
                             f"radians (if {theta2:g} is in degrees, pass "
                             f"math.radians({theta2:g}) = {math.radians(theta2):.6g})")
    (duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms, quantisation_lsb, chunk_s,
     factor, n_log) = _checked(duration_s, sample_rate_hz, internal_rate_hz, accel_noise_rms,
                               quantisation_lsb, chunk_s, seed, servo_rate_hz)
    sensors = check_sensors(params, sensors)
    signals = check_signals(signals)
    n_recorded = sum(len(SIGNALS[s]) if kp2 is not None else 1 for s in signals)
    admit(duration_s, n_log, sample_rate_hz,
          (2 if kp2 is None else 3) + len(sensors) + n_recorded)
    return _build(params, theta2, kp, sample_rate_hz, internal_rate_hz, factor, n_log,
                  seed=seed, n_modes=n_modes, noise_rms_v=noise_rms_v, band_hz=band_hz,
                  accel_noise_rms=accel_noise_rms, quantisation_lsb=quantisation_lsb,
                  damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                  anti_alias_order=anti_alias_order, chunk_s=chunk_s, modes=modes,
                  theta2_deg=theta2_deg, kp2=kp2, excite=excite, sensors=sensors,
                  signals=signals)


def simulate_experiment(params: ArmParameters, theta2: float, *, kp: float = DEFAULTS["kp"],
                        duration_s: float = 600.0,
                        sample_rate_hz: float = DEFAULTS["sample_rate_hz"],
                        seed: int = 0, n_modes: int | None = None,
                        internal_rate_hz: float = DEFAULTS["internal_rate_hz"],
                        noise_rms_v: float = DEFAULTS["noise_rms_v"],
                        band_hz: tuple[float, float] = DEFAULTS["band_hz"],
                        accel_noise_rms: float = DEFAULTS["accel_noise_rms"],
                        quantisation_lsb: float | None = None,
                        damping_ratio: float = 0.0,
                        servo_rate_hz: float | None = None,
                        anti_alias_order: int = DEFAULTS["anti_alias_order"],
                        chunk_s: float = 300.0,
                        modes: ModalModel | None = None,
                        progress: ProgressCallback | None = None,
                        theta2_deg: float | None = None,
                        kp2: float | None = None, excite: str = "shoulder",
                        out: str | Path | None = None,
                        sensors: Mapping[str, tuple[int, float]] | None = None,
                        signals: Sequence[str] = ()) -> Experiment:
    """Simulate the virtual experiment: noise voltage into the shoulder servo, tip accel out.

    Without ``out`` the record is held in memory (the :class:`Experiment`'s ``data``). With
    ``out`` it is written to that log file as it is made, chunk by chunk, in bounded memory
    for records of any length (the :class:`Experiment`'s ``path``, its ``data`` None): each
    chunk goes into a temporary file beside ``out``
    (:func:`flexarm.identify.records.log_writer`), moved onto ``out`` when the record is
    complete; on any error nothing is left under ``out``. The file is byte for byte
    ``simulate_experiment(...).to_log(out)`` with the same arguments.

    Parameters
    ----------
    params : ArmParameters
        Arm and servo parameters.
    theta2 : float
        Elbow angle theta_2 [rad].
    kp : float
        Shoulder servo gain K_P [V/rad] (eq. A2); default the Appendix's
        (:data:`flexarm.paper.SHOULDER_KP_V_PER_RAD`).
    duration_s : float
        Record length [s].
    sample_rate_hz : float
        Logging rate [Hz]; ``internal_rate_hz`` must be a whole multiple of it.
    seed : int
        Seed of the excitation and of the accelerometer noise (independent streams spawned
        from it); the same seed gives the same log.
    n_modes : int, optional
        Free-hub system modes in the model (rigid-body mode included). None (default): 5
        (``DEFAULTS["n_modes"]``) for the tip accelerometer alone; with ``sensors``, every
        mode below :data:`flexarm.sensors.SENSOR_MODE_FACTOR` times the top of ``band_hz``
        (at least 5), since a point along a link needs more modes than the payload (13 for
        the default 20 Hz band at 45 deg; the header's ``n_modes_rule`` says so).
    internal_rate_hz : float
        Rate at which the voltage is drawn and held and the model is discretised [Hz].
    noise_rms_v : float
        Expected RMS of the injected voltage v_n [V].
    band_hz : tuple of float
        Band (low, high) of the injected voltage [Hz].
    accel_noise_rms : float
        RMS of white Gaussian accelerometer noise added at the logging rate [m/s^2].
    quantisation_lsb : float, optional
        Acceleration quantisation step [m/s^2]; None for none.
    damping_ratio : float
        Structural modal damping of the flexible modes [-].
    servo_rate_hz : float, optional
        Sampled controller rate [Hz]; it must equal ``internal_rate_hz`` (the loop is then
        discrete at that rate). None: continuous controller.
    anti_alias_order : int
        Order of the DAQ's Butterworth anti-alias lowpass at 0.4 ``sample_rate_hz``.
    chunk_s : float
        Length of the chunks processed at a time [s]; bounds the memory of the
        internal-rate signals (300 s at 1 kHz: about 20 MB of them). Shorter chunks cost
        time: the simulator's per-chunk work is a fixed ~0.2 ms.
    modes : SystemModes, optional
        Free-hub modes to use instead of computing them (see
        :func:`flexarm.statespace.closed_loop`).
    progress : callable, optional
        Called with the fraction done (0..1] after each chunk.
    out : str or Path, optional
        A log file to stream the record into; refused up front when the estimated size
        (:func:`estimate_log_bytes`) exceeds its folder's free space.
    theta2_deg : float, optional
        The elbow angle as the caller wrote it [deg], for the header's ``elbow_angle_deg``
        (it must be ``theta2`` in degrees to 1e-9). None: degrees(theta2) rounded to 12
        significant digits, so 30 deg reads ``30``, not ``29.999999999999996``.
    kp2 : float, optional
        Elbow servo gain K_P2 [V/rad] (finite, >= 0): the arm as built, both joints under
        proportional control (:func:`flexarm.statespace.two_servo_loop`, inputs v1 and v2,
        ``n_modes`` then counting both rigid-body modes), and the log gains the column
        ``voltage2_v`` (v2 as logged). None (default): the single-servo loop, the elbow
        locked; the log is that of a call without ``kp2``, byte for byte.
    excite : {"shoulder", "elbow", "both"}
        Which excitation voltages carry noise: v1, v2, or both with independent streams of
        the same RMS and band (an input not excited is held at zero and logged as zeros).
        Anything but ``"shoulder"`` needs ``kp2``. The shoulder stream and the accelerometer
        noise are those of the single-servo record with the same seed; the elbow stream is a
        third child of the seed, the same for ``"elbow"`` and ``"both"``, so a ``"both"``
        record is the sum of the ``"shoulder"`` and ``"elbow"`` records (without sensor noise
        and quantisation, to rounding).

    sensors : mapping of str to (int, float), optional
        Further accelerometers: column name -> (link 1 or 2, x [m] from the link's root, up
        to L_l + o_tl on the tip body), each logging the absolute transverse acceleration
        of its point [m/s^2] through the tip's DAQ stage, with its own noise stream of
        ``accel_noise_rms`` and the same quantisation. The header gains ``outputs`` (the tip,
        then these), ``position.COLUMN`` for each (the tip's too) and ``unit.COLUMN: m/s^2``
        where the name states no unit, so that ``flexarm identify`` reads the positions from
        it. With a sampled servo, modelled for the shoulder servo alone.
    signals : sequence of str
        Recorded signals, logged after the accelerometers through the same anti-alias stage
        without sensor noise: ``"hub_angle"`` (column ``hub_angle_rad``, the shoulder
        encoder psi0; with ``kp2`` also ``elbow_angle_rad``, psi2 - psi1) and
        ``"motor_current"`` (``motor_current_a``; with ``kp2`` also ``motor2_current_a``).
        The header's ``signals`` line names them; the reader leaves them out.

    Returns
    -------
    Experiment
        The record at ``sample_rate_hz`` (in ``data``, or with ``out`` in the file ``path``),
        its number of rows and its header. The header records the model (n_modes,
        kp_v_per_rad, servo_rate_hz, damping_ratio, internal_rate_hz, anti_alias), the seed,
        ``params_sha256`` (:func:`flexarm.parameters.parameters_digest`) and
        ``flexarm_version``; with ``kp2``, also ``kp2_v_per_rad`` and ``excite``.

    Raises
    ------
    ParameterError
        A bad argument value: a non-positive duration or rate, a negative noise RMS or
        seed, a reversed band, an ``excite`` other than shoulder without ``kp2``, ...
    ModelError
        Valid arguments the experiment cannot meet: rates that are not whole multiples, a
        band above the Nyquist frequency, a sample count past 2^53, a record larger than the
        machine's memory, ...

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters, simulate_experiment
    >>> experiment = simulate_experiment(default_parameters(), math.radians(30),
    ...                                  duration_s=20.0, seed=1, n_modes=3)
    >>> experiment.data.shape
    (2000, 3)
    >>> {k: experiment.metadata[k] for k in ("elbow_angle_deg", "sample_rate_hz", "seed")}
    {'elbow_angle_deg': 30, 'sample_rate_hz': 100.0, 'seed': 1}

    The injected voltage has the 1 V RMS asked for, within the statistical error
    sqrt(f_s / (2 B N)) = 3.5 % of a 20 s record (:mod:`flexarm.excitation`):

    >>> round(float(experiment.data["voltage_v"].std()), 1)
    1.0

    Both joints servo-driven and both excited, by independent streams:

    >>> both = simulate_experiment(default_parameters(), math.radians(30), duration_s=20.0,
    ...                            seed=1, n_modes=4, kp2=43.9, excite="both")
    >>> list(both.data.columns)
    ['time_s', 'voltage_v', 'tip_accel_m_s2', 'voltage2_v']
    >>> both.metadata["kp2_v_per_rad"], both.metadata["excite"]
    (43.9, 'both')
    >>> bool(both.data["voltage_v"].equals(experiment.data["voltage_v"]))  # same v1 stream
    True

    Streamed to a file (bounded memory): the same type, its ``path`` set, no ``data``:

    >>> import tempfile
    >>> from pathlib import Path
    >>> tmp = tempfile.TemporaryDirectory()
    >>> written = simulate_experiment(default_parameters(), math.radians(30), duration_s=20.0,
    ...                               seed=1, n_modes=3, out=Path(tmp.name) / "log.csv")
    >>> written.n_samples, written.duration_s
    (2000, 20.0)
    >>> written.path.read_text().splitlines()[0]
    '# elbow_angle_deg: 30'
    >>> tmp.cleanup()
    """
    path = None if out is None else Path(out)

    def admit(duration: float, n_log: int, rate: float, n_signals: int) -> None:
        """Refuse, before anything is built, a record that would not fit where it goes."""
        if path is not None:
            check_log_fits(path, n_log, rate, n_signals=n_signals)
        else:
            check_memory_fits(duration, n_log, n_signals + 1)

    run = _prepare(params, theta2, kp, duration_s, sample_rate_hz, seed=seed, n_modes=n_modes,
                   internal_rate_hz=internal_rate_hz, noise_rms_v=noise_rms_v, band_hz=band_hz,
                   accel_noise_rms=accel_noise_rms, quantisation_lsb=quantisation_lsb,
                   damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                   anti_alias_order=anti_alias_order, chunk_s=chunk_s, modes=modes,
                   theta2_deg=theta2_deg, kp2=kp2, excite=excite, admit=admit,
                   sensors=sensors, signals=signals)
    if path is not None:  # streamed to the file, bounded memory
        with log_writer(path, run.metadata, columns=run.columns) as log:
            write = log.write_columns if run.sensors or run.signals else log.write
            for rows in _chunks(run, progress):
                write(*rows)
        return Experiment(data=None, metadata=run.metadata, system=run.system, path=path,
                          n_samples=log.n_rows)
    n_log = run.n_log
    columns = [np.empty(n_log) for _ in run.columns]
    done = 0
    for rows in _chunks(run, progress):
        for column, values in zip(columns, rows, strict=True):
            column[done:done + values.size] = values
        done += rows[0].size
    data = pd.DataFrame(dict(zip(run.columns, columns, strict=True)))
    return Experiment(data=data, metadata=run.metadata, system=run.system)
