"""The model's frequency response and the servo loop's stability margins.

:func:`model_frf` evaluates a closed loop of :func:`flexarm.statespace.closed_loop` at
s = j 2 pi f (or z = exp(j 2 pi f dt) for a sampled servo) from one input to one output: by
default the payload's absolute acceleration per volt of injected noise, the FRF that the
identification's H1 estimates from a log (docs/identification.md). :func:`servo_margins` gives
the gain and phase margins of each servo loop, broken at its armature voltage, with
:func:`control.stability_margins`.

The results follow python-control's pairing of data and picture: ``to_dataframe()``,
``to_frd()`` and ``plot(ax=None)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm import validation
from flexarm._lazy import lazy_module
from flexarm.errors import ParameterError
from flexarm.parameters import ArmParameters

if TYPE_CHECKING:
    from matplotlib.axes import Axes

control = lazy_module("control")
pd = lazy_module("pandas")

__all__ = ["FrequencyResponse", "LoopMargins", "model_frf", "servo_margins",
           "write_state_space"]

#: Units of the closed loops' signals, for axis labels and the CSV's JSON description.
SIGNAL_UNITS = {"theta_d": "rad", "v_n": "V", "v1": "V", "v2": "V", "hub_angle": "rad",
                "hub_rate": "rad/s", "tip_accel": "m/s^2", "tip_displacement": "m",
                "tip_deflection": "m", "v_a": "V", "tau": "N m", "elbow_angle": "rad",
                "i1": "A", "i2": "A"}


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """One input to one output of a model, over frequency.

    Attributes
    ----------
    frequency_hz : ndarray, shape (n,)
        Frequencies [Hz].
    response : ndarray of complex, shape (n,)
        H(j 2 pi f) [output unit / input unit].
    input_name, output_name : str
        The signals (``v_n``, ``tip_accel``, ...; an accelerometer as ``link1:0.25``).
    unit : str
        ``output unit/input unit``.
    notes : tuple of str
        What the model leaves out, one sentence each.
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    input_name: str
    output_name: str
    unit: str
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dataframe(self) -> pd.DataFrame:
        """Columns ``frequency_hz``, ``re``, ``im``, ``abs``, ``phase_deg`` (wrapped to
        (-180, 180]).

        Examples
        --------
        >>> import numpy as np
        >>> r = FrequencyResponse(np.array([1.0]), np.array([1j]), "v_n", "tip_accel",
        ...                       "(m/s^2)/V")
        >>> r.to_dataframe().round(3).to_dict("records")
        [{'frequency_hz': 1.0, 're': 0.0, 'im': 1.0, 'abs': 1.0, 'phase_deg': 90.0}]
        """
        h = self.response
        return pd.DataFrame({"frequency_hz": self.frequency_hz, "re": h.real, "im": h.imag,
                             "abs": np.abs(h), "phase_deg": np.degrees(np.angle(h))})

    def to_frd(self) -> control.FrequencyResponseData:
        """The response as python-control's ``FrequencyResponseData`` (omega in rad/s)."""
        return control.frd(self.response, 2 * np.pi * self.frequency_hz)

    def plot(self, ax: Axes | None = None, *, phase_ax: Axes | None = None,
             **line: Any) -> Axes:
        """Bode plot: |H| (log) over frequency [Hz], and the phase [deg] below it.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            The magnitude's axes. Default: a new :class:`matplotlib.figure.Figure` of its own
            (no pyplot state) with the magnitude above and the phase below
            (``ax.figure.axes[1]``).
        phase_ax : matplotlib.axes.Axes, optional
            The phase's axes; with ``ax`` given and no ``phase_ax``, the phase is not drawn.
        **line
            Passed to :meth:`matplotlib.axes.Axes.plot` (e.g. ``label``, ``color``).

        Returns
        -------
        matplotlib.axes.Axes
            The magnitude's axes.
        """
        if ax is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(8, 6), layout="constrained")
            FigureCanvasAgg(fig)
            ax, phase_ax = fig.subplots(2, 1, sharex=True,
                                        gridspec_kw={"height_ratios": [2, 1]})
        f = self.frequency_hz
        ax.plot(f, np.abs(self.response), **line)
        ax.set_yscale("log")
        ax.set_ylabel(f"|H| [{self.unit}]")
        drawn = [ax]
        if phase_ax is not None:
            phase_ax.plot(f, np.degrees(np.angle(self.response)),
                          **{k: v for k, v in line.items() if k != "label"})
            phase_ax.set_ylabel("phase [deg]")
            phase_ax.set_ylim(-190, 190)
            phase_ax.set_yticks([-180, -90, 0, 90, 180])
            drawn.append(phase_ax)
        drawn[-1].set_xlabel("frequency [Hz]")
        if f.size and f[0] > 0 and f[-1] >= 10 * f[0]:
            for a in drawn:
                a.set_xscale("log")
        for a in drawn:
            a.grid(True, which="both", alpha=0.3)
        return ax


