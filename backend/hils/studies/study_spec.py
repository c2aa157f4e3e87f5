"""Study documents: a campaign, a parameter space and the outputs to record (docs/studies.md).

A study is TOML (``models/studies/*.toml``) or the same document as JSON in the console's
database; ``parse_study`` reads either and every error names the field (``CampaignError`` /
``CampaignErrors``, the console's 422)::

    [study]
    name = "reducer-payload"            # identifier: letters, digits, - _ .
    description = "..."
    campaign = "demo-simulation"        # the campaign each point varies (run in simulation mode)

    [space]
    design = "lhs"                      # grid | list | random | lhs | sobol | montecarlo
                                        # | saltelli (Sobol indices) | morris (Morris indices)
    samples = 64                        # random, lhs, sobol, montecarlo: points; saltelli:
                                        # base samples N (N (D + 2) points); morris: trajectories
                                        # (r (D + 1) points)
    seed = 1                            # the sampling's seed (the same study: the same points)

    [[parameters]]
    key = "reducer.torsional_stiffness_N_m_per_rad"   # a machine key (as machine_overrides),
                                        # "solver.dt_s" or "cycle.time_scale"
    min = 2.5e7                         # a range (every design but list / montecarlo) ...
    max = 1.0e8
    levels = 3                          # grid over a range: this many values
    scale = "log"                       # linear (default) or log spacing / sampling
    # values = [2.5e7, 5e7, 1e8]        # ... or explicit values (grid, list)
    # distribution = "normal"           # montecarlo: uniform (min, max), normal (mean, std,
    # mean = 5e7                        # optional min/max truncation), lognormal (median,
    # std = 5e6                         # sigma), triangular (min, mode, max)

    [outputs]
    figures = ["shaft_torque_peak_Nm", "swing_energy_recovered_J"]   # run summary figures
    assessments = true                  # a test campaign: each assessment's measured value
    trace_signals = ["shaft_torque_Nm"] # a decimated trace per point (none: no trace)
    trace_every_s = 0.05

    [execution]
    points_per_task = 0                 # points batched into one Dask task (0: automatic)

Which keys exist, their units and ranges come from the machine's declarations: a study is
checked against its campaign (``check_study``) before any point runs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hils.realtime.campaign_errors import CampaignError, _Problems

from .document_fields import count_at, names_at, number_at, table_at, text_at, unknown_keys
from .parameter_spec import StudyParameter, parameter_dict, parse_parameters

DESIGNS = ("grid", "list", "random", "lhs", "sobol", "montecarlo", "saltelli", "morris")
SAMPLED_DESIGNS = ("random", "lhs", "sobol", "montecarlo", "saltelli", "morris")
SECTIONS = ("study", "space", "parameters", "outputs", "execution")
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
MAX_POINTS = 100_000  # ~1.4 h of the 16 s cycle at 10 ms on a 20-worker cluster
MAX_SAMPLES = 100_000
MAX_TRACE_SIGNALS = 16
MIN_TRACE_EVERY_S, MAX_TRACE_EVERY_S = 0.001, 1.0
MAX_POINTS_PER_TASK = 1000
DEFAULT_FIGURES = (
    "shaft_torque_peak_Nm",
    "shaft_torque_rms_Nm",
    "swing_energy_in_J",
    "swing_energy_recovered_J",
    "electrical_energy_drawn_J",
    "electrical_energy_regenerated_J",
)


@dataclass(frozen=True)
class StudyOutputs:
    """What each point records: summary figures, assessments (a test campaign), a trace."""

    figures: tuple[str, ...] = DEFAULT_FIGURES
    assessments: bool = True
    trace_signals: tuple[str, ...] = ()
    trace_every_s: float = 0.05


@dataclass(frozen=True)
class Study:
    """A parsed study document (``parse_study``); ``to_dict`` gives the document back."""

    name: str
    campaign: str
    design: str
    parameters: tuple[StudyParameter, ...]
    description: str = ""
    samples: int | None = None
    seed: int = 0
    outputs: StudyOutputs = field(default_factory=StudyOutputs)
    points_per_task: int = 0

    def to_dict(self) -> dict[str, Any]:
        space: dict[str, Any] = {"design": self.design, "seed": self.seed}
        if self.samples is not None:
            space["samples"] = self.samples
        return {
            "study": {
                "name": self.name,
                "description": self.description,
                "campaign": self.campaign,
            },
            "space": space,
            "parameters": [parameter_dict(p) for p in self.parameters],
            "outputs": {
                "figures": list(self.outputs.figures),
                "assessments": self.outputs.assessments,
                "trace_signals": list(self.outputs.trace_signals),
                "trace_every_s": self.outputs.trace_every_s,
            },
            "execution": {"points_per_task": self.points_per_task},
        }


# ---------------------------------------------------------------------------- parse
def parse_study(doc: Mapping[str, Any]) -> Study:
    """Validate a study document (the TOML read, or the console's JSON); every invalid field
    is reported at once (``CampaignErrors``), each naming its dotted path (``parameters[1].min``).
    The names in it (campaign, machine keys, figures) are checked by ``check_study``."""
    pr = _Problems()
    if not isinstance(doc, Mapping):
        raise CampaignError("study", "the document must be a table")
    unknown_keys(doc, "", SECTIONS, pr)
    head = pr.guard(table_at, doc, "study", fallback={})
    unknown_keys(head, "study", ("name", "description", "campaign"), pr)
    name = pr.guard(text_at, head, "name", "study", fallback="") if "name" in head else ""
    if not NAME_RE.match(name):
        pr.add(
            "study.name", "required: 1-64 letters, digits, '-', '_' or '.', first a letter or digit"
        )
    description = str(
        pr.guard(text_at, head, "description", "study", fallback="")
        if "description" in head
        else ""
    )
    if len(description) > 2000:
        pr.add("study.description", "at most 2000 characters")
    campaign = (
        pr.guard(text_at, head, "campaign", "study", fallback="") if "campaign" in head else ""
    )
    if not NAME_RE.match(campaign):
        pr.add("study.campaign", "required: the name of the campaign each point varies")

    space = pr.guard(table_at, doc, "space", fallback={})
    unknown_keys(space, "space", ("design", "samples", "seed"), pr)
    design = (
        pr.guard(text_at, space, "design", "space", DESIGNS, fallback="")
        if "design" in space
        else ""
    )
    if "design" not in space:
        pr.add("space.design", f"required: one of {', '.join(DESIGNS)}")
    samples = None
    if "samples" in space:
        samples = pr.guard(count_at, space, "samples", "space", 1, MAX_SAMPLES)
    elif design in SAMPLED_DESIGNS:
        pr.add("space.samples", f"required for the {design} design")
    if samples is not None and design in ("grid", "list"):
        pr.add(
            "space.samples", f"the {design} design takes its points from the values, not samples"
        )
    if design == "sobol" and samples is not None and samples & (samples - 1):
        pr.add("space.samples", f"a Sobol sequence needs a power of 2 points (got {samples})")
    seed = (
        pr.guard(count_at, space, "seed", "space", 0, 2**32 - 1, fallback=0)
        if "seed" in space
        else 0
    )

    parameters = parse_parameters(doc, design, pr)
    outputs = pr.guard(_outputs, doc, fallback=StudyOutputs())
    execution = pr.guard(table_at, doc, "execution", fallback={})
    unknown_keys(execution, "execution", ("points_per_task",), pr)
    per_task = 0
    if "points_per_task" in execution:
        per_task = pr.guard(
            count_at, execution, "points_per_task", "execution", 0, MAX_POINTS_PER_TASK, fallback=0
        )
    pr.raise_any()
    study = Study(
        name=name,
        campaign=campaign,
        design=design,
        parameters=parameters,
        description=description,
        samples=samples,
        seed=seed,
        outputs=outputs,
        points_per_task=per_task,
    )
    n = point_count(study)
    if n > MAX_POINTS:
        raise CampaignError("space", f"{n} points: at most {MAX_POINTS} in one study")
    return study


def point_count(study: Study) -> int:
    """How many points the design has (before any is run)."""
    d = len(study.parameters)
    if study.design == "grid":
        return math.prod(len(p.values) or (p.levels or 0) for p in study.parameters)
    if study.design == "list":
        return len(study.parameters[0].values) if study.parameters else 0
    n = study.samples or 0
    if study.design == "saltelli":
        return n * (d + 2)
    if study.design == "morris":
        return n * (d + 1)
    return n


def _outputs(doc: Mapping[str, Any]) -> StudyOutputs:
    pr = _Problems()
    t = table_at(doc, "outputs")
    unknown_keys(t, "outputs", ("figures", "assessments", "trace_signals", "trace_every_s"), pr)
    figures = DEFAULT_FIGURES
    if "figures" in t:
        figures = tuple(pr.guard(names_at, t, "figures", 64, fallback=()))
    assessments = True
    if "assessments" in t:
        if not isinstance(t["assessments"], bool):
            pr.add("outputs.assessments", "must be true or false")
        else:
            assessments = t["assessments"]
    signals: tuple[str, ...] = ()
    if "trace_signals" in t:
        signals = tuple(pr.guard(names_at, t, "trace_signals", MAX_TRACE_SIGNALS, fallback=()))
    every = 0.05
    if "trace_every_s" in t:
        every = pr.guard(number_at, t, "trace_every_s", "outputs", fallback=every)
        if not MIN_TRACE_EVERY_S <= every <= MAX_TRACE_EVERY_S:
            pr.add(
                "outputs.trace_every_s",
                f"must be between {MIN_TRACE_EVERY_S:g} and {MAX_TRACE_EVERY_S:g} s",
            )
    pr.raise_any()
    return StudyOutputs(figures, assessments, signals, every)
