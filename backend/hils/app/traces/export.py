"""Export of a run's whole trace: CSV (streamed), Parquet, ASAM MDF 4 (asammdf).

- CSV: one header line of column names, then one line per sample; produced batch by batch
  (``iter_csv``) so a long run streams without being held in memory as text.
- Parquet: the run's own trace.parquet; a run still going gets its trace.arrow converted.
- MF4: one channel group on the ``time_s`` master (asammdf's time channel), one channel per
  other column with its unit taken from the name's suffix (``unit_of``), the campaign document
  attached as ``campaign.json`` and the run id and notes in the file comment.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hils.app.traces.trace_store import TIME_COLUMN, iter_trace_batches, trace_columns, trace_file

MEDIA_TYPES = {
    "csv": "text/csv",
    "parquet": "application/vnd.apache.parquet",
    "mf4": "application/octet-stream",
}
CSV_BATCH_ROWS = 32_768  # rows converted to text at a time (a few MB per chunk)
MF4_BATCH_ROWS = 65_536  # rows read at a time for the MF4 writer (asammdf holds the rest)

# unit suffixes of the column names (the longest match wins): suffix -> unit text
UNIT_SUFFIXES: dict[str, str] = {
    "_rad_per_s2": "rad/s^2",
    "_rad_per_s": "rad/s",
    "_m3_per_s": "m^3/s",
    "_m_per_s2": "m/s^2",
    "_m_per_s": "m/s",
    "_Nm_per_s": "N m/s",
    "_kg_m2": "kg m^2",
    "_Nm": "N m",
    "_Pa": "Pa",
    "_rad": "rad",
    "_deg": "deg",
    "_us": "us",
    "_ms": "ms",
    "_s": "s",
    "_m3": "m^3",
    "_m": "m",
    "_N": "N",
    "_W": "W",
    "_J": "J",
    "_A": "A",
    "_V": "V",
    "_K": "K",
    "_Hz": "Hz",
    "_kg": "kg",
}
_SUFFIXES_LONGEST_FIRST = sorted(UNIT_SUFFIXES, key=len, reverse=True)


def unit_of(column: str) -> str:
    """The unit of a column from its name's suffix ("shaft_torque_Nm" -> "N m"); "" if none."""
    for suffix in _SUFFIXES_LONGEST_FIRST:
        if column.endswith(suffix) and len(column) > len(suffix):
            return UNIT_SUFFIXES[suffix]
    return ""


def export_filename(run_id: str, fmt: str) -> str:
    return f"{run_id}.{fmt}"


# ------------------------------------------------------------------ CSV
def iter_csv(run_dir: str | Path, batch_rows: int = CSV_BATCH_ROWS) -> Iterator[bytes]:
    """The whole trace as CSV, in chunks of ``batch_rows`` lines (the first chunk has the
    header). Floats are written with pyarrow's shortest round-trip representation."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    header = True
    for batch in iter_trace_batches(run_dir, batch_rows):
        buf = io.BytesIO()
        pacsv.write_csv(batch, buf, pacsv.WriteOptions(include_header=header))
        header = False
        yield buf.getvalue()
    if header:  # no rows at all: still the header
        buf = io.BytesIO()
        schema = pa.schema([(n, pa.float64()) for n in trace_columns(run_dir)])
        pacsv.write_csv(schema.empty_table(), buf)
        yield buf.getvalue()


# ------------------------------------------------------------------ Parquet
def parquet_file(run_dir: str | Path, scratch_dir: str | Path) -> tuple[Path, bool]:
    """A Parquet file of the whole trace and whether it is a temporary copy (to delete after
    sending): the run's trace.parquet itself, or trace.arrow converted into ``scratch_dir``."""
    p = trace_file(run_dir)
    if p.suffix == ".parquet":
        return p, False
    from hils.realtime.recorder import finalize_to_parquet

    scratch = Path(scratch_dir)
    scratch.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        prefix=f"export-{Path(run_dir).name}-", suffix=".parquet", dir=scratch
    )
    os.close(fd)
    finalize_to_parquet(p, name)
    return Path(name), True


# ------------------------------------------------------------------ MF4
def write_mf4(
    run_dir: str | Path,
    dst: str | Path,
    run_id: str = "",
    campaign: Mapping[str, Any] | None = None,
    notes: list[tuple[float | None, str]] | None = None,
) -> Path:
    """Write the whole trace as MDF 4.10 to ``dst``; returns ``dst``."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    comment = f"HILS run {run_id}".strip()
    if notes:
        comment += "\n" + "\n".join(
            f"t={ts:.3f} s: {text}" if ts is not None else text for ts, text in notes
        )
    mdf.header.comment = comment
    first = True
    for batch in iter_trace_batches(run_dir, MF4_BATCH_ROWS):
        names = batch.schema.names
        if TIME_COLUMN not in names:
            raise ValueError("the trace has no time_s column")
        t = np.ascontiguousarray(batch.column(TIME_COLUMN).to_numpy())
        cols = [(n, np.ascontiguousarray(batch.column(n).to_numpy())) for n in names]
        cols = [(n, x) for n, x in cols if n != TIME_COLUMN]
        if first:
            sigs = [Signal(x, t, unit=unit_of(n), name=n) for n, x in cols]
            mdf.append(sigs, acq_name=run_id or "trace", comment="trace", common_timebase=True)
            first = False
        else:  # the same channel group grows by this batch
            mdf.extend(0, [(t, None)] + [(x, None) for _, x in cols])
    if campaign is not None:
        mdf.attach(
            json.dumps(campaign, indent=1).encode(),
            file_name="campaign.json",
            comment="campaign document frozen at the start of the run",
            mime="application/json",
        )
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    out = mdf.save(dst, overwrite=True)
    mdf.close()
    return Path(out)
