"""A point-to-point move of the shoulder in the virtual rig: the servo's reference input.

The shoulder servo's P law with a reference angle (eq. A2), v_a = K_P (theta_ref -
theta_hub), is the input ``theta_d`` of :func:`flexarm.statespace.closed_loop`; with both
servos (:func:`flexarm.statespace.two_servo_loop`, whose set points are zero) the same law is
the excitation voltage v1 = K_P1 theta_ref. A move is a step of theta_ref, or the step
convolved with an input shaper (:mod:`flexarm.shaping`): a staircase of impulses at times that
need not fall on the sampling grid. :func:`simulate_move` computes the response exactly at
the samples (each impulse's step starts between samples through the zero-order-hold integral
from its own time), and measures the residual vibration after the command ends.

Residual vibration is measured on the tip deflection w_P - R psi_0 (the payload's transverse
displacement less the rigid rotation: the vibration itself, in metres) and on the tip
acceleration the accelerometer reads, over a window that starts when the command ends plus
the settling time of the servo's non-oscillatory transient (its real poles and any pole
damped more than :data:`flexarm.shaping.HINGE_DAMPING`, decayed to exp(-5) of their start),
so that the rigid-body motion the last step starts is not counted as vibration. The unshaped
move's residual over a window of the same length is the reference of the ratio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm import validation
from flexarm._version import __version__
from flexarm.errors import ModelError
from flexarm.parameters import ArmParameters, parameters_digest
from flexarm.poles import Poles
from flexarm.shaping import HINGE_DAMPING, Shaper, unshaped
from flexarm.statespace import ModalModel
from flexarm.tools import new_axes

if TYPE_CHECKING:  # annotations only
    import pandas as pd
    from matplotlib.axes import Axes

__all__ = ["MOVE_COLUMNS", "SETTLE_TIME_CONSTANTS", "MoveResponse", "settle_time",
           "simulate_move", "simulate_moves"]

#: Columns of a move's log, in order.
MOVE_COLUMNS = ("time_s", "reference_rad", "hub_angle_rad", "tip_accel_m_s2",
                "tip_deflection_m")

#: The residual window starts this many time constants of the slowest non-oscillatory pole
#: after the command ends (exp(-5) = 0.7 % of that transient left).
SETTLE_TIME_CONSTANTS = 5.0


@dataclass(frozen=True, eq=False)
class MoveResponse:
    """A simulated move and its residual vibration.

    Attributes
    ----------
    time_s, reference_rad, hub_angle_rad, tip_accel_m_s2, tip_deflection_m : numpy.ndarray
        The samples: time [s], shoulder reference theta_ref [rad], hub angle psi_0 [rad],
        payload absolute transverse acceleration [m/s^2], tip deflection w_P - R psi_0 [m].
    shaper : Shaper
        The shaper of the command (kind ``"none"``: a step).
    move_rad : float
        Size of the move [rad].
    command_end_s : float
        Time of the last impulse [s].
    settle_s : float
        Time after the command's end before the residual window opens [s].
    window_s : tuple of float
        The residual window (start, end) [s].
    residual : dict
        ``{"tip_deflection_m": {"peak": ..., "rms": ...}, "tip_accel_m_s2": {...}}`` over the
        window.
    unshaped_residual : dict
        The same for the unshaped move over a window of the same length after its own
        settling.
    ratio : dict
        ``residual / unshaped_residual``, signal by signal, peak and RMS [-].
    metadata : dict
        The log's header.
    """

    time_s: np.ndarray
    reference_rad: np.ndarray
    hub_angle_rad: np.ndarray
    tip_accel_m_s2: np.ndarray
    tip_deflection_m: np.ndarray
    shaper: Shaper
    move_rad: float
    command_end_s: float
    settle_s: float
    window_s: tuple[float, float]
    residual: dict
    unshaped_residual: dict
    ratio: dict
    metadata: dict[str, Any] = field(default_factory=dict)

    def to_dataframe(self) -> pd.DataFrame:
        """One row per sample, the columns :data:`MOVE_COLUMNS`.

        Returns
        -------
        pandas.DataFrame
        """
        import pandas as pd

        return pd.DataFrame({name: getattr(self, name) for name in MOVE_COLUMNS})

    def to_log(self, path: str | Path) -> Path:
        """Write the samples as a CSV with the ``# key: value`` header, atomically; an
        existing file is refused (:class:`~flexarm.errors.OutputError`)."""
        from flexarm.errors import OutputError
        from flexarm.tools import atomic_write

        path = Path(path)
        if path.exists():
            raise OutputError(f"{path}: exists; choose a new file name")
        with atomic_write(path) as handle:
            for key, value in self.metadata.items():
                handle.write(f"# {key}: {value}\n")
            handle.write(",".join(MOVE_COLUMNS) + "\n")
            columns = [getattr(self, name) for name in MOVE_COLUMNS]
            for row in zip(*columns, strict=True):
                handle.write(",".join(repr(float(v)) for v in row) + "\n")
        return path

    def summary(self) -> dict:
        """JSON-ready: the shaper, the timing, the residuals and the ratios."""
        return {"move_deg": math.degrees(self.move_rad), "shaper": self.shaper.to_dict(),
                "command_end_s": self.command_end_s, "settle_s": self.settle_s,
                "residual_window_s": list(self.window_s), "residual": self.residual,
                "unshaped_residual": self.unshaped_residual, "ratio": self.ratio}

    def plot(self, ax: Axes | None = None) -> Axes:
        """Tip deflection against time with the residual window shaded; returns the axes.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; a new figure (no pyplot state) when None.
        """
        ax = new_axes(ax)
        ax.plot(self.time_s, 1e3 * self.tip_deflection_m, lw=0.8)
        ax.axvspan(*self.window_s, color="0.9")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("tip deflection [mm]")
        return ax


def settle_time(poles: Poles) -> float:
    """The wait before residual vibration is measured: :data:`SETTLE_TIME_CONSTANTS` time
    constants 1/|Re s| of the slowest real pole or pole damped more than
    :data:`~flexarm.shaping.HINGE_DAMPING` [s] (0 when there is none).

    Parameters
    ----------
    poles : Poles
        The closed loop's poles (:func:`flexarm.statespace.closed_loop_poles`).

    Returns
    -------
    float

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.statespace import closed_loop, closed_loop_poles
    >>> from flexarm.move import settle_time
    >>> poles = closed_loop_poles(closed_loop(default_parameters(), 0.0, 8.7, n_modes=8))
    >>> round(settle_time(poles), 3)  # 5 / 3.17 s, the servo's slow real pole
    1.576
    """
    real = np.abs(np.asarray(poles.real_poles, dtype=float))
    damped = np.asarray(poles.damping_ratio) >= HINGE_DAMPING
    rates = np.concatenate([real, np.abs(poles.poles[:poles.frequency_hz.size][damped].real)])
    rates = rates[rates > 0]
    return SETTLE_TIME_CONSTANTS / float(rates.min()) if rates.size else 0.0


def _stats(values: np.ndarray) -> dict[str, float]:
    return {"peak": float(np.max(np.abs(values))), "rms": float(np.sqrt(np.mean(values**2)))}


def _response(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, shaper: Shaper,
              move: float, time: np.ndarray) -> np.ndarray:
    """Outputs (p, n) at ``time`` for the staircase sum_i A_i move step(t - t_i), exact.

    In the eigenvector basis of A (x = V z, distinct poles lambda_j) a unit step at t_i gives
    z_j(t) = beta_j (exp(lambda_j (t - t_i)) - 1) / lambda_j for t >= t_i, beta = V^-1 b:
    the staircase is the sum of these, evaluated at every sample, whatever the impulse times.
    """
    lam, vec = np.linalg.eig(a)
    if np.any(lam == 0) or np.linalg.cond(vec) > _MAX_CONDITION:
        raise ModelError("the closed loop has a pole at zero or nearly repeated poles (its "
                         "eigenvector basis has condition number above "
                         f"{_MAX_CONDITION:g}): the move cannot be computed mode by mode")
    from scipy import signal

    beta = np.linalg.solve(vec, b.astype(complex))
    gain = (c @ vec) * (beta / lam)                     # (p, n_states)
    dt = float(time[1] - time[0]) if time.size > 1 else 1.0
    # S_j[k] = sum over impulses reached by sample k of A_i move exp(lambda_j (t_k - t_i)):
    # impulse i enters at its first sample k_i with exp(lambda_j (t_(k_i) - t_i)), and the
    # sum then grows by exp(lambda_j dt) per sample (a first-order recursion, lfilter).
    first = np.ceil(shaper.times_s / dt - 1e-9).astype(int)
    inside = first < time.size
    kicks = np.zeros((lam.size, time.size), dtype=complex)
    command = np.zeros(time.size)
    for k_i, t_i, amp in zip(first[inside], shaper.times_s[inside],
                             shaper.amplitudes[inside], strict=True):
        kicks[:, k_i] += amp * move * np.exp(lam * (time[k_i] - t_i))
        command[k_i] += amp * move
    decay = np.exp(lam * dt)
    sums = np.vstack([signal.lfilter([1.0], [1.0, -decay[j]], kicks[j])
                      for j in range(lam.size)])
    level = np.cumsum(command)
    return (gain @ (sums - level)).real + d[:, np.newaxis] * level


#: Largest condition number of the closed loop's eigenvector basis :func:`simulate_move`
#: accepts: its round-off is about cond * eps of the response, 1e-6 of it at 1e10.
_MAX_CONDITION = 1e10


def simulate_move(params: ArmParameters, theta2: float, kp: float, move_rad: float,
                  shaper: Shaper | None = None, *, duration_s: float | None = None,
                  sample_rate_hz: float = 100.0, kp2: float | None = None, n_modes: int = 8,
                  damping_ratio: float = 0.0, modes: ModalModel | None = None,
                  theta2_deg: float | None = None, accel_noise_rms: float = 0.0,
                  seed: int | None = None) -> MoveResponse:
    """A shaped (or unshaped) step of the shoulder's reference angle, simulated exactly.

    Parameters
    ----------
    params : ArmParameters
        Arm and servo parameters of the rig simulated.
    theta2 : float
        Elbow angle [rad].
    kp : float
        Shoulder servo gain K_P [V/rad] (eq. A2).
    move_rad : float
        Size of the move: the final reference angle [rad] (the arm starts at rest at 0).
    shaper : Shaper, optional
        The command's shaper (:mod:`flexarm.shaping`); None: a step.
    duration_s : float, optional
        Record length [s]; default the command's end, the settling time and 20 s of residual
        window. It must leave at least one second of window.
    sample_rate_hz : float
        Sample rate of the record [Hz].
    kp2 : float, optional
        Elbow servo gain K_P2 [V/rad]: both joints servo-driven, the elbow's set point held
        at zero; None: the elbow locked.
    n_modes : int
        System modes in the closed-loop model.
    damping_ratio : float
        Structural modal damping ratio of the flexible modes [-].
    modes : ModalModel, optional
        Modes to use instead of the exact ones (e.g. :func:`flexarm.fem.fe_modes` with the
        shoulder free), as in :func:`flexarm.statespace.closed_loop`.
    theta2_deg : float, optional
        The elbow angle as the caller wrote it, for the header [deg].
    accel_noise_rms : float
        RMS of white Gaussian accelerometer noise added to ``tip_accel_m_s2`` as logged
        [m/s^2]; the residuals are measured on the noise-free outputs.
    seed : int, optional
        Seed of that noise.

    Returns
    -------
    MoveResponse

    Raises
    ------
    ModelError
        A record too short for a residual window of one second.

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters
    >>> from flexarm.move import simulate_move
    >>> from flexarm.shaping import scheduled_shaper
    >>> params, theta2 = default_parameters(), math.radians(60)
    >>> shaper = scheduled_shaper(params, theta2, 8.7, modes=(1, 2, 3), kind="zvd")
    >>> move = simulate_move(params, theta2, 8.7, math.radians(10), shaper)
    >>> move.ratio["tip_deflection_m"]["peak"] < 0.01
    True
    """
    return simulate_moves(params, theta2, kp, move_rad, [shaper], duration_s=duration_s,
                          sample_rate_hz=sample_rate_hz, kp2=kp2, n_modes=n_modes,
                          damping_ratio=damping_ratio, modes=modes,
                          theta2_deg=theta2_deg, accel_noise_rms=accel_noise_rms,
                          seed=seed)[0]


def simulate_moves(params: ArmParameters, theta2: float, kp: float, move_rad: float,
                   shapers: Sequence[Shaper | None], *, duration_s: float | None = None,
                   sample_rate_hz: float = 100.0, kp2: float | None = None,
                   n_modes: int = 8, damping_ratio: float = 0.0,
                   modes: ModalModel | None = None,
                   theta2_deg: float | None = None, accel_noise_rms: float = 0.0,
                   seed: int | None = None) -> tuple[MoveResponse, ...]:
    """:func:`simulate_move` for several shapers on one closed loop (built once).

    Parameters
    ----------
    params, theta2, kp, move_rad
        As in :func:`simulate_move`.
    shapers : sequence of Shaper or None
        The commands' shapers (None: a step).
    duration_s : float, optional
        Record length [s], the same for all; default the longest shaper's end, the
        settling time and 20 s. Every move's residual window, and the unshaped move's it is
        compared with, has the length the longest shaper leaves.
    sample_rate_hz, kp2, n_modes, damping_ratio, modes, theta2_deg
        As in :func:`simulate_move`.
    accel_noise_rms, seed
        As in :func:`simulate_move`; each move's noise is drawn from its own stream of the
        seed.

    Returns
    -------
    tuple of MoveResponse
        One per shaper, in order.

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters
    >>> from flexarm.move import simulate_moves
    >>> from flexarm.shaping import zv
    >>> step, shaped = simulate_moves(default_parameters(), 0.0, 8.7, math.radians(5),
    ...                               [None, zv(0.1734, 0.0121)])
    >>> step.ratio["tip_deflection_m"]["peak"], shaped.shaper.kind
    (1.0, 'zv')
    """
    from flexarm.statespace import closed_loop, closed_loop_poles  # the servo layer

    move = validation.finite("move_rad", move_rad, "rad")
    rate = validation.positive("sample_rate_hz", sample_rate_hz, "Hz")
    shapers = [unshaped() if sh is None else sh for sh in shapers]
    if not shapers:
        raise ModelError("shapers: give at least one (None for a step)")
    gain = kp if kp2 is None else (kp, kp2)
    if kp2 is not None and modes is None:   # the free-free modes, for the deflection row too
        from flexarm.modes import system_modes

        modes = system_modes(params, theta2, validation.count("n_modes", n_modes),
                             shoulder_stiffness=0.0, elbow_stiffness=0.0)
    system = closed_loop(params, theta2, gain, n_modes=n_modes, damping_ratio=damping_ratio,
                         modes=modes)
    settle = settle_time(closed_loop_poles(system))
    longest = max(sh.duration_s for sh in shapers)
    if duration_s is None:
        duration_s = longest + settle + 20.0
    duration = validation.positive("duration_s", duration_s, "s")
    length = duration - longest - settle
    if length < 1.0:
        raise ModelError(f"duration_s = {duration:g}: the command ends at {longest:.3g} s "
                         f"and the servo settles {settle:.3g} s later; at least "
                         f"{longest + settle + 1:.3g} s are needed for one second of residual "
                         "window")
    a, b, c, d = _move_system(system, kp, kp2, modes)
    time = np.arange(math.floor(duration * rate + 1e-9) + 1) / rate
    y0 = _response(a, b, c, d, unshaped(), move, time)
    reference = _residuals(y0, time, settle, length)
    noise = validation.nonnegative("accel_noise_rms", accel_noise_rms, "m/s^2")
    streams = np.random.SeedSequence(seed).spawn(len(shapers))
    out = []
    for shaper, stream in zip(shapers, streams, strict=True):
        y = y0 if shaper.kind == "none" else _response(a, b, c, d, shaper, move, time)
        start = shaper.duration_s + settle
        residual = _residuals(y, time, start, length)
        ratio = {s: {k: residual[s][k] / reference[s][k] if reference[s][k] > 0 else math.nan
                     for k in ("peak", "rms")} for s in residual}
        out.append(MoveResponse(
            time_s=time, reference_rad=shaper.command(time, move), hub_angle_rad=y[1],
            tip_accel_m_s2=y[0] + noise * np.random.default_rng(stream).standard_normal(
                time.size) if noise > 0 else y[0],
            tip_deflection_m=y[2], shaper=shaper, move_rad=move,
            command_end_s=shaper.duration_s, settle_s=settle, window_s=(start, start + length),
            residual=residual, unshaped_residual=reference, ratio=ratio,
            metadata={**_header(params, theta2, kp, kp2, move, shaper, rate, n_modes,
                                damping_ratio, theta2_deg),
                      "accel_noise_rms_m_s2": noise,
                      "seed": "none" if seed is None else int(seed)}))
    return tuple(out)


def _move_system(system, kp: float, kp2: float | None, modes):
    """(A, b, C, d) from theta_ref to (tip_accel, hub_angle, tip_deflection)."""
    outputs = ["tip_accel", "hub_angle", "tip_deflection"]
    names = list(system.output_labels)
    a = np.asarray(system.A, dtype=float)
    if kp2 is None:
        column, scale = system.input_labels.index("theta_d"), 1.0
        c = np.asarray(system.C, dtype=float)[[names.index(o) for o in outputs]]
        d = np.asarray(system.D, dtype=float)[[names.index(o) for o in outputs], column]
    else:
        column, scale = system.input_labels.index("v1"), float(kp)   # v1 = K_P1 theta_ref
        rows = [names.index(o) for o in outputs[:2]]
        c = np.vstack([np.asarray(system.C, dtype=float)[rows],
                       _deflection_row(system, modes)])
        d = np.append(np.asarray(system.D, dtype=float)[rows, column], 0.0) * scale
    b = np.asarray(system.B, dtype=float)[:, column] * scale
    return a, b, c, d


def _residuals(y: np.ndarray, time: np.ndarray, start: float, length: float) -> dict:
    """Peak and RMS of the tip acceleration (row 0) and deflection (row 2) over
    [start, start + length]."""
    window = (time >= start - 1e-9) & (time <= start + length + 1e-9)
    return {"tip_deflection_m": _stats(y[2, window]), "tip_accel_m_s2": _stats(y[0, window])}


def _header(params, theta2, kp, kp2, move, shaper, rate, n_modes, damping_ratio,
            theta2_deg) -> dict[str, Any]:
    return {
        "elbow_angle_deg": (f"{math.degrees(theta2):.12g}" if theta2_deg is None
                            else f"{theta2_deg:g}"),
        "sample_rate_hz": rate, "kp_v_per_rad": float(kp),
        **({} if kp2 is None else {"kp2_v_per_rad": float(kp2)}),
        "move_deg": f"{math.degrees(move):.12g}", "shaper": shaper.kind,
        "shaper_times_s": " ".join(f"{t:.9g}" for t in shaper.times_s),
        "shaper_amplitudes": " ".join(f"{v:.9g}" for v in shaper.amplitudes),
        "command_end_s": f"{shaper.duration_s:.9g}", "n_modes": int(n_modes),
        "damping_ratio": float(damping_ratio),
        "model": "flexarm.statespace.closed_loop, reference input theta_d (exact step "
                 "responses)",
        "params_sha256": parameters_digest(params), "flexarm_version": __version__,
    }


def _deflection_row(system, modes) -> np.ndarray:
    """The tip deflection w_P - R psi_0 on the two-servo loop's states, which that loop does
    not output: the structure's row (:func:`flexarm.statespace.two_joint_structure`) placed
    by state name (the loop keeps the structure's states, named ``arm_<state>``)."""
    from flexarm.statespace import two_joint_structure

    structure = two_joint_structure(modes)
    row = np.asarray(structure.C, dtype=float)[structure.output_labels.index("tip_deflection")]
    out = np.zeros(system.nstates)
    labels = list(system.state_labels)
    for value, label in zip(row, structure.state_labels, strict=True):
        out[labels.index(f"arm_{label}")] = value
    return out
