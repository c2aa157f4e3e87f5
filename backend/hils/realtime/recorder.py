"""Crash-safe run trace recording: an Arrow IPC *stream* file, converted to Parquet at the end.

Conventions:
- Every column is float64; the column names and a metadata dict are fixed at creation. Metadata
  is stored as Arrow schema metadata, one entry per key, each value JSON-encoded
  (``decode_metadata`` reverses it).
- The recorder runs in the parent process, fed with the rows a ``RingReader`` copies out of the
  telemetry ring; it never runs in the real-time worker.
- Durability: the file first exists under a temporary name until the schema message (and an
  empty batch, so the schema is really written) is flushed, then it is renamed into place, so
  ``path_arrow`` is either absent or readable. Afterwards rows are buffered and written as one
  record batch, then flushed to the OS, whenever ``flush_interval_s`` has elapsed at an
  ``append``/``flush_if_due`` call (or on ``flush()``). A killed process (SIGKILL) keeps what was
  flushed: the OS owns those bytes. ``read_ipc_stream`` stops at a truncated last batch. Power
  loss is not covered (no fsync).
- ``rows_flushed`` counts the rows handed to the OS; after a kill at least that many are readable.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

DEFAULT_FLUSH_INTERVAL_S = 0.1  # at most ~100 ms of rows are lost when the recorder is killed
PARQUET_ROW_GROUP_ROWS = 65_536  # rows per Parquet row group when finalizing (~1 min at 1 kHz)
TEMP_SUFFIX = ".partial"  # name of the file until its schema is written


def encode_metadata(metadata: Mapping[str, object]) -> dict[str, str]:
    """Schema metadata: each value JSON-encoded (raises TypeError for non-JSON values)."""
    return {str(key): json.dumps(value) for key, value in metadata.items()}


def decode_metadata(schema_metadata: Mapping[bytes | str, bytes | str] | None) -> dict:
    """Inverse of ``encode_metadata``; skips entries that are not JSON (e.g. pyarrow's own)."""
    decoded: dict[str, object] = {}
    for key, value in (schema_metadata or {}).items():
        key_text = key.decode() if isinstance(key, bytes) else key
        try:
            decoded[key_text] = json.loads(value)
        except (ValueError, UnicodeDecodeError):
            continue
    return decoded


def _schema(column_names: Sequence[str], metadata: Mapping[str, object]) -> pa.Schema:
    names = list(column_names)
    if not names:
        raise ValueError("a trace needs at least one column")
    if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
        raise ValueError("column names must be unique non-empty strings")
    return pa.schema([(n, pa.float64()) for n in names], metadata=encode_metadata(metadata))


class TraceRecorder:
    """Append float64 rows to an Arrow IPC stream file (see module docstring for durability).

    ``path_arrow``: output file (its parent is created). ``column_names``: one per row value.
    ``metadata``: JSON-able values stored in the schema. ``flush_interval_s`` [s]: longest time a
    row stays buffered in this process, provided ``append``/``flush_if_due`` keeps being called.
    ``overwrite``: replace an existing ``path_arrow`` (default: refuse, FileExistsError, so a
    finished run is never destroyed by accident).
    """

    def __init__(
        self,
        path_arrow: str | Path,
        column_names: Sequence[str],
        metadata: Mapping[str, object],
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        *,
        overwrite: bool = False,
    ) -> None:
        if not flush_interval_s >= 0.0:
            raise ValueError(f"flush_interval_s must be >= 0, got {flush_interval_s}")
        self.path = Path(path_arrow)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"trace {self.path} exists (pass overwrite=True to replace it)")
        self.schema = _schema(column_names, metadata)
        self.n_columns = len(self.schema)
        self.flush_interval_s = float(flush_interval_s)
        self.rows_appended = 0
        self.rows_flushed = 0
        self._pending: list[np.ndarray] = []
        self._pending_rows = 0
        self._closed = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        temp_path = self.path.with_name(self.path.name + TEMP_SUFFIX)
        self._sink = pa.OSFile(str(temp_path), "wb")
        self._writer = pa.ipc.new_stream(self._sink, self.schema)
        self._write_block(np.empty((0, self.n_columns)))  # forces the schema message out
        self._sink.flush()
        os.replace(temp_path, self.path)  # the open file follows the rename
        self._last_flush_s = time.monotonic()

    def append(self, rows: np.ndarray) -> None:
        """Buffer ``rows`` (shape ``(n, n_columns)``, copied) and flush if the interval elapsed."""
        if self._closed:
            raise ValueError("recorder is closed")
        block = np.array(rows, dtype=np.float64, copy=True, ndmin=2)
        if block.ndim != 2 or block.shape[1] != self.n_columns:
            raise ValueError(f"rows of shape {block.shape}, expected (n, {self.n_columns})")
        if len(block):
            self._pending.append(block)
            self._pending_rows += len(block)
            self.rows_appended += len(block)
        self.flush_if_due()

    def flush_if_due(self) -> bool:
        """Flush when ``flush_interval_s`` elapsed since the last flush; True if it flushed."""
        if time.monotonic() - self._last_flush_s < self.flush_interval_s:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Write the buffered rows as one record batch and hand the bytes to the OS."""
        if self._pending_rows:
            block = self._pending[0] if len(self._pending) == 1 else np.concatenate(self._pending)
            self._write_block(block)
            self._sink.flush()
            self.rows_flushed += self._pending_rows
            self._pending.clear()
            self._pending_rows = 0
        self._last_flush_s = time.monotonic()

    def _write_block(self, block: np.ndarray) -> None:
        columns = np.ascontiguousarray(block.T)  # one contiguous row per column: zero-copy arrays
        arrays = [pa.array(column) for column in columns]
        self._writer.write_batch(pa.RecordBatch.from_arrays(arrays, schema=self.schema))

    @property
    def last_flush_s(self) -> float:
        """``time.monotonic()`` of the last flush [s]."""
        return self._last_flush_s

    @property
    def rows_pending(self) -> int:
        """Rows buffered in this process, not yet handed to the OS."""
        return self._pending_rows

    def close(self) -> None:
        """Flush, write the end-of-stream marker and close the file. Idempotent."""
        if self._closed:
            return
        self.flush()
        self._writer.close()
        self._sink.close()
        self._closed = True

    def __enter__(self) -> TraceRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def iter_ipc_batches(path: str | Path) -> tuple[pa.Schema, Iterator[pa.RecordBatch]]:
    """Open an Arrow IPC stream file; return its schema and an iterator over the complete record
    batches, which ends silently at a truncated last batch (a killed writer). A file without a
    complete schema raises ``pyarrow.ArrowInvalid``."""
    source = pa.OSFile(str(path), "rb")  # copies into memory: safe while a writer appends
    try:
        reader = pa.ipc.open_stream(source)
    except BaseException:
        source.close()
        raise

    def batches() -> Iterator[pa.RecordBatch]:
        try:
            while True:
                try:
                    batch = reader.read_next_batch()
                except StopIteration:
                    return
                except (pa.ArrowInvalid, OSError):  # truncated tail: metadata or body cut short
                    return
                yield batch
        finally:
            source.close()

    return reader.schema, batches()


def read_ipc_stream(path: str | Path) -> pa.Table:
    """Every complete record batch of an Arrow IPC stream file as one table (schema metadata
    kept); stops at a truncated tail."""
    schema, batches = iter_ipc_batches(path)
    return pa.Table.from_batches(list(batches), schema=schema)


def finalize_to_parquet(arrow_path: str | Path, parquet_path: str | Path) -> int:
    """Convert a recorded stream (truncated tail tolerated) to Parquet, keeping the schema
    metadata, streaming in row groups of ``PARQUET_ROW_GROUP_ROWS``; returns the row count.
    Written under a temporary name and renamed, so ``parquet_path`` is complete or absent."""
    import pyarrow.parquet as pq

    parquet_path = Path(parquet_path)
    parquet_path.parent.mkdir(parents=True, exist_ok=True)
    temp_path = parquet_path.with_name(parquet_path.name + TEMP_SUFFIX)
    schema, batches = iter_ipc_batches(arrow_path)
    rows = 0
    pending: list[pa.RecordBatch] = []
    pending_rows = 0
    with pq.ParquetWriter(str(temp_path), schema) as writer:
        for batch in batches:
            pending.append(batch)
            pending_rows += batch.num_rows
            if pending_rows >= PARQUET_ROW_GROUP_ROWS:
                writer.write_table(pa.Table.from_batches(pending, schema=schema))
                rows += pending_rows
                pending, pending_rows = [], 0
        if pending_rows or rows == 0:
            writer.write_table(pa.Table.from_batches(pending, schema=schema))
            rows += pending_rows
    os.replace(temp_path, parquet_path)
    return rows
