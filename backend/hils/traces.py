"""Writing run traces to files users can open: Parquet and CSV (by suffix)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

SUFFIXES = (".parquet", ".csv")


def write_trace(
    path: str | Path, columns: Mapping[str, np.ndarray], metadata: Mapping[str, str] | None = None
) -> Path:
    """Write named columns (equal length) to ``path``; the format follows the suffix."""
    import pyarrow as pa

    path = Path(path)
    if path.suffix not in SUFFIXES:
        raise ValueError(f"unsupported trace suffix {path.suffix!r} (use {', '.join(SUFFIXES)})")
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.table({k: np.asarray(v, dtype=np.float64) for k, v in columns.items()})
    if metadata:
        table = table.replace_schema_metadata({k: str(v) for k, v in metadata.items()})
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, path)
    else:
        import pyarrow.csv as pacsv

        pacsv.write_csv(table, path)
    return path


def read_trace(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trace written by ``write_trace``."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        t = pq.read_table(path)
    else:
        import pyarrow.csv as pacsv

        t = pacsv.read_csv(path)
    return {n: t.column(n).to_numpy() for n in t.column_names}
