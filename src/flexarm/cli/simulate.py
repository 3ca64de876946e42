"""``flexarm simulate``: write a simulated log of the virtual experiment (section 4.2)."""

from __future__ import annotations

import argparse
import math
import textwrap
from pathlib import Path

from flexarm.cli import COMMAND_HELP, _chain_model, _chain_simulate
from flexarm.cli._common import (
    add_elbow_servo_argument,
    add_loop_arguments,
    add_overwrite_argument,
    add_params_argument,
    bounded_float,
    emit_json,
    frequency_band,
    output_file,
    positive_float,
    progress,
    progress_by_tenths,
)
from flexarm.cli._move import add_move_arguments, run_move
from flexarm.errors import ModelError, OutputError, ParameterError
from flexarm.identify.records import EXCITE, SAMPLE_RATE_BOUNDS_HZ, parse_position
from flexarm.parameters import load_parameters
from flexarm.sensors import SENSOR_MODE_FACTOR, SIGNALS
from flexarm.simulate import DEFAULTS, check_log_fits, simulate_experiment
from flexarm.tools import check_outputs, commit_outputs

#: Ranges of the signal options: the rates those the log reader accepts; a voltage or an
#: acceleration RMS past 1e6 (V, m/s^2) is beyond any amplifier or accelerometer, and its log
#: would come near the reader's bound of 1e100 once the arm's response multiplies it.
_RATE = bounded_float(*SAMPLE_RATE_BOUNDS_HZ, open_lo=False, unit="Hz",
                      why="the rates a log may have")
_SIGNAL = bounded_float(0.0, 1e6, why="beyond any amplifier or accelerometer")
_LSB = bounded_float(0.0, 1e6, open_lo=True, unit="m/s^2",
                     why="beyond any accelerometer's range")

#: Runs longer than this get progress lines on stderr [s of wall time].
_PROGRESS_AFTER_S = 2.0


def _band(text: str) -> tuple[float, float]:
    """``--band LO:HI``; a lone number (the old ``--band LO HI``) is told the new form."""
    try:
        return frequency_band(text)
    except argparse.ArgumentTypeError as exc:
        refusal = exc
    try:
        lo = float(text)
    except ValueError:
        raise refusal from None
    raise argparse.ArgumentTypeError(
        f"{text!r}: a band is one argument LO:HI in Hz, not two numbers "
        f"(use --band {lo:g}:HI, e.g. --band 0:20)")


