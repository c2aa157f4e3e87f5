"""Reading a run's trace from its run directory, whichever file holds it.

A finished run has ``trace.parquet``; a HILS run still going (or one that crashed before it was
finalized) has ``trace.arrow``, the Arrow IPC stream its recorder appends to
(``hils.realtime.recorder``). Every column is float64; ``time_s`` is the time axis (ascending).
Parquet reads only the columns asked for; the IPC stream is read whole (it is only the current
run's) and the columns picked afterwards.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from hils.realtime.run_record import TRACE_ARROW, TRACE_PARQUET

TIME_COLUMN = "time_s"


class TraceNotFound(LookupError):
    """The run directory holds no trace (yet)."""


class UnknownSignal(KeyError):
    """A signal name the trace does not have; ``name`` says which."""

    def __init__(self, name: str, known: Sequence[str]) -> None:
        super().__init__(name)
        self.name = name
        self.known = list(known)

    def __str__(self) -> str:
        return f"unknown signal {self.name!r}"


def trace_file(run_dir: str | Path) -> Path:
    """The file holding the run's trace: trace.parquet, else trace.arrow; TraceNotFound if none."""
    d = Path(run_dir)
    for name in (TRACE_PARQUET, TRACE_ARROW):
        p = d / name
        if p.is_file() and p.stat().st_size > 0:
            return p
    raise TraceNotFound(f"no trace in {d}")


def trace_columns(run_dir: str | Path) -> list[str]:
    """Column names of the run's trace, in file order."""
    p = trace_file(run_dir)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq

        return list(pq.read_schema(p).names)
    with pa.OSFile(str(p), "rb") as f:
        return list(pa.ipc.open_stream(f).schema.names)


def read_trace_table(run_dir: str | Path, names: Sequence[str] | None = None) -> pa.Table:
    """The run's trace as a table (``names``: these columns in this order; None: all).
    Unknown names raise ``UnknownSignal``."""
    p = trace_file(run_dir)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq

        if names is not None:
            known = pq.read_schema(p).names
            _check_names(names, known)
        return pq.read_table(p, columns=list(names) if names is not None else None, memory_map=True)
    from hils.realtime.recorder import read_ipc_stream

    table = read_ipc_stream(p)
    if names is None:
        return table
    _check_names(names, table.column_names)
    return table.select(list(names))


def read_trace_columns(
    run_dir: str | Path,
    names: Sequence[str],
    t0: float | None = None,
    t1: float | None = None,
) -> dict[str, np.ndarray]:
    """``time_s`` and the named columns as float64 numpy arrays (time_s first; read-only).

    A finished (Parquet) trace's columns are kept in ``COLUMN_CACHE``, so the zooms and pans of
    a review after the first look read no file. With ``t0``/``t1`` and columns not cached, only
    the row groups whose time range meets the window are read (the caller still cuts the window
    exactly: rows outside it come along)."""
    wanted = [TIME_COLUMN] + [n for n in names if n != TIME_COLUMN]
    p = trace_file(run_dir)
    if p.suffix != ".parquet":
        table = read_trace_table(run_dir, wanted)
        return {n: table.column(n).to_numpy() for n in wanted}
    key = _file_key(p)
    cached = COLUMN_CACHE.get_many(key, wanted)
    missing = [n for n in wanted if n not in cached]
    if not missing:
        return {n: cached[n] for n in wanted}
    if t0 is not None or t1 is not None:
        table = _read_parquet_window(p, wanted, t0, t1)
        return {n: table.column(n).to_numpy() for n in wanted}
    table = read_trace_table(run_dir, missing)
    for n in missing:
        x = table.column(n).to_numpy()
        x.flags.writeable = False
        cached[n] = x
        COLUMN_CACHE.put(key, n, x)
    return {n: cached[n] for n in wanted}


def _file_key(p: Path) -> tuple[str, int, int]:
    """The file as it is now: a rewritten trace (recovery) gets other columns."""
    st = p.stat()
    return (f"{p.resolve()}:{st.st_ino}", st.st_mtime_ns, st.st_size)


class ColumnCache:
    """Least recently used float64 columns of finished traces, at most ``max_bytes`` in all."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self.bytes = 0
        self._items: OrderedDict[tuple[tuple[str, int, int], str], np.ndarray] = OrderedDict()
        self._lock = threading.Lock()

    def get_many(self, key: tuple[str, int, int], names: Sequence[str]) -> dict[str, np.ndarray]:
        out = {}
        with self._lock:
            for n in names:
                x = self._items.get((key, n))
                if x is not None:
                    self._items.move_to_end((key, n))
                    out[n] = x
        return out

    def put(self, key: tuple[str, int, int], name: str, x: np.ndarray) -> None:
        if x.nbytes > self.max_bytes:
            return
        with self._lock:
            old = self._items.pop((key, name), None)
            if old is not None:
                self.bytes -= old.nbytes
            self._items[(key, name)] = x
            self.bytes += x.nbytes
            while self.bytes > self.max_bytes:
                _, dropped = self._items.popitem(last=False)
                self.bytes -= dropped.nbytes

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self.bytes = 0


COLUMN_CACHE_BYTES = 512 * 1024 * 1024  # ~18 column-hours at 1 kHz (20 signals x 10 min: 96 MB)
COLUMN_CACHE = ColumnCache(COLUMN_CACHE_BYTES)


def _read_parquet_window(p: Path, names: list[str], t0: float | None, t1: float | None) -> pa.Table:
    import pyarrow.parquet as pq

    f = pq.ParquetFile(p, memory_map=True)
    _check_names(names, f.schema_arrow.names)
    i_time = f.schema_arrow.get_field_index(TIME_COLUMN)
    lo = -np.inf if t0 is None else t0
    hi = np.inf if t1 is None else t1
    groups = []
    for i in range(f.metadata.num_row_groups):
        st = f.metadata.row_group(i).column(i_time).statistics
        if st is None or not st.has_min_max or (st.max >= lo and st.min <= hi):
            groups.append(i)
    if not groups:
        return pa.table({n: pa.array([], pa.float64()) for n in names})
    return f.read_row_groups(groups, columns=names)


def _check_names(names: Sequence[str], known: Sequence[str]) -> None:
    known_set = set(known)
    for n in names:
        if n not in known_set:
            raise UnknownSignal(n, known)


def iter_trace_batches(run_dir: str | Path, batch_rows: int) -> Iterator[pa.RecordBatch]:
    """The whole trace as record batches of at most ``batch_rows`` rows, in time order."""
    p = trace_file(run_dir)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq

        yield from pq.ParquetFile(p, memory_map=True).iter_batches(batch_size=batch_rows)
        return
    from hils.realtime.recorder import iter_ipc_batches

    _, batches = iter_ipc_batches(p)
    for batch in batches:
        for start in range(0, batch.num_rows, batch_rows):
            yield batch.slice(start, batch_rows)
