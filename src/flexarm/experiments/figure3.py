"""Figure 3: eigenfrequencies against elbow angle, exact and identified (section 4).

The exact (clamped-shoulder, locked-elbow) eigenfrequencies of modes 1-3 on a fine grid of
elbow angles, the closed-loop poles of the servo-in-the-loop model, and the frequencies
identified by the virtual experiment at the tested angles: simulate -> log file -> read ->
H1 -> peaks and modal fit, at the paper's two resolutions, exactly the path a real log takes.
With user logs, their identified frequencies are overlaid (elbow angle from each header) and
compared with the closed-loop model of the K_P and model size the header states (the study's
own where it states none). The user logs are read and checked before anything is simulated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from flexarm import paper
from flexarm.compare import match_modes, model_frequencies
from flexarm.errors import IdentificationError, LogFormatError
from flexarm.experiments import (
    TESTED_DEG,
    Progress,
    new_figure,
    quiet,
    save_figure,
    write_csv,
)
from flexarm.identify import Identification, identify_log
from flexarm.identify.records import Log, read_log
from flexarm.modes import eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.simulate import simulate_experiment
from flexarm.tools import LOG_SUFFIXES  # re-exported: the endings taken as logs in a folder

__all__ = ["FULL", "LOG_SUFFIXES", "QUICK", "Figure3Result", "Figure3Settings", "UserLog",
           "read_user_logs", "run"]



@dataclass(frozen=True)
class Figure3Settings:
    """Settings of the Figure 3 study.

    Attributes
    ----------
    fine_step_deg : float
        Step of the exact sweep over 0-90 deg [deg].
    tested_deg : tuple of float
        Elbow angles of the virtual experiment [deg].
    resolutions_hz : tuple of float
        Requested H1 resolutions [Hz] (the paper's two, :data:`flexarm.paper.RESOLUTIONS_HZ`).
    kp : float
        Shoulder servo gain [V/rad] (the Appendix's, :data:`flexarm.paper.SHOULDER_KP_V_PER_RAD`).
    duration_s, sample_rate_hz : float
        Record length [s] and logging rate [Hz] of each virtual log.
    seed : int
        Base seed; the log at angle index i uses ``seed + i``.
    n_model_modes : int
        Free-hub system modes in the simulated model (rigid mode included).
    n_modes : int
        Modes plotted and identified.
    band_hz : tuple of float, optional
        Band searched for the resonances [Hz]; None (default) reads the first ``n_modes``
        resonances of the identifier's default band, as the paper read the first three.
    """

    fine_step_deg: float = 0.5
    tested_deg: tuple[float, ...] = TESTED_DEG
    resolutions_hz: tuple[float, ...] = paper.RESOLUTIONS_HZ
    kp: float = paper.SHOULDER_KP_V_PER_RAD
    duration_s: float = 600.0
    sample_rate_hz: float = 100.0
    seed: int = 1999
    n_model_modes: int = 8
    n_modes: int = 3
    band_hz: tuple[float, float] | None = None


FULL = Figure3Settings()
QUICK = Figure3Settings(fine_step_deg=5.0, tested_deg=(0.0, 90.0), duration_s=300.0)


@dataclass(frozen=True)
class Figure3Result:
    """Numbers of the Figure 3 study (frequencies in Hz, angles in degrees)."""

    settings: Figure3Settings
    fine_deg: np.ndarray
    exact_hz: np.ndarray  # (n_fine, n_modes), clamped shoulder
    loop_deg: np.ndarray
    loop_hz: np.ndarray  # (n_loop, n_modes) closed-loop natural frequencies
    identified: list[dict] = field(default_factory=list)  # one row per angle/res/mode
    user_logs: list[dict] = field(default_factory=list)
    log_paths: list[Path] = field(default_factory=list)


@dataclass(frozen=True)
class UserLog:
    """A user log read and checked before the study runs.

    Attributes
    ----------
    path : Path
        The file.
    log : Log
        What :func:`flexarm.identify.records.read_log` read.
    kp : float
        Shoulder gain K_P of the closed-loop comparison [V/rad]: the header's
        ``kp_v_per_rad``, or the study's when the header has none.
    n_model_modes : int
        Free-hub modes of that model: the header's ``n_modes``, or the study's.
    model_source : str
        ``"log header"`` or ``"study settings"``.
    """

    path: Path
    log: Log
    kp: float
    n_model_modes: int
    model_source: str


def _header_number(log: Log, key: str, kind: type) -> float | int | None:
    value = log.metadata.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if not (math.isfinite(value) and value > 0) or (kind is int and value != int(value)):
        return None
    return kind(value)


def read_user_logs(logs_dir: str | Path, settings: Figure3Settings) -> list[UserLog]:
    """Read and check every log of ``logs_dir`` (``*.csv``, ``*.tsv``, ``*.txt``, not hidden).

    Raises :class:`~flexarm.errors.LogFormatError` (one line naming the folder or file) for a
    folder that is missing, unreadable or holds no log, and for a log that cannot be read or
    has no ``elbow_angle_deg`` in its header; nothing is simulated or written before.

    Parameters
    ----------
    logs_dir : str or Path
        The folder.
    settings : Figure3Settings
        The study's settings (K_P and model size where a header states none).
    """
    from flexarm.tools import log_files, os_error_message

    folder = Path(logs_dir)
    if not folder.is_dir():
        raise LogFormatError(f"{folder}: not a folder (expected a folder of logs)")
    logs = []
    for path in log_files(folder):
        try:
            log = read_log(path)
        except LogFormatError:
            raise
        except OSError as exc:
            raise LogFormatError(f"{path}: cannot read: {os_error_message(exc)}") from None
        if log.theta2_deg is None:
            raise LogFormatError(f"{path}: no elbow_angle_deg in the header; "
                                 "the overlay needs each log's elbow angle")
        kp = _header_number(log, "kp_v_per_rad", float)
        n_model = _header_number(log, "n_modes", int)
        from_header = kp is not None
        logs.append(UserLog(path, log, settings.kp if kp is None else kp,
                            settings.n_model_modes if n_model is None else n_model,
                            "log header" if from_header else "study settings"))
    return logs


def _closed_loop_modes(params: ArmParameters, theta2: float,
                       settings: Figure3Settings) -> np.ndarray:
    """Closed-loop natural frequencies of modes 1..n, matched to the clamped modes [Hz]
    (NaN where none matches); the model is the one the virtual logs are simulated with."""
    model = model_frequencies(params, theta2, settings.kp, n_modes=settings.n_modes,
                              n_model_modes=settings.n_model_modes)
    which = match_modes(model.closed_loop_hz, model.clamped_hz)
    return np.array([np.nan if i is None else model.closed_loop_hz[i] for i in which])


def _identify(log, resolution_hz: float, settings: Figure3Settings,
              progress: Progress) -> Identification | None:
    """identify_log with the study's settings; None (and a progress note) if it finds none."""
    try:
        return identify_log(log, resolution_hz=resolution_hz, n_peaks=settings.n_modes,
                            band=settings.band_hz)
    except IdentificationError as exc:
        progress(f"figure 3: {log.source}: nothing identified at {resolution_hz} Hz: {exc}")
        return None


def _rows(ident: Identification | None, requested_hz: float, theta2_deg: float,
          exact: np.ndarray, loop: np.ndarray | None, source: str) -> list[dict]:
    """Identified peaks and fits matched to the model's modes (nearest in ratio); a mode
    with nothing identified keeps its row with empty values."""
    peaks = np.array([] if ident is None else [p.frequency_hz for p in ident.peaks])
    fits = [] if ident is None else ident.fits
    resolution = None if ident is None else ident.estimate.resolution_hz
    peak_of = match_modes(peaks, exact)
    fit_of = match_modes(np.array([f.frequency_hz for f in fits]), exact)
    rows = []
    for j, ref in enumerate(exact):
        fit = None if fit_of[j] is None else fits[fit_of[j]]
        rows.append({
            "source": source, "theta2_deg": theta2_deg,
            "requested_resolution_hz": requested_hz, "resolution_hz": resolution,
            "mode": j + 1, "exact_clamped_hz": float(ref),
            "closed_loop_hz": (None if loop is None or not np.isfinite(loop[j])
                               else float(loop[j])),
            "peak_hz": None if peak_of[j] is None else float(peaks[peak_of[j]]),
            "fit_hz": None if fit is None else fit.frequency_hz,
            "fit_ci95_lo_hz": None if fit is None else fit.ci95_hz[0],
            "fit_ci95_hi_hz": None if fit is None else fit.ci95_hz[1],
            "fit_damping_ratio": None if fit is None else fit.damping_ratio,
        })
    return rows


def run(params: ArmParameters, settings: Figure3Settings, out_dir: Path, *,
        logs_dir: Path | None = None, user_logs: list[UserLog] | None = None,
        progress: Progress = quiet) -> Figure3Result:
    """Run the study and write ``figure3*.csv``, ``figure3.png`` and ``logs/*.csv``.

    Parameters
    ----------
    params : ArmParameters
    settings : Figure3Settings
    out_dir : Path
        Output folder.
    logs_dir : Path, optional
        Folder of user logs, read and checked (:func:`read_user_logs`) before simulating.
    user_logs : list of UserLog, optional
        User logs already read by :func:`read_user_logs` (instead of ``logs_dir``).
    progress : callable
        Receives one line per step.
    """
    out_dir = Path(out_dir)
    if logs_dir is not None and user_logs is None:
        user_logs = read_user_logs(logs_dir, settings)
    fine = np.arange(0.0, 90.0 + 1e-9, settings.fine_step_deg)
    # each angle solved once: the exact sweep covers the fine grid and the tested angles off
    # it, the closed loop the plotted grid and the tested angles off it
    tested = [float(t) for t in settings.tested_deg]
    swept = np.concatenate([fine, [t for t in tested if not np.isin(t, fine)]])
    swept_hz = eigenfrequencies(params, np.radians(swept), settings.n_modes).frequency_hz
    exact_at = {float(t): f for t, f in zip(swept, swept_hz)}
    progress(f"figure 3: exact sweep over {swept.size} elbow angles done")
    loop_deg = np.arange(0.0, 91.0, 5.0 if settings.fine_step_deg <= 5 else 15.0)
    loop_at = {t: _closed_loop_modes(params, math.radians(t), settings)
               for t in dict.fromkeys([*map(float, loop_deg), *tested])}
    result = Figure3Result(settings, fine, swept_hz[:fine.size], loop_deg,
                           np.array([loop_at[float(t)] for t in loop_deg]))
    for i, deg in enumerate(tested):
        th, ex, cl = math.radians(deg), exact_at[deg], loop_at[deg]
        experiment = simulate_experiment(params, th, kp=settings.kp,
                                         duration_s=settings.duration_s,
                                         sample_rate_hz=settings.sample_rate_hz,
                                         seed=settings.seed + i,
                                         n_modes=settings.n_model_modes)
        path = experiment.to_log(out_dir / "logs" / f"virtual_theta{deg:04.1f}.csv")
        result.log_paths.append(path)
        log = read_log(path)
        for res in settings.resolutions_hz:
            ident = _identify(log, res, settings, progress)
            result.identified.extend(_rows(ident, res, deg, ex, cl, path.name))
        progress(f"figure 3: virtual experiment at {deg:g} deg identified "
                 f"({i + 1}/{len(settings.tested_deg)})")
    for user in user_logs or ():
        result.user_logs.extend(_user_log_rows(params, settings, user, progress))
    _write(result, out_dir)
    return result


def _user_log_rows(params: ArmParameters, settings: Figure3Settings, user: UserLog,
                   progress: Progress) -> list[dict]:
    """Rows of one user log, compared with the closed loop of its own K_P and model size."""
    th = math.radians(user.log.theta2_deg)
    ex = eigenfrequencies(params, th, settings.n_modes).frequency_hz[0]
    cl = _closed_loop_modes(params, th, replace(settings, kp=user.kp,
                                                n_model_modes=user.n_model_modes))
    rows = []
    for res in settings.resolutions_hz:
        ident = _identify(user.log, res, settings, progress)
        for row in _rows(ident, res, user.log.theta2_deg, ex, cl, user.path.name):
            rows.append({**row, "closed_loop_kp_v_per_rad": user.kp,
                         "closed_loop_model_modes": user.n_model_modes,
                         "closed_loop_from": user.model_source})
    progress(f"figure 3: user log {user.path.name} identified")
    return rows


_COLUMNS = ("source", "theta2_deg", "requested_resolution_hz", "resolution_hz", "mode",
            "exact_clamped_hz", "closed_loop_hz", "peak_hz", "fit_hz", "fit_ci95_lo_hz",
            "fit_ci95_hi_hz", "fit_damping_ratio")
_USER_COLUMNS = (*_COLUMNS, "closed_loop_kp_v_per_rad", "closed_loop_model_modes",
                 "closed_loop_from")


def _write(result: Figure3Result, out_dir: Path) -> None:
    n = result.settings.n_modes
    write_csv(out_dir / "figure3_exact.csv",
              ["theta2_deg", *[f"f{i + 1}_clamped_hz" for i in range(n)]],
              [[float(t), *map(float, f)] for t, f in zip(result.fine_deg, result.exact_hz)])
    write_csv(out_dir / "figure3_closed_loop.csv",
              ["theta2_deg", *[f"f{i + 1}_closed_loop_hz" for i in range(n)]],
              [[float(t), *map(float, f)] for t, f in zip(result.loop_deg, result.loop_hz)])
    write_csv(out_dir / "figure3_identified.csv", _COLUMNS,
              [[r[c] for c in _COLUMNS] for r in result.identified])
    if result.user_logs:
        write_csv(out_dir / "figure3_user_logs.csv", _USER_COLUMNS,
                  [[r[c] for c in _USER_COLUMNS] for r in result.user_logs])
    save_figure(plot(result), out_dir / "figure3.png")


# Markers of the user logs, one per requested resolution (filled: peak; open: fit).
_USER_MARKERS = (("s", "C5"), ("D", "C6"), ("v", "C7"), ("^", "C8"))


def plot(result: Figure3Result):
    """Three panels (mode 3 on top), exact lines, closed-loop dashes, identified markers."""
    n = result.settings.n_modes
    fig = new_figure(figsize=(7.5, 2.6 * n))
    axes = fig.subplots(n, 1, sharex=True)
    markers = {0: ("*", "C1"), 1: ("+", "C3")}
    for k, ax in enumerate(axes):
        mode = n - k
        ax.plot(result.fine_deg, result.exact_hz[:, mode - 1], color="C0", lw=1.8,
                label="exact, clamped shoulder")
        ax.plot(result.loop_deg, result.loop_hz[:, mode - 1], color="C2", lw=1, ls="--",
                label=f"closed-loop poles (K_P = {result.settings.kp:g} V/rad)")
        for r_i, res in enumerate(result.settings.resolutions_hz):
            rows = [r for r in result.identified if r["mode"] == mode and
                    r["requested_resolution_hz"] == res and r["peak_hz"] is not None]
            if not rows:
                continue
            marker, colour = markers.get(r_i, ("x", "C4"))
            offset = (r_i - 0.5) * 1.2  # side by side so both error bars show
            ax.errorbar([r["theta2_deg"] + offset for r in rows], [r["peak_hz"] for r in rows],
                        yerr=[r["resolution_hz"] for r in rows], fmt=marker, color=colour,
                        ms=9, capsize=3, label=f"virtual experiment, peak (Δf = {res} Hz)")
        fit_rows = [r for r in result.identified if r["mode"] == mode and r["fit_hz"] is not None
                    and r["requested_resolution_hz"] == result.settings.resolutions_hz[0]]
        if fit_rows:
            ax.plot([r["theta2_deg"] for r in fit_rows], [r["fit_hz"] for r in fit_rows], "o",
                    mfc="none", color="k", ms=6, label="modal fit (sub-bin)")
        for r_i, res in enumerate(result.settings.resolutions_hz):
            mine = [r for r in result.user_logs if r["mode"] == mode
                    and r["requested_resolution_hz"] == res]
            marker, colour = _USER_MARKERS[r_i % len(_USER_MARKERS)]
            peaks = [r for r in mine if r["peak_hz"] is not None]
            offset = (r_i - 0.5) * 1.2
            if peaks:
                ax.errorbar([r["theta2_deg"] + offset for r in peaks],
                            [r["peak_hz"] for r in peaks],
                            yerr=[r["resolution_hz"] for r in peaks], fmt=marker,
                            color=colour, ms=6, capsize=3,
                            label=f"your logs, peak (Δf = {res} Hz)")
            fits = [r for r in mine if r["fit_hz"] is not None]
            if fits:
                ax.plot([r["theta2_deg"] + offset for r in fits], [r["fit_hz"] for r in fits],
                        marker, mfc="none", mec="k", ms=9, ls="none",
                        label=f"your logs, modal fit (Δf = {res} Hz)")
        ax.set_ylabel(f"mode {mode}: f [Hz]")
        ax.grid(alpha=0.3)
    legend: dict[str, object] = {}  # every entry once, whichever panel has it
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncol=2, fontsize=8)
    axes[-1].set_xlabel("elbow angle θ2 [deg]")
    axes[-1].set_xlim(-4, 94)
    fig.suptitle("Configuration-dependent eigenfrequencies (Table 2 arm, locked elbow)")
    return fig
