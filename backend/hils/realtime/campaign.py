"""Campaign files: what one run (or a series of repetitions) of the HILS or the simulation is.

A campaign is a TOML file (``models/campaigns/*.toml``) or the same document as JSON in the
console's database; ``parse_campaign`` validates either and every error names the field::

    [campaign]
    name = "demo-hils"                 # identifier, letters, digits, - and _
    description = "..."
    mode = "hils"                      # "hils": the real-time loop against a bench
                                       # "simulation": offline, motor and inverter simulated
    machine = "excavator-20t"          # models/machines/<machine>/machine.toml
    cycle = "digging-90deg"            # models/cycles/<cycle>.csv
    repetitions = 1                    # the cycle played back to back this many times

    [machine_overrides]                # dotted keys of the machine file, numbers only
    "motor.rotor_inertia_kg_m2" = 0.16

    [solver]
    dt_s = 0.001                       # plant step; in hils mode also the loop period
    scheme = "monolithic"              # or "cosim" (simulation mode only)

    [bench]                            # hils mode
    name = "virtual-bench"             # models/benches/<name>.toml + .dbc
    start_virtual = true               # start `hils bench virtual` for this run
    inertia_compensation = true        # subtract J_dyno * measured acceleration from the command
    delay_compensation_s = 0.002       # drive the plant with the speed extrapolated this far

    [realtime]                         # hils mode; each is applied when the OS permits it
    cpu = 1                            # CPU affinity of the worker (-1: none); unset: the
                                       # bench file's [realtime] worker_cpu, the only other choice
    fifo_priority = 80                 # SCHED_FIFO priority (0: none); unset: the bench file's
                                       # worker_fifo_priority, which is also the highest allowed
    lock_memory = true                 # mlockall
    require_host_check = false         # arm only after a passing `hils rt check` of the
    host_check_max_age_s = 3600        # worker's CPU no older than this (else a 5 s check runs)

    [limits]                           # safety limits (realtime/safety_config.py)
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .campaign_bounds import FieldBound, bound_in_any_mode, bound_of
from .campaign_errors import CampaignError, CampaignErrors, _Problems
from .sequence_steps import SequenceChoice, Step, parse_sequence

MODES = ("hils", "simulation")
SCHEMES = ("monolithic", "cosim")
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
SECTIONS = (
    "campaign",
    "machine_overrides",
    "solver",
    "bench",
    "realtime",
    "limits",
    "sequence",
    "steps",
    "assessments",
)


@dataclass(frozen=True)
class BenchChoice:
    name: str = "virtual-bench"
    start_virtual: bool = True
    inertia_compensation: bool = True
    delay_compensation_s: float = 0.002


@dataclass(frozen=True)
class RealtimeChoice:
    """The worker's real-time placement asked by the campaign; None: the bench file's
    ``[realtime]`` value (``resolve`` gives the values in force)."""

    cpu: int | None = None
    fifo_priority: int | None = None
    lock_memory: bool = True
    require_host_check: bool = False
    host_check_max_age_s: float = 3600.0

    def resolve(self, host: Any) -> tuple[int, int]:
        """(cpu, fifo priority) in force on the bench's host (``RealtimeHost``): -1 / 0 = none."""
        cpu = host.worker_cpu if self.cpu is None else self.cpu
        prio = host.worker_fifo_priority if self.fifo_priority is None else self.fifo_priority
        return cpu, prio


@dataclass(frozen=True)
class Campaign:
    name: str
    machine: str
    cycle: str
    mode: str = "hils"
    description: str = ""
    repetitions: int = 1
    machine_overrides: dict[str, float] = field(default_factory=dict)
    dt_s: float = 0.001
    scheme: str = "monolithic"
    bench: BenchChoice = field(default_factory=BenchChoice)
    realtime: RealtimeChoice = field(default_factory=RealtimeChoice)
    limits: dict[str, Any] = field(default_factory=dict)
    # a test (docs/test-sequences.md): its steps (none: the cycle, repetitions times), the
    # machine keys its set_parameter steps may write, and its assessments (tables)
    steps: tuple[Step, ...] = ()
    sequence: SequenceChoice = field(default_factory=SequenceChoice)
    assessments: tuple[dict[str, Any], ...] = ()

    @property
    def is_test(self) -> bool:
        """A campaign with steps or assessments: a test with a verdict and a report."""
        return bool(self.steps or self.assessments)

    def to_dict(self) -> dict[str, Any]:
        """The campaign as the nested document ``parse_campaign`` reads (JSON/TOML-ready)."""
        d = asdict(self)
        return {
            "campaign": {
                k: d[k] for k in ("name", "description", "mode", "machine", "cycle", "repetitions")
            },
            "machine_overrides": dict(self.machine_overrides),
            "solver": {"dt_s": self.dt_s, "scheme": self.scheme},
            "bench": d["bench"],
            "realtime": {k: v for k, v in d["realtime"].items() if v is not None},
            "limits": d["limits"],
        } | self._test_dict()

    def _test_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.sequence.settable:
            out["sequence"] = self.sequence.to_dict()
        if self.steps:
            out["steps"] = [s.to_dict() for s in self.steps]
        if self.assessments:
            out["assessments"] = [dict(a) for a in self.assessments]
        return out


