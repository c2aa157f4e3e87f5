"""Reading a measured log: MF4, CSV or Parquet, into named channels with their own time bases.

``read_log(path, time_channel=None, time_unit=None) -> LogData``. Every channel has a name, the
unit the file gives (``""`` when it gives none), its time [s] and its values (float64; a missing
sample is NaN). Per format:

* **MF4** (``.mf4``, ``.mf3``; asammdf): each channel with its group's master as its time
  base (its own rate); the unit from the file. ``time_channel`` names a channel whose values are
  the time of the channels of its group instead (``time_unit`` its unit, else the file's).
  Channels that are not numeric one-dimensional series (strings, arrays) are skipped.
* **CSV**: a header row of names; the units from a second header row (when none of its cells
  is a number) or from ``name [unit]`` headers. One time column for all (``time_channel``;
  without one: ``guess_time_column``).
* **Parquet** (pyarrow): one column per channel, the unit from the field metadata ``unit``.
  The time column as for CSV.

The time column is converted to seconds (``time_unit``, else its unit in the file, else s).
A file may hold at most ``MAX_CHANNELS`` channels and ``MAX_SAMPLES`` samples in all
(``LogTooLarge``); an unreadable file raises ``LogReadError`` saying why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hils.physics.units import UnitError, convert

MAX_CHANNELS = 2000  # channels one log may hold (a logger's DBC decodes a few hundred)
MAX_SAMPLES = 100_000_000  # samples of all channels together (800 MB as float64)
FORMATS = {".mf4": "mf4", ".mf3": "mf4", ".csv": "csv", ".parquet": "parquet"}
TIME_NAMES = ("time_s", "time", "t", "timestamp", "zeit", "time [s]")


class LogReadError(ValueError):
    """The log cannot be read (the message says why); ``field`` names what is at fault."""

    def __init__(self, reason: str, field: str = "body") -> None:
        super().__init__(reason)
        self.field = field
        self.reason = reason


class LogTooLarge(LogReadError):
    """More channels or samples than one log may hold."""


@dataclass(frozen=True, eq=False)
class LogChannel:
    """One measured series: ``values[k]`` at ``time_s[k]`` (the log's own time axis)."""

    name: str
    unit: str
    time_s: np.ndarray
    values: np.ndarray
    group: int = 0

    @property
    def samples(self) -> int:
        return int(self.values.shape[0])

    @property
    def rate_hz(self) -> float:
        """1 / the median sample interval (0 with fewer than two samples)."""
        if self.samples < 2:
            return 0.0
        dt = float(np.median(np.diff(self.time_s)))
        return 1.0 / dt if dt > 0 else 0.0


@dataclass
class LogData:
    """A log's channels by name, its format and the time column used (CSV/Parquet)."""

    file: Path
    format: str
    channels: dict[str, LogChannel] = field(default_factory=dict)
    time_channel: str | None = None
    columns: list[str] = field(default_factory=list)  # CSV/Parquet: every numeric column

    @property
    def start_s(self) -> float:
        return min((float(c.time_s[0]) for c in self.channels.values() if c.samples), default=0.0)

    @property
    def end_s(self) -> float:
        return max((float(c.time_s[-1]) for c in self.channels.values() if c.samples), default=0.0)


def log_format(path: str | Path) -> str:
    """``mf4``, ``csv`` or ``parquet`` from the suffix; ``LogReadError`` (field filename)."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise LogReadError(
            f"unsupported log suffix {suffix or '(none)'!r} (use {', '.join(FORMATS)})", "filename"
        )
    return FORMATS[suffix]


def read_log(
    path: str | Path, time_channel: str | None = None, time_unit: str | None = None
) -> LogData:
    """The channels of the log at ``path`` (see the module docstring)."""
    from .log_formats import read_mf4, read_table_log

    p = Path(path)
    fmt = log_format(p)
    if not p.is_file():
        raise LogReadError(f"no such file: {p.name}")
    if fmt == "mf4":
        return read_mf4(p, time_channel, time_unit)
    return read_table_log(p, fmt, time_channel, time_unit)


def check_limits(channels: int, samples: int) -> None:
    """``LogTooLarge`` above ``MAX_CHANNELS`` channels or ``MAX_SAMPLES`` samples."""
    if channels > MAX_CHANNELS:
        raise LogTooLarge(f"the log has {channels} channels; at most {MAX_CHANNELS} are read")
    if samples > MAX_SAMPLES:
        raise LogTooLarge(
            f"the log has {samples:,} samples in all; at most {MAX_SAMPLES:,} are read"
        )


def guess_time_column(names: list[str], units: dict[str, str]) -> str:
    """The time column of a table without a mapping: one named like time (``t``, ``time``,
    ``timestamp``...), else the first with a time unit, else the first column."""
    for n in names:
        if n.strip().lower() in TIME_NAMES:
            return n
    for n in names:
        try:
            convert(0.0, units.get(n, "") or "?", "s")
            return n
        except UnitError:
            continue
    if not names:
        raise LogReadError("the log has no columns")
    return names[0]


def seconds(values: np.ndarray, unit: str, channel: str) -> np.ndarray:
    """A time column in seconds (``LogReadError`` naming the channel for a non-time unit)."""
    try:
        return convert(values, unit or "s", "s", f"the time channel {channel!r}")
    except UnitError as exc:
        raise LogReadError(str(exc), "time_unit") from exc