def _unit(input_name: str, output_name: str) -> str:
    out = "m/s^2" if output_name.startswith("link") else SIGNAL_UNITS.get(output_name, "-")
    inp = SIGNAL_UNITS.get(input_name, "-")
    out = f"({out})" if "/" in out else out
    return f"{out}/{inp}"


def model_frf(system: control.StateSpace, frequency_hz: Sequence[float] | np.ndarray, *,
              input_name: str | None = None, output_name: str = "tip_accel",
              output_row: tuple[np.ndarray, np.ndarray] | None = None) -> FrequencyResponse:
    """A closed loop's frequency response from one input to one output.

    Parameters
    ----------
    system : control.StateSpace
        E.g. :func:`flexarm.statespace.closed_loop` (continuous, or sampled: then evaluated
        at z = exp(j 2 pi f dt)).
    frequency_hz : array_like
        Frequencies [Hz], finite and >= 0 (below the Nyquist frequency of a sampled loop).
    input_name : str, optional
        An input of ``system``; default ``v_n`` (the injected noise), or ``v1`` for the
        two-servo loop.
    output_name : str
        An output of ``system`` (default ``tip_accel``, the payload's absolute acceleration
        [m/s^2]), or a name for ``output_row``.
    output_row : (ndarray, ndarray), optional
        The output's C row (n_states,) and D row (n_inputs,) instead of one of the system's
        (an accelerometer: :func:`flexarm.sensors.sensor_rows`).

    Returns
    -------
    FrequencyResponse

    Raises
    ------
    ParameterError
        An unknown input or output, or frequencies that are not finite, negative or (for a
        sampled loop) at or above its Nyquist frequency.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.statespace import closed_loop
    >>> loop = closed_loop(default_parameters(), 0.0, 8.7, n_modes=5)
    >>> frf = model_frf(loop, [0.1, 1.0])
    >>> frf.unit, frf.to_dataframe().shape
    ('(m/s^2)/V', (2, 5))
    """
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ParameterError("frequency_hz: give finite frequencies >= 0 [Hz]")
    inputs = list(system.input_labels)
    if input_name is None:
        input_name = "v_n" if "v_n" in inputs else inputs[0 if "v1" not in inputs
                                                           else inputs.index("v1")]
    if input_name not in inputs:
        raise ParameterError(f"input {input_name!r}: the model's inputs are "
                             f"{', '.join(inputs)}")
    a = np.asarray(system.A, dtype=float)
    b = np.asarray(system.B, dtype=float)[:, inputs.index(input_name)]
    if output_row is None:
        outputs = list(system.output_labels)
        if output_name not in outputs:
            raise ParameterError(f"output {output_name!r}: the model's outputs are "
                                 f"{', '.join(outputs)}, or an accelerometer linkN:X")
        c = np.asarray(system.C, dtype=float)[outputs.index(output_name)]
        d = float(np.asarray(system.D, dtype=float)[outputs.index(output_name),
                                                       inputs.index(input_name)])
    else:
        c = np.asarray(output_row[0], dtype=float).ravel()
        d = float(np.asarray(output_row[1], dtype=float).ravel()[inputs.index(input_name)])
    if system.isdtime(strict=True):
        dt = float(system.dt)
        if np.any(f >= 0.5 / dt):
            raise ParameterError(f"frequency_hz: a servo sampled at {1 / dt:g} Hz has a "
                                 f"response below {0.5 / dt:g} Hz only")
        points = np.exp(2j * np.pi * f * dt)
    else:
        points = 2j * np.pi * f
    eye = np.eye(a.shape[0])
    response = np.array([c @ np.linalg.solve(s * eye - a, b) + d for s in points])
    return FrequencyResponse(frequency_hz=f, response=response, input_name=input_name,
                             output_name=output_name, unit=_unit(input_name, output_name))


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of one servo loop broken at its armature voltage.

    Attributes
    ----------
    joint : str
        ``"shoulder"`` or ``"elbow"``.
    gain_margin : float
        Factor by which K_P may grow before the loop is unstable (inf: at no frequency does
        the phase cross -180 deg) [-].
    gain_margin_db : float
        The same in dB.
    phase_margin_deg : float
        Phase margin [deg] at the gain crossover (inf: |L| never crosses 1).
    phase_crossover_hz, gain_crossover_hz : float
        Where they are read [Hz] (NaN when there is none).
    stability_margin : float
        Smallest distance of L(j w) from -1 [-].
    """

    joint: str
    gain_margin: float
    gain_margin_db: float
    phase_margin_deg: float
    phase_crossover_hz: float
    gain_crossover_hz: float
    stability_margin: float

    def to_dict(self) -> dict[str, Any]:
        """The margins as a JSON-ready dict (inf as None is left to the caller)."""
        return dict(self.__dict__)

    def to_dataframe(self) -> pd.DataFrame:
        """The margins as a one-row table (the columns of :meth:`to_dict`)."""
        return pd.DataFrame([self.to_dict()])


def _open_loop(params: ArmParameters, theta2: float, kp: float | tuple[float, float],
               joint: int, **loop: Any) -> control.StateSpace:
    """The loop transfer L = K_P P of ``joint``, P = angle / v_a with that loop's gain set to
    zero (the other loop, if any, closed): the loop broken at its armature voltage."""
    from flexarm.statespace import closed_loop

    if isinstance(kp, tuple):
        gains = (0.0, kp[1]) if joint == 1 else (kp[0], 0.0)
        plant = closed_loop(params, theta2, gains, **loop)
        name, angle, gain = ("v1", "hub_angle", kp[0]) if joint == 1 else \
            ("v2", "elbow_angle", kp[1])
    else:
        plant = closed_loop(params, theta2, 0.0, **loop)
        name, angle, gain = "v_n", "hub_angle", kp
    inp, out = plant.input_labels.index(name), plant.output_labels.index(angle)
    return plant[out, inp] * gain


def servo_margins(params: ArmParameters, theta2: float, kp: float | tuple[float, float], *,
                  n_modes: int = 5, damping_ratio: float | Sequence[float] = 0.0,
                  servo_rate_hz: float | None = None, band_hz: tuple[float, float] = (1e-3, 1e3),
                  points: int = 20000) -> tuple[LoopMargins, ...]:
    """Gain and phase margins of the servo loop(s) (:func:`control.stability_margins`).

    Parameters
    ----------
    params : ArmParameters
        Arm and motors.
    theta2 : float
        Elbow angle [rad].
    kp : float or (float, float)
        K_P [V/rad] of the shoulder servo, or (K_P1, K_P2) for both: then each loop is broken
        in turn with the other closed.
    n_modes : int
        System modes (free hub; free-free with two servos).
    damping_ratio : float or sequence of float
        Structural modal damping [-].
    servo_rate_hz : float, optional
        A sampled servo [Hz] (its zero-order hold's lag enters the margins).
    band_hz : (float, float)
        Frequencies searched [Hz] (log-spaced; capped below the Nyquist frequency of a
        sampled servo).
    points : int
        Frequencies of the search.

    Returns
    -------
    tuple of LoopMargins
        The shoulder's, then the elbow's with two servos.

    Notes
    -----
    The margins are read from the loop's frequency response on the grid
    (``stability_margins`` of a ``FrequencyResponseData``, which interpolates between
    points): its polynomial form for a 20-state arm loses the digits the roots need. The grid
    must reach below the rigid-body mode and above the gain crossover.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> (m,) = servo_margins(default_parameters(), 0.0, 8.7)
    >>> m.joint, m.gain_margin > 1, m.phase_margin_deg > 0
    ('shoulder', True, True)
    """
    validation.count("points", points, lo=16)
    lo, hi = (float(v) for v in band_hz)
    if not (0 < lo < hi and math.isfinite(hi)):
        raise ParameterError(f"band_hz {band_hz!r}: need 0 < low < high [Hz]")
    if servo_rate_hz is not None:
        hi = min(hi, 0.499 * float(servo_rate_hz))
        if not hi > lo:
            raise ParameterError(f"servo_rate_hz = {servo_rate_hz!r}: its Nyquist frequency is "
                                 f"below the band searched, {lo:g} Hz")
    omega = 2 * np.pi * np.logspace(math.log10(lo), math.log10(hi), int(points))
    two = isinstance(kp, (tuple, list, np.ndarray))
    gains = tuple(float(k) for k in kp) if two else float(kp)
    result = []
    for joint in ((1, 2) if two else (1,)):
        loop = _open_loop(params, theta2, gains, joint, n_modes=n_modes,
                          damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz)
        frd = control.frd(np.asarray(loop.frequency_response(omega).complex).reshape(-1),
                          omega)
        gm, pm, sm, w_pc, w_gc, _ = control.stability_margins(frd)
        result.append(LoopMargins(
            joint="shoulder" if joint == 1 else "elbow", gain_margin=float(gm),
            gain_margin_db=float(20 * np.log10(gm)) if gm > 0 else -math.inf,
            phase_margin_deg=float(pm),
            phase_crossover_hz=float(w_pc) / (2 * np.pi) if np.isfinite(gm) else math.nan,
            gain_crossover_hz=float(w_gc) / (2 * np.pi) if np.isfinite(pm) else math.nan,
            stability_margin=float(sm)))
    return tuple(result)


def write_state_space(system: control.StateSpace, path: str | Path) -> Path:
    """The state-space matrices of a model as a NumPy ``.npz`` file, written atomically.

    Parameters
    ----------
    system : control.StateSpace
        The model.
    path : str or Path
        Output file (``.npz``).

    Returns
    -------
    Path
        ``path``; the file holds ``A``, ``B``, ``C``, ``D``, ``dt`` (0 for continuous time
        [s]) and the ``inputs``, ``outputs`` and ``states`` labels.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from flexarm import default_parameters
    >>> from flexarm.statespace import closed_loop
    >>> folder = tempfile.TemporaryDirectory()
    >>> path = write_state_space(closed_loop(default_parameters(), 0.0, 8.7, n_modes=3),
    ...                          Path(folder.name) / "loop.npz")
    >>> data = np.load(path)
    >>> data["A"].shape, [str(label) for label in data["inputs"]]
    ((6, 6), ['theta_d', 'v_n'])
    >>> data.close()
    >>> folder.cleanup()
    """
    from flexarm.tools import atomic_path

    path = Path(path)
    dt = float(system.dt) if system.isdtime(strict=True) else 0.0
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez(handle, A=np.asarray(system.A, float), B=np.asarray(system.B, float),
                 C=np.asarray(system.C, float), D=np.asarray(system.D, float), dt=dt,
                 inputs=np.array(system.input_labels), outputs=np.array(system.output_labels),
                 states=np.array(system.state_labels))
    return path