def _table(doc: Mapping[str, Any], key: str, required: bool = False) -> Mapping[str, Any]:
    t = doc.get(key)
    if t is None and not required:
        return {}
    if not isinstance(t, Mapping):
        raise CampaignError(key, "missing table" if t is None else "must be a table")
    return t


def _check_keys(t: Mapping[str, Any], allowed: tuple[str, ...], at: str) -> None:
    unknown = [
        CampaignError(f"{at}.{k}", "unknown key (known: " + ", ".join(allowed) + ")")
        for k in t
        if k not in allowed
    ]
    if unknown:
        raise CampaignErrors(unknown)


def _str(t: Mapping[str, Any], key: str, at: str, default: str | None = None) -> str:
    v = t.get(key, default)
    if not isinstance(v, str) or not v:
        raise CampaignError(f"{at}.{key}", "required text" if v is None else "must be text")
    return v


def _bool(t: Mapping[str, Any], key: str, at: str, default: bool) -> bool:
    v = t.get(key, default)
    if not isinstance(v, bool):
        raise CampaignError(f"{at}.{key}", "must be true or false")
    return v


def _number(t: Mapping[str, Any], key: str, at: str, default: float) -> float:
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise CampaignError(f"{at}.{key}", f"must be a finite number (got {v!r})")
    return float(v)


def _bounded(t: Mapping[str, Any], bound: FieldBound) -> Any:
    """The value of ``bound.path`` in table ``t`` (its default when left out), in its range."""
    at, key = bound.path.rsplit(".", 1)
    v = t.get(key, bound.default)
    if v is None and bound.default is None:
        return None
    if bound.integer and (isinstance(v, bool) or not isinstance(v, int)):
        raise CampaignError(bound.path, "must be an integer")
    x = _number(t, key, at, math.nan if bound.default is None else bound.default)
    if not bound.minimum <= x <= bound.maximum:
        raise CampaignError(bound.path, f"{bound.message()} (got {v!r})")
    return v if bound.integer else x


def parse_campaign(doc: Mapping[str, Any]) -> Campaign:
    """Validate the structure and ranges of a campaign document (no files are read).

    Every invalid field is reported at once (``CampaignErrors``, a ``CampaignError``).
    ``check_campaign`` then checks it against the model files (machine, cycle, overrides, bench,
    limits against the bench's ratings).
    """
    c, errors = parse_campaign_all(doc)
    if errors:
        raise CampaignErrors(errors)
    return c


