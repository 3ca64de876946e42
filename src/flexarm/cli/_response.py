"""``flexarm model``'s frequency response, state-space file and servo margins.

The options are added by :func:`add_response_arguments`; :func:`run_response` does what they
ask and returns what the JSON gains, :func:`print_response` prints it for the table.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from flexarm.cli._common import frequency_band, output_file, positive_int
from flexarm.errors import OutputError, ParameterError

#: Frequencies of ``--frf-csv`` and ``--plot`` when ``--points`` is not given.
DEFAULT_POINTS = 1000
#: Modes of the model when neither ``--n-modes`` nor a band chooses them.
TABLE_MODES = 5


def add_response_arguments(p: argparse.ArgumentParser) -> None:
    """``--frf-csv``, ``--band``, ``--points``, ``--frf-input``, ``--frf-output``, ``--plot``,
    ``--ss``."""
    p.add_argument("--frf-csv", type=output_file, default=None, metavar="FILE",
                   help="write the model's frequency response over --band as CSV (columns "
                        "frequency_hz, re, im, abs, phase_deg); by default the tip "
                        "acceleration per volt of injected noise, the FRF that identify "
                        "estimates (default: none)")
    p.add_argument("--band", type=frequency_band, default=None, metavar="LO:HI",
                   help="frequencies of --frf-csv and --plot [Hz]: log-spaced when LO > 0 and "
                        "HI >= 10 LO, else evenly spaced (required by them; default none)")
    p.add_argument("--points", type=positive_int, default=DEFAULT_POINTS, metavar="N",
                   help=f"frequencies in --band (default {DEFAULT_POINTS})")
    p.add_argument("--frf-input", default=None, metavar="SIGNAL",
                   help="input of the response: v_n or theta_d (with --kp2: v1 or v2) "
                        "(default v_n, with --kp2 v1)")
    p.add_argument("--frf-output", default="tip_accel", metavar="SIGNAL",
                   help="output of the response: tip_accel, hub_angle, hub_rate, v_a, tau, "
                        "... (the model's outputs), or an accelerometer at linkN:X "
                        "(default tip_accel)")
    p.add_argument("--plot", type=output_file, default=None, metavar="FILE",
                   help="Bode plot of that response over --band (.png, .pdf or .svg; "
                        "default: none)")
    p.add_argument("--ss", type=output_file, default=None, metavar="FILE.npz",
                   help="write the closed loop's state-space matrices A, B, C, D, dt and "
                        "labels as a NumPy .npz file (default: none)")


def response_modes(args: argparse.Namespace, params, theta2: float) -> int:
    """``--n-modes``, or every mode below SENSOR_MODE_FACTOR x the band's top for a response,
    or :data:`TABLE_MODES`."""
    from flexarm.sensors import SENSOR_MODE_FACTOR, modes_below

    if args.n_modes is not None:
        return args.n_modes
    if args.band is None or not (args.frf_csv or args.plot or args.ss):
        return TABLE_MODES
    return modes_below(params, theta2, SENSOR_MODE_FACTOR * args.band[1],
                       elbow_free=args.kp2 is not None, minimum=TABLE_MODES)


def _frequencies(args: argparse.Namespace) -> np.ndarray:
    lo, hi = args.band
    if lo > 0 and hi >= 10 * lo:
        return np.logspace(math.log10(lo), math.log10(hi), args.points)
    return np.linspace(lo, hi, args.points)


def _output_row(args, system, modes, params):
    """An accelerometer ``linkN:X`` as the output: its C, D rows (None for a model output)."""
    from flexarm.identify.records import parse_position
    from flexarm.sensors import check_sensors, sensor_rows

    if not args.frf_output.lower().startswith("link"):
        return None
    try:
        where = parse_position(args.frf_output)
    except ValueError as exc:
        raise ParameterError(f"--frf-output {args.frf_output}: {exc}") from None
    check_sensors(params, {"accelerometer": where})
    c, d = sensor_rows(system, modes, [where], params, damping_ratio=args.damping_ratio)
    return c[0], d[0]


def run_response(args: argparse.Namespace, params, theta2: float) -> dict[str, Any]:
    """Resolve ``args.n_modes``; write what the response options ask; compute the margins.

    Returns the JSON keys the command adds: ``margins`` always; ``frf`` (file, band, points,
    input, output, unit, n_modes) and ``state_space`` when asked.
    """
    from flexarm.response import model_frf, servo_margins, write_state_space

    args.n_modes = response_modes(args, params, theta2)
    wants_frf = args.frf_csv is not None or args.plot is not None
    if wants_frf and args.band is None:
        option = "--frf-csv" if args.frf_csv is not None else "--plot"
        raise ParameterError(f"{option} needs --band LO:HI, the frequencies [Hz] of the "
                             "response (e.g. --band 0:20)")
    kp = args.kp if args.kp2 is None else (args.kp, args.kp2)
    loop = {"n_modes": args.n_modes, "damping_ratio": args.damping_ratio,
            "servo_rate_hz": args.servo_rate}
    margins = servo_margins(params, theta2, kp, **loop)
    payload: dict[str, Any] = {"margins": [m.to_dict() for m in margins]}
    if not (wants_frf or args.ss is not None):
        return payload
    from flexarm.modes import system_modes
    from flexarm.statespace import closed_loop

    modes = system_modes(params, theta2, args.n_modes, shoulder_stiffness=0.0,
                         elbow_stiffness=math.inf if args.kp2 is None else 0.0)
    system = closed_loop(params, theta2, kp, damping_ratio=args.damping_ratio,
                         servo_rate_hz=args.servo_rate, modes=modes)
    if args.ss is not None:
        payload["state_space"] = {"file": str(write_state_space(system, args.ss)),
                                  "n_states": system.nstates,
                                  "inputs": list(system.input_labels),
                                  "outputs": list(system.output_labels),
                                  "dt_s": float(system.dt) if system.isdtime(strict=True)
                                  else 0.0}
    if not wants_frf:
        return payload
    try:
        frf = model_frf(system, _frequencies(args), input_name=args.frf_input,
                        output_name=args.frf_output,
                        output_row=_output_row(args, system, modes, params))
    except ParameterError as exc:
        raise ParameterError(f"--band/--frf-input/--frf-output: {exc}") from None
    payload["frf"] = {"input": frf.input_name, "output": frf.output_name, "unit": frf.unit,
                      "band_hz": list(args.band), "points": args.points,
                      "n_modes": args.n_modes}
    if args.frf_csv is not None:
        from flexarm.tools import atomic_write

        with atomic_write(args.frf_csv) as handle:
            frf.to_dataframe().to_csv(handle, index=False, lineterminator="\n")
        payload["frf"]["file"] = str(args.frf_csv)
    if args.plot is not None:
        _plot(args, frf, system)
        payload["frf"]["plot"] = str(args.plot)
    return payload


def _plot(args: argparse.Namespace, frf, system) -> None:
    from flexarm.identify.figures import FIGURE_FORMATS
    from flexarm.statespace import closed_loop_poles
    from flexarm.tools import atomic_path

    path = Path(args.plot)
    image_format = path.suffix.lower().lstrip(".")
    if image_format not in FIGURE_FORMATS:
        raise OutputError(f"--plot {path}: a figure is written as {', '.join(FIGURE_FORMATS)} "
                          f"(from the suffix), not {image_format or 'a name without suffix'!r}")
    ax_mag = frf.plot(color="C0", lw=1.2, label=f"{frf.output_name} / {frf.input_name}")
    fig = ax_mag.figure
    ax_phase = fig.axes[1]
    poles = closed_loop_poles(system).frequency_hz
    shown = poles[(poles >= frf.frequency_hz[0]) & (poles <= frf.frequency_hz[-1])]
    for i, f in enumerate(shown):
        for ax in (ax_mag, ax_phase):
            ax.axvline(f, color="C3", lw=0.8, ls=":",
                       label="closed-loop poles" if (i == 0 and ax is ax_mag) else None)
    gains = f"K_P = {args.kp:g} V/rad" + ("" if args.kp2 is None else
                                           f", K_P2 = {args.kp2:g} V/rad")
    servo = "continuous servo" if args.servo_rate is None else \
        f"servo sampled at {args.servo_rate:g} Hz"
    ax_mag.set_title(f"model at theta2 = {args.theta2:g} deg, {gains}, {args.n_modes} modes, "
                     f"{servo}", fontsize="medium")
    ax_mag.legend(loc="best", fontsize="small")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=image_format, dpi=120)


def print_response(payload: dict[str, Any]) -> None:
    """The margins and the files written, after the pole table."""
    for m in payload["margins"]:
        gm = "inf (the phase never crosses -180 deg)" if math.isinf(m["gain_margin"]) else \
            f"{m['gain_margin']:.4g} ({m['gain_margin_db']:.1f} dB at " \
            f"{m['phase_crossover_hz']:.4g} Hz)"
        pm = "inf (|L| never crosses 1)" if math.isinf(m["phase_margin_deg"]) else \
            f"{m['phase_margin_deg']:.1f} deg at {m['gain_crossover_hz']:.4g} Hz"
        print(f"{m['joint']} loop (broken at its armature voltage): gain margin {gm}, "
              f"phase margin {pm}, stability margin {m['stability_margin']:.3f}")
    frf = payload.get("frf")
    if frf is not None:
        for key, what in (("file", "response"), ("plot", "Bode plot")):
            if key in frf:
                print(f"{what} {frf['output']} / {frf['input']} [{frf['unit']}] over "
                      f"{frf['band_hz'][0]:g}-{frf['band_hz'][1]:g} Hz ({frf['points']} "
                      f"points, {frf['n_modes']} modes) written to {frf[key]}")
    if "state_space" in payload:
        ss = payload["state_space"]
        print(f"state space ({ss['n_states']} states, inputs {', '.join(ss['inputs'])}) "
              f"written to {ss['file']}")
