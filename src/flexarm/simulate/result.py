"""The result of a virtual experiment: a simulated record, in memory or written to a log."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from flexarm._lazy import lazy_module
from flexarm.errors import ParameterError
from flexarm.identify.records import TWO_INPUT_COLUMNS

if TYPE_CHECKING:
    import control
    from matplotlib.axes import Axes

    from flexarm.identify.records import Log

pd = lazy_module("pandas")

__all__ = ["Experiment"]


@dataclass(frozen=True, eq=False)
class Experiment:
    """A simulated record and how it was made: held in memory, or streamed to a log file.

    :func:`flexarm.simulate.simulate_experiment` returns one whatever its ``out``: without
    ``out`` the samples are in :attr:`data` and :attr:`path` is None; with ``out`` they were
    written to :attr:`path` as they were made (bounded memory) and :attr:`data` is None. The
    methods work on both (a written record is read back from its file).

    Attributes
    ----------
    data : pandas.DataFrame or None
        Columns ``time_s`` [s], ``voltage_v`` (injected voltage v_n, or v1, as logged) [V],
        ``tip_accel_m_s2`` (payload absolute acceleration as logged) [m/s^2]; with ``kp2``
        also ``voltage2_v`` (the elbow servo's excitation v2 as logged) [V]; then any
        further accelerometers and recorded signals. None for a record written to
        :attr:`path`.
    metadata : dict
        The header of the log (elbow_angle_deg, sample_rate_hz, kp_v_per_rad, seed, ...).
    system : control.StateSpace
        The continuous (or servo-rate) closed loop that was simulated.
    path : Path or None
        The log file the record was written to; None for one held in memory.
    n_samples : int
        Rows of the record (default: those of :attr:`data`).
    """

    data: pd.DataFrame | None
    metadata: dict[str, Any] = field(default_factory=dict)
    system: control.StateSpace | None = None
    path: Path | None = None
    n_samples: int | None = None

    def __post_init__(self) -> None:
        if self.data is None and self.path is None:
            raise ParameterError("Experiment: give its data or the path of its log")
        if self.n_samples is None:
            if self.data is None:
                raise ParameterError("Experiment: a record written to a path needs n_samples")
            object.__setattr__(self, "n_samples", len(self.data))

    @property
    def sample_rate_hz(self) -> float:
        """The logging rate of the header [Hz]."""
        return float(self.metadata["sample_rate_hz"])

    @property
    def duration_s(self) -> float:
        """Record length n_samples / sample rate [s]."""
        return self.n_samples / self.sample_rate_hz

    def to_dataframe(self) -> pd.DataFrame:
        """The record as a table, one row per logged sample (a copy of :attr:`data`, or the
        log read back from :attr:`path`).

        A written log is read whole into memory (float64); for one too long for that, read
        it in pieces with ``pandas.read_csv(..., chunksize=...)``. The file is not recorded
        as an input (unlike :func:`flexarm.identify.records.read_log`).

        Returns
        -------
        pandas.DataFrame
            Columns ``time_s`` [s], ``voltage_v`` [V], ``tip_accel_m_s2`` [m/s^2]; its
            ``attrs`` hold ``sample_rate_hz`` [Hz] and the header's ``metadata``, as
            :meth:`flexarm.identify.records.Log.to_dataframe` gives them for the log read back.

        Examples
        --------
        >>> import math, tempfile
        >>> from pathlib import Path
        >>> from flexarm import default_parameters, simulate_experiment
        >>> params, theta2 = default_parameters(), math.radians(30)
        >>> experiment = simulate_experiment(params, theta2, duration_s=20.0, seed=1, n_modes=3)
        >>> table = experiment.to_dataframe()
        >>> table.shape, list(table.columns)
        ((2000, 3), ['time_s', 'voltage_v', 'tip_accel_m_s2'])
        >>> table.attrs["sample_rate_hz"], table.attrs["metadata"]["kp_v_per_rad"]
        (100.0, 8.7)

        Streamed to a file, the same numbers read back:

        >>> tmp = tempfile.TemporaryDirectory()
        >>> written = simulate_experiment(params, theta2, duration_s=20.0, seed=1, n_modes=3,
        ...                               out=Path(tmp.name) / "log.csv")
        >>> written.data is None, written.n_samples
        (True, 2000)
        >>> bool(written.to_dataframe().equals(table))
        True
        >>> tmp.cleanup()
        """
        if self.data is not None:
            frame = self.data.copy()
        else:
            frame = pd.read_csv(self.path, comment="#", dtype=float, engine="c")
        frame.attrs = {"sample_rate_hz": self.sample_rate_hz, "metadata": dict(self.metadata)}
        return frame

    def as_log(self) -> Log:
        """The record as a :class:`flexarm.identify.records.Log` in memory, as
        :func:`flexarm.identify.records.read_log`
        gives it for the file :meth:`to_log` writes: the step from a simulation to
        :func:`flexarm.identify.identify_log` without a file.

        Returns
        -------
        flexarm.identify.records.Log
            Its ``data`` a copy of :attr:`data`, its ``metadata`` the header's.

        Examples
        --------
        >>> from flexarm import default_parameters, simulate_experiment
        >>> log = simulate_experiment(default_parameters(), 0.0, duration_s=20.0, n_modes=3,
        ...                           theta2_deg=0.0).as_log()
        >>> log.sample_rate_hz, log.theta2_deg, log.n_samples
        (100.0, 0.0, 2000)
        """
        from flexarm.identify.records import Log

        rate, frame = self.sample_rate_hz, self.to_dataframe()
        frame.attrs = {}
        return Log(frame, rate, metadata=dict(self.metadata),
                   sample_rate_note=f"sample rate {rate:g} Hz from the simulation's header",
                   input2_name="voltage2_v" if "voltage2_v" in frame.columns else None)

    def to_log(self, path: str | Path) -> Path:
        """Write the CSV log of ``docs/log-format.md`` with the metadata header, atomically."""
        from flexarm.identify.records import write_log

        data = self.to_dataframe()
        second = data.get("voltage2_v")
        extra = {name: data[name].to_numpy() for name in data.columns
                 if name not in TWO_INPUT_COLUMNS}
        return write_log(path, data["time_s"].to_numpy(), data["voltage_v"].to_numpy(),
                         data["tip_accel_m_s2"].to_numpy(), self.metadata,
                         voltage2_v=None if second is None else second.to_numpy(),
                         extra=extra or None)

    def plot(self, ax: Axes | None = None) -> Axes:
        """The time series: the tip acceleration in the lower half of the axes (left scale),
        the injected voltage (both, with two inputs) in the upper half (right scale).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a second scale is added with ``ax.twinx()``); None: on a new
            :class:`matplotlib.figure.Figure` (never pyplot's current figure).

        Returns
        -------
        matplotlib.axes.Axes
            The axes of the acceleration (the voltage's scale is its twin).

        Examples
        --------
        >>> from flexarm import default_parameters, simulate_experiment
        >>> ax = simulate_experiment(default_parameters(), 0.5, duration_s=5.0, n_modes=2).plot()
        >>> ax.get_xlabel(), len(ax.figure.axes)
        ('time [s]', 2)
        """
        import numpy as np
        from matplotlib.figure import Figure

        frame = self.to_dataframe()
        if ax is None:
            ax = Figure(figsize=(7.5, 3.6), layout="constrained").subplots()
        time = frame["time_s"].to_numpy()
        accel = frame["tip_accel_m_s2"].to_numpy()
        ax.plot(time, accel, color="C0", lw=0.5)
        _half(ax, float(np.max(np.abs(accel), initial=0.0)), lower=True)
        ax.set_ylabel("tip acceleration [m/s²]", color="C0")
        ax.set_xlabel("time [s]")
        volts = ax.twinx()
        inputs = [name for name in ("voltage_v", "voltage2_v") if name in frame.columns]
        peak = 0.0
        for name, colour in zip(inputs, ("C1", "C2"), strict=False):
            values = frame[name].to_numpy()
            volts.plot(time, values, color=colour, lw=0.5, label=name)
            peak = max(peak, float(np.max(np.abs(values), initial=0.0)))
        _half(volts, peak, lower=False)
        volts.set_ylabel("voltage [V]", color="C1")
        if len(inputs) > 1:
            volts.legend(loc="upper right", fontsize=7)
        if time.size > 1:
            ax.set_xlim(time[0], time[-1])
        meta = self.metadata
        ax.set_title(f"simulated record: θ2 = {meta.get('elbow_angle_deg', '?')}°, "
                     f"{self.sample_rate_hz:g} Hz, seed {meta.get('seed', '?')}", fontsize=9)
        return ax


def _half(ax: Axes, peak: float, *, lower: bool) -> None:
    """Limits that put the data (within +-``peak``) in the lower or upper half of ``ax``,
    with ticks only beside it."""
    peak = peak if peak > 0 else 1.0
    ax.set_ylim((-1.1 * peak, 3.3 * peak) if lower else (-3.3 * peak, 1.1 * peak))
    ticks = [t for t in ax.get_yticks() if abs(t) <= 1.1 * peak]
    ax.set_yticks(ticks)
    ax.set_ylim((-1.1 * peak, 3.3 * peak) if lower else (-3.3 * peak, 1.1 * peak))
