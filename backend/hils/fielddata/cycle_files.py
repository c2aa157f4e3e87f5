"""Writing an imported cycle: ``<name>.csv``, its sidecar ``<name>.toml`` and its reference.

The name rule is the model files' (a campaign's ``NAME_RE`` of ``hils.realtime.campaign``,
repeated here because this layer does not import the real-time one; a unit test keeps the two
equal) without the dot, which a cycle name cannot carry (``<name>.reference.parquet``,
``resolve_cycle`` takes a name ending in ``.csv`` for a path). A name that exists is refused
(``CycleExists``). Every file is written to a temporary name first; the CSV, which makes the
cycle exist, is linked into place last and only if no file of that name appeared meanwhile
(``os.link`` fails on an existing name), then the sidecar and the reference are renamed in.
"""

from __future__ import annotations

import os
import re
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hils.physics.model.cycle import CYCLE_COLUMNS, VALUE_COLUMNS

from .mapping import mapping_toml
from .reference import REFERENCE_SUFFIX, write_reference

if TYPE_CHECKING:
    from .importer import ImportResult

CYCLE_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
_SIGNS = {
    "time_s": "-",
    "boom_pilot_Pa": "+ boom up (boom cylinder extends), - boom down (retracts)",
    "arm_pilot_Pa": "+ arm in / dig (arm cylinder extends), - arm out (retracts)",
    "bucket_pilot_Pa": "+ bucket curl in (bucket cylinder extends), - bucket dump (retracts)",
    "motor_speed_target_rad_per_s": "+ swings left (counter-clockwise seen from above)",
}
_write_lock = threading.Lock()


class CycleNameError(ValueError):
    """A cycle name that breaks the rule (``field`` name)."""


class CycleExists(FileExistsError):
    """A cycle (or one of its files) of that name exists."""


def cycle_files_of(name: str, models_dir: Path) -> list[Path]:
    d = models_dir / "cycles"
    return [d / f"{name}.csv", d / f"{name}.toml", d / f"{name}{REFERENCE_SUFFIX}"]


def check_new_name(name: str, models_dir: Path) -> None:
    """``CycleNameError`` for a bad name, ``CycleExists`` for a taken one."""
    if not CYCLE_NAME_RE.fullmatch(name):
        raise CycleNameError(
            f"{name!r}: letters, digits, '-' and '_' only, starting with a letter or digit, "
            "1-64 long"
        )
    taken = [p.name for p in cycle_files_of(name, models_dir) if p.exists()]
    if taken:
        raise CycleExists(f"cycle {name!r} exists ({', '.join(taken)}); choose another name")


def _csv_text(result: ImportResult) -> str:
    header = ",".join(c[0] for c in CYCLE_COLUMNS)
    data = np.column_stack([result.time_s, *(result.cycle[c] for c in VALUE_COLUMNS)])
    lines = [header]
    lines.extend(f"{r[0]:.9f}," + ",".join(f"{x:.10g}" for x in r[1:]) for r in data.tolist())
    return "\n".join(lines) + "\n"


def sidecar(result: ImportResult, name: str, imported_by: str, title: str | None) -> dict[str, Any]:
    """The sidecar document of an imported cycle (``cycle.SIDECAR_SCHEMA``)."""
    window = f"{result.log_start_s:.3f} to {result.log_end_s:.3f} s"
    return {
        "title": title or f"{name} (measured, {result.source_file})",
        "description": (
            f"Imported from the measured log {result.source_file} ({result.source_format}), "
            f"log time {window}, resampled every {result.sample_period_s:g} s for machine "
            f"{result.machine}. Channels: {', '.join(result.channels_used)}."
        ),
        "source": f"Measured (M): {result.source_file}, SHA-256 {result.source_sha256}",
        "status": "M",
        "duration_s": result.duration_s,
        "sample_period_s": result.sample_period_s,
        "reducer_ratio": result.reducer_ratio,
        "columns": {
            col: {"unit": unit, "description": description, "sign": _SIGNS[col]}
            for col, unit, description in CYCLE_COLUMNS
        },
        "provenance": {
            "source_file": result.source_file,
            "source_sha256": result.source_sha256,
            "source_format": result.source_format,
            "source_size_bytes": result.source_size_bytes,
            "imported_at": datetime.now(UTC).isoformat(timespec="seconds").replace("+00:00", "Z"),
            "imported_by": imported_by,
            "mapping": mapping_toml(result.mapping),
            "machine": result.machine,
            "log_start_s": result.log_start_s,
            "log_end_s": result.log_end_s,
            "bridged_gaps": [g.as_dict() for g in result.bridged_gaps],
            "reference_signals": list(result.reference),
        },
    }


def write_cycle_files(
    result: ImportResult, models_dir: Path, name: str, imported_by: str, title: str | None
) -> list[Path]:
    """Write the cycle of ``result`` as ``name`` (module docstring); the files written."""
    import tomli_w

    csv_path, toml_path, ref_path = cycle_files_of(name, models_dir)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    suffix = f".{os.getpid()}.{threading.get_ident()}.tmp"
    tmp_csv = csv_path.with_name(csv_path.name + suffix)
    tmp_toml = toml_path.with_name(toml_path.name + suffix)
    staged = [tmp_csv, tmp_toml]
    try:
        tmp_csv.write_text(_csv_text(result), encoding="utf-8")
        tmp_toml.write_text(tomli_w.dumps(sidecar(result, name, imported_by, title)), "utf-8")
        if result.reference:
            tmp_ref = ref_path.with_name(ref_path.name + suffix)
            staged.append(tmp_ref)
            write_reference(
                tmp_ref, name, result.time_s, result.reference, result.units, result.source_file
            )
        with _write_lock:
            check_new_name(name, models_dir)
            os.link(tmp_csv, csv_path)  # FileExistsError if it appeared meanwhile
            tmp_toml.replace(toml_path)
            if result.reference:
                staged[2].replace(ref_path)
    except FileExistsError as exc:
        raise CycleExists(f"cycle {name!r} exists; choose another name") from exc
    finally:
        for p in staged:
            p.unlink(missing_ok=True)
    return [csv_path, toml_path] + ([ref_path] if result.reference else [])
