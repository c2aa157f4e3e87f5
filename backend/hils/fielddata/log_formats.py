"""The format readers behind ``log_reader.read_log``: MF4 (asammdf) and tables (CSV, Parquet).

See ``log_reader`` for what each format gives; these functions return its ``LogData``.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any

import numpy as np

from .log_reader import (
    LogChannel,
    LogData,
    LogReadError,
    check_limits,
    guess_time_column,
    seconds,
)

_BRACKET_UNIT = re.compile(r"^(.*?)\s*[\[(]([^\])]*)[\])]\s*$")  # "p_boom [bar]", "n (rpm)"


# ------------------------------------------------------------------ MF4
def _mf4_channel_refs(mdf: Any) -> list[tuple[str, int, int, str]]:
    """(name, group, index, unit) of every channel that is not its group's master."""
    refs = []
    for gi, group in enumerate(mdf.groups):
        master = mdf.masters_db.get(gi)
        for ci, ch in enumerate(group.channels):
            if ci == master:
                continue
            refs.append((ch.name, gi, ci, str(getattr(ch, "unit", "") or "")))
    return refs


def read_mf4(path: Path, time_channel: str | None, time_unit: str | None) -> LogData:
    from asammdf import MDF

    try:
        mdf = MDF(str(path))
    except Exception as exc:  # asammdf raises many types for a damaged or foreign file
        raise LogReadError(f"not a readable MDF file: {exc}") from exc
    try:
        refs = _mf4_channel_refs(mdf)
        cycles = [int(g.channel_group.cycles_nr) for g in mdf.groups]
        check_limits(len(refs), sum(cycles[gi] for _, gi, _, _ in refs))
        signals = mdf.select([(name, gi, ci) for name, gi, ci, _ in refs]) if refs else []
    finally:
        mdf.close()
    out = LogData(path, "mf4", time_channel=time_channel)
    by_name: dict[str, tuple[Any, int, str]] = {}
    for (name, gi, _ci, unit), sig in zip(refs, signals, strict=True):
        samples = np.asarray(sig.samples)
        if samples.ndim != 1 or samples.dtype.kind not in "fiub":
            continue  # strings, byte arrays, structures: not a series
        key = name if name not in by_name else f"{name}~{gi}"
        by_name[key] = (sig, gi, unit or str(sig.unit or ""))
    time_of_group: dict[int, np.ndarray] = {}
    if time_channel is not None and time_channel in by_name:
        sig, gi, unit = by_name.pop(time_channel)
        time_of_group[gi] = seconds(
            np.asarray(sig.samples, np.float64), time_unit or unit, time_channel
        )
    for key, (sig, gi, unit) in by_name.items():
        t = time_of_group.get(gi)
        if t is None or t.shape[0] != np.asarray(sig.samples).shape[0]:
            t = np.asarray(sig.timestamps, dtype=np.float64)
        values = np.asarray(sig.samples, dtype=np.float64)
        out.channels[key] = LogChannel(key, unit, t, values, gi)
    return out


# ------------------------------------------------------------------ CSV and Parquet
def _split_unit(header: str) -> tuple[str, str | None]:
    m = _BRACKET_UNIT.match(header.strip())
    if m and m.group(1):
        return m.group(1).strip(), m.group(2).strip()
    return header.strip(), None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _csv_header(path: Path) -> tuple[list[str], dict[str, str], int]:
    """(names, units, header rows) of a CSV log."""
    with path.open(newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        try:
            first = next(reader)
        except (StopIteration, csv.Error, UnicodeDecodeError) as exc:
            raise LogReadError(f"not a CSV file with a header row ({exc or 'empty'})") from exc
        try:
            second = next(reader, [])
        except (csv.Error, UnicodeDecodeError) as exc:
            raise LogReadError(f"unreadable CSV: {exc}") from exc
    parsed = [_split_unit(h) for h in first]
    names = [n for n, _ in parsed]
    units = {n: u for n, u in parsed if u is not None}
    rows = 1
    cells = [c.strip() for c in second]
    if len(cells) == len(names) and cells and not any(_is_number(c) for c in cells if c):
        units.update({n: c for n, c in zip(names, cells, strict=True) if c})
        rows = 2
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise LogReadError(f"duplicate column names: {', '.join(dup)}")
    return names, units, rows


def _read_csv_columns(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    names, units, rows = _csv_header(path)
    check_limits(len(names), 0)
    try:
        table = pacsv.read_csv(
            path,
            read_options=pacsv.ReadOptions(column_names=names, skip_rows=rows),
            convert_options=pacsv.ConvertOptions(
                column_types={n: pa.float64() for n in names},
                strings_can_be_null=True,
                null_values=["", "NaN", "nan", "NA", "null"],
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError, UnicodeDecodeError) as exc:
        raise LogReadError(f"unreadable CSV: {exc}") from exc
    check_limits(len(names), table.num_rows * len(names))
    return {n: _floats(table.column(n)) for n in names}, units


def _floats(column: Any) -> np.ndarray:
    return np.asarray(column.to_numpy(zero_copy_only=False), dtype=np.float64)


def _read_parquet_columns(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        meta = pq.read_metadata(path)
        schema = pq.read_schema(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise LogReadError(f"not a readable Parquet file: {exc}") from exc
    check_limits(len(schema.names), meta.num_rows * len(schema.names))
    numeric = [
        f.name
        for f in schema
        if pa.types.is_integer(f.type)
        or pa.types.is_floating(f.type)
        or pa.types.is_boolean(f.type)
    ]
    units = {}
    for f in schema:
        raw = (f.metadata or {}).get(b"unit")
        if raw is not None:
            units[f.name] = raw.decode("utf-8", "replace")
    table = pq.read_table(path, columns=numeric)
    return {n: _floats(table.column(n)) for n in numeric}, units


def read_table_log(
    path: Path, fmt: str, time_channel: str | None, time_unit: str | None
) -> LogData:
    columns, units = _read_csv_columns(path) if fmt == "csv" else _read_parquet_columns(path)
    names = list(columns)
    tname = time_channel if time_channel is not None else guess_time_column(names, units)
    out = LogData(path, fmt, time_channel=tname, columns=names)
    if tname not in columns:
        return out  # the mapping names a missing time column: its check says so
    t = seconds(columns.pop(tname), time_unit or units.get(tname, ""), tname)
    for n, v in columns.items():
        out.channels[n] = LogChannel(n, units.get(n, ""), t, v)
    return out