def parse_campaign_all(doc: Mapping[str, Any]) -> tuple[Campaign, list[CampaignError]]:
    """The campaign of ``doc`` with every invalid field replaced by its default (or an empty
    name), and the errors found, in document order; the campaign is only meaningful when there
    are none, but can still be checked against the model files to find the other errors."""
    if not isinstance(doc, Mapping):
        bad = CampaignError("campaign", "the document must be a table")
        return Campaign(name="", machine="", cycle=""), [bad]
    pr = _Problems()
    pr.guard(_check_keys, doc, SECTIONS, "campaign file")
    c = pr.guard(_table, doc, "campaign", True, fallback={})
    pr.guard(
        _check_keys,
        c,
        ("name", "description", "mode", "machine", "cycle", "repetitions"),
        "campaign",
    )
    name = pr.guard(_str, c, "name", "campaign", fallback="")
    if name and not NAME_RE.fullmatch(name):
        pr.add("campaign.name", "letters, digits, '.', '-' and '_' only, 1-64 long")
    mode = pr.guard(_str, c, "mode", "campaign", "hils", fallback="hils")
    if mode not in MODES:
        pr.add("campaign.mode", f"must be one of {', '.join(MODES)} (got {mode!r})")
        mode = "hils"
    description = c.get("description", "")
    if not isinstance(description, str):
        pr.add("campaign.description", "must be text")
    reps = pr.guard(_bounded, c, bound_in_any_mode("campaign.repetitions"), fallback=1)
    machine = pr.guard(_str, c, "machine", "campaign", fallback="")
    cycle = pr.guard(_str, c, "cycle", "campaign", fallback="")
    ov = pr.guard(_table, doc, "machine_overrides", fallback={})
    overrides: dict[str, float] = {}
    for k in ov:
        v = pr.guard(_number, ov, k, "machine_overrides", math.nan)
        if v is not None:
            overrides[str(k)] = v
    s = pr.guard(_table, doc, "solver", fallback={})
    pr.guard(_check_keys, s, ("dt_s", "scheme"), "solver")
    dt = pr.guard(_bounded, s, bound_of("solver.dt_s", mode), fallback=0.001)
    scheme = pr.guard(_str, s, "scheme", "solver", "monolithic", fallback="monolithic")
    if scheme not in SCHEMES:
        pr.add("solver.scheme", f"must be one of {', '.join(SCHEMES)}")
    elif mode == "hils" and scheme != "monolithic":
        pr.add("solver.scheme", "the HILS loop runs the monolithic scheme only")
    b = pr.guard(_table, doc, "bench", fallback={})
    pr.guard(
        _check_keys,
        b,
        ("name", "start_virtual", "inertia_compensation", "delay_compensation_s"),
        "bench",
    )
    bench = BenchChoice(
        pr.guard(_str, b, "name", "bench", "virtual-bench", fallback="virtual-bench"),
        pr.guard(_bool, b, "start_virtual", "bench", True, fallback=True),
        pr.guard(_bool, b, "inertia_compensation", "bench", True, fallback=True),
        pr.guard(_bounded, b, bound_in_any_mode("bench.delay_compensation_s"), fallback=0.0),
    )
    r = pr.guard(_table, doc, "realtime", fallback={})
    pr.guard(
        _check_keys,
        r,
        ("cpu", "fifo_priority", "lock_memory", "require_host_check", "host_check_max_age_s"),
        "realtime",
    )
    rt = RealtimeChoice(
        pr.guard(_bounded, r, bound_in_any_mode("realtime.cpu")),
        pr.guard(_bounded, r, bound_in_any_mode("realtime.fifo_priority")),
        pr.guard(_bool, r, "lock_memory", "realtime", True, fallback=True),
        pr.guard(_bool, r, "require_host_check", "realtime", False, fallback=False),
        pr.guard(_bounded, r, bound_in_any_mode("realtime.host_check_max_age_s"), fallback=3600.0),
    )
    limits = dict(pr.guard(_table, doc, "limits", fallback={}))
    steps, sequence, step_errors = parse_sequence(doc.get("steps"), doc.get("sequence"))
    pr.errors.extend(step_errors)
    assessments = _assessment_tables(doc.get("assessments"), steps, pr)
    c = Campaign(
        name=name,
        machine=machine,
        cycle=cycle,
        mode=mode,
        description=description,
        repetitions=reps,
        machine_overrides=overrides,
        dt_s=dt,
        scheme=scheme,
        bench=bench,
        realtime=rt,
        limits=limits,
        steps=steps,
        sequence=sequence,
        assessments=assessments,
    )
    return c, pr.errors


def _assessment_tables(
    doc: Any, steps: tuple[Step, ...], pr: _Problems
) -> tuple[dict[str, Any], ...]:
    """The ``[[assessments]]`` tables, validated (``assessment_spec``); errors go to ``pr``."""
    if doc is None:
        return ()
    from .assessment_spec import parse_assessments

    names = [s.name for s in steps] or ["cycle"]
    parsed, errors = parse_assessments(doc, names)
    pr.errors.extend(errors)
    return tuple(a.to_dict() for a in parsed)


def load_campaign(path: str | Path) -> Campaign:
    """Read a campaign file: TOML, or JSON when it ends in ``.json`` (the document the
    console's REST API stores and returns); errors name the file and the field."""
    import json

    p = Path(path)
    try:
        text = p.read_text()
        doc = json.loads(text) if p.suffix.lower() == ".json" else tomllib.loads(text)
    except FileNotFoundError as exc:
        raise CampaignError("file", f"campaign file not found: {p}") from exc
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise CampaignError("file", f"{p}: {exc}") from exc
    return parse_campaign(doc)


# The check against the model files lives in campaign_check (re-exported here for callers).
from .campaign_check import CHECK_PARTS, check_campaign, check_realtime  # noqa: E402

__all__ = [
    "CHECK_PARTS",
    "MODES",
    "NAME_RE",
    "SCHEMES",
    "SECTIONS",
    "BenchChoice",
    "Campaign",
    "CampaignError",
    "CampaignErrors",
    "RealtimeChoice",
    "check_campaign",
    "check_realtime",
    "load_campaign",
    "parse_campaign",
    "parse_campaign_all",
]
