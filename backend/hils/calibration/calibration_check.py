"""A calibration checked against the model files: every parameter resolved to its declaration
(unit, description, finite bounds inside the declared range, the machine file's value), the
cycle's measured reference read, the signals found in it and in the simulation's trace, the
window inside the reference. Every error at its dotted path, all at once."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hils.fielddata.reference import MeasuredReference, NoReference, load_reference
from hils.realtime.campaign import Campaign
from hils.realtime.campaign_errors import CampaignError, _Problems

from .calibration_spec import MIN_WINDOW_SAMPLES, Calibration


@dataclass(frozen=True)
class FittedParameter:
    """A parameter the fit varies: [unit] bounds ``lower`` < ``upper``, start ``initial``,
    ``file_value`` the machine file's number (its declared default when the file omits it)."""

    key: str
    unit: str
    description: str
    lower: float
    upper: float
    initial: float
    file_value: float

    def scaled(self, value: float) -> float:
        """value [unit] -> [0, 1] over the bounds."""
        return (value - self.lower) / (self.upper - self.lower)

    def unscaled(self, u: float) -> float:
        return self.lower + float(u) * (self.upper - self.lower)


@dataclass(frozen=True)
class CheckedCalibration:
    """A calibration ready to run: its document, parameters, reference and window [s]."""

    spec: Calibration
    parameters: tuple[FittedParameter, ...]
    reference: MeasuredReference
    window_s: tuple[float, float]
    models_dir: Path | None

    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.parameters]

    def campaign(self) -> Campaign:
        """The offline campaign every evaluation varies (simulation mode, the cycle once)."""
        return Campaign(
            name=f"calibration-{self.spec.name}",
            machine=self.spec.machine,
            cycle=self.spec.cycle,
            mode="simulation",
            dt_s=self.spec.dt_s,
        )

    def values_of(self, scaled: Any) -> dict[str, float]:
        """Scaled [0, 1] vector -> {key: value [unit]}."""
        return {p.key: p.unscaled(u) for p, u in zip(self.parameters, scaled, strict=True)}


def file_value(doc: Mapping[str, Any], key: str) -> float | None:
    """The number at dotted ``key`` of a parsed machine file (None when it is not there)."""
    node: Any = doc
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return float(node) if isinstance(node, int | float) and not isinstance(node, bool) else None


def machine_parameters(machine: str, models_dir: Path | None) -> list[dict[str, Any]]:
    """Every declared key of the machine: key, unit, description, min, max, value (the file's,
    else the declared default); the REST catalog of calibration parameters."""
    from hils.physics.model.declarations import declarations_by_key
    from hils.physics.model.machine import resolve_machine

    doc = tomllib.loads(resolve_machine(machine, models_dir).read_text())
    out = []
    for key, p in declarations_by_key(doc).items():
        value = file_value(doc, key)
        value = value if value is not None else p.default
        if value is None:
            continue
        out.append(
            {
                "key": key,
                "unit": p.unit,
                "description": p.description,
                "min": p.minimum,
                "max": p.maximum,
                "value": float(value),
            }
        )
    return out


def check_calibration(cal: Calibration, models_dir: Path | None = None) -> CheckedCalibration:
    """Resolve ``cal`` against the model files (``CampaignErrors`` naming every bad field)."""
    from hils.physics.model.declarations import declarations_by_key
    from hils.physics.model.machine import resolve_machine

    pr = _Problems()
    doc: dict[str, Any] = {}
    try:
        path = resolve_machine(cal.machine, models_dir)
        doc = tomllib.loads(path.read_text())
    except (OSError, ValueError, tomllib.TOMLDecodeError) as exc:
        pr.add("calibration.machine", f"machine {cal.machine!r} cannot be read: {exc}")
    decls = declarations_by_key(doc) if doc else {}
    params = []
    for i, p in enumerate(cal.parameters):
        at = f"parameters[{i}]"
        d = decls.get(p.key)
        if d is None:
            if doc:
                pr.add(f"{at}.key", f"{p.key!r} is not a declared key of machine {cal.machine!r}")
            continue
        fitted = pr.guard(_resolve, p, d, file_value(doc, p.key), at)
        if fitted is not None:
            params.append(fitted)
    reference = None
    try:
        reference = load_reference(cal.cycle, models_dir)
    except NoReference:
        pr.add("calibration.cycle", f"cycle {cal.cycle!r} has no measured reference")
    except (OSError, ValueError) as exc:
        pr.add("calibration.cycle", f"cycle {cal.cycle!r}: {exc}")
    window = (0.0, 0.0)
    if reference is not None:
        window = pr.guard(_window_of, cal, reference, fallback=window)
        simulated = _simulated_signals(cal, models_dir) if doc else set()
        for i, s in enumerate(cal.signals):
            if s.name not in reference.columns:
                have = ", ".join(reference.signals) or "none"
                pr.add(f"signals[{i}].name", f"{s.name!r} is not in the reference ({have})")
            elif simulated and s.name not in simulated:
                pr.add(f"signals[{i}].name", f"{s.name!r} is not a signal of the simulation")
            elif not _has_range(reference, s.name, window):
                pr.add(f"signals[{i}].name", f"{s.name!r} is constant or missing in the window")
    pr.raise_any()
    assert reference is not None
    return CheckedCalibration(cal, tuple(params), reference, window, models_dir)


