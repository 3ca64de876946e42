"""The record of a measurement, :class:`Log`, and its schema: the columns a log has, in their
units, and the bounds of what the numerics downstream can take.

A log holds the time [s], one input (the servo voltage [V], or an impact hammer's force [N]),
the tip acceleration [m/s²] and, for a two-input experiment, the elbow servo's voltage [V];
further response channels and recorded signals beside them. ``docs/log-format.md``
describes the file format.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import LogFormatError

pd = lazy_module("pandas")  # imported on first use: start-up time

__all__ = ["COLUMNS", "EXCITE", "FORCE_COLUMNS", "INPUTS", "MAX_ABS_VALUE", "MAX_COLUMNS",
           "MIN_SIGNAL_PEAK", "SAMPLE_RATE_BOUNDS_HZ", "SCHEMA_COLUMNS", "SIGNAL_COLUMNS",
           "TWO_INPUT_COLUMNS", "Log"]

#: The canonical column names, in file order: time [s], servo voltage [V], tip acceleration
#: [m/s²].
COLUMNS = ("time_s", "voltage_v", "tip_accel_m_s2")
#: What the input column of a log may be, by its name: the quantity and its SI unit. A servo's
#: (or a shaker amplifier's) voltage, or the force of an impact hammer.
INPUTS = {"voltage_v": ("voltage", "V"), "force_n": ("force", "N")}
#: The columns of an impact (hammer) record: the hammer's force [N] in place of the voltage.
FORCE_COLUMNS = ("time_s", "force_n", "tip_accel_m_s2")
#: The columns of a log with two excitation inputs: the canonical three, then the elbow
#: servo's excitation voltage v2 [V] (last, so that a reader of the first three is unchanged).
TWO_INPUT_COLUMNS = (*COLUMNS, "voltage2_v")
#: Columns a simulated log may carry besides the response channels: the encoders' angles
#: [rad] and the armature currents [A]. A log's ``signals`` header line names those it has;
#: the reader leaves them out as ``ignore_columns`` would (identification uses none of them).
SIGNAL_COLUMNS = ("hub_angle_rad", "elbow_angle_rad", "motor_current_a", "motor2_current_a")
#: Every column name of the schema: what a column mapping may name.
SCHEMA_COLUMNS = (*TWO_INPUT_COLUMNS, "force_n")


# Bounds on what downstream numerics can take. A record of 1e10 samples whose values reach
# 1e100 gives segment sums up to 1e110, squared 1e220, and divided by a sample rate down to
# 1e-9 Hz 1e229: still far below the float64 maximum 1.8e308. A channel whose largest value
# is 1e-100 squares to 1e-200, far above the smallest normal float 2.2e-308 (below it,
# spectra lose their precision and intervals become [-inf, inf]). No sensor gives either.
#: Largest accepted magnitude of any value in SI units.
MAX_ABS_VALUE = 1e100
#: Smallest accepted largest-magnitude of a signal channel (that is not all zero) in SI units.
MIN_SIGNAL_PEAK = 1e-100
#: Accepted sample rates [Hz]: 1 GHz is beyond any accelerometer DAQ (they stop near 100
#: kHz), and the identification's segment lengths (sample_rate_hz / resolution) must stay
#: countable; 1e-9 Hz is one sample in 30 years.
SAMPLE_RATE_BOUNDS_HZ = (1e-9, 1e9)
#: Widest header accepted: the reader uses three columns and each other one must be named in
#: ``ignore_columns``; a wider header is not a log (and is refused before any per-column work).
MAX_COLUMNS = 1024
#: Values of the ``excite`` header: which servo inputs the simulator's noise drove.
EXCITE = ("shoulder", "elbow", "both")


@dataclass(frozen=True, eq=False)
class Log:
    """A uniformly sampled record, as :func:`~flexarm.identify.records.read_log` and the other
    readers give it.

    Attributes
    ----------
    data : pandas.DataFrame
        Columns ``time_s`` [s], the input (``voltage_v`` [V], or ``force_n`` [N] for a
        hammer's force; see :attr:`input_column`) and ``tip_accel_m_s2`` [m/s²], float64;
        then ``voltage2_v`` [V] (the elbow servo's excitation of a two-input log) when the
        file has that column.
    sample_rate_hz : float
        Sample rate [Hz]: (n - 1) / (last time - first time), or the stated rate when there is
        no time column.
    metadata : dict
        The ``# key: value`` header lines; values parsed to int or float where possible.
    source : Path or None
        The file read.
    jitter : float
        Maximum relative deviation of the time step from its median [-] (0 when the time was
        built from the sample rate).
    input_name, output_name : str
        The file's names of the input and output columns.
    accel_unit : str
        The acceleration unit of the file (``"m/s^2"`` or ``"g"``); ``data`` is in m/s².
    time_source : str
        ``"column"`` or ``"sample_rate"``.
    comments : tuple of str
        Comment lines that are not ``key: value`` metadata.
    notes : tuple of str
        Every assumption the reader made, one sentence each: a unit assumed because neither
        the column name nor the header states one, a unit read from a column name, a sample
        rate inferred from the time column and stated nowhere else. Empty for a log whose
        names and header state everything (as the simulator writes them).
    time_unit : str
        Unit of the file's time column (``"s"``, ``"ms"`` or ``"us"``); ``data`` is in s.
    sample_rate_note : str
        Where the sample rate comes from, as a sentence, e.g. ``"sample rate 0.1 Hz inferred
        from column 'time' read as seconds (...; if it is in ms use --time-unit ms)"``; for
        messages that concern the rate.
    ignored_columns : tuple of str
        The file's columns left out (``ignore_columns``).
    input2_name : str or None
        The file's name of the second input column (``voltage2_v``), None when it has none.
    channels : dict of str to ndarray
        Response channels read as the file has them (``channels`` of :func:`read_log`, or
        the header's ``outputs`` line), by column name, no unit applied; empty otherwise.
        When the file has no acceleration column of its own, ``tip_accel_m_s2`` is the first
        of them, as it is.
    channel_units : dict of str to str or None
        The unit each channel's name states (``elbow (V)``, ``mid_accel_g``), or None.
    input_column : str
        What the input is, by its schema name (a key of :data:`INPUTS`): ``"voltage_v"`` or
        ``"force_n"``; the name of its column in :attr:`data`.
    input_unit : str
        The unit of :attr:`input`: ``"V"`` for a voltage, ``"N"`` for a force, or the unit a
        column mapped to ``voltage_v`` states when it is not a voltage (``"N"`` for
        ``columns={"voltage_v": "Force (N)"}``).
    """

    data: pd.DataFrame
    sample_rate_hz: float
    metadata: dict[str, object] = field(default_factory=dict)
    source: Path | None = None
    jitter: float = 0.0
    input_name: str = "voltage_v"
    output_name: str = "tip_accel_m_s2"
    accel_unit: str = "m/s^2"
    time_source: str = "column"
    comments: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    time_unit: str = "s"
    sample_rate_note: str = ""
    ignored_columns: tuple[str, ...] = ()
    input2_name: str | None = None
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    channel_units: dict[str, str | None] = field(default_factory=dict)
    input_column: str = "voltage_v"
    input_unit: str = "V"

    @property
    def time_s(self) -> np.ndarray:
        """Sample times [s]."""
        return self.data["time_s"].to_numpy()

    @property
    def input(self) -> np.ndarray:
        """Input samples [:attr:`input_unit`]: the voltage [V] or the hammer's force [N]."""
        return self.data[self.input_column].to_numpy()

    @property
    def voltage_v(self) -> np.ndarray:
        """Input voltage samples [V] (or the unit of a column mapped to ``voltage_v``).

        Raises
        ------
        LogFormatError
            When the input is not a voltage (a hammer's ``force_n``): use :attr:`input`.
        """
        if self.input_column != "voltage_v":
            raise LogFormatError(f"{self.source or 'log'}: the input is {self.input_column} "
                                 f"[{self.input_unit}], not a voltage (Log.input gives it)")
        return self.data["voltage_v"].to_numpy()

    @property
    def force_n(self) -> np.ndarray | None:
        """The hammer's force [N] of an impact record, or None when the input is a voltage."""
        if self.input_column != "force_n":
            return None
        return self.data["force_n"].to_numpy()

    @property
    def voltage2_v(self) -> np.ndarray | None:
        """Second input samples [V] (the elbow servo's excitation), or None if not logged."""
        if "voltage2_v" not in self.data.columns:
            return None
        return self.data["voltage2_v"].to_numpy()

    @property
    def tip_accel_m_s2(self) -> np.ndarray:
        """Output samples [m/s²]."""
        return self.data["tip_accel_m_s2"].to_numpy()

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.data)

    @property
    def theta2_deg(self) -> float | None:
        """The elbow angle θ₂ of the header's ``elbow_angle_deg`` line [deg], or None."""
        value = self.metadata.get("elbow_angle_deg")
        return None if value is None else float(value)

    def to_dataframe(self) -> pd.DataFrame:
        """The record as a table, one row per sample (a copy of :attr:`data`).

        Returns
        -------
        pandas.DataFrame
            The columns of :attr:`data` (``time_s`` [s], ``voltage_v`` [V] or ``force_n``
            [N], ``tip_accel_m_s2`` [m/s²]); its ``attrs`` hold ``sample_rate_hz`` [Hz], the
            header's ``metadata`` and ``input_unit``.

        Examples
        --------
        >>> log = Log(data=pd.DataFrame({"time_s": [0.0, 0.01], "voltage_v": [0.0, 0.1],
        ...                              "tip_accel_m_s2": [0.0, 0.098]}),
        ...           sample_rate_hz=100.0, metadata={"seed": 1})
        >>> table = log.to_dataframe()
        >>> table.columns.tolist()
        ['time_s', 'voltage_v', 'tip_accel_m_s2']
        >>> table.attrs
        {'sample_rate_hz': 100.0, 'metadata': {'seed': 1}, 'input_unit': 'V'}
        """
        frame = self.data.copy()
        frame.attrs = {"sample_rate_hz": self.sample_rate_hz, "metadata": dict(self.metadata),
                       "input_unit": self.input_unit}
        return frame