class _HelpFormatter(argparse.HelpFormatter):
    """The default help layout, but never breaking a line inside a hyphenated path."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        text = self._whitespace_matcher.sub(" ", text).strip()
        return textwrap.fill(text, width, initial_indent=indent, subsequent_indent=indent,
                             break_on_hyphens=False)


def _sensor(text: str) -> tuple[str, tuple[int, float]]:
    """``--sensor NAME=linkN:X``."""
    name, equals, where = text.partition("=")
    if not equals or not name.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: give NAME=linkN:X, e.g. "
                                         "mid1_accel_m_s2=link1:0.25")
    try:
        return name.strip(), parse_position(where)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help=COMMAND_HELP["simulate"],
        description="Band-limited white-noise voltage into the shoulder servo (with --kp2: "
                    "into the shoulder, the elbow or both servos, by independent streams), tip "
                    "accelerometer out, through an exact ZOH model of the closed loop and a "
                    "DAQ stage (anti-alias lowpass, decimation, sensor noise). Writes the "
                    "CSV log chunk by chunk (the memory does not grow with --duration), "
                    "with a header that records the model, the seed and a digest of the "
                    "parameters. A record that would not fit on the disk is refused before "
                    "it starts.",
        epilog="The log format and its header keys are described in docs/log-format.md.",
        formatter_class=_HelpFormatter)
    add_loop_arguments(p, n_modes=None, n_modes_default=(
        f"{DEFAULTS['n_modes']}; with --sensor every mode below "
        f"{SENSOR_MODE_FACTOR:g} x the band's top, which a point along a link needs"))
    add_elbow_servo_argument(p, ", and the log gains a voltage2_v column")
    p.add_argument("--excite", choices=EXCITE, default=None,
                   help="which servo inputs carry the noise: shoulder (v1, the default), "
                        "elbow (v2) or both, by independent streams of the same RMS and band; "
                        "elbow and both need --kp2")
    p.add_argument("--duration", type=positive_float, required=True, metavar="S",
                   help="record length [s]")
    rate = DEFAULTS["sample_rate_hz"]
    p.add_argument("--sample-rate", type=_RATE, default=rate, metavar="HZ",
                   help=f"sample rate of the log (the DAQ's logging rate) [Hz] "
                        f"(default {rate:g})")
    p.add_argument("--seed", type=int, required=True, metavar="N",
                   help="seed of the excitation and sensor noise (whole number >= 0); the "
                        "same seed gives the same log")
    p.add_argument("--out", required=True, type=output_file, metavar="LOG.csv",
                   help="output log file in an existing folder (written atomically)")
    add_overwrite_argument(p, "replace the --out log if it exists")
    p.add_argument("--internal-rate", type=_RATE, default=None, metavar="HZ",
                   help="internal simulation rate [Hz], a whole multiple of --sample-rate "
                        f"(default {DEFAULTS['internal_rate_hz']:g}, or the --servo-rate)")
    p.add_argument("--servo-rate", type=_RATE, default=None, metavar="HZ",
                   help="sampled (zero-order-hold) servo controller at this rate [Hz], which "
                        "is then the internal rate (default: continuous)")
    p.add_argument("--sensor", action="append", type=_chain_simulate.sensor_type(_sensor),
                   default=[], metavar="NAME=linkN:X[:strain]",
                   help="a further accelerometer logged as column NAME, X metres along link "
                        "N from its root (up to the tip body's end), with the tip's DAQ "
                        "stage and noise; its position goes in the header for identify "
                        "(repeatable; default none); NAME=linkN:X:strain: a strain gauge "
                        "-c w''(X), c half the link's thickness, and NAME=linkN:X:accel an "
                        "accelerometer on any link of an N-link arm (both the N-link path)")
    p.add_argument("--record", action="append", choices=tuple(SIGNALS), default=[],
                   help="log a servo signal too: hub_angle (hub_angle_rad; with --kp2 also "
                        "elbow_angle_rad) or motor_current (motor_current_a; with --kp2 "
                        "also motor2_current_a) (repeatable; default none)")
    p.add_argument("--noise-rms", type=_SIGNAL, default=DEFAULTS["noise_rms_v"],
                   metavar="V", help="injected voltage RMS [V] (default 1)")
    lo, hi = DEFAULTS["band_hz"]
    p.add_argument("--band", type=_band, default=DEFAULTS["band_hz"], metavar="LO:HI",
                   help=f"band of the injected voltage [Hz] (default {lo:g}:{hi:g})")
    p.add_argument("--accel-noise", type=_SIGNAL,
                   default=DEFAULTS["accel_noise_rms"], metavar="RMS",
                   help="accelerometer noise RMS [m/s^2] (default 0.001)")
    p.add_argument("--lsb", type=_LSB, default=None, metavar="LSB",
                   help="acceleration quantisation step [m/s^2] (default none)")
    add_params_argument(p, "; its digest goes in the header")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="table: one line on stderr (default); json: a summary on stdout "
                        "(path, samples, duration, header)")
    add_move_arguments(p)
    _chain_simulate.add_chain_arguments(p)
    p.set_defaults(run=run)



def _check_inputs(args: argparse.Namespace) -> str:
    """The ``--excite`` asked for, refused by its option where ``--kp2`` does not allow it."""
    excite = "shoulder" if args.excite is None else args.excite
    if args.kp2 is None:
        if excite != "shoulder":
            raise ParameterError(f"--excite {excite} needs --kp2 (the elbow servo's gain "
                                 "[V/rad]); without it the elbow is locked and has no input")
        return excite
    if args.n_modes is not None and args.n_modes < 2:
        raise ParameterError(f"--n-modes {args.n_modes}: with --kp2 the model needs both "
                             "rigid-body modes of the free-free arm (at least 2)")
    return excite


def _check_sensors(args: argparse.Namespace) -> dict[str, tuple[int, float]]:
    """``--sensor`` options as the API's mapping; a name given twice refused by its option."""
    sensors: dict[str, tuple[int, float]] = {}
    for name, where in args.sensor:
        if name in sensors:
            raise ParameterError(f"--sensor {name}: given twice")
        sensors[name] = where
    if sensors and args.servo_rate is not None and args.kp2 is not None:
        raise ParameterError("--sensor with --servo-rate and --kp2: the sampled two-servo "
                             "loop's further accelerometers are not modelled; drop one")
    return sensors


