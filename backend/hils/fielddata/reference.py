"""The measured reference of an imported cycle: what the test machine's log measured beside its
inputs (strokes, pressures, swing speed, motor torque), kept next to the cycle.

File: ``<models_dir>/cycles/<cycle>.reference.parquet`` beside ``<cycle>.csv`` and its sidecar.
Columns: ``time_s`` on the cycle's own time axis (0 = the cycle's first row, the cycle's sample
period, strictly increasing) and one float64 column per measured signal, named as the model's
trace signal it is compared with (``boom_stroke_m``, ``motor_speed_rad_per_s``,
``shaft_torque_Nm``...), in SI units as the name's unit token says. Missing samples are NaN.
Schema metadata: ``hils.units`` (JSON ``{signal: unit token}``), ``hils.source_file`` (the log's
file name), ``hils.cycle`` (the cycle's name).

Pure numpy + pyarrow; imports only the physics (cycle resolution).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hils.physics.model.cycle import resolve_cycle

REFERENCE_SUFFIX = ".reference.parquet"
TIME_COLUMN = "time_s"
_UNITS_KEY = "hils.units"
_SOURCE_KEY = "hils.source_file"
_CYCLE_KEY = "hils.cycle"


class NoReference(LookupError):
    """The cycle has no measured reference (it was not imported from a log with outputs)."""


@dataclass(frozen=True, eq=False)
class MeasuredReference:
    """A cycle's measured outputs.

    Attributes:
        cycle: the cycle's name.
        file: the Parquet file it was read from.
        time_s: (n,) times on the cycle's axis [s], strictly increasing, starting at 0.
        columns: signal name -> (n,) float64 values in SI (NaN: not measured at that time).
        units: signal name -> unit token (``m``, ``Pa``, ``rad_per_s``, ``Nm``...).
        source_file: the log's file name (provenance; the full record is in the sidecar).
    """

    cycle: str
    file: Path
    time_s: np.ndarray
    columns: dict[str, np.ndarray]
    units: dict[str, str]
    source_file: str

    @property
    def signals(self) -> list[str]:
        return list(self.columns)


def reference_path(cycle: str | Path, models_dir: Path | None = None) -> Path:
    """``<models_dir>/cycles/<cycle>.reference.parquet`` (or beside a cycle CSV path)."""
    csv_path = resolve_cycle(cycle, models_dir)
    return csv_path.with_name(csv_path.stem + REFERENCE_SUFFIX)


def has_reference(cycle: str | Path, models_dir: Path | None = None) -> bool:
    return reference_path(cycle, models_dir).is_file()


def write_reference(
    path: Path,
    cycle: str,
    time_s: np.ndarray,
    columns: Mapping[str, np.ndarray],
    units: Mapping[str, str],
    source_file: str,
) -> Path:
    """Write a reference file (atomically: a temporary name, then a rename)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.diff(t) > 0.0):
        raise ValueError("time_s must be 1-D, at least 2 samples, strictly increasing")
    data = {TIME_COLUMN: t}
    for name, values in columns.items():
        v = np.asarray(values, dtype=np.float64)
        if v.shape != t.shape:
            raise ValueError(f"{name}: {v.shape[0]} samples, time_s has {t.shape[0]}")
        if name not in units:
            raise ValueError(f"{name}: no unit given")
        data[name] = v
    table = pa.table(data).replace_schema_metadata(
        {
            _UNITS_KEY: json.dumps({n: units[n] for n in columns}),
            _SOURCE_KEY: source_file,
            _CYCLE_KEY: cycle,
        }
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)
    return path


def load_reference(cycle: str | Path, models_dir: Path | None = None) -> MeasuredReference:
    """The measured reference of ``cycle`` (a name in ``<models_dir>/cycles`` or a CSV path);
    ``NoReference`` when the cycle has none."""
    import pyarrow.parquet as pq

    path = reference_path(cycle, models_dir)
    if not path.is_file():
        name = Path(str(cycle)).stem
        raise NoReference(f"cycle {name!r} has no measured reference ({path.name} not found)")
    table = pq.read_table(path)
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    units = json.loads(meta.get(_UNITS_KEY, "{}"))
    cols = {n: table.column(n).to_numpy().astype(np.float64) for n in table.column_names}
    time_s = cols.pop(TIME_COLUMN)
    return MeasuredReference(
        cycle=meta.get(_CYCLE_KEY, path.name.removesuffix(REFERENCE_SUFFIX)),
        file=path,
        time_s=time_s,
        columns=cols,
        units={n: str(units.get(n, "")) for n in cols},
        source_file=meta.get(_SOURCE_KEY, ""),
    )
