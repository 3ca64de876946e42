"""Calibration: physical parameters of the arm from identified frequencies across configurations.

Given natural frequencies identified at several elbow angles (and, optionally, several shoulder
servo gains), :func:`calibrate` estimates chosen parameters of the consistent model by weighted
nonlinear least squares on the exact model (or on the damped closed-loop poles when the gain is
known):

    minimise  chi^2(x) = sum_i ((f_model,i(p(x)) - f_i) / sigma_i)^2,    p_j = p_start,j exp(x_j)

The parameters are fitted as logarithms: they stay positive, and every column of the Jacobian
is a relative sensitivity, so the singular values of the weighted Jacobian compare parameters
of different units on one scale. docs/calibration.md explains the method, the mode matching,
the identifiability check and which parameters each mode is sensitive to.

Mode matching is part of the problem: each measured frequency carries a model mode number or
none; a missing mode is simply absent; a frequency that matches no model mode within
``k_sigma`` standard errors plus a relative window is *spurious*: rejected from the fit and
reported. The matching is redone after every fit until the accepted set no longer changes.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", J. Sound Vib. 222(2), 191-207, 1999.
   https://doi.org/10.1006/jsvi.1998.2020
.. [2] Y. Bard, *Nonlinear Parameter Estimation*, Academic Press, 1974 (weighted least
   squares, linearised covariance, chi-square test of fit).
.. [3] M. I. Friswell and J. E. Mottershead, *Finite Element Model Updating in Structural
   Dynamics*, Kluwer, 1995 (sensitivity-based updating, mode pairing, ill-conditioning).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from scipy import optimize, stats

from flexarm.errors import (
    IdentificationError,
    LogFormatError,
    ModelError,
    ParameterError,
    SolverError,
)
from flexarm.modes import eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.servo import servo_stiffness
from flexarm.tools import MAX_TABLE_FILE_BYTES, atomic_write, check_input_file, note_input

if TYPE_CHECKING:  # annotations only: matplotlib is imported where it is drawn
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "TABLE_COLUMNS",
    "CalibrationResult",
    "calibrate",
    "frequency_table_from_identifications",
    "frequency_table_from_logs",
    "model_frequencies_hz",
    "parameter_label",
    "plot_sensitivity",
    "read_frequency_table",
    "resolve_parameter",
    "save_sensitivity_figure",
    "sensitivity",
]

#: Columns of a frequency table (CSV and DataFrame), in order.
TABLE_COLUMNS = ("theta2_deg", "kp_v_per_rad", "mode", "frequency_hz", "sigma_hz")

_LINK_KEYS = ("length", "beam_mass", "flexural_rigidity", "hub_inertia", "tip_mass",
              "tip_inertia", "hub_offset", "tip_offset")
_MOTOR_KEYS = ("gear_ratio", "torque_constant", "back_emf_constant", "armature_resistance",
               "viscous_friction", "rotor_inertia")
#: The structural modal damping ratio of the closed-loop model (not an ArmParameters key).
DAMPING = "damping_ratio"
_SHORT = {"flexural_rigidity": "EI"}
#: Free parameters stay within a factor 20 of their start values (in ln p).
_LOG_BOUND = math.log(20.0)


def _aliases() -> dict[str, str]:
    table = {DAMPING: DAMPING, "zeta": DAMPING}
    for number in (1, 2):
        for key in _LINK_KEYS:
            canonical = f"link{number}.{key}"
            table[f"{_SHORT.get(key, key)}{number}"] = canonical
            table[f"{key}{number}"] = canonical
        for key in _MOTOR_KEYS:
            table[f"{key}{number}"] = f"motor{number}.{key}"
    table["payload"] = "link2.tip_mass"
    return {k.lower(): v for k, v in table.items()}


_ALIASES = _aliases()


def resolve_parameter(name: str) -> str:
    """The canonical ``section.key`` of a parameter name (or ``"damping_ratio"``).

    Parameters
    ----------
    name : str
        ``link1.flexural_rigidity``, ``link1__flexural_rigidity``, or a short name: ``EI1``,
        ``EI2``, ``beam_mass1``, ``tip_mass2`` (also ``payload``), ``hub_inertia2``,
        ``tip_offset1``, ``torque_constant1``, ... (the key followed by the link or motor
        number), or ``damping_ratio`` (structural damping of the closed-loop model).

    Returns
    -------
    str
        ``link1.flexural_rigidity``, ``motor1.torque_constant``, ... or ``damping_ratio``.

    Raises
    ------
    ParameterError
        An unknown name; the message lists the short names.

    Examples
    --------
    >>> from flexarm.calibrate import resolve_parameter
    >>> resolve_parameter("EI1"), resolve_parameter("payload"), resolve_parameter("zeta")
    ('link1.flexural_rigidity', 'link2.tip_mass', 'damping_ratio')
    >>> resolve_parameter("link2__hub_offset"), resolve_parameter("torque_constant1")
    ('link2.hub_offset', 'motor1.torque_constant')
    >>> resolve_parameter("EI3")
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: free parameter 'EI3': unknown; the short names are ...
    """
    text = str(name).strip()
    dotted = text.replace("__", ".")
    section, sep, key = dotted.partition(".")
    if sep:
        keys = _LINK_KEYS if section in ("link1", "link2") else (
            _MOTOR_KEYS if section in ("motor1", "motor2") else ())
        if key in keys:
            return f"{section}.{key}"
    elif text.lower() in _ALIASES:
        return _ALIASES[text.lower()]
    known = ", ".join(dict.fromkeys(parameter_label(v) for v in _ALIASES.values()))
    raise ParameterError(f"free parameter {name!r}: unknown; the short names are {known} "
                         "(payload = tip_mass2), or section.key, e.g. link1.flexural_rigidity")


def parameter_label(canonical: str) -> str:
    """The short name of a canonical parameter (``link1.flexural_rigidity`` -> ``EI1``).

    Parameters
    ----------
    canonical : str
        A name returned by :func:`resolve_parameter`.

    Returns
    -------
    str
        The short name (``EI1``, ``tip_mass2``, ``torque_constant1``, ``damping_ratio``).

    Examples
    --------
    >>> from flexarm.calibrate import parameter_label, resolve_parameter
    >>> parameter_label("link1.flexural_rigidity"), parameter_label("motor1.torque_constant")
    ('EI1', 'torque_constant1')
    >>> parameter_label(resolve_parameter("payload"))
    'tip_mass2'
    """
    if canonical == DAMPING:
        return DAMPING
    section, _, key = canonical.partition(".")
    return f"{_SHORT.get(key, key)}{section[-1]}"


def _get(params: ArmParameters, canonical: str) -> float:
    section, _, key = canonical.partition(".")
    return float(getattr(getattr(params, section), key))


def _with(params: ArmParameters, names: Sequence[str], values: Sequence[float]
          ) -> tuple[ArmParameters, float | None]:
    """``params`` with the named values set; the structural damping ratio returned apart."""
    changes, zeta = {}, None
    for name, value in zip(names, values):
        if name == DAMPING:
            zeta = float(value)
        else:
            changes[name.replace(".", "__")] = float(value)
    return (params.replace(**changes) if changes else params), zeta


# ---------------------------------------------------------------------------------------------
# Model frequencies per configuration
# ---------------------------------------------------------------------------------------------


def model_frequencies_hz(params: ArmParameters, theta2: Sequence[float] | np.ndarray,
                         kp: Sequence[float] | np.ndarray | None = None, *, n_modes: int = 4,
                         model: str = "exact", damping_ratio: float = 0.0,
                         elbow_stiffness: float = math.inf,
                         closed_loop_modes: int = 8) -> np.ndarray:
    """Model natural frequencies at each configuration, shape (n_configs, n_modes) [Hz].

    Parameters
    ----------
    params : ArmParameters
    theta2 : array_like
        Elbow angles [rad].
    kp : array_like, optional
        Shoulder servo gain of each configuration [V/rad]; NaN (or no array) for a clamped
        shoulder.
    n_modes : int
        Modes per configuration, counted from the lowest oscillatory one.
    model : {"exact", "closed_loop"}
        ``"exact"``: undamped eigenfrequencies, the shoulder a spring k1 = N_g K_m K_P / R_a
        (eq. A3) where the gain is known. ``"closed_loop"``: natural frequencies |s|/2pi of
        the oscillatory closed-loop poles (eqs. A1-A2, back-EMF damping and ``damping_ratio``
        included) where the gain is known. Clamped configurations use the exact clamped model
        in both cases.
    damping_ratio : float
        Structural modal damping ratio of the closed-loop model [-].
    elbow_stiffness : float
        Elbow joint stiffness [N m/rad]; inf locks the elbow.
    closed_loop_modes : int
        Free-hub modes kept in the closed-loop model (the simulator's default is 8).

    Returns
    -------
    numpy.ndarray
        NaN where the model has fewer oscillatory modes than ``n_modes``.

    Examples
    --------
    >>> import math
    >>> import numpy as np
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import model_frequencies_hz
    >>> params, theta2 = default_parameters(), np.radians([0.0, 90.0])

    Table 2 at 0 and 90 deg with the shoulder clamped, then with the shoulder at 90 deg a
    spring of K_P = 8.7 V/rad (the exact model), which adds the servo's hub mode (3.53 Hz):

    >>> model_frequencies_hz(params, theta2, n_modes=3).round(3)
    array([[0.179, 0.925, 4.505],
           [0.224, 0.634, 4.426]])
    >>> model_frequencies_hz(params, theta2, [math.nan, 8.7], n_modes=3).round(3)
    array([[0.179, 0.925, 4.505],
           [0.216, 0.613, 3.531]])
    """
    if model not in ("exact", "closed_loop"):
        raise ParameterError(f"model = {model!r}: must be 'exact' or 'closed_loop'")
    theta2 = np.atleast_1d(np.asarray(theta2, float))
    kp = np.full(theta2.shape, np.nan) if kp is None else np.broadcast_to(
        np.asarray(kp, float), theta2.shape)
    out = np.full((theta2.size, n_modes), np.nan)
    clamped = np.isnan(kp)
    if np.any(clamped):
        out[clamped] = eigenfrequencies(
            params, theta2[clamped], n_modes, elbow_stiffness=elbow_stiffness).frequency_hz
    hinged = ~clamped
    if not np.any(hinged):
        return out
    if model == "exact":
        k1 = servo_stiffness(params.motor1, 1.0) * kp[hinged]
        out[hinged] = eigenfrequencies(
            params, theta2[hinged], n_modes, shoulder_stiffness=k1,
            elbow_stiffness=elbow_stiffness).frequency_hz
        return out
    from flexarm.statespace import closed_loop, closed_loop_poles  # the servo layer

    for i in np.flatnonzero(hinged):
        poles = closed_loop_poles(closed_loop(params, float(theta2[i]), float(kp[i]),
                                              n_modes=closed_loop_modes,
                                              damping_ratio=damping_ratio,
                                              elbow_stiffness=elbow_stiffness))
        freq = np.asarray(poles.frequency_hz, float)[:n_modes]
        out[i, :freq.size] = freq
    return out


# ---------------------------------------------------------------------------------------------
# Frequency tables
# ---------------------------------------------------------------------------------------------

#: Highest mode number a frequency table may state (the model is built up to it; the beam
#: model is far past its validity long before).
MAX_MODE = 100
#: Smallest sigma_hz / frequency_hz accepted: no measurement knows a frequency to better than
#: 1e-9 relative, and a weight 1/sigma of 1e320 overflows the fit (1e-320 Hz was seen).
MIN_RELATIVE_SIGMA = 1e-9

def _check_table(table: pd.DataFrame, source: str = "frequency table") -> pd.DataFrame:
    missing = [c for c in TABLE_COLUMNS if c not in table.columns]
    if missing:
        raise ParameterError(f"{source}: missing column(s) {', '.join(missing)} "
                             f"(expected {', '.join(TABLE_COLUMNS)})")
    out = pd.DataFrame({
        "theta2_deg": np.asarray(table["theta2_deg"], float),
        "kp_v_per_rad": np.asarray(table["kp_v_per_rad"], float),
        "mode": pd.array(table["mode"], dtype="Int64"),
        "frequency_hz": np.asarray(table["frequency_hz"], float),
        "sigma_hz": np.asarray(table["sigma_hz"], float),
    })
    if "source" in table.columns:
        out["source"] = list(table["source"])
    checks = (("theta2_deg", np.isfinite(out["theta2_deg"])),
              ("kp_v_per_rad", np.isnan(out["kp_v_per_rad"]) | (out["kp_v_per_rad"] > 0)),
              ("mode", out["mode"].isna().to_numpy()
               | ((out["mode"].fillna(1) >= 1) & (out["mode"].fillna(1) <= MAX_MODE)).to_numpy()),
              ("frequency_hz", np.isfinite(out["frequency_hz"]) & (out["frequency_hz"] > 0)),
              ("sigma_hz", np.isfinite(out["sigma_hz"])
               & (out["sigma_hz"] >= MIN_RELATIVE_SIGMA * out["frequency_hz"])))
    for column, ok in checks:
        bad = np.flatnonzero(~np.asarray(ok, bool))
        if bad.size:
            rule = {"theta2_deg": "finite", "kp_v_per_rad": "> 0 or empty",
                    "mode": f"from 1 to {MAX_MODE} or empty", "frequency_hz": "> 0",
                    "sigma_hz": f">= {MIN_RELATIVE_SIGMA:g} x frequency_hz"}[column]
            raise ParameterError(f"{source}: row {bad[0] + 1}: {column} = "
                                 f"{table[column].iloc[bad[0]]!r}: out of range (must be "
                                 f"{rule})")
    return out


def read_frequency_table(path: str | Path) -> pd.DataFrame:
    """Read a CSV of identified frequencies (columns :data:`TABLE_COLUMNS`).

    Parameters
    ----------
    path : str or Path
        CSV with a header row ``theta2_deg,kp_v_per_rad,mode,frequency_hz,sigma_hz`` (any
        order, more columns ignored; lines starting with ``#`` are comments).
        ``kp_v_per_rad`` empty for a clamped shoulder, ``mode`` empty when unknown,
        ``sigma_hz`` the standard error of the frequency.

    Returns
    -------
    pandas.DataFrame
        The five columns plus ``source`` (``path:line``).

    Raises
    ------
    LogFormatError
        The file is missing, has no such header, or a cell is not a number or out of range;
        the message names the file, line and column.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.calibrate import read_frequency_table
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = Path(tmp.name) / "frequencies.csv"
    >>> _ = path.write_text("# rig 2, accelerometer at the tip\\n"
    ...                     "theta2_deg,kp_v_per_rad,mode,frequency_hz,sigma_hz\\n"
    ...                     "0,,1,0.1790,0.0002\\n"
    ...                     "0,,2,0.9250,0.0009\\n"
    ...                     "90,8.7,,0.6130,0.0006\\n")
    >>> table = read_frequency_table(path)
    >>> table.drop(columns="source")
       theta2_deg  kp_v_per_rad  mode  frequency_hz  sigma_hz
    0         0.0           NaN     1         0.179    0.0002
    1         0.0           NaN     2         0.925    0.0009
    2        90.0           8.7  <NA>         0.613    0.0006
    >>> table["source"].tolist()
    ['frequencies.csv:3', 'frequencies.csv:4', 'frequencies.csv:5']
    >>> _ = path.write_text("theta2_deg,kp_v_per_rad,mode,frequency_hz,sigma_hz\\n"
    ...                     "0,,1.5,0.179,0.0002\\n")
    >>> read_frequency_table(path)
    Traceback (most recent call last):
    ...
    flexarm.errors.LogFormatError: ...frequencies.csv:2: column mode: '1.5' must be a whole
    number from 1 to 100 or empty
    >>> tmp.cleanup()
    """
    path = Path(path)
    note_input(path)
    check_input_file(path, max_bytes=MAX_TABLE_FILE_BYTES)
    try:  # utf-8-sig: a table saved by a spreadsheet starts with a byte-order mark
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise LogFormatError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LogFormatError(f"{path}: cannot read: {exc}") from None
    content = [(n, line) for n, line in enumerate(lines, 1)
               if line.strip() and not line.lstrip().startswith("#")]
    if not content:
        raise LogFormatError(f"{path}: empty (expected a header {','.join(TABLE_COLUMNS)})")
    header_line, header = content[0]
    names = [h.strip() for h in header.split(",")]
    missing = [c for c in TABLE_COLUMNS if c not in names]
    if missing:
        raise LogFormatError(f"{path}:{header_line}: missing column(s) {', '.join(missing)} "
                             f"(expected {','.join(TABLE_COLUMNS)})")
    where = {c: names.index(c) for c in TABLE_COLUMNS}
    rows: dict[str, list] = {c: [] for c in (*TABLE_COLUMNS, "source")}
    for number, line in content[1:]:
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != len(names):
            raise LogFormatError(f"{path}:{number}: {len(cells)} cells, the header has "
                                 f"{len(names)}")
        for column in TABLE_COLUMNS:
            rows[column].append(_cell(path, number, column, cells[where[column]]))
        rows["source"].append(f"{path.name}:{number}")
    if not rows["source"]:
        raise LogFormatError(f"{path}: no rows after the header")
    return pd.DataFrame(rows).pipe(_check_table, str(path))


def _cell(path: Path, line: int, column: str, text: str) -> float | None:
    if text == "" and column in ("kp_v_per_rad", "mode"):
        return math.nan if column == "kp_v_per_rad" else None
    try:
        value = float(text)
    except ValueError:
        raise LogFormatError(f"{path}:{line}: column {column}: {text!r} is not a number") \
            from None
    ok = {"theta2_deg": math.isfinite(value),
          "kp_v_per_rad": math.isfinite(value) and value > 0,
          "mode": math.isfinite(value) and 1 <= value <= MAX_MODE and value == round(value),
          "frequency_hz": math.isfinite(value) and value > 0,
          "sigma_hz": math.isfinite(value) and value > 0}[column]
    if not ok:
        rule = {"mode": f"a whole number from 1 to {MAX_MODE} or empty",
                "kp_v_per_rad": "a positive gain or empty (clamped shoulder)",
                "theta2_deg": "finite"}.get(column, "positive")
        raise LogFormatError(f"{path}:{line}: column {column}: {text!r} must be {rule}")
    return int(value) if column == "mode" else value


def frequency_table_from_identifications(
        identifications: Iterable[Any], kp: Sequence[float | None] | None = None,
        theta2_deg: Sequence[float] | None = None) -> pd.DataFrame:
    """A frequency table from :class:`flexarm.identify.Identification` results.

    Parameters
    ----------
    identifications : iterable of Identification
        One per log; each fitted resonance becomes a row with its standard error ``std_hz``
        and no mode number (the identifier numbers resonances by frequency, which need not
        be the model's numbering; :func:`calibrate` matches them).
    kp : sequence of float or None, optional
        Shoulder servo gain of each identification [V/rad]; None for a clamped shoulder.
        Default: None for all.
    theta2_deg : sequence of float, optional
        Elbow angle of each [deg]; default each identification's ``elbow_angle_deg``.

    Returns
    -------
    pandas.DataFrame
        The columns :data:`TABLE_COLUMNS` plus ``source`` (each identification's source).

    Raises
    ------
    IdentificationError
        An identification without an elbow angle, or without any fitted resonance.

    Examples
    --------
    >>> import math, tempfile
    >>> from pathlib import Path
    >>> from flexarm import default_parameters, simulate_experiment
    >>> from flexarm.calibrate import frequency_table_from_identifications
    >>> from flexarm.identify import identify_log
    >>> from flexarm.identify.records import read_log

    A 60 s virtual experiment at 30 deg (K_P = 8.7 V/rad), identified at 0.098 Hz (the
    identifier's standard errors on such a record are about 1e-6 Hz):

    >>> tmp = tempfile.TemporaryDirectory()
    >>> experiment = simulate_experiment(default_parameters(), math.radians(30),
    ...                                  duration_s=60.0, seed=1)
    >>> ident = identify_log(read_log(experiment.to_log(Path(tmp.name) / "log.csv")),
    ...                      resolution_hz=0.098, n_peaks=2)
    >>> table = frequency_table_from_identifications([ident], kp=[8.7])
    >>> table[["theta2_deg", "kp_v_per_rad", "mode", "frequency_hz"]].round(3)
       theta2_deg  kp_v_per_rad  mode  frequency_hz
    0        30.0           8.7  <NA>         0.855
    1        30.0           8.7  <NA>         4.483
    >>> bool((table["sigma_hz"] < 1e-4).all())
    True
    >>> tmp.cleanup()
    """
    identifications = list(identifications)
    kp = [None] * len(identifications) if kp is None else list(kp)
    rows, dropped = [], []
    for i, ident in enumerate(identifications):
        name = ident.source or f"identification {i + 1}"
        angle = ident.elbow_angle_deg if theta2_deg is None else theta2_deg[i]
        if angle is None:
            raise IdentificationError(f"{name}: no elbow_angle_deg (in the log header or given)")
        if not ident.fits:
            raise IdentificationError(f"{name}: no fitted resonance to calibrate on")
        for fit in ident.fits:
            if not (math.isfinite(fit.std_hz) and fit.std_hz > 0):
                # no interval (a fit ended on a bound of its search): a chi-square term needs
                # a standard error, and zero or an invented one would be a silent assumption
                dropped.append(f"{name}: the resonance at {fit.frequency_hz:.6g} Hz has no "
                               "standard error (its fit ended on a bound) and is left out")
                continue
            rows.append({"theta2_deg": float(angle),
                         "kp_v_per_rad": math.nan if kp[i] is None else float(kp[i]),
                         "mode": None, "frequency_hz": fit.frequency_hz,
                         "sigma_hz": fit.std_hz, "source": name})
    if not rows:
        raise IdentificationError("; ".join(dropped) or "no fitted resonance to calibrate on")
    table = _check_table(pd.DataFrame(rows), "identifications")
    table.attrs["notes"] = dropped  # said in the calibration's notes
    return table


def frequency_table_from_logs(logs: Iterable[Any], *, resolution_hz: float = 0.049,
                              n_peaks: int = 3,
                              progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Identify each log (:func:`flexarm.identify.identify_log`) and tabulate the fits.

    Parameters
    ----------
    logs : iterable of path or flexarm.identify.records.Log
        The logs; the elbow angle (``elbow_angle_deg``) and the shoulder gain
        (``kp_v_per_rad``; absent: clamped shoulder) come from each header.
    resolution_hz : float
        Resolution of the estimate the peaks are picked from [Hz].
    n_peaks : int
        Resonances to identify per log.
    progress : callable, optional
        Called with one line of text per log.

    Returns
    -------
    pandas.DataFrame
        As :func:`frequency_table_from_identifications`: one row per fitted resonance, no
        mode number.

    Examples
    --------
    >>> import math, tempfile
    >>> from pathlib import Path
    >>> from flexarm import default_parameters, simulate_experiment
    >>> from flexarm.calibrate import frequency_table_from_logs
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = simulate_experiment(default_parameters(), math.radians(30), duration_s=60.0,
    ...                            seed=1).to_log(Path(tmp.name) / "log30.csv")
    >>> table = frequency_table_from_logs([path], resolution_hz=0.098, n_peaks=2,
    ...                                   progress=print)
    identified ...log30.csv: 0.855..., 4.48... Hz
    >>> table[["theta2_deg", "kp_v_per_rad", "frequency_hz"]].round(3)
       theta2_deg  kp_v_per_rad  frequency_hz
    0        30.0           8.7         0.855
    1        30.0           8.7         4.483
    >>> tmp.cleanup()
    """
    from flexarm.identify import identify_log
    from flexarm.identify.records import read_log

    idents, gains = [], []
    for item in logs:
        log = item if hasattr(item, "metadata") else read_log(item)
        ident = identify_log(log, resolution_hz=resolution_hz, n_peaks=n_peaks)
        gain = log.metadata.get("kp_v_per_rad")
        idents.append(ident)
        gains.append(None if gain in (None, "", "none") else float(gain))
        if progress is not None:
            progress(f"identified {ident.source or 'log'}: "
                     + ", ".join(f"{f.frequency_hz:.4f}" for f in ident.fits) + " Hz")
    return frequency_table_from_identifications(idents, gains)


# ---------------------------------------------------------------------------------------------
# Matching
# ---------------------------------------------------------------------------------------------

def _match(table: pd.DataFrame, model_hz: np.ndarray, groups: np.ndarray, *, k_sigma: float,
           rel_window: float) -> np.ndarray:
    """Model mode index (0-based) of each row, -1 where spurious.

    A numbered row is accepted when it lies within the gate of its own mode; an unnumbered
    row takes the nearest unclaimed mode (in units of the gate) within the gate. Each model
    mode of a configuration takes one row at most: the nearest wins.
    """
    f = table["frequency_hz"].to_numpy()
    sigma = table["sigma_hz"].to_numpy()
    modes = table["mode"].to_numpy(dtype=float, na_value=np.nan)
    assigned = np.full(f.size, -1)
    for g in np.unique(groups):
        rows = np.flatnonzero(groups == g)
        model = model_hz[g]
        candidates = []
        for i in rows:
            gate = k_sigma * sigma[i] + rel_window * model
            distance = np.abs(f[i] - model) / gate
            if not np.isnan(modes[i]):
                j = int(modes[i]) - 1
                if j < model.size and np.isfinite(distance[j]) and distance[j] <= 1:
                    candidates.append((0, distance[j], i, j))  # numbered rows claim first
                continue
            for j in np.flatnonzero(np.isfinite(distance) & (distance <= 1)):
                candidates.append((1, distance[j], i, j))
        taken: set[int] = set()
        for _, _, i, j in sorted(candidates):
            if assigned[i] < 0 and j not in taken:
                assigned[i] = j
                taken.add(j)
    return assigned


# ---------------------------------------------------------------------------------------------
# Identifiability
# ---------------------------------------------------------------------------------------------

def _join(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _direction_sentence(vector: np.ndarray, labels: Sequence[str], significant: float = 0.2
                        ) -> tuple[str, list[int]]:
    """A sentence naming the parameter combination along a (near-)null direction."""
    v = vector / np.max(np.abs(vector))
    involved = [j for j in range(v.size) if abs(v[j]) >= significant]  # in the order given
    names = [labels[j] for j in involved]
    if len(involved) == 1:
        return (f"the frequencies do not depend on {names[0]} (in this model and these "
                f"configurations): it cannot be estimated; fix it", involved)
    signs = np.sign(v[involved])
    if np.all(signs == signs[0]):
        spread = np.abs(v[involved])
        together = "in proportion" if spread.min() > 0.7 else "together"
        return (f"{_join(names)} move {together}: scaling them by one factor leaves the "
                "frequencies unchanged, so only their ratios are informative; fix one of them",
                involved)
    up = [labels[j] for j in involved if v[j] > 0]
    down = [labels[j] for j in involved if v[j] < 0]
    return (f"the data cannot separate {_join(up)} from {_join(down)}: raising the first and "
            "lowering the second (in relative terms) leaves the frequencies unchanged; fix "
            "one of them", involved)


# ---------------------------------------------------------------------------------------------
# Diagnosis of a rejected fit: which parameter not freed would explain the residuals
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Diagnosis:
    """A parameter not freed, scored by how much freeing it would lower chi^2.

    Attributes
    ----------
    parameter : str
        Short name (``tip_inertia1``).
    name : str
        Canonical name (``link1.tip_inertia``, or ``damping_ratio``).
    model_value : float
        Its value in the fitted model [SI].
    chi_square_linear : float
        chi^2 the score test predicts with it freed (the Gauss-Newton step from the estimate,
        linearised) [-].
    value_linear : float
        The value that step gives it [SI].
    equivalent : tuple of str
        Other parameters not freed whose effect on these frequencies is the same (their
        columns of the weighted Jacobian are parallel): the data cannot tell them apart.
    chi_square_refit, dof_refit, p_value_refit : float, int, float or None
        chi^2, degrees of freedom and p-value of the fit refitted with it freed as well; None
        when not refitted.
    value_refit : float or None
        Its estimate in that refit [SI].
    refit_note : str or None
        Why a refit gave no result (the library's sentence).
    """

    parameter: str
    name: str
    model_value: float
    chi_square_linear: float
    value_linear: float
    equivalent: tuple[str, ...] = ()
    chi_square_refit: float | None = None
    dof_refit: int | None = None
    p_value_refit: float | None = None
    value_refit: float | None = None
    refit_note: str | None = None

    @property
    def chi_square_if_freed(self) -> float:
        """The refit's chi^2 when refitted, else the score test's prediction."""
        return self.chi_square_linear if self.chi_square_refit is None else \
            self.chi_square_refit

    def to_dict(self) -> dict[str, object]:
        """JSON-ready (NaN and None as None)."""
        def clean(x):
            return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x
        return {"parameter": self.parameter, "name": self.name,
                "model_value": clean(self.model_value),
                "chi_square_if_freed": clean(self.chi_square_if_freed),
                "chi_square_linear": clean(self.chi_square_linear),
                "value_linear": clean(self.value_linear),
                "equivalent": list(self.equivalent),
                "refitted": self.chi_square_refit is not None,
                "chi_square_refit": clean(self.chi_square_refit),
                "dof_refit": self.dof_refit, "p_value_refit": clean(self.p_value_refit),
                "value_refit": clean(self.value_refit), "refit_note": self.refit_note}


def _candidates(params: ArmParameters, free: Sequence[str], model: str, has_gain: bool,
                elbow_stiffness: float) -> tuple[list[str], list[str]]:
    """Parameters the diagnosis tries, and those left out because they are zero.

    Only what can enter the model's frequencies: the links' keys; the shoulder motor's where
    some configuration has a gain (it enters as the servo's spring and damper, eqs. A1-A3);
    the elbow hub inertia only with a finite elbow stiffness (with a locked elbow it
    multiplies a rotation that vanishes); the elbow motor never (the elbow is a locked joint or
    the given stiffness); the structural damping ratio with the closed-loop model.
    """
    names = [f"link{n}.{key}" for n in (1, 2) for key in _LINK_KEYS]
    if has_gain:
        names += [f"motor1.{key}" for key in _MOTOR_KEYS]
    if not math.isfinite(elbow_stiffness) and "link2.hub_inertia" in names:
        names.remove("link2.hub_inertia")
    if model == "closed_loop" and has_gain:
        names.append(DAMPING)
    names = [n for n in names if n not in free]
    zero = [n for n in names if n != DAMPING and not _get(params, n) > 0]
    return [n for n in names if n not in zero], zero


def _score_test(jac: np.ndarray, r: np.ndarray, columns: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Score (Lagrange-multiplier) test of adding each column to a least-squares fit.

    Parameters
    ----------
    jac : numpy.ndarray, shape (n, p)
        Weighted Jacobian of the fit at its solution.
    r : numpy.ndarray, shape (n,)
        Weighted residuals (model - data) / sigma there.
    columns : numpy.ndarray, shape (n, q)
        Weighted Jacobian columns of the candidates.

    Returns
    -------
    drop : numpy.ndarray, shape (q,)
        Decrease of chi^2 the Gauss-Newton step with the candidate freed predicts,
        (g_perp^T r)^2 / (g_perp^T g_perp), g_perp the column with the fitted directions
        projected out (NaN where g_perp vanishes: no effect, or none the free parameters
        cannot already give).
    step : numpy.ndarray, shape (q,)
        That step of the candidate, -(g_perp^T r) / (g_perp^T g_perp).
    perp : numpy.ndarray, shape (n, q)
        The projected columns g_perp.

    Notes
    -----
    The score test's statistic [2]: at the solution J^T r = 0, so freeing one more parameter
    with column g lowers the linearised chi^2 by exactly this amount.
    """
    q, _ = np.linalg.qr(jac)
    perp = columns - q @ (q.T @ columns)
    norm2 = np.sum(perp**2, axis=0)
    scale = np.sum(columns**2, axis=0)
    dot = perp.T @ r
    usable = norm2 > 1e-12 * np.maximum(scale, np.finfo(float).tiny)
    with np.errstate(invalid="ignore", divide="ignore"):
        drop = np.where(usable, dot**2 / norm2, np.nan)
        step = np.where(usable, -dot / norm2, np.nan)
    return drop, step, perp


def _parallel_groups(perp: np.ndarray, order: Sequence[int], tol: float = 1e-6
                     ) -> dict[int, list[int]]:
    """Candidates (indices in ``order``, best first) grouped by parallel projected columns."""
    unit = perp / np.maximum(np.linalg.norm(perp, axis=0), np.finfo(float).tiny)
    groups: dict[int, list[int]] = {}
    for i in order:
        for lead in groups:
            if abs(float(unit[:, lead] @ unit[:, i])) > 1 - tol:
                groups[lead].append(i)
                break
        else:
            groups[i] = []
    return groups


#: Absolute step of the structural damping ratio in the diagnosis (it is often zero) [-].
_DAMPING_STEP = 1e-3


def _score_candidates(tried: Sequence[str], params_fit: ArmParameters, zeta_fit: float,
                      jac: np.ndarray, r0: np.ndarray, sigma_rows: np.ndarray,
                      model_rows: Callable[[ArmParameters, float | None], np.ndarray],
                      step: float) -> tuple[tuple[Diagnosis, ...], int, list[str]]:
    """Score test of each parameter in ``tried``: entries best first, how many were scored,
    notes."""
    notes: list[str] = []
    base = model_rows(params_fit, None)
    columns, kept, start = [], [], []
    failed, no_effect = [], []
    for name in tried:
        if name == DAMPING:
            value, arm, zeta, h = zeta_fit, params_fit, zeta_fit + _DAMPING_STEP, _DAMPING_STEP
        else:
            value = _get(params_fit, name)
            arm, zeta, h = _with(params_fit, [name], [value * math.exp(step)])[0], None, step
        try:
            hz = model_rows(arm, zeta)
        except (ParameterError, SolverError, ModelError):
            failed.append(parameter_label(name))
            continue
        if not np.all(np.isfinite(hz)):
            failed.append(parameter_label(name))
            continue
        columns.append((hz - base) / h / sigma_rows)
        kept.append(name)
        start.append(value)
    if failed:
        notes.append(f"diagnosis: {_join(failed)} not scored (the model lost a mode when "
                     "each was changed)")
    if not kept:
        return (), 0, notes
    drop, gn_step, perp = _score_test(jac, r0, np.column_stack(columns))
    chi_square = float(np.sum(r0**2))
    entries: dict[int, Diagnosis] = {}
    for i, name in enumerate(kept):
        if not np.isfinite(drop[i]):
            no_effect.append(parameter_label(name))
            continue
        if name == DAMPING:
            value = start[i] + gn_step[i]
            if value < 0:  # the step asks for negative damping: no physical improvement
                value, drop[i] = 0.0, 0.0
        else:
            value = start[i] * math.exp(gn_step[i])
        entries[i] = Diagnosis(parameter=parameter_label(name), name=name,
                               model_value=float(start[i]),
                               chi_square_linear=max(chi_square - float(drop[i]), 0.0),
                               value_linear=float(value))
    if no_effect:
        notes.append(f"diagnosis: {_join(no_effect)}: no effect on these frequencies that the "
                     "free parameters cannot already give")
    order = sorted(entries, key=lambda i: -drop[i])
    ranked = [replace(entries[lead], equivalent=tuple(entries[i].parameter for i in others))
              for lead, others in _parallel_groups(perp, order).items()]
    return tuple(ranked), len(entries), notes


def _refit_best(ranked: Sequence[Diagnosis], refit: Callable[[str, float], CalibrationResult],
                n_refits: int, progress: Callable[[str], None] | None
                ) -> tuple[tuple[Diagnosis, ...], CalibrationResult | None]:
    """Refit the best ``n_refits`` entries; the entries re-ranked (by the refit's chi^2
    where refitted), and the refit with the lowest chi^2 (None without one)."""
    ranked = list(ranked)
    refits: list[CalibrationResult] = []
    for k, entry in enumerate(ranked[:n_refits]):
        if entry.name == DAMPING and entry.value_linear <= 0:
            ranked[k] = replace(entry, refit_note="not refitted: the score test asks for "
                                "negative damping")
            continue
        if entry.name == DAMPING:
            first = entry.value_linear
        else:  # the Gauss-Newton step, at most a factor 5, as the refit's start
            ratio = min(max(entry.value_linear / entry.model_value, 0.2), 5.0)
            first = entry.model_value * ratio
        if progress is not None:
            progress(f"diagnosis: refit with {entry.parameter} free as well")
        try:
            result = refit(entry.name, first)
        except (IdentificationError, ParameterError, SolverError, ModelError) as exc:
            ranked[k] = replace(entry, refit_note=f"refit failed: {exc}")
            continue
        refits.append(result)
        ranked[k] = replace(entry, chi_square_refit=result.chi_square, dof_refit=result.dof,
                            p_value_refit=result.p_value,
                            value_refit=float(result.estimate[-1]))
    ranked.sort(key=lambda d: d.chi_square_if_freed)
    best = min(refits, key=lambda r: r.chi_square) if refits else None
    return tuple(ranked), best


def _diagnosis_sentence(entry: Diagnosis, chi_square: float, alpha: float) -> str:
    """"the residual pattern is best explained by X: chi^2 A -> B if freed (...)"."""
    if entry.chi_square_refit is not None:
        value = entry.value_refit
        how = "refitted"
        if entry.p_value_refit is not None and entry.p_value_refit < alpha:
            how += ", still rejected"
    else:
        value, how = entry.value_linear, "score test, linearised"
    change = (f"{entry.parameter} {100 * (value / entry.model_value - 1):+.3g} %"
              if entry.model_value > 0 else f"{entry.parameter} = {value:.3g}")
    also = (f"; equally {_join(list(entry.equivalent))}, which the data cannot tell from it"
            if entry.equivalent else "")
    return (f"the residual pattern is best explained by {entry.parameter}: chi^2 "
            f"{chi_square:.3g} -> {entry.chi_square_if_freed:.3g} if freed ({how}: {change}"
            f"{also})")


# ---------------------------------------------------------------------------------------------
# The result
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """The outcome of :func:`calibrate`.

    Attributes
    ----------
    names : tuple of str
        Canonical free parameters (``link1.flexural_rigidity``, ..., ``damping_ratio``).
    labels : tuple of str
        Their short names (``EI1``, ...).
    start, estimate : numpy.ndarray
        Starting values and estimates [SI units of each parameter]; an estimate is NaN when
        the data cannot identify the parameter (see ``identifiability``).
    std_error : numpy.ndarray
        Standard errors, ``estimate * sigma_log`` with ``sigma_log`` from the covariance of
        the log-parameters (linearised; see ``covariance_scaled``; times ``widening`` when
        the fit is rejected).
    ci95 : numpy.ndarray, shape (n, 2)
        95% intervals ``estimate * exp(+-1.96 sigma_log)`` (normal in log-parameter space);
        when the fit is rejected, widened (``widened``, ``interval_note``).
    covariance_log : numpy.ndarray
        Covariance of the log-parameters ln p [-], (J_w^T J_w)^-1 with the weighted
        Jacobian J_w (times chi^2/dof when ``covariance_scaled``, times ``widening``^2 when
        widened); NaN in the rows and columns of an unidentified parameter.
    correlation : numpy.ndarray
        Correlation matrix of the estimates.
    singular_values : numpy.ndarray
        Singular values of the weighted Jacobian in relative parameter units, descending: a
        direction with singular value s is determined to a relative standard error 1/s.
    singular_vectors : numpy.ndarray
        Right singular vectors, one per column, in the order of ``singular_values``.
    identifiable : bool
        False when some direction is determined worse than ``max_relative_sigma``.
    identifiability : tuple of str
        One sentence per unidentified direction, naming the parameters involved.
    residuals : pandas.DataFrame
        Every input row with ``model_mode`` (1-based, <NA> when spurious), ``model_hz``,
        ``residual_hz`` (measured minus model), ``residual_percent``, ``residual_sigma``
        and ``status`` (``"fitted"`` or ``"spurious"``).
    missing_modes : tuple of (theta2_deg, kp, mode)
        Model modes up to the highest fitted mode with no measured frequency.
    chi_square : float
        sum of squared weighted residuals of the fitted rows at the estimate.
    dof : int
        Fitted rows minus free parameters.
    p_value : float
        P(chi^2_dof >= chi_square) (scipy.stats.chi2.sf).
    alpha : float
        Level below which the fit is rejected.
    verdict : str
        A sentence: whether the model explains the data, with chi^2, dof and p.
    params_start, params : ArmParameters
        The parameters before and after (unidentified ones left at their start values).
    model : str
        ``"exact"`` or ``"closed_loop"``.
    damping_ratio : float
        Structural damping ratio used (estimated when free).
    elbow_stiffness : float
        Elbow stiffness of the model [N m/rad].
    covariance_scaled : bool
        Whether the covariance was multiplied by chi^2/dof.
    n_model_evaluations : int
        Evaluations of the model at all configurations (Jacobian columns included).
    n_outer_iterations : int
        Match-then-fit rounds.
    n_modes : int
        Modes per configuration in the model.
    closed_loop_modes : int
        Free-hub modes in the closed-loop model.
    widened : bool
        True when the chi-square test rejects the model and the intervals are therefore
        widened by the fit's own evidence (docs/calibration.md, section 4).
    widening : float
        Factor applied to the standard errors: the Birge ratio sqrt(chi^2/dof) when widened
        (1 when not, or when ``covariance_scaled`` already applied it) [-].
    ci95_unwidened : numpy.ndarray, shape (n, 2)
        The statistical 95% intervals before widening (equal to ``ci95`` when not widened).
    interval_note : str
        How the intervals were obtained, in words.
    diagnosis : tuple of Diagnosis
        Parameters not freed, best first: how much freeing each would lower chi^2 (empty
        when the fit is accepted, unless asked for).
    notes : tuple of str
        What the fit assumed or left out, in words (the model chosen by ``auto``, a sigma
        floor, candidates the diagnosis could not try).
    sigma_floor : float
        Relative floor applied to the standard errors of the frequencies [-].
    score_p_value : float or None
        p-value of the best score test of the parameters not freed, Bonferroni-corrected
        over the parameters tried (None when the diagnosis did not run).
    """

    names: tuple[str, ...]
    labels: tuple[str, ...]
    start: np.ndarray
    estimate: np.ndarray
    std_error: np.ndarray
    ci95: np.ndarray
    covariance_log: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    singular_vectors: np.ndarray
    identifiable: bool
    identifiability: tuple[str, ...]
    residuals: pd.DataFrame
    missing_modes: tuple[tuple[float, float | None, int], ...]
    chi_square: float
    dof: int
    p_value: float
    alpha: float
    verdict: str
    params_start: ArmParameters
    params: ArmParameters
    model: str
    damping_ratio: float
    elbow_stiffness: float
    covariance_scaled: bool
    n_model_evaluations: int
    n_outer_iterations: int
    n_modes: int
    closed_loop_modes: int = 8
    widened: bool = False
    widening: float = 1.0
    ci95_unwidened: np.ndarray | None = None
    interval_note: str = "statistical: linearised covariance of the weighted fit"
    diagnosis: tuple[Diagnosis, ...] = ()
    notes: tuple[str, ...] = ()
    sigma_floor: float = 0.0
    score_p_value: float | None = None

    @property
    def fit_accepted(self) -> bool:
        """True when neither the chi-square test nor the score test of the parameters not
        freed (``score_p_value``) rejects the model at level ``alpha``."""
        return bool(self.p_value >= self.alpha
                    and (self.score_p_value is None or self.score_p_value >= self.alpha))

    @property
    def rejected(self) -> pd.DataFrame:
        """The input rows rejected as spurious (matching no model mode)."""
        return self.residuals[self.residuals["status"] == "spurious"]

    def to_dataframe(self) -> pd.DataFrame:
        """One row per free parameter: start, estimate, std_error, 95% interval, change, and
        ``interval`` (``"widened"`` when the chi-square test rejected the model, else
        ``"statistical"``)."""
        return pd.DataFrame({
            "parameter": self.labels, "name": self.names, "start": self.start,
            "estimate": self.estimate, "std_error": self.std_error,
            "ci95_low": self.ci95[:, 0], "ci95_high": self.ci95[:, 1],
            "change_percent": 100.0 * (self.estimate / self.start - 1.0),
            "interval": "widened" if self.widened else "statistical",
        })

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary (parameters, fit statistics, residuals, identifiability)."""
        def clean(x):
            return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x

        params = [{k: clean(v.item() if hasattr(v, "item") else v) for k, v in row.items()}
                  for row in self.to_dataframe().to_dict("records")]
        residuals = [{k: clean(None if v is pd.NA else (v.item() if hasattr(v, "item") else v))
                      for k, v in row.items()}
                     for row in self.residuals.to_dict("records")]
        return {"model": self.model, "parameters": params,
                "correlation": self.correlation.tolist(),
                "singular_values": self.singular_values.tolist(),
                "identifiable": self.identifiable,
                "identifiability": list(self.identifiability),
                "chi_square": self.chi_square, "dof": self.dof, "p_value": self.p_value,
                "fit_accepted": self.fit_accepted, "score_p_value": self.score_p_value,
                "verdict": self.verdict,
                "covariance_scaled": self.covariance_scaled,
                "intervals": {"widened": self.widened, "widening": self.widening,
                              "method": self.interval_note,
                              "unwidened": [[clean(float(v)) for v in row]
                                            for row in self._unwidened()]},
                "diagnosis": [d.to_dict() for d in self.diagnosis],
                "sigma_floor": self.sigma_floor, "calibration_notes": list(self.notes),
                "residuals": residuals,
                "missing_modes": [list(m) for m in self.missing_modes],
                "n_model_evaluations": self.n_model_evaluations}

    def _unwidened(self) -> np.ndarray:
        return self.ci95 if self.ci95_unwidened is None else self.ci95_unwidened

    def parameter_changes(self) -> dict[str, dict[str, float]]:
        """The ArmParameters keys to write as a TOML-shaped mapping.

        The identified estimates, and every other key of the starting parameters that
        differs from Table 2 (an override of the ``--params`` file the fit started from), so
        that the file read on top of Table 2 gives :attr:`params`.
        """
        from flexarm.parameters import default_parameters

        out: dict[str, dict[str, float]] = {}
        for name, value in zip(self.names, self.estimate):
            if name != DAMPING and math.isfinite(value):
                section, _, key = name.partition(".")
                out.setdefault(section, {})[key] = float(value)
        table2 = default_parameters().to_dict()
        for section, values in self.params.to_dict().items():
            for key, value in values.items():
                if key not in out.get(section, {}) and value != table2[section][key]:
                    out.setdefault(section, {})[key] = float(value)
        return out

    def write_parameters(self, path: str | Path, *, provenance: Sequence[str] = (),
                         accept_rejected: bool = False) -> Path:
        """Write a parameter TOML with the changed keys (:meth:`parameter_changes`), atomically.

        The file overrides Table 2 key by key (``--params FILE``). A comment header records
        the fit: model, free parameters, chi^2, dof, p, the verdict, the estimates with
        standard errors and 95% intervals (marked when widened), and the lines of
        ``provenance`` (input files, command, date).

        Parameters
        ----------
        path : str or Path
            The TOML file.
        provenance : sequence of str
            Extra comment lines (e.g. the input files).
        accept_rejected : bool
            Write the file even when the chi-square test rejects the model; its header then
            starts with ``# REJECTED`` and the verdict. Default False: refuse.

        Raises
        ------
        IdentificationError
            No parameter was identified (nothing to write), or the fit is rejected and
            ``accept_rejected`` is False.
        """
        if not self.fit_accepted and not accept_rejected:
            raise IdentificationError(
                f"{path}: not written: the chi-square test rejects the model (p = "
                f"{self.p_value:.3g} < {self.alpha:g}), so these are not the rig's parameters; "
                "accept_rejected=True (flexarm calibrate --accept-rejected) writes them with "
                "the verdict in the header")
        changes = self.parameter_changes()
        if not changes:
            raise IdentificationError(f"{path}: no identified parameter to write")
        lines = ["# flexarm calibration: parameters fitted to identified frequencies"]
        if not self.fit_accepted:
            lines.append("# REJECTED by the chi-square test, written on request "
                         "(--accept-rejected): the model cannot explain the data")
        lines += [f"# model: {self.model}, elbow stiffness {self.elbow_stiffness:g} N m/rad, "
                  f"free: {', '.join(self.labels)}",
                  f"# {self.verdict}",
                  f"# covariance {'scaled by chi^2/dof' if self.covariance_scaled else 'unscaled'}"]
        if self.widened:
            lines.append(f"# intervals WIDENED: {self.interval_note}")
        tag = ", widened" if self.widened else ""
        for label, est, se, (lo, hi) in zip(self.labels, self.estimate, self.std_error,
                                            self.ci95):
            lines.append(f"# {label} = {est:.6g} +- {se:.2g} (1 sigma{tag}), 95 % interval "
                         f"[{lo:.6g}, {hi:.6g}]{tag}")
        lines += [f"# {p}" for p in provenance]
        for section, values in changes.items():
            lines += ["", f"[{section}]"]
            lines += [f"{key} = {value!r}" for key, value in values.items()]
        path = Path(path)
        with atomic_write(path) as handle:
            handle.write("\n".join(lines) + "\n")
        return path

    def band(self, theta2: np.ndarray, kp: float | None = None, *, coverage: float = 0.95
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Model before, after, and the after-model's half-width band on an angle grid [Hz].

        The band is linearised: ``z sqrt(diag(J_theta C J_theta^T))`` with J_theta the
        derivative of the frequencies on the grid with respect to the log-parameters
        (forward differences, step 1e-6) and C = ``covariance_log`` (widened with it when
        the fit is rejected). When a parameter is unidentified (NaN in C) the band is NaN:
        its variance is unknown, not zero.

        Parameters
        ----------
        theta2 : array_like
            Elbow angles [rad].
        kp : float, optional
            Shoulder gain [V/rad]; None for the clamped shoulder.
        coverage : float
            Two-sided coverage of the band (0.95: z = 1.96).
        """
        theta2 = np.asarray(theta2, float)
        gains = None if kp is None else np.full(theta2.shape, float(kp))
        before = self._frequencies(self.params_start, self._start_zeta(), theta2, gains)
        x = np.log(np.where(np.isfinite(self.estimate), self.estimate, self.start))
        after = self._frequencies(*_with(self.params_start, self.names, np.exp(x)), theta2,
                                  gains, default_zeta=self.damping_ratio)
        step = 1e-6
        jac = np.empty((*after.shape, x.size))
        for j in range(x.size):
            xs = x.copy()
            xs[j] += step
            jac[..., j] = (self._frequencies(*_with(self.params_start, self.names, np.exp(xs)),
                                             theta2, gains, default_zeta=self.damping_ratio)
                           - after) / step
        cov = self.covariance_log
        z = stats.norm.ppf(0.5 + coverage / 2)
        if not np.all(np.isfinite(cov)):
            # an unidentified parameter has no variance (not a zero one): the after-model's
            # uncertainty is unknown, and the band is NaN rather than too narrow
            return before, after, np.full(after.shape, np.nan)
        var = np.einsum("...i,ij,...j->...", jac, cov, jac)
        return before, after, z * np.sqrt(np.maximum(var, 0.0))

    def _start_zeta(self) -> float:
        if DAMPING in self.names:
            return float(self.start[self.names.index(DAMPING)])
        return self.damping_ratio

    def _frequencies(self, params, zeta, theta2, kp, default_zeta=None):
        zeta = default_zeta if zeta is None else zeta
        return model_frequencies_hz(params, theta2, kp, n_modes=self.n_modes, model=self.model,
                                    damping_ratio=0.0 if zeta is None else zeta,
                                    elbow_stiffness=self.elbow_stiffness,
                                    closed_loop_modes=self.closed_loop_modes)

    def plot(self, ax: Axes | None = None, *, n_angles: int = 46) -> Axes:
        """Frequency against elbow angle: measurements, model before and after, 95% band.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; default a new Figure (Agg canvas, no pyplot state).
        n_angles : int
            Angles of the model curves over the measured range.

        Returns
        -------
        matplotlib.axes.Axes
        """
        if ax is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(7.0, 5.0))
            FigureCanvasAgg(fig)
            ax = fig.add_subplot()
        res = self.residuals
        lo, hi = res["theta2_deg"].min(), res["theta2_deg"].max()
        grid_deg = np.linspace(lo, hi, n_angles) if hi > lo else np.array([lo])
        fitted_modes = res["model_mode"].dropna()
        top = int(fitted_modes.max()) if len(fitted_modes) else self.n_modes
        gains = sorted(set(res["kp_v_per_rad"].fillna(-1.0)))
        markers = "osD^v"
        for gi, gain in enumerate(gains):
            kp = None if gain < 0 else gain
            tag = "clamped" if kp is None else f"K_P {kp:g} V/rad"
            before, after, half = self.band(np.radians(grid_deg), kp)
            for m in range(top):
                first = m == 0
                ax.fill_between(grid_deg, after[:, m] - half[:, m], after[:, m] + half[:, m],
                                color=f"C{gi}", alpha=0.25, lw=0,
                                label=f"after, 95% band ({tag})" if first else None)
                ax.plot(grid_deg, after[:, m], color=f"C{gi}", lw=1.2,
                        label=f"after ({tag})" if first else None)
                ax.plot(grid_deg, before[:, m], color=f"C{gi}", lw=1.0, ls="--",
                        label=f"before ({tag})" if first else None)
            rows = res[res["kp_v_per_rad"].fillna(-1.0) == gain]
            for status, face in (("fitted", f"C{gi}"), ("spurious", "none")):
                sel = rows[rows["status"] == status]
                if len(sel):
                    ax.errorbar(sel["theta2_deg"], sel["frequency_hz"], yerr=sel["sigma_hz"],
                                fmt=markers[gi % len(markers)], mfc=face, mec=f"C{gi}",
                                ecolor=f"C{gi}", ms=4, capsize=2, ls="none",
                                label=f"measured ({tag})" if status == "fitted"
                                else f"rejected as spurious ({tag})")
        ax.set_yscale("log")
        _readable_log_ticks(ax)
        if gains:
            _, after, _ = self.band(np.radians(grid_deg), None if gains[0] < 0 else gains[0])
            for m in range(top):
                ax.annotate(f"mode {m + 1}", (grid_deg[-1], after[-1, m]), xytext=(4, 0),
                            textcoords="offset points", va="center", fontsize=8)
        ax.set_xlabel("elbow angle θ2 [deg]")
        ax.set_ylabel("natural frequency [Hz]")
        title = (f"calibration ({self.model}): χ² = {self.chi_square:.3g}, "
                 f"{self.dof} dof, p = {self.p_value:.2g}")
        if self.widened:
            title += f"; rejected: band widened ×{self.widening:.3g}"
        if not np.all(np.isfinite(self.covariance_log)):
            title += "; no band (a parameter is not identified)"
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7, loc="best")
        return ax

    def plot_figure(self, fig: Figure | None = None, *, n_angles: int = 46) -> Figure:
        """The calibration figure: :meth:`plot` above, and per mode the deviation from the
        after-model in per cent below (where the error bars and the 95 % band, a fraction of
        a per cent, can be seen).

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Figure to draw on; default a new one on an Agg canvas (no pyplot state).
        n_angles : int
            Angles of the model curves over the measured range.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import FuncFormatter

        res = self.residuals
        fitted_modes = res["model_mode"].dropna()
        top = int(fitted_modes.max()) if len(fitted_modes) else self.n_modes
        if fig is None:
            fig = Figure(figsize=(max(7.0, 3.2 * top), 8.0), layout="constrained")
            FigureCanvasAgg(fig)
        grid = fig.add_gridspec(2, top, height_ratios=(1.6, 1.0))
        self.plot(fig.add_subplot(grid[0, :]), n_angles=n_angles)
        lo, hi = res["theta2_deg"].min(), res["theta2_deg"].max()
        grid_deg = np.linspace(lo, hi, n_angles) if hi > lo else np.array([lo])
        gains = sorted(set(res["kp_v_per_rad"].fillna(-1.0)))
        curves = {g: self.band(np.radians(grid_deg), None if g < 0 else g) for g in gains}
        for m in range(top):
            ax = fig.add_subplot(grid[1, m])
            extent, shift = [], []
            for gi, gain in enumerate(gains):
                before, after, half = curves[gain]
                scale = 100.0 / after[:, m]
                ax.fill_between(grid_deg, -half[:, m] * scale, half[:, m] * scale,
                                color=f"C{gi}", alpha=0.25, lw=0)
                ax.plot(grid_deg, (before[:, m] - after[:, m]) * scale, color=f"C{gi}",
                        ls="--", lw=1.0)
                ax.axhline(0.0, color=f"C{gi}", lw=1.0)
                if np.any(np.isfinite(half[:, m])):  # NaN: no band (unidentified)
                    extent.append(np.nanmax(half[:, m] * scale))
                shift.append((before[:, m] - after[:, m]) * scale)
                rows = res[(res["kp_v_per_rad"].fillna(-1.0) == gain)
                           & (res["model_mode"] == m + 1)].dropna(subset=["model_hz"])
                if len(rows):
                    bar = 100.0 * rows["sigma_hz"] / rows["model_hz"]
                    ax.errorbar(rows["theta2_deg"], rows["residual_percent"], yerr=bar,
                                fmt="o", color=f"C{gi}", ms=3, capsize=2, ls="none")
                    extent.append(float(np.max(np.abs(rows["residual_percent"]) + bar)))
            # the scale of the measurements and the band; the before-model, often many
            # per cent away, is then named in the title instead of squashing them
            limit = 1.3 * max(extent) if extent and max(extent) > 0 else 1.0
            ax.set_ylim(-limit, limit)
            shift = np.concatenate(shift)
            title = f"mode {m + 1}: measured − after [%]"
            if np.nanmax(np.abs(shift)) > limit:
                title += (f"\nbefore − after: {np.nanmin(shift):+.3g} to "
                          f"{np.nanmax(shift):+.3g} % (off scale)")
            ax.set_title(title, fontsize=8)
            # deviations of 1e-5 % would get an offset label over the title: plain numbers
            ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:.2g}"))
            ax.set_xlabel("elbow angle θ2 [deg]")
            if m == 0:
                ax.set_ylabel("deviation from the after-model [%]")
        return fig


# ---------------------------------------------------------------------------------------------
# The fit
# ---------------------------------------------------------------------------------------------

def calibrate(table: pd.DataFrame, free: Sequence[str], params: ArmParameters, *,
              model: str = "auto", start: Mapping[str, float] | None = None,
              damping_ratio: float = 0.0, elbow_stiffness: float = math.inf,
              k_sigma: float = 5.0, rel_window: float = 0.05, max_ratio: float = 1.5,
              alpha: float = 0.01, max_relative_sigma: float = 1.0,
              scale_covariance: bool = False, on_unidentifiable: str = "raise",
              closed_loop_modes: int = 8, max_outer: int = 8, diff_step: float = 1e-6,
              sigma_floor: float = 0.0, diagnose: bool | None = None,
              diagnose_refits: int = 1, candidates: Sequence[str] | None = None,
              progress: Callable[[str], None] | None = None) -> CalibrationResult:
    """Estimate free parameters of the arm from identified frequencies (weighted NLS).

    Parameters
    ----------
    table : pandas.DataFrame
        Columns :data:`TABLE_COLUMNS` (see :func:`read_frequency_table`): elbow angle [deg],
        shoulder gain [V/rad] (NaN: clamped shoulder), model mode number (1-based; <NA>:
        unknown), frequency [Hz] and its standard error [Hz].
    free : sequence of str
        Parameters to estimate, by any name :func:`resolve_parameter` accepts.
    params : ArmParameters
        The model; its values are the starting point and hold the fixed parameters.
    model : {"auto", "exact", "closed_loop"}
        Model of configurations with a known gain (see :func:`model_frequencies_hz`).
        ``"auto"`` (default, as ``flexarm calibrate``): ``"closed_loop"`` when some row has
        a gain (what a servo-driven rig measures), else ``"exact"``; ``notes`` says which.
    start : mapping, optional
        Starting values of some free parameters (by any accepted name), overriding
        ``params`` (and ``damping_ratio``).
    damping_ratio : float
        Structural modal damping of the closed-loop model (start value when freed) [-].
    elbow_stiffness : float
        Elbow stiffness of the model [N m/rad]; inf locks the elbow.
    k_sigma, rel_window : float
        Gate of the mode matching: a frequency matches a model mode when it is within
        ``k_sigma * sigma_hz + rel_window * f_model`` of it.
    max_ratio : float
        Gate of the first match from the starting values (frequency ratio), before the robust
        pre-fit; wide so that starting values tens of per cent off still pair the modes.
    alpha : float
        Level of the chi-square test: the fit is rejected when p < alpha.
    max_relative_sigma : float
        A direction of the log-parameters whose standard error exceeds this is not
        identified (1.0: not even the factor e is known).
    scale_covariance : bool
        Multiply the covariance by chi^2/dof (for standard errors that are known only up to a
        common factor). Default False: ``sigma_hz`` are taken as the true standard errors.
    on_unidentifiable : {"raise", "report"}
        ``"raise"``: refuse with an IdentificationError whose message is the sentence naming
        the inseparable parameters. ``"report"``: return a result with NaN for them.
    closed_loop_modes : int
        Free-hub modes in the closed-loop model.
    max_outer : int
        Most match-then-fit rounds.
    diff_step : float
        Forward-difference step of the Jacobian in log-parameters (relative step) [-].
    sigma_floor : float
        Relative floor of the standard errors: each ``sigma_hz`` is raised to at least
        ``sigma_floor * frequency_hz`` (0.001 for 0.1 %; default 0: the table's values) [-].
    diagnose : bool, optional
        Rank the parameters not freed by how much freeing each would lower chi^2
        (``diagnosis``, a score test: one model evaluation each). Default None: the score
        test always (a significant one, Bonferroni over the parameters tried, rejects the
        model as the chi-square test does), the refits only when the model is rejected.
        True: refit even when accepted; False: no diagnosis.
    diagnose_refits : int
        How many of the best-ranked parameters are refitted (freed along with ``free``) to
        give the chi^2 they actually reach; the others carry the score test's prediction.
    candidates : sequence of str, optional
        Parameters the diagnosis tries; default every parameter that can enter the model's
        frequencies and is not zero (the links' keys, the shoulder motor's where a gain is
        known, the damping ratio in the closed-loop model).
    progress : callable, optional
        Called with one line of text per round.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ParameterError
        An unknown parameter name, a parameter freed twice, a zero start value (log space),
        the damping ratio freed with the exact model, or a bad option.
    IdentificationError
        Too few matched frequencies for the free parameters, a parameter that drives the
        model out of its physical range, or (``on_unidentifiable="raise"``) parameters the
        data cannot separate.

    Notes
    -----
    The fit is ``scipy.optimize.least_squares`` (trust region reflective) on
    x = ln(p / p_start), with residuals (f_model - f) / sigma. Matching first pairs each row
    with a model mode at the starting values (numbered rows with their own mode, others with
    the nearest mode within a factor ``max_ratio``) and runs a robust pre-fit (``soft_l1``,
    scale 3 sigma) so that a wrong pairing or a spurious peak cannot pull it far; then rows
    are re-matched with the strict gate and refitted with the ordinary quadratic loss until
    the accepted set repeats. The covariance, chi-square and p-value are those of the last,
    ordinary weighted least-squares fit on the accepted rows, so they have their textbook
    meaning.

    When the chi-square test rejects the model, the statistical intervals are known to be
    too narrow: the standard errors are multiplied by the Birge ratio sqrt(chi^2/dof), the
    parameters not freed are ranked by the score test (the drop of chi^2 the Gauss-Newton
    step with each one freed predicts; the best ``diagnose_refits`` refitted), and each
    interval is extended to cover the interval of the best refit: the estimate if the missing
    parameter the residuals point to were freed. ``widened`` and ``interval_note`` say so.

    Examples
    --------
    >>> import numpy as np
    >>> import pandas as pd
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import calibrate, model_frequencies_hz

    A rig whose link 1 is 5 % softer and whose payload is 10 % heavier than Table 2, measured
    at three angles (clamped shoulder) with a standard error of 0.1 % on each frequency:

    >>> table2 = default_parameters()
    >>> rig = table2.replace(link1__flexural_rigidity=0.95 * table2.link1.flexural_rigidity,
    ...                      link2__tip_mass=1.10 * table2.link2.tip_mass)
    >>> angles_deg = [0.0, 45.0, 90.0]
    >>> f = model_frequencies_hz(rig, np.radians(angles_deg), n_modes=3).ravel()
    >>> sigma = 1e-3 * f
    >>> measured = f + sigma * np.random.default_rng(0).standard_normal(f.size)
    >>> table = pd.DataFrame({"theta2_deg": np.repeat(angles_deg, 3), "kp_v_per_rad": np.nan,
    ...                       "mode": np.tile([1, 2, 3], 3), "frequency_hz": measured,
    ...                       "sigma_hz": sigma})
    >>> result = calibrate(table, ["EI1", "payload"], table2)
    >>> result.to_dataframe()[["parameter", "change_percent"]].round(1)
       parameter  change_percent
    0        EI1            -5.0
    1  tip_mass2             9.9
    >>> (100 * result.std_error / result.estimate).round(1)  # relative standard errors [%]
    array([0.2, 0.4])
    >>> result.fit_accepted, result.dof, round(result.chi_square, 1)
    (True, 7, 3.1)
    >>> columns = ["theta2_deg", "model_mode", "residual_sigma", "status"]
    >>> result.residuals[columns].head(3).round(1)
       theta2_deg  model_mode  residual_sigma  status
    0         0.0           1            -0.4  fitted
    1         0.0           2            -0.3  fitted
    2         0.0           3             0.6  fitted

    A parameter the data cannot see (the shoulder motor's torque constant, with the shoulder
    clamped) is refused before any fit, in words:

    >>> calibrate(table, ["EI1", "torque_constant1"], table2)
    Traceback (most recent call last):
    ...
    flexarm.errors.IdentificationError: not identifiable: the frequencies do not depend on
    torque_constant1 (in this model and these configurations): it cannot be estimated; fix it
    """
    if model not in ("auto", "exact", "closed_loop"):
        raise ParameterError(f"model = {model!r}: must be 'auto', 'exact' or 'closed_loop'")
    if on_unidentifiable not in ("raise", "report"):
        raise ParameterError(f"on_unidentifiable = {on_unidentifiable!r}: must be 'raise' or "
                             "'report'")
    if not (math.isfinite(sigma_floor) and 0.0 <= sigma_floor < 1.0):
        raise ParameterError(f"sigma_floor = {sigma_floor!r}: must be a fraction in [0, 1) "
                             "(0.001 for 0.1 %)")
    if not (isinstance(diagnose_refits, int) and diagnose_refits >= 0):
        raise ParameterError(f"diagnose_refits = {diagnose_refits!r}: must be a whole "
                             "number >= 0")
    table = _check_table(table)
    notes: list[str] = []
    has_gain = bool(table["kp_v_per_rad"].notna().any())
    if model == "auto":
        model = "closed_loop" if has_gain else "exact"
        notes.append(f"model: {model} (auto: "
                     + ("some rows have a servo gain)" if has_gain else "no row has a servo "
                        "gain, the shoulder is clamped)"))
    if sigma_floor > 0:
        floor = sigma_floor * table["frequency_hz"].to_numpy()
        raised = table["sigma_hz"].to_numpy() < floor
        if np.any(raised):
            factor = float(np.max(floor[raised] / table["sigma_hz"].to_numpy()[raised]))
            table["sigma_hz"] = np.maximum(table["sigma_hz"].to_numpy(), floor)
            notes.append(f"sigma floor {100 * sigma_floor:g} %: {int(raised.sum())} of "
                         f"{len(table)} standard errors raised to {100 * sigma_floor:g} % of "
                         f"their frequency (by up to a factor {factor:.3g})")
        else:
            notes.append(f"sigma floor {100 * sigma_floor:g} %: no standard error below it")
    names = [resolve_parameter(n) for n in free]
    if not names:
        raise ParameterError("free: no parameter to estimate")
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise ParameterError(f"free: {', '.join(sorted(dupes))} given twice")
    if DAMPING in names and model != "closed_loop":
        raise ParameterError("free: damping_ratio enters only model='closed_loop'")
    labels = tuple(parameter_label(n) for n in names)
    overrides = {resolve_parameter(k): float(v) for k, v in (start or {}).items()}
    for key in overrides:
        if key not in names:
            raise ParameterError(f"start: {key} is not a free parameter")
    if DAMPING in overrides:
        damping_ratio = overrides.pop(DAMPING)
    params0, _ = _with(params, list(overrides), list(overrides.values()))
    p_start = np.array([damping_ratio if n == DAMPING else _get(params0, n) for n in names])
    for label, value in zip(labels, p_start):
        if not value > 0:
            raise ParameterError(f"free: {label} starts at {float(value)!r}; parameters are "
                                 "fitted as logarithms, give a positive start value")

    theta = np.radians(table["theta2_deg"].to_numpy())
    gains = table["kp_v_per_rad"].to_numpy()
    configs = pd.DataFrame({"t": theta, "k": np.nan_to_num(gains, nan=-1.0)})
    keys, groups = np.unique(configs.to_numpy(), axis=0, return_inverse=True)
    groups = groups.ravel()
    cfg_theta = keys[:, 0]
    cfg_kp = np.where(keys[:, 1] < 0, np.nan, keys[:, 1])
    numbered = table["mode"].dropna()
    # one model mode beyond the data, for unnumbered rows to be matched against (and not
    # forced onto the highest mode); numbered rows need only their own modes
    top_numbered = int(numbered.max()) if len(numbered) else 0
    n_modes = top_numbered if len(numbered) == len(table) else max(top_numbered, 3) + 1
    f = table["frequency_hz"].to_numpy()
    sigma = table["sigma_hz"].to_numpy()
    counter = [0]

    def frequencies(x: np.ndarray) -> np.ndarray:
        counter[0] += 1
        values = p_start * np.exp(x)
        try:
            arm, zeta = _with(params0, names, values)
            return model_frequencies_hz(arm, cfg_theta, cfg_kp, n_modes=n_modes, model=model,
                                        damping_ratio=damping_ratio if zeta is None else zeta,
                                        elbow_stiffness=elbow_stiffness,
                                        closed_loop_modes=closed_loop_modes)
        except (ParameterError, SolverError) as exc:
            detail = ", ".join(f"{lb} = {v:.4g}" for lb, v in zip(labels, values))
            raise IdentificationError(f"the model became unphysical during the fit at {detail}: "
                                      f"{exc}") from None

    def residual_fn(rows: np.ndarray, modes: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        def fn(x: np.ndarray) -> np.ndarray:
            model_hz = frequencies(x)[groups[rows], modes]
            if not np.all(np.isfinite(model_hz)):
                bad = rows[~np.isfinite(model_hz)][0]
                raise IdentificationError(
                    f"row {bad + 1}: the {model} model lost mode {modes[rows == bad][0] + 1} at "
                    f"theta2 = {table['theta2_deg'].iloc[bad]:g} deg during the fit")
            return (model_hz - f[rows]) / sigma[rows]
        return fn

    def jacobian(fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray,
                 r0: np.ndarray | None = None) -> np.ndarray:
        """Forward differences in ln p: one model evaluation per free parameter."""
        r0 = fn(x) if r0 is None else r0
        return np.column_stack([(fn(x + diff_step * e) - r0) / diff_step
                                for e in np.eye(x.size)])

    def cached(fn: Callable[[np.ndarray], np.ndarray]):
        """fn and its Jacobian, sharing the evaluation at x (least_squares asks for both)."""
        last: dict[str, Any] = {}

        def value(x):
            last["x"], last["r"] = np.array(x, float), fn(x)
            return last["r"]

        def jac(x):
            same = "x" in last and np.array_equal(last["x"], x)
            return jacobian(fn, x, last["r"] if same else None)
        return value, jac

    def fit(x0: np.ndarray, assigned: np.ndarray, loss: str) -> optimize.OptimizeResult:
        # the robust pre-fit only has to bring the model near enough for the strict match
        tol = 1e-3 if loss != "linear" else 1e-8
        rows = np.flatnonzero(assigned >= 0)
        if rows.size <= len(names):
            if first_match[0] is not None and np.sum(first_match[0] >= 0) > len(names):
                raise IdentificationError(
                    f"only {rows.size} of {len(table)} frequencies stay within the matching "
                    f"gate of a model mode with {', '.join(labels)} free: the model cannot "
                    "come near the data with these parameters (free others, or check that "
                    "the frequencies are this arm's)")
            raise IdentificationError(
                f"{rows.size} matched frequencies for {len(names)} free parameter(s) "
                f"({', '.join(labels)}): need more frequencies than unknowns")
        value, jac = cached(residual_fn(rows, assigned[rows]))
        # robust scale: the median residual at the start (at least 3 sigma), so that the
        # pre-fit is least squares for the bulk of the rows and L1 for the outliers
        scale = max(3.0, float(np.median(np.abs(value(x0))))) if loss != "linear" else 1.0
        limit = np.full(x0.size, _LOG_BOUND)  # a factor 20 either way from the start
        return optimize.least_squares(value, x0, jac=jac, bounds=(-limit, limit), loss=loss,
                                      f_scale=scale, method="trf", x_scale=1.0, xtol=tol,
                                      ftol=tol, gtol=tol, max_nfev=100)

    def unidentified(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str], set[int]]:
        _, s, vt = np.linalg.svd(jac, full_matrices=False)
        weak = s < max(1.0 / max_relative_sigma, s[0] * 1e-9)
        sentences, involved = [], set()
        for k in np.flatnonzero(weak):
            text, who = _direction_sentence(vt[k], labels)
            sentences.append(text)
            involved.update(who)
        return s, vt, sentences, involved

    first_match: list[np.ndarray | None] = [None]  # the wide first pairing, for messages

    def at_bound(x: np.ndarray) -> None:
        if np.any(np.abs(x) > _LOG_BOUND * (1 - 1e-6)):
            j = int(np.argmax(np.abs(x)))
            raise IdentificationError(
                f"{labels[j]} ran to a factor 20 from its start value: the model cannot fit "
                "the data physically with these parameters")

    # first pairing at the starting values, wide gate, then a robust pre-fit
    x = np.zeros(len(names))
    model0 = frequencies(x)
    assigned = _match(table, model0, groups, k_sigma=0.0, rel_window=max_ratio - 1.0)
    first_match[0] = assigned
    if on_unidentifiable == "raise":
        # the weighted Jacobian depends on the parameters and the sigmas, not on the measured
        # values: an exact invariance (a scaling, a parameter without effect) shows at the
        # start already, and is refused before a fit that could only wander along it
        rows0 = np.flatnonzero(assigned >= 0)
        if rows0.size > len(names):
            sentences = unidentified(jacobian(residual_fn(rows0, assigned[rows0]), x))[2]
            if sentences:
                raise IdentificationError("not identifiable: " + "; ".join(sentences))
    strict = _match(table, model0, groups, k_sigma=k_sigma, rel_window=rel_window)
    if not np.array_equal(assigned, strict):  # some pairing is in doubt: robust pre-fit
        x = fit(x, assigned, "soft_l1").x
        at_bound(x)  # before the strict match, which a runaway parameter would empty
    assigned = _match(table, frequencies(x), groups, k_sigma=k_sigma, rel_window=rel_window)
    for outer in range(1, max_outer + 1):
        sol = fit(x, assigned, "linear")
        x = sol.x
        rematched = _match(table, frequencies(x), groups, k_sigma=k_sigma,
                           rel_window=rel_window)
        if progress is not None:
            progress(f"round {outer}: {int(np.sum(assigned >= 0))} frequencies fitted, "
                     f"chi^2 = {2 * sol.cost:.4g}")
        if np.array_equal(rematched, assigned):
            break
        assigned = rematched
    at_bound(x)

    rows = np.flatnonzero(assigned >= 0)
    # the Jacobian at the solution itself (least_squares' own may date from an earlier
    # iterate): forward differences in ln p
    fn = residual_fn(rows, assigned[rows])
    r0 = fn(x)
    jac = jacobian(fn, x)
    chi_square = float(np.sum(r0**2))
    dof = int(rows.size - len(names))
    p_value = float(stats.chi2.sf(chi_square, dof))
    s, vt, sentences, involved = unidentified(jac)
    weak = s < max(1.0 / max_relative_sigma, s[0] * 1e-9)
    if sentences and on_unidentifiable == "raise":
        raise IdentificationError("not identifiable: " + "; ".join(sentences))
    inv_s2 = np.where(weak, 0.0, 1.0 / np.where(weak, 1.0, s) ** 2)
    cov = (vt.T * inv_s2) @ vt
    scale = chi_square / dof if scale_covariance and dof > 0 else 1.0
    cov = cov * scale
    sd_log = np.sqrt(np.diag(cov))
    values = p_start * np.exp(x)
    nan_mask = np.zeros(len(names), bool)
    nan_mask[list(involved)] = True
    estimate = np.where(nan_mask, np.nan, values)

    kept = np.where(nan_mask, p_start, values)
    params_after, zeta_after = _with(params0, names, kept)
    final_hz = frequencies(x)
    residuals = _residual_frame(table, groups, assigned, final_hz)
    missing = []
    top = int(assigned.max()) + 1 if rows.size else 0
    for g in range(len(keys)):
        have = set(assigned[(groups == g) & (assigned >= 0)])
        for m in range(top):
            if m not in have:
                kp = None if np.isnan(cfg_kp[g]) else float(cfg_kp[g])
                missing.append((float(np.degrees(cfg_theta[g])), kp, m + 1))
    verdict = _verdict(chi_square, dof, p_value, alpha, residuals)

    # diagnosis: the score test of every parameter not freed (cheap: one model evaluation
    # each); a significant one rejects the model even when the overall chi^2 test does not
    diagnosis: tuple[Diagnosis, ...] = ()
    best_refit: CalibrationResult | None = None
    score_p = None
    if diagnose is not False and sentences:
        notes.append("diagnosis: not run, some free parameters are not identified")
    elif diagnose is not False:
        params_fit, zeta_fit = _with(params0, names, values)
        zeta_fit = damping_ratio if zeta_fit is None else zeta_fit

        def model_rows(arm: ArmParameters, zeta: float | None) -> np.ndarray:
            counter[0] += 1
            hz = model_frequencies_hz(
                arm, cfg_theta, cfg_kp, n_modes=n_modes, model=model,
                damping_ratio=zeta_fit if zeta is None else zeta,
                elbow_stiffness=elbow_stiffness, closed_loop_modes=closed_loop_modes)
            return hz[groups[rows], assigned[rows]]

        if candidates is None:
            tried, zero = _candidates(params_fit, names, model, has_gain, elbow_stiffness)
            if zero:
                notes.append("diagnosis: " + _join([parameter_label(n) for n in zero])
                             + " not tried (zero in the model: no relative change)")
        else:
            tried = [n for n in dict.fromkeys(resolve_parameter(c) for c in candidates)
                     if n not in names]
        if progress is not None:
            progress(f"diagnosis: score test of {len(tried)} parameters not freed")
        diagnosis, n_scored, more = _score_candidates(tried, params_fit, zeta_fit, jac, r0,
                                                      sigma[rows], model_rows, diff_step)
        notes += more
        if diagnosis:
            # Bonferroni over the parameters scored: under a right model each drop of chi^2
            # is chi^2 with 1 dof
            score_best = diagnosis[0]
            best_drop = chi_square - score_best.chi_square_linear
            score_p = min(1.0, n_scored * float(stats.chi2.sf(best_drop, 1)))
    rejected = p_value < alpha or (score_p is not None and score_p < alpha)
    if diagnosis and (rejected or diagnose):
        def refit(name: str, value: float) -> CalibrationResult:
            first = dict(zip(names, values, strict=True))
            return calibrate(
                table, [*names, name], params0, model=model, start={**first, name: value},
                damping_ratio=damping_ratio, elbow_stiffness=elbow_stiffness,
                k_sigma=k_sigma, rel_window=rel_window, max_ratio=max_ratio, alpha=alpha,
                max_relative_sigma=max_relative_sigma, scale_covariance=scale_covariance,
                closed_loop_modes=closed_loop_modes, max_outer=max_outer,
                diff_step=diff_step, diagnose=False, progress=None)

        diagnosis, best_refit = _refit_best(diagnosis, refit, diagnose_refits, progress)

    # a rejected fit: the sigma_hz do not describe the misfit; widen by the fit's own
    # evidence, at least the Birge ratio
    widening = (max(1.0, math.sqrt(chi_square / dof)) if rejected and not scale_covariance
                else 1.0)
    cov = cov * widening**2
    z95 = 1.959963984540054
    ci95_unwidened = np.column_stack([estimate * np.exp(-z95 * sd_log),
                                      estimate * np.exp(z95 * sd_log)])
    sd_log = sd_log * widening
    std_error = np.where(nan_mask, np.nan, values * sd_log)
    ci95 = np.column_stack([estimate * np.exp(-z95 * sd_log), estimate * np.exp(z95 * sd_log)])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd_log, sd_log)
    corr[nan_mask, :] = np.nan
    corr[:, nan_mask] = np.nan
    cov[nan_mask, :] = np.nan
    cov[:, nan_mask] = np.nan

    interval_note = "statistical: linearised covariance of the weighted fit" + (
        ", scaled by chi^2/dof" if scale_covariance else "")
    if rejected:
        why = ("the chi-square test rejects the model" if p_value < alpha else
               f"freeing {score_best.parameter} would lower chi^2 by "
               f"{best_drop:.3g} (score test, p = "
               f"{score_p:.2g} over the {n_scored} parameters tried): the model lacks it")
        parts = []
        if widening > 1:
            parts.append(f"standard errors multiplied by the Birge ratio sqrt(chi^2/dof) = "
                         f"{widening:.3g}")
        elif scale_covariance:
            parts.append("standard errors already scaled by chi^2/dof")
        if best_refit is not None:
            k = len(names)
            ci95 = np.column_stack([np.fmin(ci95[:, 0], best_refit.ci95[:k, 0]),
                                    np.fmax(ci95[:, 1], best_refit.ci95[:k, 1])])
            parts.append(f"each 95 % interval extended to cover that of the refit with "
                         f"{best_refit.labels[-1]} free (chi^2 = {best_refit.chi_square:.4g} "
                         f"for {best_refit.dof} dof)")
        interval_note = f"widened, because {why}: " + "; ".join(parts or ["none"])
        if p_value >= alpha:
            verdict = (f"chi^2 = {chi_square:.4g} for {dof} degrees of freedom (p = "
                       f"{p_value:.3g}) passes the chi-square test, but {why}")
        if diagnosis:
            verdict += "; " + _diagnosis_sentence(diagnosis[0], chi_square, alpha)
        verdict += "; intervals widened (" + ", ".join(
            (["Birge ratio"] if widening > 1 else [])
            + ([f"the refit with {best_refit.labels[-1]} free"] if best_refit is not None
               else [])) + ")"
    return CalibrationResult(
        names=tuple(names), labels=labels, start=p_start, estimate=estimate,
        std_error=std_error, ci95=ci95, covariance_log=cov, correlation=corr,
        singular_values=s, singular_vectors=vt.T, identifiable=not sentences,
        identifiability=tuple(sentences), residuals=residuals, missing_modes=tuple(missing),
        chi_square=chi_square, dof=dof, p_value=p_value, alpha=alpha, verdict=verdict,
        params_start=params0, params=params_after, model=model,
        damping_ratio=damping_ratio if zeta_after is None else zeta_after,
        elbow_stiffness=float(elbow_stiffness), covariance_scaled=bool(scale_covariance),
        n_model_evaluations=counter[0], n_outer_iterations=outer, n_modes=n_modes,
        closed_loop_modes=closed_loop_modes, widened=bool(rejected), widening=widening,
        score_p_value=score_p,
        ci95_unwidened=ci95_unwidened, interval_note=interval_note, diagnosis=diagnosis,
        notes=tuple(notes), sigma_floor=float(sigma_floor))


def _residual_frame(table: pd.DataFrame, groups: np.ndarray, assigned: np.ndarray,
                    model_hz: np.ndarray) -> pd.DataFrame:
    out = table.copy()
    ok = assigned >= 0
    mhz = np.full(len(table), np.nan)
    mhz[ok] = model_hz[groups[ok], assigned[ok]]
    out["model_mode"] = pd.array(np.where(ok, assigned + 1, 0), dtype="Int64")
    out.loc[~ok, "model_mode"] = pd.NA
    out["model_hz"] = mhz
    out["residual_hz"] = out["frequency_hz"] - mhz
    out["residual_percent"] = 100.0 * out["residual_hz"] / mhz
    out["residual_sigma"] = out["residual_hz"] / out["sigma_hz"]
    out["status"] = np.where(ok, "fitted", "spurious")
    return out


def _verdict(chi_square: float, dof: int, p_value: float, alpha: float,
             residuals: pd.DataFrame) -> str:
    head = f"chi^2 = {chi_square:.4g} for {dof} degrees of freedom (p = {p_value:.3g})"
    fitted = residuals[residuals["status"] == "fitted"]
    if p_value >= alpha:
        return f"{head}: the model explains the data within their standard errors"
    worst = fitted.loc[fitted["residual_sigma"].abs().idxmax()]
    return (f"{head}: the model cannot explain the data (rejected at the {alpha:g} level; "
            f"chi^2/dof = {chi_square / max(dof, 1):.3g}); the largest residual is "
            f"{worst['residual_sigma']:+.3g} sigma ({worst['residual_percent']:+.3g} %) for "
            f"mode {int(worst['model_mode'])} at theta2 = {worst['theta2_deg']:g} deg: a feature "
            "the model lacks, or standard errors that are too small")


# ---------------------------------------------------------------------------------------------
# Sensitivities
# ---------------------------------------------------------------------------------------------

def sensitivity(params: ArmParameters, theta2: Sequence[float] | np.ndarray,
                names: Sequence[str], *, n_modes: int = 3, kp: float | None = None,
                model: str = "exact", elbow_stiffness: float = math.inf,
                step: float = 1e-4) -> np.ndarray:
    """Normalised sensitivities (p / f) df/dp of the modes, shape (n_angles, n_modes, n_names).

    Parameters
    ----------
    params : ArmParameters
    theta2 : array_like
        Elbow angles [rad].
    names : sequence of str
        Parameters (any name :func:`resolve_parameter` accepts); each must be > 0.
    n_modes : int
        Modes, from the lowest.
    kp : float, optional
        Shoulder gain [V/rad]; None for a clamped shoulder.
    model : {"exact", "closed_loop"}
        As in :func:`model_frequencies_hz`.
    elbow_stiffness : float
        Elbow stiffness [N m/rad].
    step : float
        Central-difference step in ln p (1e-4: truncation error ~1e-8, far above the solver's
        1e-12 bracket) [-].

    Notes
    -----
    d ln f / d ln p: a value of 0.5 means 1 % more p gives 0.5 % more f. With a clamped shoulder
    and locked elbow, the sensitivities to every stiffness sum to +1/2 and to every mass and
    inertia to -1/2 (dimensional analysis: f scales as sqrt(EI / m)).

    Returns
    -------
    numpy.ndarray
        d ln f / d ln p, shape (n_angles, n_modes, n_names) [-].

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import sensitivity

    Mode 1 of Table 2 follows EI1 (about 0.46) against the payload; mode 2 at 90 deg feels
    the payload as much as EI2:

    >>> s = sensitivity(default_parameters(), np.radians([0.0, 90.0]), ["EI1", "tip_mass2"],
    ...                 n_modes=2)
    >>> s.shape
    (2, 2, 2)
    >>> s[:, 0, :].round(2)  # mode 1 at 0 and 90 deg: EI1, tip_mass2
    array([[ 0.46, -0.32],
           [ 0.46, -0.29]])
    >>> s[1, 1, :].round(2)  # mode 2 at 90 deg
    array([ 0.23, -0.26])
    """
    theta2 = np.atleast_1d(np.asarray(theta2, float))
    canon = [resolve_parameter(n) for n in names]
    gains = None if kp is None else np.full(theta2.shape, float(kp))
    out = np.empty((theta2.size, n_modes, len(canon)))
    for j, name in enumerate(canon):
        value = 0.0 if name == DAMPING else _get(params, name)
        if not value > 0:
            raise ParameterError(f"sensitivity: {parameter_label(name)} = {value!r} must be > 0")
        sides = []
        for sign in (1.0, -1.0):
            arm, zeta = _with(params, [name], [value * math.exp(sign * step)])
            sides.append(model_frequencies_hz(arm, theta2, gains, n_modes=n_modes, model=model,
                                              damping_ratio=zeta or 0.0,
                                              elbow_stiffness=elbow_stiffness))
        out[:, :, j] = (np.log(sides[0]) - np.log(sides[1])) / (2 * step)
    return out


#: Parameters of the sensitivity figure.
SENSITIVITY_NAMES = ("EI1", "EI2", "beam_mass1", "beam_mass2", "tip_mass1", "tip_inertia1",
                     "tip_mass2", "tip_inertia2", "tip_offset1", "hub_offset2")


def _readable_log_ticks(ax: Axes) -> None:
    """Major ticks 1, 2, 5 per decade written as plain numbers (0.2, 0.5, 1, 2) on a log
    frequency axis, no minor labels: a calibration's modes span one or two decades, where
    the default labels are a few powers of ten or crowded minor labels."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    lo, hi = ax.get_ylim()
    decades = range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
    ticks = [k * 10.0**d for d in decades for k in (1, 2, 5) if lo <= k * 10.0**d <= hi]
    if len(ticks) >= 2:
        ax.yaxis.set_major_locator(FixedLocator(ticks))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())

def plot_sensitivity(params: ArmParameters, *, names: Sequence[str] = SENSITIVITY_NAMES,
                     n_modes: int = 3, n_angles: int = 31, fig: Figure | None = None
                     ) -> Figure:
    """One panel per mode: (p/f) df/dp against the elbow angle (0-90 deg), clamped shoulder.

    Parameters
    ----------
    params : ArmParameters
    names : sequence of str
        Parameters to show.
    n_modes : int
        Modes (panels).
    n_angles : int
        Angles from 0 to 90 deg.
    fig : matplotlib.figure.Figure, optional
        Figure to draw on; default a new one on an Agg canvas.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import plot_sensitivity
    >>> fig = plot_sensitivity(default_parameters(), names=["EI1", "EI2", "tip_mass2"],
    ...                        n_modes=2, n_angles=4)
    >>> [ax.get_title() for ax in fig.axes]
    ['mode 1', 'mode 2']
    >>> [line.get_label() for line in fig.axes[0].get_lines()][:3]
    ['EI1', 'EI2', 'tip_mass2']
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if fig is None:
        fig = Figure(figsize=(11.0, 3.8), layout="constrained")
        FigureCanvasAgg(fig)
    deg = np.linspace(0.0, 90.0, n_angles)
    values = sensitivity(params, np.radians(deg), names, n_modes=n_modes)
    axes = fig.subplots(1, n_modes, sharey=True)
    styles = ["-", "--", ":", "-."]
    for m, ax in enumerate(np.atleast_1d(axes)):
        for j, name in enumerate(names):
            ax.plot(deg, values[:, m, j], ls=styles[j // 10 % 4], color=f"C{j % 10}",
                    label=parameter_label(resolve_parameter(name)))
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_title(f"mode {m + 1}")
        ax.set_xlabel("elbow angle θ2 [deg]")
    np.atleast_1d(axes)[0].set_ylabel("(p / f) df/dp [-]")
    np.atleast_1d(axes)[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return fig


def save_sensitivity_figure(path: str | Path, params: ArmParameters | None = None, *,
                            dpi: int = 120) -> Path:
    """Write :func:`plot_sensitivity` of ``params`` (default Table 2) as a PNG, atomically.

    Parameters
    ----------
    path : str or Path
        Output PNG (docs/figures/sensitivity.png in the docs).
    params : ArmParameters, optional
        Default Table 2.
    dpi : int
        Resolution [dots per inch].

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.calibrate import save_sensitivity_figure
    >>> tmp = tempfile.TemporaryDirectory()
    >>> png = save_sensitivity_figure(Path(tmp.name) / "sensitivity.png", dpi=40)
    >>> png.name, png.read_bytes()[:4]
    ('sensitivity.png', b'\x89PNG')
    >>> tmp.cleanup()
    """
    from flexarm.parameters import default_parameters
    from flexarm.tools import atomic_path

    fig = plot_sensitivity(params or default_parameters())
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return path
