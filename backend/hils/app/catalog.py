"""Machines, cycles and benches of ``models/`` as the API shows them.

Machine parameters come from the declarations in ``hils.physics`` (each ``Param`` once, with
name, unit, description, default and bounds) matched with the tables of the machine file: the
dotted key of a parameter is ``<table>.<name>_<unit>`` (``motor.rotor_inertia_kg_m2``), the key a
campaign's ``machine_overrides`` uses. Tables repeated per instance (pumps, cylinders, hydraulic
nodes and branch elements) are listed per instance. Valve land tables (arrays) are not
parameters. Names are only ever looked up in the lists (never used as paths).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hils.app.traces.decimate import decimate_minmax
from hils.bench.settings import list_benches, load_bench
from hils.model_names import list_machines as shipped_machines
from hils.physics.model.cycle import CYCLE_COLUMNS, list_cycles, load_cycle
from hils.physics.model.declarations import parameter_tables
from hils.physics.model.declarations import sub_table as _sub
from hils.realtime.campaign_bounds import CAMPAIGN_BOUNDS
from hils.realtime.limit_fields import limit_fields

from .schemas.catalog import (
    BenchPublic,
    BenchRatingsPublic,
    CycleColumn,
    CycleDetail,
    CyclePhase,
    CyclePreview,
    CycleProvenance,
    CycleSummary,
    FieldBoundPublic,
    LimitFieldPublic,
    MachineDetail,
    MachineParameter,
    MachineSummary,
)

MACHINE_FILE = "machine.toml"


class NotFound(LookupError):
    """No such machine / cycle / bench (the message lists the known ones)."""


def list_machines(models_dir: Path) -> list[str]:
    """The machines of ``models_dir`` (``hils.model_names``, the CLI's lookup too)."""
    return shipped_machines(models_dir)


def _check_known(name: str, known: list[str], what: str) -> None:
    if name not in known:
        raise NotFound(f"no {what} {name!r} (known: {', '.join(known) or 'none'})")


def _read_machine_doc(name: str, models_dir: Path) -> dict[str, Any]:
    _check_known(name, list_machines(models_dir), "machine")
    return tomllib.loads((models_dir / "machines" / name / MACHINE_FILE).read_text())


def _number(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        return None
    return float(x)


def machine_parameters(doc: Mapping[str, Any]) -> list[MachineParameter]:
    out = []
    for section, table, decl in parameter_tables(doc):
        if not isinstance(table, Mapping):
            continue
        for p in decl:
            in_file = p.key in table
            value = _number(table[p.key]) if in_file else p.default
            out.append(
                MachineParameter(
                    key=f"{section}.{p.key}",
                    section=section,
                    name=p.name,
                    unit=p.unit,
                    description=p.description,
                    default=p.default,
                    value=value,
                    min=p.minimum,
                    max=p.maximum,
                    positive=p.positive,
                    in_file=in_file,
                )
            )
    return out


def machine_summary(name: str, models_dir: Path) -> MachineSummary:
    doc = _read_machine_doc(name, models_dir)
    return MachineSummary(name=name, description=str(_sub(doc, "meta").get("description", "")))


def machine_detail(name: str, models_dir: Path) -> MachineDetail:
    doc = _read_machine_doc(name, models_dir)
    return MachineDetail(
        name=name,
        description=str(_sub(doc, "meta").get("description", "")),
        parameters=machine_parameters(doc),
    )


def _load_cycle(name: str, models_dir: Path) -> Any:
    _check_known(name, list_cycles(models_dir), "cycle")
    return load_cycle(name, models_dir)


def _swing_angle_deg(c: Any) -> float | None:
    """Largest |swing angle| [deg] of a cycle: the trapezoidal integral of its motor speed
    target over the reducer ratio of its sidecar (None without one)."""
    ratio = _number(c.metadata.get("reducer_ratio"))
    if not ratio:
        return None
    w = c.column("motor_speed_target_rad_per_s")
    angle = np.concatenate([[0.0], np.cumsum(np.diff(c.time_s) * (w[1:] + w[:-1]) / 2)])
    return float(np.degrees(np.abs(angle).max() / ratio))


def cycle_summary(name: str, models_dir: Path) -> CycleSummary:
    c = _load_cycle(name, models_dir)
    angle = _swing_angle_deg(c)
    return CycleSummary(
        name=name,
        title=str(c.metadata.get("title", name)),
        duration_s=c.duration_s,
        rows=len(c.time_s),
        swing_angle_deg=round(angle, 3) if angle is not None else None,
        peak_motor_speed_rad_per_s=float(np.abs(c.column("motor_speed_target_rad_per_s")).max()),
        reference_signals=list(c.metadata.get("provenance", {}).get("reference_signals", [])),
    )


def cycle_detail(name: str, models_dir: Path) -> CycleDetail:
    c = _load_cycle(name, models_dir)
    summary = cycle_summary(name, models_dir)
    meta = c.metadata
    sidecar = meta.get("columns", {})
    columns = []
    for col, unit, description in CYCLE_COLUMNS:
        side = sidecar.get(col, {})
        columns.append(
            CycleColumn(
                name=col,
                unit=str(side.get("unit", unit)),
                description=str(side.get("description", description)),
                sign=str(side.get("sign", "")),
            )
        )
    phases = [
        CyclePhase(
            name=str(p.get("name", "")),
            start_s=float(p.get("start_s", 0.0)),
            end_s=float(p.get("end_s", 0.0)),
            description=str(p.get("description", "")),
        )
        for p in meta.get("phases", [])
    ]
    period = meta.get("sample_period_s")
    return CycleDetail(
        **summary.model_dump(),
        description=str(meta.get("description", "")),
        source=str(meta.get("source", "")),
        sample_period_s=float(period) if period is not None else None,
        columns=columns,
        phases=phases,
        provenance=_provenance(meta.get("provenance")),
    )


def _provenance(p: Any) -> CycleProvenance | None:
    """The sidecar's ``[provenance]`` of an imported cycle (``hils.fielddata.cycle_files``)."""
    if not isinstance(p, Mapping):
        return None
    return CycleProvenance(
        source_file=str(p.get("source_file", "")),
        source_sha256=str(p.get("source_sha256", "")),
        source_format=str(p.get("source_format", "")),
        imported_at=str(p.get("imported_at", "")),
        imported_by=str(p.get("imported_by", "")),
        mapping=str(p.get("mapping", "")),
        reference_signals=[str(s) for s in p.get("reference_signals", [])],
    )


def cycle_preview(name: str, models_dir: Path, max_points: int) -> CyclePreview:
    """The cycle min/max-decimated to exactly ``max_points`` (even) points, or raw if it has
    no more samples than that (``decimate_minmax(..., exact_count=True)``)."""
    c = _load_cycle(name, models_dir)
    signals = {col: c.values[:, i] for i, col in enumerate(c.columns)}
    d = decimate_minmax(c.time_s, signals, max_points, exact_count=True)
    return CyclePreview(
        name=name,
        method="minmax" if d.decimated else "raw",
        source_rows=len(c.time_s),
        time_s=d.time_s.tolist(),
        columns={col: y.tolist() for col, y in d.signals.items()},
    )


def bench_public(name: str, models_dir: Path) -> BenchPublic:
    _check_known(name, list_benches(models_dir), "bench")
    b = load_bench(name, models_dir)
    return BenchPublic(
        name=b.name,
        description=b.description,
        interface=b.bus.interface,
        channel=b.bus.channel,
        command_period_s=b.command_period_s,
        heartbeat_period_s=b.heartbeat_period_s,
        feedback_timeout_s=b.feedback_timeout_s,
        ratings=BenchRatingsPublic(
            torque_Nm=b.ratings.torque_Nm, speed_rad_per_s=b.ratings.speed_rad_per_s
        ),
        limit_fields=[
            LimitFieldPublic(
                path=f.path,
                unit=f.unit,
                description=f.description,
                default=f.default,
                min=f.minimum,
                max=f.maximum,
                positive=f.positive,
                rule=f.rule,
            )
            for f in limit_fields(b.ratings, b.feedback_timeout_s, b.safety)
        ],
    )


def campaign_field_bounds() -> list[FieldBoundPublic]:
    """The declared bounds of the campaign's own numeric fields (``CAMPAIGN_BOUNDS``)."""
    return [
        FieldBoundPublic(
            path=b.path,
            unit=b.unit,
            description=b.description,
            min=b.minimum,
            max=b.maximum,
            default=b.default,
            reason=b.reason,
            mode=b.mode,
            integer=b.integer,
        )
        for b in CAMPAIGN_BOUNDS
    ]