def _resolve(p: Any, d: Any, in_file: float | None, at: str) -> FittedParameter:
    pr = _Problems()
    lo = p.minimum if p.minimum is not None else d.minimum
    hi = p.maximum if p.maximum is not None else d.maximum
    for k, v in (("min", lo), ("max", hi)):
        if v is None or not math.isfinite(v):
            pr.add(f"{at}.{k}", f"required: {p.key}'s declared range is unbounded on this side")
    if d.minimum is not None and lo is not None and lo < d.minimum:
        pr.add(f"{at}.min", f"below the declared minimum {d.minimum:g} {d.unit}")
    if d.positive and lo is not None and lo <= 0.0:
        pr.add(f"{at}.min", f"{p.key} must be > 0")
    if d.maximum is not None and hi is not None and hi > d.maximum:
        pr.add(f"{at}.max", f"above the declared maximum {d.maximum:g} {d.unit}")
    if lo is not None and hi is not None and not lo < hi:
        pr.add(f"{at}.max", f"must be above min ({hi:g} <= {lo:g})")
    value = in_file if in_file is not None else d.default
    initial = p.initial if p.initial is not None else value
    if initial is None:
        pr.add(f"{at}.initial", "required: the machine file has no value for this key")
    elif lo is not None and hi is not None and not lo <= initial <= hi:
        pr.add(f"{at}.initial", f"must lie within [{lo:g}, {hi:g}] (got {initial:g})")
    pr.raise_any()
    return FittedParameter(
        p.key, d.unit, d.description, float(lo), float(hi), float(initial), float(value or 0.0)
    )


def _window_of(cal: Calibration, ref: MeasuredReference) -> tuple[float, float]:
    t0, t1 = float(ref.time_s[0]), float(ref.time_s[-1])
    a, b = cal.window_s if cal.window_s is not None else (t0, t1)
    if a < t0 or b > t1 + 1e-9:
        raise CampaignError(
            "calibration.window_s", f"must lie within the reference's [{t0:g}, {t1:g}] s"
        )
    n = int(np.count_nonzero((ref.time_s >= a) & (ref.time_s <= b)))
    if n < MIN_WINDOW_SAMPLES:
        raise CampaignError(
            "calibration.window_s", f"{n} reference samples: at least {MIN_WINDOW_SAMPLES}"
        )
    return float(a), float(b)


def _has_range(ref: MeasuredReference, name: str, window: tuple[float, float]) -> bool:
    inside = (ref.time_s >= window[0]) & (ref.time_s <= window[1])
    x = ref.columns[name][inside]
    x = x[np.isfinite(x)]
    return len(x) > 1 and float(np.ptp(x)) > 0.0


def _simulated_signals(cal: Calibration, models_dir: Path | None) -> set[str]:
    """The trace signals of the machine in simulation mode (empty when it does not load: the
    parameter errors say why)."""
    from hils.physics.model.machine import load_machine
    from hils.physics.signal_table import build_signal_table

    try:
        return set(build_signal_table(load_machine(cal.machine, models_dir, "simulation")).names)
    except Exception:  # a machine error is reported at calibration.machine by the caller
        return set()
