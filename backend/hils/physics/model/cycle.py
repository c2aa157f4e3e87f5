"""Duty cycles: time series of signed pilot pressures and the swing motor speed target.

A cycle is a CSV file (``models/cycles/<name>.csv``) with a header naming each column with its
SI unit, and an optional TOML sidecar beside it (``<name>.toml``) with metadata. Sign convention
of every pilot pressure: ``+`` extends the cylinder (boom up, arm in/dig, bucket curl in), ``-``
retracts it (boom down, arm out, bucket dump). The motor speed target is the swing motor shaft
speed (upper-structure speed times the reducer ratio); ``+`` swings left (counter-clockwise seen
from above).

Pure numpy: ``Cycle.time_s`` (n,) and ``Cycle.values`` (n, 4) are plain float64 C-contiguous
arrays that can be handed to compiled kernels as they are (do not modify them in place).
"""

from __future__ import annotations

import csv
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelFileError

#: Required columns: (column name, unit, description), in the order of ``Cycle.values`` after time.
CYCLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("time_s", "s", "time since the start of the cycle; starts at 0, strictly increasing"),
    ("boom_pilot_Pa", "Pa", "boom pilot pressure, signed: + boom up (extend), - boom down"),
    ("arm_pilot_Pa", "Pa", "arm pilot pressure, signed: + arm in / dig (extend), - arm out"),
    ("bucket_pilot_Pa", "Pa", "bucket pilot pressure, signed: + curl in (extend), - dump"),
    (
        "motor_speed_target_rad_per_s",
        "rad_per_s",
        "swing motor shaft speed target (swing speed x reducer ratio); + swings left (CCW)",
    ),
)
TIME_COLUMN = "time_s"
VALUE_COLUMNS: tuple[str, ...] = tuple(c[0] for c in CYCLE_COLUMNS[1:])
PILOT_COLUMNS: tuple[str, ...] = VALUE_COLUMNS[:3]
MAX_PILOT_PA = 5e6  # |pilot| above this is a unit mistake or a typo, not a lever
MIN_ROWS = 2
TIME_TOL_S = 1e-6  # tolerance when checking duration_s / sample_period_s against the CSV

_ALL = tuple(c[0] for c in CYCLE_COLUMNS)
_UNIT_TOKENS = ("rad_per_s", "rad", "Pa", "s")  # unit tokens used in cycle and sidecar keys
_STEMS = {name[: -len(unit) - 1]: name for name, unit, _ in CYCLE_COLUMNS}

# Sidecar schema: str / float (any number) / nested table / ("map", table) keyed by column name /
# ("array", table) array of tables / ("strings",) array of strings.
_COLUMN_META = {"unit": str, "description": str, "sign": str}
_PHASE = {"name": str, "start_s": float, "end_s": float, "description": str, "source": str}
_LEVER = {"dead_band_Pa": float, "full_stroke_Pa": float, "ramp_s": float, "mapping": str}
_BRIDGED_GAP = {"channel": str, "start_s": float, "end_s": float}
# [provenance] of a cycle imported from a measured log (hils.fielddata.importer): the log's file
# name, SHA-256, format and size, when and by whom, the mapping document (TOML text), the
# window taken from the log [s, log time], the gaps bridged (cycle time [s]), the signals of the
# measured reference (<name>.reference.parquet) and the machine whose ranges were applied.
_PROVENANCE = {
    "source_file": str,
    "source_sha256": str,
    "source_format": str,
    "source_size_bytes": float,
    "imported_at": str,
    "imported_by": str,
    "mapping": str,
    "machine": str,
    "log_start_s": float,
    "log_end_s": float,
    "bridged_gaps": ("array", _BRIDGED_GAP),
    "reference_signals": ("strings",),
}
SIDECAR_SCHEMA: dict[str, Any] = {
    "title": str,
    "description": str,
    "source": str,
    "status": str,
    "generator": str,
    "duration_s": float,
    "sample_period_s": float,
    "swing_angle_rad": float,
    "swing_peak_speed_rad_per_s": float,
    "reducer_ratio": float,
    "lever": _LEVER,
    "columns": ("map", _COLUMN_META),
    "phases": ("array", _PHASE),
    "provenance": _PROVENANCE,
}


def default_models_dir() -> Path:
    """The repository's ``models/`` directory (this file's ``parents[4]``)."""
    return Path(__file__).resolve().parents[4] / "models"