def _internal_rate(args: argparse.Namespace) -> float:
    """The internal rate: ``--internal-rate``, else the ``--servo-rate`` (a sampled servo runs
    at it), else the default; a sampled servo too slow for the loop is refused."""
    if args.servo_rate is None:
        return DEFAULTS["internal_rate_hz"] if args.internal_rate is None else args.internal_rate
    if args.internal_rate is not None and args.internal_rate != args.servo_rate:
        raise ParameterError(f"--servo-rate {args.servo_rate:g}: a sampled servo runs at the "
                             f"internal rate, but --internal-rate is {args.internal_rate:g}; "
                             "give one of them")
    from flexarm.cli.model import _check_servo_rate

    check = argparse.Namespace(**{**vars(args), "n_modes": DEFAULTS["n_modes"]
                                  if args.n_modes is None else args.n_modes})
    _check_servo_rate(check, load_parameters(args.params), math.radians(args.theta2))
    return args.servo_rate


def _check_size(args: argparse.Namespace, out: Path) -> None:
    """Refuse, by its option, a ``--duration`` whose log would not fit on the disk.

    A request past 2^53 samples is left to :func:`~flexarm.simulate.simulate_experiment`.
    """
    samples = args.duration * args.sample_rate
    if not math.isfinite(samples) or samples > 2**53:
        return
    recorded = len(set(args.record)) * (1 if args.kp2 is None else 2)
    try:
        check_log_fits(out, math.floor(samples + 1e-9), args.sample_rate,
                       n_signals=(2 if args.kp2 is None else 3) + len(args.sensor) + recorded)
    except OutputError as exc:
        raise OutputError(f"--duration {args.duration:g}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ParameterError(f"--seed {args.seed}: must be a whole number >= 0")
    if _chain_simulate.requested(args):  # an N-link arm or a strain gauge
        return _chain_simulate.run_chain_simulate(args)
    _chain_model.check_theta2(args, 2)
    if args.move is not None or args.shaper is not None:  # a point-to-point move instead
        return run_move(args)
    excite = _check_inputs(args)
    sensors = _check_sensors(args)
    internal_rate = _internal_rate(args)
    out = args.out
    params = load_parameters(args.params)
    check_outputs([("--out", out)], overwrite=args.overwrite)
    _check_size(args, out)
    report = progress_by_tenths("flexarm simulate", _PROGRESS_AFTER_S)

    try:
        written = simulate_experiment(
            params, math.radians(args.theta2), kp=args.kp, duration_s=args.duration,
            sample_rate_hz=args.sample_rate,
            seed=args.seed, n_modes=args.n_modes, internal_rate_hz=internal_rate,
            noise_rms_v=args.noise_rms, band_hz=args.band, accel_noise_rms=args.accel_noise,
            quantisation_lsb=args.lsb, damping_ratio=args.damping_ratio, progress=report,
            theta2_deg=args.theta2, kp2=args.kp2, excite=excite, out=out,
            servo_rate_hz=args.servo_rate, sensors=sensors, signals=sorted(set(args.record)))
    except ModelError as error:
        # The two-servo model's refusal of the gain names the API's field; name the option.
        prefix = f"kp2 = {args.kp2:g}: " if args.kp2 is not None else None
        if prefix is None or not str(error).startswith(prefix):
            raise
        raise ModelError(f"--kp2 {args.kp2:g}: {str(error).removeprefix(prefix)}") from None
    commit_outputs()  # the log in place before it is reported written
    if args.format == "json":
        emit_json({"path": str(written.path), "samples": written.n_samples,
                   "duration_s": written.duration_s, "header": written.metadata})
    else:
        progress(f"flexarm simulate: wrote {written.n_samples} samples "
                 f"({written.duration_s:g} s) to {written.path}")
        rule = written.metadata.get("n_modes_rule")
        if rule is not None:
            progress(f"flexarm simulate: note: {written.metadata['n_modes']} modes: {rule} "
                     "(--n-modes N to choose)")
    return 0
