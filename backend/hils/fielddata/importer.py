"""Importing a measured log as a duty cycle with its measured reference.

``import_log(log_path, mapping, models_dir, name)`` reads the log (``log_reader``), checks the
mapping (``mapping``) against it and the machine's ranges (``machine_ranges``), resamples every
mapped channel onto the cycle's grid ``t = 0, dt, ... <= end - start`` (``resample``: time
checks, gaps, zero-phase anti-aliasing) and writes ``<name>.csv``, ``<name>.toml`` (status
``M``, ``[provenance]``) and, when the mapping has outputs, ``<name>.reference.parquet``
(``reference.write_reference``) in ``<models_dir>/cycles`` (``cycle_files``: atomically, never
over an existing cycle). ``preview_import`` does the same and writes nothing.

Every problem of the mapping or of the data is a ``mapping.Issue`` at its path, raised together
as ``MappingError``; an unreadable log raises ``log_reader.LogReadError``.

Column values: ``value = (raw * scale + offset)`` in ``unit``, converted to SI; a signed pilot
is ``channel - minus_channel``; a motor speed ``at = "upper_structure"`` is multiplied by the
machine's reducer ratio (``motor = N * upper structure``, sign kept: + swings left).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hils.physics.model.cycle import PILOT_COLUMNS, VALUE_COLUMNS
from hils.physics.units import convert, token_of_name

from .log_reader import LogData, log_format, read_log
from .machine_ranges import MachineRanges, UnknownMachine, machine_ranges
from .mapping import (
    ImportMapping,
    Issue,
    MappingError,
    check_against_log,
    parse_mapping,
)
from .resample import ChannelGrid, resample_channel, time_problem


@dataclass
class BridgedGap:
    channel: str
    start_s: float  # cycle time [s]
    end_s: float

    def as_dict(self) -> dict[str, Any]:
        return {"channel": self.channel, "start_s": self.start_s, "end_s": self.end_s}


@dataclass
class ImportResult:
    """What an import made (or would make: ``files`` empty for a preview)."""

    name: str | None
    source_file: str
    source_format: str
    source_sha256: str
    source_size_bytes: int
    machine: str
    reducer_ratio: float
    sample_period_s: float
    log_start_s: float
    log_end_s: float
    time_s: np.ndarray
    cycle: dict[str, np.ndarray]
    reference: dict[str, np.ndarray]
    units: dict[str, str]
    channels_used: list[str]
    bridged_gaps: list[BridgedGap] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    filter_taps: dict[str, int] = field(default_factory=dict)  # channel -> anti-aliasing FIR taps
    files: list[Path] = field(default_factory=list)
    mapping: dict[str, Any] = field(default_factory=dict)

    @property
    def rows(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def preview_import(
    log_path: Path,
    mapping: dict[str, Any],
    models_dir: Path,
    *,
    log: LogData | None = None,
    source_name: str | None = None,
) -> ImportResult:
    """The import of ``log_path`` under ``mapping`` computed, nothing written. ``log``: the
    log already read (with the mapping's time column); ``source_name``: the log's file name
    for the provenance when it is stored under another (an upload)."""
    m = parse_mapping(mapping)
    log = log if log is not None else read_log(log_path, m.time_channel, m.time_unit)
    try:
        ranges = machine_ranges(m.machine, models_dir)
    except UnknownMachine as exc:
        raise MappingError([Issue(("machine", "name"), str(exc))]) from exc
    issues = check_against_log(m, log, ranges.signals)
    if issues:
        raise MappingError(issues)
    return _compute(log_path, m, log, ranges, source_name or Path(log_path).name)


def import_log(
    log_path: Path,
    mapping: dict[str, Any],
    models_dir: Path,
    name: str,
    *,
    imported_by: str = "cli",
    title: str | None = None,
    log: LogData | None = None,
    source_name: str | None = None,
) -> ImportResult:
    """Import ``log_path`` as cycle ``name`` of ``models_dir`` (module docstring)."""
    from .cycle_files import check_new_name, write_cycle_files

    check_new_name(name, models_dir)
    result = preview_import(Path(log_path), mapping, models_dir, log=log, source_name=source_name)
    result.name = name
    result.files = write_cycle_files(result, models_dir, name, imported_by, title)
    return result


def _window(m: ImportMapping, log: LogData) -> tuple[float, float, list[Issue]]:
    used = [s.channel for s in m.inputs.values() if s.channel] + [
        s.minus_channel for s in m.inputs.values() if s.minus_channel
    ]
    starts, ends = [], []
    for n in used:
        t = log.channels[n].time_s
        v = log.channels[n].values
        ok = np.isfinite(t) & np.isfinite(v)
        if ok.any():
            starts.append(float(t[ok][0]))
            ends.append(float(t[ok][-1]))
    if not starts:  # every input a constant: the outputs' span
        for o in m.outputs.values():
            t = log.channels[o.channel].time_s
            starts.append(float(np.nanmin(t)))
            ends.append(float(np.nanmax(t)))
    start = m.start_s if m.start_s is not None else (max(starts) if starts else 0.0)
    end = m.end_s if m.end_s is not None else (min(ends) if ends else 0.0)
    issues = []
    if end - start < 2 * m.sample_period_s:
        issues.append(
            Issue(
                ("source", "end_s"),
                f"the window {start:.3f} to {end:.3f} s is shorter than "
                f"two samples of {m.sample_period_s:g} s",
            )
        )
    return start, end, issues


def _grid(
    ch_name: str, log: LogData, grid: np.ndarray, m: ImportMapping, output: bool
) -> ChannelGrid:
    ch = log.channels[ch_name]
    return resample_channel(
        ch_name,
        ch.time_s,
        ch.values,
        grid,
        gaps=m.gaps,
        max_gap_s=m.max_gap_s,
        max_bridge_s=m.max_bridge_s,
        keep_gaps_as_nan=output,
    )


def _compute(
    log_path: Path, m: ImportMapping, log: LogData, ranges: MachineRanges, source_name: str
) -> ImportResult:
    issues: list[Issue] = []
    used: dict[str, tuple[str, ...]] = {}
    for col, s in m.inputs.items():
        for key in ("channel", "minus_channel"):
            n = getattr(s, key)
            if n:
                used.setdefault(n, ("inputs", col, key))
    for sig, o in m.outputs.items():
        used.setdefault(o.channel, ("outputs", sig, "channel"))
    for n, path in used.items():
        problem = time_problem(n, log.channels[n].time_s)
        if problem:
            issues.append(Issue(path, problem))
    if issues:
        raise MappingError(issues)
    start, end, issues = _window(m, log)
    if issues:
        raise MappingError(issues)
    dt = m.sample_period_s
    n_rows = math.floor((end - start) / dt + 1e-9) + 1
    t = np.arange(n_rows, dtype=np.float64) * dt
    grid = start + t
    result = ImportResult(
        name=None,
        source_file=source_name,
        source_format=log_format(log_path),
        source_sha256=sha256_of(log_path),
        source_size_bytes=log_path.stat().st_size,
        machine=ranges.name,
        reducer_ratio=ranges.reducer_ratio,
        sample_period_s=dt,
        log_start_s=start,
        log_end_s=float(grid[-1]),
        time_s=t,
        cycle={},
        reference={},
        units={},
        channels_used=list(used),
        mapping=dict(m.document),
    )
    for col in VALUE_COLUMNS:
        values = _input_column(col, m, log, grid, ranges, result, issues)
        if values is not None:
            result.cycle[col] = values
    for sig, o in m.outputs.items():
        token = token_of_name(sig) or "1"
        ch = log.channels[o.channel]
        got = _grid(o.channel, log, grid, m, output=True)
        _note_bridged(result, o.channel, got)
        raw = got.values * o.scale + o.offset
        result.reference[sig] = convert(raw, o.unit or ch.unit, token, sig)
        result.units[sig] = token
        missing = int(np.count_nonzero(np.isnan(result.reference[sig])))
        if missing:
            result.warnings.append(
                f"{sig} (channel {o.channel!r}): {missing} of {n_rows} samples missing (NaN)"
            )
    if issues:
        raise MappingError(issues)
    return result


def _note_bridged(result: ImportResult, channel: str, got: ChannelGrid) -> None:
    if got.filtered_taps:
        result.filter_taps[channel] = got.filtered_taps
    for a, b in got.bridged:
        gap = BridgedGap(channel, round(a, 9), round(b, 9))
        if gap not in result.bridged_gaps:
            result.bridged_gaps.append(gap)


def _input_column(
    col: str,
    m: ImportMapping,
    log: LogData,
    grid: np.ndarray,
    ranges: MachineRanges,
    result: ImportResult,
    issues: list[Issue],
) -> np.ndarray | None:
    s = m.inputs[col]
    token = token_of_name(col) or "1"
    at = ("inputs", col)
    if s.constant is not None:
        values = np.full(grid.shape, float(convert(s.constant, s.unit or token, token, col)))
    else:
        values = np.zeros(grid.shape)
        for key, sign in (("channel", 1.0), ("minus_channel", -1.0)):
            name = getattr(s, key)
            if name is None:
                continue
            got = _grid(name, log, grid, m, output=False)
            if got.problems:
                issues.extend(Issue((*at, key), p) for p in got.problems)
                continue
            _note_bridged(result, name, got)
            unit = s.unit or log.channels[name].unit
            values += sign * convert(got.values * s.scale + s.offset, unit, token, col)
        if any(i.path[:2] == at for i in issues):
            return None
    if col == "motor_speed_target_rad_per_s" and s.at == "upper_structure":
        values = values * ranges.reducer_ratio
    label = f"{col} (channel {s.channel!r})" if s.channel else f"{col} (constant)"
    if col in PILOT_COLUMNS:
        _check_range(
            values, grid, ranges.max_pilot_Pa, 1e6, "MPa", label, "the maximum", at, issues
        )
    else:
        bound = f"the motor's maximum (machine {ranges.name}, inverter.speed_limit_rad_per_s)"
        _check_range(
            values, grid, ranges.max_motor_speed_rad_per_s, 1.0, "rad/s", label, bound, at, issues
        )
    return values


def _check_range(
    values: np.ndarray,
    grid: np.ndarray,
    bound: float,
    scale: float,
    unit: str,
    label: str,
    what: str,
    at: tuple[str, ...],
    issues: list[Issue],
) -> None:
    """An issue at the first sample with ``|value| > bound``: "<label>: 5.6 MPa at t = 12.340 s
    is above the maximum 5 MPa" (below the minimum -5 MPa for a negative one); ``scale``
    divides SI into the message's ``unit``, ``grid`` holds the log's times."""
    over = np.flatnonzero(np.abs(values) > bound * (1.0 + 1e-12))
    if not over.size:
        return
    k = int(over[0])
    v = values[k] / scale
    if v > 0:
        where = f"above {what} {bound / scale:g} {unit}"
    else:
        where = f"below {what.replace('maximum', 'minimum')} -{bound / scale:g} {unit}"
    issues.append(Issue(at, f"{label}: {v:.3g} {unit} at t = {grid[k]:.3f} s is {where}"))
