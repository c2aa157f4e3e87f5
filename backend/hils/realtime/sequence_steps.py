"""The steps of a test sequence (``[[steps]]`` of a campaign) and its ``[sequence]`` table.

Each step is a table with a ``kind`` (docs/test-sequences.md shows one of each)::

    cycle          a duty cycle: cycle (default: the campaign's), repetitions (default 1)
    hold           the pose held (every pilot 0 Pa) and a motor speed target, for duration_s
    speed_profile  the motor speed target linear between points [[t_s, rad/s], ...] from t = 0,
                   pilots 0 Pa; lasts until the last point
    wait           the inputs of the step before held until |signal| (abs = true) or signal is
                   op ("<" or ">") level for hold_s; timeout_s fails the step, then on_timeout
                   "stop" (a controlled stop, default) or "continue"
    fault          a fault from the step's start to its end (duration_s), the inputs held:
                   feedback_loss, speed_offset (value [rad/s]) act on the worker's plant input,
                   any bench; freeze_counter, inverter_fault, dyno_fault on the virtual bench
                   (its control channel; offline: its model)
    set_parameter  write a machine key of ``[sequence] settable`` (value in the key's unit)
                   into the running plant; takes no time

Every error names its field as ``steps[i].key`` (0-based) or ``sequence.key``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .campaign_errors import CampaignError, _Problems

STEP_KINDS = ("cycle", "hold", "speed_profile", "wait", "fault", "set_parameter")
WORKER_FAULTS = ("feedback_loss", "speed_offset")  # the worker's plant input: any bench, offline
BENCH_FAULTS = ("freeze_counter", "inverter_fault", "dyno_fault")  # the virtual bench's
FAULTS = WORKER_FAULTS + BENCH_FAULTS
WAIT_OPS = ("<", ">")
ON_TIMEOUT = ("stop", "continue")
MAX_STEPS = 200
MAX_STEP_S = 3600.0  # longest step (and wait timeout) [s]
MAX_REPETITIONS = 1000
MAX_PROFILE_POINTS = 1000
STEP_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.:-]{0,63}$")

# keys each kind takes besides name and kind
KIND_KEYS: dict[str, tuple[str, ...]] = {
    "cycle": ("cycle", "repetitions"),
    "hold": ("duration_s", "speed_rad_per_s"),
    "speed_profile": ("points",),
    "wait": ("signal", "op", "level", "abs", "hold_s", "timeout_s", "on_timeout"),
    "fault": ("fault", "duration_s", "value"),
    "set_parameter": ("parameter", "value"),
}


@dataclass(frozen=True)
class Step:
    """One parsed step; only the fields of its kind are meaningful (the others keep defaults)."""

    name: str
    kind: str
    cycle: str = ""
    repetitions: int = 1
    duration_s: float = 0.0
    speed_rad_per_s: float = 0.0
    points: tuple[tuple[float, float], ...] = ()
    signal: str = ""
    op: str = "<"
    level: float = 0.0
    use_abs: bool = False
    hold_s: float = 0.0
    timeout_s: float = 0.0
    on_timeout: str = "stop"
    fault: str = ""
    value: float = 0.0
    parameter: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The step as its TOML/JSON table (its kind's keys only)."""
        out: dict[str, Any] = {"name": self.name, "kind": self.kind}
        for key in KIND_KEYS[self.kind]:
            if key == "value" and self.kind == "fault" and self.fault != "speed_offset":
                continue
            attr = "use_abs" if key == "abs" else key
            v = getattr(self, attr)
            out[key] = [list(p) for p in v] if key == "points" else v
        return out


@dataclass(frozen=True)
class SequenceChoice:
    """``[sequence]``: the machine keys set_parameter steps may write."""

    settable: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        return {"settable": list(self.settable)}