@dataclass(frozen=True, eq=False)
class Cycle:
    """A loaded, validated duty cycle.

    Attributes:
        name: cycle name (the file stem).
        file: the CSV it was read from.
        metadata: the sidecar TOML as a dict (empty when there is none).
        time_s: (n,) sample times [s], time_s[0] == 0, strictly increasing.
        values: (n, 4) float64 C-contiguous, columns in the order of ``columns``.
        columns: the value column names (``VALUE_COLUMNS``).
    """

    name: str
    file: Path
    metadata: dict[str, Any]
    time_s: np.ndarray
    values: np.ndarray
    columns: tuple[str, ...] = field(default=VALUE_COLUMNS)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    def at(self, t: float) -> np.ndarray:
        """Values (4,) at time t: linear interpolation, held constant outside [0, duration]."""
        return interpolate(self.time_s, self.values, np.array([float(t)]))[0]

    def column(self, name: str) -> np.ndarray:
        """One column by name (``time_s`` or a value column), as a (n,) view."""
        if name == TIME_COLUMN:
            return self.time_s
        try:
            return self.values[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"{name!r}: no such column (columns: {', '.join(_ALL)})") from None

    def resample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Uniform grid t = 0, dt, 2 dt, ... <= duration and the interpolated values (m, 4)."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 (got {dt!r})")
        n = math.floor(self.duration_s / dt + 1e-9)
        t = np.arange(n + 1, dtype=np.float64) * dt
        return t, interpolate(self.time_s, self.values, t)


