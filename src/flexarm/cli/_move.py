"""``flexarm simulate --move DEG``: a shaped or unshaped point-to-point move of the shoulder.

The options are added to ``flexarm simulate`` by :func:`add_move_arguments`; with ``--move``
its ``run`` hands over to :func:`run_move`, which simulates the move
(:func:`flexarm.move.simulate_move`), writes its log and reports the residual vibration.
"""

from __future__ import annotations

import argparse
import math

from flexarm.cli._common import emit_json, positive_float, progress
from flexarm.errors import ParameterError

__all__ = ["add_move_arguments", "run_move"]

#: Options of the noise experiment that a move does not use (dest, flag).
_NOISE_ONLY = (("excite", "--excite"), ("band", "--band"), ("noise_rms", "--noise-rms"),
               ("lsb", "--lsb"), ("internal_rate", "--internal-rate"),
               ("servo_rate", "--servo-rate"), ("sensor", "--sensor"), ("record", "--record"))


def _modes(text: str) -> tuple[int, ...]:
    from flexarm.cli.shape import _modes as parse  # one parser for the mode list

    return parse(text)


def add_move_arguments(p: argparse.ArgumentParser) -> None:
    """The "point-to-point move" option group: --move, --shaper, --shaper-modes,
    --tolerance."""
    from flexarm.shaping import KINDS

    group = p.add_argument_group(
        "point-to-point move", "instead of the noise experiment, a step of the shoulder's "
        "reference angle (v = K_P (theta_ref - theta_hub)), shaped or not; the log holds "
        "the reference, the hub angle, the tip acceleration (with --accel-noise) and the tip "
        "deflection, and the residual vibration after the command ends is reported, also "
        "as a ratio to the unshaped move (docs/shaping.md)")
    group.add_argument("--move", type=float, default=None, metavar="DEG",
                       help="size of the move [deg]")
    group.add_argument("--shaper", choices=KINDS, default=None,
                       help="shaper of the command, designed on the closed loop's poles at "
                            "--theta2 (default none: a step)")
    group.add_argument("--shaper-modes", type=_modes, default=(1, 2, 3), metavar="LIST",
                       help="vibration modes the shaper targets (default 1,2,3)")
    group.add_argument("--tolerance", type=positive_float, default=0.05, metavar="V",
                       help="vibration tolerance of an EI shaper [-] (default 0.05)")


def _check(args: argparse.Namespace) -> None:
    from flexarm.simulate import DEFAULTS

    if args.move is None:
        raise ParameterError("--shaper shapes a --move; give --move DEG")
    defaults = {"excite": None, "band": DEFAULTS["band_hz"],
                "noise_rms": DEFAULTS["noise_rms_v"], "lsb": None,
                "internal_rate": None, "servo_rate": None, "sensor": [], "record": []}
    if not math.isfinite(args.move) or args.move == 0:
        raise ParameterError(f"--move {args.move!r}: a finite, non-zero angle [deg]")
    for dest, flag in _NOISE_ONLY:
        if getattr(args, dest, None) != defaults.get(dest):
            raise ParameterError(f"{flag} belongs to the noise experiment; a --move is "
                                 "computed exactly at the log's samples, with no injected "
                                 "noise")


def run_move(args: argparse.Namespace) -> int:
    """Run ``flexarm simulate --move`` (a noise option given with it is refused by name)."""
    from flexarm.move import simulate_move
    from flexarm.parameters import load_parameters
    from flexarm.shaping import scheduled_shaper

    _check(args)
    if args.n_modes is None:  # the simulator's default (a move logs the tip, not --sensor)
        from flexarm.simulate import DEFAULTS

        args.n_modes = DEFAULTS["n_modes"]
    params = load_parameters(args.params)
    theta2 = math.radians(args.theta2)
    kind = args.shaper or "none"
    shaper = scheduled_shaper(params, theta2, args.kp, args.shaper_modes, kind, kp2=args.kp2,
                              n_modes=args.n_modes, damping_ratio=args.damping_ratio,
                              vibration_tolerance=args.tolerance)
    move = simulate_move(params, theta2, args.kp, math.radians(args.move), shaper,
                         duration_s=args.duration, sample_rate_hz=args.sample_rate,
                         kp2=args.kp2, n_modes=args.n_modes,
                         damping_ratio=args.damping_ratio, theta2_deg=args.theta2,
                         accel_noise_rms=args.accel_noise, seed=args.seed)
    path = move.to_log(args.out)
    summary = {"path": str(path), "samples": int(move.time_s.size), **move.summary(),
               "notes": ["residuals from the model's noise-free outputs; the log's "
                         "acceleration carries the accelerometer noise (--accel-noise)",
                         "residual window: from the command's end plus "
                         f"{move.settle_s:.3g} s (the servo's non-oscillatory transient "
                         "decayed to exp(-5)) to the end of the record"]}
    if args.format == "json":
        emit_json(summary)
        return 0
    w0, w1 = move.window_s
    print(f"# move {args.move:g} deg at theta2 = {args.theta2:g} deg, shaper {kind}"
          + (f" on modes {','.join(map(str, args.shaper_modes))}" if kind != "none" else "")
          + f", command ends at {move.command_end_s:.4g} s, residual over {w0:.4g}-{w1:.4g} s")
    print(f"{'signal':<18} {'peak':>11} {'RMS':>11} {'peak ratio':>11} {'RMS ratio':>11}")
    for signal in ("tip_deflection_m", "tip_accel_m_s2"):
        r, q = move.residual[signal], move.ratio[signal]
        print(f"{signal:<18} {r['peak']:11.4g} {r['rms']:11.4g} {q['peak']:11.4g} "
              f"{q['rms']:11.4g}")
    print("# ratios: to the unshaped move over a window of the same length; " +
          summary["notes"][0])
    progress(f"flexarm simulate: wrote {move.time_s.size} samples to {path}")
    return 0
