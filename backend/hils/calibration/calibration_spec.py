"""Calibration documents: which machine parameters to fit to which measured signals of an
imported cycle. TOML for ``hils calibrate``, the same structure as a JSON object over REST::

    [calibration]
    name = "boom-hose-losses"          # identifier: letters, digits, - _ .
    machine = "excavator-20t"          # models/machines/<machine>/machine.toml
    cycle = "field-log-1"              # an imported cycle with a measured reference
    window_s = [1.0, 15.0]             # on the cycle's time axis (default: the whole cycle)
    dt_s = 0.002                       # solver step of each simulation (10 us - 20 ms)
    method = "least_squares"           # or "differential_evolution" (non-smooth cases)
    max_evaluations = 200              # simulations at most
    delay = "estimate"                 # or a number [s]: the measurement's delay behind the
                                       # model (estimated once on the initial model)
    write_machine = true               # false: no new machine version is written

    [[parameters]]
    key = "cylinders.boom.coulomb_friction_N"   # a declared key (as machine_overrides)
    min = 500.0                        # within the declared range; default: that range
    max = 8000.0
    initial = 3000.0                   # default: the machine file's value

    [[signals]]
    name = "boom_stroke_m"             # a signal of the reference and of the simulation
    weight = 1.0

``parse_calibration`` checks the structure, ``check_calibration`` the names against the model
files (the machine's declarations, the cycle's reference, the simulation's signals); both
report every error at once (``CampaignErrors``), each at its dotted path
(``parameters[0].min``, ``calibration.cycle``, ``signals[1].name``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hils.realtime.campaign_errors import CampaignError, _Problems
from hils.studies.document_fields import count_at, number_at, table_at, text_at, unknown_keys

METHODS = ("least_squares", "differential_evolution")
SECTIONS = ("calibration", "parameters", "signals")
HEAD_KEYS = (
    "name",
    "machine",
    "cycle",
    "window_s",
    "dt_s",
    "method",
    "max_evaluations",
    "delay",
    "write_machine",
)
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
SIGNAL_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,79}$")
MIN_DT_S, MAX_DT_S, DEFAULT_DT_S = 1e-5, 0.02, 0.002  # the simulation bounds of the studies
MAX_EVALUATIONS, DEFAULT_MAX_EVALUATIONS = 5000, 200
MAX_PARAMETERS = 12
MAX_SIGNALS = 16
MAX_DELAY_S = 5.0  # a given delay: |delay| at most this [s]
MIN_WINDOW_SAMPLES = 10  # reference samples in the window


@dataclass(frozen=True)
class CalibrationParameter:
    """One fitted machine parameter: its dotted key [its unit], bounds and start (None: the
    declared range, the machine file's value)."""

    key: str
    minimum: float | None = None
    maximum: float | None = None
    initial: float | None = None


@dataclass(frozen=True)
class CalibrationSignal:
    """One compared signal (a reference column and a simulation trace signal) and its weight."""

    name: str
    weight: float = 1.0


@dataclass(frozen=True)
class Calibration:
    """A parsed calibration document; ``to_dict`` gives the document back."""

    name: str
    machine: str
    cycle: str
    parameters: tuple[CalibrationParameter, ...]
    signals: tuple[CalibrationSignal, ...]
    window_s: tuple[float, float] | None = None
    dt_s: float = DEFAULT_DT_S
    method: str = "least_squares"
    max_evaluations: int = DEFAULT_MAX_EVALUATIONS
    delay_s: float | None = None  # None: estimated
    write_machine: bool = True

    def to_dict(self) -> dict[str, Any]:
        head: dict[str, Any] = {
            "name": self.name,
            "machine": self.machine,
            "cycle": self.cycle,
            "dt_s": self.dt_s,
            "method": self.method,
            "max_evaluations": self.max_evaluations,
            "delay": "estimate" if self.delay_s is None else self.delay_s,
            "write_machine": self.write_machine,
        }
        if self.window_s is not None:
            head["window_s"] = list(self.window_s)
        params = []
        for p in self.parameters:
            d: dict[str, Any] = {"key": p.key}
            d.update({k: v for k, v in (("min", p.minimum), ("max", p.maximum)) if v is not None})
            if p.initial is not None:
                d["initial"] = p.initial
            params.append(d)
        return {
            "calibration": head,
            "parameters": params,
            "signals": [{"name": s.name, "weight": s.weight} for s in self.signals],
        }


# ---------------------------------------------------------------------------- parse
def parse_calibration(doc: Mapping[str, Any]) -> Calibration:
    """Validate the document's structure; every invalid field reported at once."""
    pr = _Problems()
    if not isinstance(doc, Mapping):
        raise CampaignError("calibration", "the document must be a table")
    unknown_keys(doc, "", SECTIONS, pr)
    head = pr.guard(table_at, doc, "calibration", fallback={})
    unknown_keys(head, "calibration", HEAD_KEYS, pr)
    names = {}
    for key, what in (
        ("name", "the calibration's name"),
        ("machine", "the machine to calibrate (models/machines)"),
        ("cycle", "an imported cycle with a measured reference"),
    ):
        v = pr.guard(text_at, head, key, "calibration", fallback="") if key in head else ""
        if not NAME_RE.match(v or ""):
            pr.add(f"calibration.{key}", f"required: {what}; 1-64 letters, digits, - _ .")
        names[key] = v or ""
    window = pr.guard(_window, head, fallback=None) if "window_s" in head else None
    dt = DEFAULT_DT_S
    if "dt_s" in head:
        dt = pr.guard(number_at, head, "dt_s", "calibration", fallback=dt)
        if not MIN_DT_S <= dt <= MAX_DT_S:
            pr.add("calibration.dt_s", f"must be between {MIN_DT_S:g} and {MAX_DT_S:g} s")
    method = "least_squares"
    if "method" in head:
        method = pr.guard(text_at, head, "method", "calibration", METHODS, fallback=method)
    evals = DEFAULT_MAX_EVALUATIONS
    if "max_evaluations" in head:
        evals = pr.guard(
            count_at, head, "max_evaluations", "calibration", 2, MAX_EVALUATIONS, fallback=evals
        )
    delay = pr.guard(_delay, head, fallback=None) if "delay" in head else None
    write = head.get("write_machine", True)
    if not isinstance(write, bool):
        pr.add("calibration.write_machine", "must be true or false")
        write = True
    params = _parameters(doc, pr)
    signals = _signals(doc, pr)
    if params and evals < len(params) + 1:
        pr.add(
            "calibration.max_evaluations",
            f"at least {len(params) + 1} for {len(params)} parameter(s): the base point and "
            "one finite-difference column each",
        )
    pr.raise_any()
    return Calibration(
        name=names["name"],
        machine=names["machine"],
        cycle=names["cycle"],
        parameters=params,
        signals=signals,
        window_s=window,
        dt_s=dt,
        method=method,
        max_evaluations=evals,
        delay_s=delay,
        write_machine=write,
    )


def _window(head: Mapping[str, Any]) -> tuple[float, float]:
    v = head["window_s"]
    ok = isinstance(v, list) and len(v) == 2
    nums = [x for x in v if isinstance(x, int | float) and not isinstance(x, bool)] if ok else []
    if len(nums) != 2 or not all(math.isfinite(x) for x in nums):
        raise CampaignError("calibration.window_s", "must be [start_s, end_s], two numbers")
    a, b = float(nums[0]), float(nums[1])
    if not 0.0 <= a < b:
        raise CampaignError("calibration.window_s", f"must have 0 <= start < end (got {v!r})")
    return a, b


def _delay(head: Mapping[str, Any]) -> float | None:
    v = head["delay"]
    if v == "estimate":
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise CampaignError("calibration.delay", f'must be "estimate" or a number [s] (got {v!r})')
    if abs(v) > MAX_DELAY_S:
        raise CampaignError("calibration.delay", f"|delay| must be <= {MAX_DELAY_S:g} s")
    return float(v)


def _parameters(doc: Mapping[str, Any], pr: _Problems) -> tuple[CalibrationParameter, ...]:
    raw = doc.get("parameters", [])
    if not isinstance(raw, list) or not raw:
        pr.add("parameters", "required: a list of at least one parameter table ([[parameters]])")
        return ()
    if len(raw) > MAX_PARAMETERS:
        pr.add("parameters", f"at most {MAX_PARAMETERS} parameters (got {len(raw)})")
        return ()
    out, seen = [], set()
    for i, t in enumerate(raw):
        at = f"parameters[{i}]"
        if not isinstance(t, Mapping):
            pr.add(at, "must be a table with key (and optional min, max, initial)")
            continue
        unknown_keys(t, at, ("key", "min", "max", "initial"), pr)
        key = pr.guard(text_at, t, "key", at, fallback="") if "key" in t else ""
        if not key:
            pr.add(f"{at}.key", "required: a declared machine key (as in machine_overrides)")
        elif key in seen:
            pr.add(f"{at}.key", f"{key} is fitted twice")
        seen.add(key)
        nums = {k: pr.guard(number_at, t, k, at) if k in t else None for k in ("min", "max")}
        initial = pr.guard(number_at, t, "initial", at) if "initial" in t else None
        lo, hi = nums["min"], nums["max"]
        if lo is not None and hi is not None and not lo < hi:
            pr.add(f"{at}.max", f"must be above min ({hi:g} <= {lo:g})")
        out.append(CalibrationParameter(key, lo, hi, initial))
    return tuple(out)


def _signals(doc: Mapping[str, Any], pr: _Problems) -> tuple[CalibrationSignal, ...]:
    raw = doc.get("signals", [])
    if not isinstance(raw, list) or not raw:
        pr.add("signals", "required: a list of at least one signal table ([[signals]])")
        return ()
    if len(raw) > MAX_SIGNALS:
        pr.add("signals", f"at most {MAX_SIGNALS} signals (got {len(raw)})")
        return ()
    out, seen = [], set()
    for i, t in enumerate(raw):
        at = f"signals[{i}]"
        if not isinstance(t, Mapping):
            pr.add(at, "must be a table with name (and optional weight)")
            continue
        unknown_keys(t, at, ("name", "weight"), pr)
        name = pr.guard(text_at, t, "name", at, fallback="") if "name" in t else ""
        if not SIGNAL_RE.match(name or ""):
            pr.add(f"{at}.name", "required: a signal name (letters, digits, _)")
        elif name in seen:
            pr.add(f"{at}.name", f"{name} is listed twice")
        seen.add(name)
        weight = pr.guard(number_at, t, "weight", at, fallback=1.0) if "weight" in t else 1.0
        if not weight > 0.0:
            pr.add(f"{at}.weight", "must be > 0")
        out.append(CalibrationSignal(name, float(weight)))
    return tuple(out)