def interpolate(time_s: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rows of ``values`` linearly interpolated at times ``t`` (m,) -> (m, k), ends held.

    Exact at the sample times (weights 0 and 1 give the stored rows bit for bit).
    """
    n = time_s.shape[0]
    i = np.clip(np.searchsorted(time_s, t, side="right") - 1, 0, n - 2)
    t0, t1 = time_s[i], time_s[i + 1]
    w = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)[:, None]
    return np.ascontiguousarray((1.0 - w) * values[i] + w * values[i + 1])


def list_cycles(models_dir: Path | None = None) -> list[str]:
    """Names of the cycles shipped in ``<models_dir>/cycles``."""
    d = (models_dir or default_models_dir()) / "cycles"
    return sorted(p.stem for p in d.glob("*.csv")) if d.is_dir() else []


def resolve_cycle(name_or_path: str | Path, models_dir: Path | None = None) -> Path:
    """A bare name -> ``<models_dir>/cycles/<name>.csv``; anything path-like is used as is."""
    s = str(name_or_path)
    if isinstance(name_or_path, Path) or "/" in s or "\\" in s or s.endswith(".csv"):
        return Path(name_or_path)
    return (models_dir or default_models_dir()) / "cycles" / f"{s}.csv"


def load_cycle(name_or_path: str | Path, models_dir: Path | None = None) -> Cycle:
    """Load and validate a cycle CSV (and its sidecar TOML, when present).

    Raises ModelFileError(file, key, reason) for any problem; see the module tests for the list.
    """
    path = resolve_cycle(name_or_path, models_dir)
    if not path.is_file():
        known = ", ".join(list_cycles(models_dir)) or "none"
        raise ModelFileError(path, "file", f"no such cycle file (shipped cycles: {known})")
    time_s, values = _read_csv(path)
    sidecar = path.with_suffix(".toml")
    metadata = _read_sidecar(sidecar, time_s) if sidecar.is_file() else {}
    return Cycle(path.stem, path, metadata, time_s, values)


def _column_error(file: Path, header: str) -> ModelFileError:
    for stem, expected in _STEMS.items():
        if header == stem or header.startswith(stem + "_"):
            return ModelFileError(
                file, header, f"wrong unit: expected {expected} (SI units only, never converted)"
            )
    return ModelFileError(file, header, f"unknown column (expected columns: {', '.join(_ALL)})")


def _read_csv(file: Path) -> tuple[np.ndarray, np.ndarray]:
    with file.open(newline="", encoding="utf-8-sig") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if not rows:
        raise ModelFileError(file, "header", "empty file (expected a header row)")
    header = [h.strip() for h in rows[0]]
    for h in header:
        if h not in _ALL:
            raise _column_error(file, h)
        if header.count(h) > 1:
            raise ModelFileError(file, h, "duplicate column")
    for name in _ALL:
        if name not in header:
            raise ModelFileError(file, name, "missing column")
    body = rows[1:]
    if len(body) < MIN_ROWS:
        raise ModelFileError(file, "rows", f"needs at least {MIN_ROWS} data rows (got {len(body)})")
    data = np.empty((len(body), len(_ALL)), dtype=np.float64)
    order = [header.index(name) for name in _ALL]
    for r, cells in enumerate(body, start=1):
        if len(cells) != len(header):
            raise ModelFileError(
                file, f"row {r}", f"expected {len(header)} cells, got {len(cells)}"
            )
        for j, k in enumerate(order):
            key = f"{_ALL[j]}[row {r}]"
            try:
                x = float(cells[k])
            except ValueError:
                raise ModelFileError(file, key, f"not a number (got {cells[k]!r})") from None
            if not math.isfinite(x):
                raise ModelFileError(file, key, f"must be finite (got {cells[k].strip()!r})")
            data[r - 1, j] = x
    _check_values(file, data)
    return np.ascontiguousarray(data[:, 0]), np.ascontiguousarray(data[:, 1:])


def _check_values(file: Path, data: np.ndarray) -> None:
    t = data[:, 0]
    if t[0] != 0.0:
        raise ModelFileError(file, "time_s[row 1]", f"time must start at 0 (got {t[0]:g})")
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        r = int(bad[0]) + 2
        raise ModelFileError(
            file,
            f"time_s[row {r}]",
            f"time must increase strictly (got {t[r - 1]:g} after {t[r - 2]:g})",
        )
    for j, name in enumerate(PILOT_COLUMNS, start=1):
        over = np.flatnonzero(np.abs(data[:, j]) > MAX_PILOT_PA)
        if over.size:
            r = int(over[0]) + 1
            raise ModelFileError(
                file,
                f"{name}[row {r}]",
                f"|pilot pressure| must be <= {MAX_PILOT_PA:g} Pa (got {data[r - 1, j]:g})",
            )


def _read_sidecar(file: Path, time_s: np.ndarray) -> dict[str, Any]:
    try:
        with file.open("rb") as fh:
            meta = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(file, "toml", f"invalid TOML: {exc}") from None
    _check_table(file, meta, SIDECAR_SCHEMA, "")
    duration = meta.get("duration_s")
    if duration is not None and abs(duration - time_s[-1]) > TIME_TOL_S:
        raise ModelFileError(
            file, "duration_s", f"{duration:g} s disagrees with the CSV ({time_s[-1]:g} s)"
        )
    period = meta.get("sample_period_s")
    if period is not None and np.max(np.abs(np.diff(time_s) - period)) > TIME_TOL_S:
        raise ModelFileError(file, "sample_period_s", f"the CSV is not sampled every {period:g} s")
    for i, phase in enumerate(meta.get("phases", [])):
        if phase.get("start_s", 0.0) > phase.get("end_s", math.inf):
            raise ModelFileError(file, f"phases[{i}].end_s", "must be >= start_s")
    return meta


def _check_table(file: Path, table: Mapping[str, Any], schema: Mapping[str, Any], at: str) -> None:
    for key, value in table.items():
        path = f"{at}{key}"
        if key not in schema:
            raise _sidecar_key_error(file, path, key, schema)
        _check_value(file, value, schema[key], path)


def _check_value(file: Path, value: Any, spec: Any, path: str) -> None:
    if spec is str:
        if not isinstance(value, str):
            raise ModelFileError(file, path, f"must be a string (got {type(value).__name__})")
    elif spec is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ModelFileError(file, path, f"must be a number (got {type(value).__name__})")
        if not math.isfinite(value):
            raise ModelFileError(file, path, f"must be finite (got {value})")
    elif isinstance(spec, dict):
        if not isinstance(value, dict):
            raise ModelFileError(file, path, f"must be a table (got {type(value).__name__})")
        _check_table(file, value, spec, path + ".")
    elif spec[0] == "strings":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ModelFileError(file, path, "must be an array of strings")
    elif spec[0] == "map":
        _check_value(file, value, {name: spec[1] for name in _ALL}, path)
    else:  # ("array", table)
        if not isinstance(value, list):
            raise ModelFileError(
                file, path, f"must be an array of tables (got {type(value).__name__})"
            )
        for i, item in enumerate(value):
            _check_value(file, item, spec[1], f"{path}[{i}]")


def _sidecar_key_error(
    file: Path, path: str, key: str, schema: Mapping[str, Any]
) -> ModelFileError:
    for known in schema:
        stem = _unit_stem(known)
        if stem and (key == stem or key.startswith(stem + "_")):
            return ModelFileError(file, path, f"wrong unit: expected {known}")
    return ModelFileError(file, path, f"unknown key (known keys: {', '.join(schema)})")


def _unit_stem(key: str) -> str:
    """``start_s`` -> ``start``; keys without a unit token (``title``) -> ``""``."""
    for unit in _UNIT_TOKENS:
        if key.endswith("_" + unit):
            return key[: -len(unit) - 1]
    return ""