def _finite(v: Any, at: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise CampaignError(at, f"must be a finite number (got {v!r})")
    return float(v)


def _span(v: Any, at: str, allow_zero: bool = False) -> float:
    x = _finite(v, at)
    if not (x >= 0.0 if allow_zero else x > 0.0) or x > MAX_STEP_S:
        lo = ">= 0" if allow_zero else "> 0"
        raise CampaignError(at, f"must be {lo} and at most {MAX_STEP_S:g} s (got {v!r})")
    return x


def _points(v: Any, at: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(v, list) or not 2 <= len(v) <= MAX_PROFILE_POINTS:
        raise CampaignError(at, f"must be a list of 2 to {MAX_PROFILE_POINTS} [t_s, rad/s] pairs")
    out: list[tuple[float, float]] = []
    for j, p in enumerate(v):
        if not isinstance(p, list) or len(p) != 2:
            raise CampaignError(f"{at}[{j}]", "must be a pair [t_s, speed_rad_per_s]")
        t, w = _finite(p[0], f"{at}[{j}][0]"), _finite(p[1], f"{at}[{j}][1]")
        if j == 0 and t != 0.0:
            raise CampaignError(f"{at}[0][0]", "the first point is at t = 0 s")
        if out and t <= out[-1][0]:
            raise CampaignError(f"{at}[{j}][0]", "times must increase")
        out.append((t, w))
    if out[-1][0] > MAX_STEP_S:
        raise CampaignError(f"{at}[{len(out) - 1}][0]", f"at most {MAX_STEP_S:g} s")
    return tuple(out)


def _choice(v: Any, allowed: Sequence[str], at: str) -> str:
    if v not in allowed:
        raise CampaignError(at, f"must be one of {', '.join(allowed)} (got {v!r})")
    return str(v)


def _step(t: Any, i: int, settable: Sequence[str], pr: _Problems) -> Step | None:
    at = f"steps[{i}]"
    if not isinstance(t, Mapping):
        pr.add(at, "must be a table")
        return None
    kind = t.get("kind")
    if kind not in STEP_KINDS:
        pr.add(f"{at}.kind", f"must be one of {', '.join(STEP_KINDS)} (got {kind!r})")
        return None
    name = t.get("name", f"step-{i + 1}")
    if not isinstance(name, str) or not STEP_NAME_RE.fullmatch(name):
        pr.add(f"{at}.name", "letters, digits, space, '.', ':', '-' and '_', 1-64 long")
        name = f"step-{i + 1}"
    keys = KIND_KEYS[kind]
    for k in t:
        if k not in ("name", "kind", *keys):
            pr.add(f"{at}.{k}", f"does not apply to kind {kind} (known: {', '.join(keys)})")
    f: dict[str, Any] = {}
    g = pr.guard
    if kind == "cycle":
        c = t.get("cycle", "")
        if not isinstance(c, str):
            pr.add(f"{at}.cycle", "must be text (a cycle name)")
        else:
            f["cycle"] = c
        r = t.get("repetitions", 1)
        if isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= MAX_REPETITIONS:
            pr.add(f"{at}.repetitions", f"an integer from 1 to {MAX_REPETITIONS} (got {r!r})")
        else:
            f["repetitions"] = r
    elif kind == "hold":
        f["duration_s"] = g(_span, t.get("duration_s"), f"{at}.duration_s", fallback=1.0)
        f["speed_rad_per_s"] = g(
            _finite, t.get("speed_rad_per_s", 0.0), f"{at}.speed_rad_per_s", fallback=0.0
        )
    elif kind == "speed_profile":
        f["points"] = g(_points, t.get("points"), f"{at}.points", fallback=((0.0, 0.0), (1, 0)))
    elif kind == "wait":
        s = t.get("signal")
        if not isinstance(s, str) or not s:
            pr.add(f"{at}.signal", "required: a plant signal name")
        else:
            f["signal"] = s
        f["op"] = g(_choice, t.get("op", "<"), WAIT_OPS, f"{at}.op", fallback="<")
        f["level"] = g(_finite, t.get("level"), f"{at}.level", fallback=0.0)
        a = t.get("abs", False)
        if not isinstance(a, bool):
            pr.add(f"{at}.abs", "must be true or false")
        else:
            f["use_abs"] = a
        f["hold_s"] = g(_span, t.get("hold_s", 0.0), f"{at}.hold_s", True, fallback=0.0)
        f["timeout_s"] = g(_span, t.get("timeout_s"), f"{at}.timeout_s", fallback=1.0)
        f["on_timeout"] = g(
            _choice, t.get("on_timeout", "stop"), ON_TIMEOUT, f"{at}.on_timeout", fallback="stop"
        )
    elif kind == "fault":
        f["fault"] = g(_choice, t.get("fault"), FAULTS, f"{at}.fault", fallback="feedback_loss")
        f["duration_s"] = g(_span, t.get("duration_s"), f"{at}.duration_s", fallback=1.0)
        f["value"] = g(_finite, t.get("value", 0.0), f"{at}.value", fallback=0.0)
        if f["fault"] == "speed_offset" and f["value"] == 0.0 and "value" in t:
            pr.add(f"{at}.value", "a speed offset of 0 rad/s injects nothing")
        elif f["fault"] != "speed_offset" and "value" in t:
            pr.add(f"{at}.value", "only a speed_offset fault takes a value")
    else:  # set_parameter
        p = t.get("parameter")
        if p not in settable:
            allowed = ", ".join(settable) or "none: list keys in [sequence] settable"
            pr.add(f"{at}.parameter", f"must be a key of [sequence] settable ({allowed})")
        else:
            f["parameter"] = p
        f["value"] = g(_finite, t.get("value"), f"{at}.value", fallback=0.0)
    return Step(name=name, kind=kind, **{k: v for k, v in f.items() if v is not None})


def parse_sequence(
    steps_doc: Any, sequence_doc: Any
) -> tuple[tuple[Step, ...], SequenceChoice, list[CampaignError]]:
    """The steps and the ``[sequence]`` table of a campaign document, and every error found."""
    pr = _Problems()
    settable: tuple[str, ...] = ()
    if sequence_doc is not None:
        if not isinstance(sequence_doc, Mapping):
            pr.add("sequence", "must be a table")
        else:
            for k in sequence_doc:
                if k != "settable":
                    pr.add(f"sequence.{k}", "unknown key (known: settable)")
            s = sequence_doc.get("settable", [])
            if not isinstance(s, list) or not all(isinstance(x, str) and x for x in s):
                pr.add("sequence.settable", "must be a list of machine keys")
            else:
                settable = tuple(s)
    steps: list[Step] = []
    if steps_doc is not None:
        if not isinstance(steps_doc, list):
            pr.add("steps", "must be an array of tables ([[steps]])")
        elif len(steps_doc) > MAX_STEPS:
            pr.add("steps", f"at most {MAX_STEPS} steps (got {len(steps_doc)})")
        else:
            seen: set[str] = set()
            for i, t in enumerate(steps_doc):
                st = _step(t, i, settable, pr)
                if st is None:
                    continue
                if st.name in seen:
                    pr.add(f"steps[{i}].name", f"step name {st.name!r} is used twice")
                seen.add(st.name)
                steps.append(st)
    return tuple(steps), SequenceChoice(settable), pr.errors
