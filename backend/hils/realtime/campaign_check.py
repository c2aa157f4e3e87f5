"""A parsed campaign checked against the model files (``check_campaign``): the machine with its
overrides, the cycle, and in hils mode the bench (limits, step, real-time placement); every
error names the campaign field and all of them are reported at once (``CampaignErrors``)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .campaign_errors import CampaignError, _Problems

if TYPE_CHECKING:
    from .campaign import Campaign, RealtimeChoice


CHECK_PARTS = ("machine", "cycle", "bench")


def check_campaign(
    c: Campaign, models_dir: Path | None = None, parts: tuple[str, ...] = CHECK_PARTS
) -> None:
    """Check a parsed campaign against the model files; errors name the campaign field, and
    every one is reported at once (``CampaignErrors``).

    Each machine override must name a parameter of the machine file and lie in its declared
    range (``machine_overrides.<key>``); the machine must then load with the valid overrides
    applied, the cycle must load, and in hils mode the bench must exist, the limits must be valid
    for its ratings (``limits.<...>``) and the step and real-time placement fit the bench.
    ``parts``: which of machine, cycle and bench to check (a caller that found a name unknown
    leaves its part out).
    """
    pr = _Problems()
    if "machine" in parts:
        pr.guard(_check_machine, c, models_dir)
    if "cycle" in parts:
        pr.guard(_check_cycle, c, models_dir)
    if (c.mode == "hils" or c.is_test) and "bench" in parts:  # a test's offline loop: its bench
        pr.guard(_check_bench, c, models_dir)
    if c.steps and "machine" in parts and "cycle" in parts and not pr.errors:
        pr.guard(_check_sequence, c, models_dir)
    pr.raise_any()


def _check_sequence(c: Campaign, models_dir: Path | None) -> None:
    """The steps compiled against the machine: wait signals, cycles, set_parameter writes."""
    from .test_sequence import schedule_table

    schedule_table(c, models_dir)


def _check_overrides(c: Campaign, path: Path, pr: _Problems) -> dict[str, float]:
    """The overrides that name a numeric parameter in its declared range; the others go to
    ``pr`` naming ``machine_overrides.<key>``."""
    from hils.physics.errors import ModelFileError
    from hils.physics.model.declarations import declarations_by_key
    from hils.physics.model.machine import apply_overrides

    doc = tomllib.loads(path.read_text())
    declared = declarations_by_key(doc)
    good: dict[str, float] = {}
    for key, value in c.machine_overrides.items():
        try:
            apply_overrides(doc, {key: value}, str(path))
            p = declared.get(key)
            if p is not None:
                p.check(value, str(path), key)
        except ModelFileError as exc:
            pr.add(f"machine_overrides.{key}", exc.reason)
            continue
        good[key] = value
    return good


def _check_machine(c: Campaign, models_dir: Path | None) -> None:
    from hils.model_names import list_machines, unknown_name
    from hils.physics.errors import ModelFileError
    from hils.physics.model.machine import load_machine, resolve_machine

    path = resolve_machine(c.machine, models_dir)
    if not path.is_file():
        known = list_machines(models_dir)
        raise CampaignError("campaign.machine", unknown_name("machine", c.machine, known))
    pr = _Problems()
    good = _check_overrides(c, path, pr)
    try:
        load_machine(c.machine, models_dir, mode="hils-plant", overrides=good)
    except ModelFileError as exc:
        if exc.key in good:
            pr.add(f"machine_overrides.{exc.key}", exc.reason)
        elif exc.key == "file":
            pr.add(
                "campaign.machine", unknown_name("machine", c.machine, list_machines(models_dir))
            )
        else:
            pr.add("campaign.machine", str(exc))
    pr.raise_any()


def _check_cycle(c: Campaign, models_dir: Path | None) -> None:
    from hils.model_names import list_cycles, unknown_name
    from hils.physics.errors import ModelFileError
    from hils.physics.model.cycle import load_cycle

    try:
        load_cycle(c.cycle, models_dir)
    except ModelFileError as exc:
        if exc.key == "file":
            known = list_cycles(models_dir)
            raise CampaignError("campaign.cycle", unknown_name("cycle", c.cycle, known)) from exc
        raise CampaignError("campaign.cycle", str(exc)) from exc
    except FileNotFoundError as exc:
        known = list_cycles(models_dir)
        raise CampaignError("campaign.cycle", unknown_name("cycle", c.cycle, known)) from exc


def _check_bench(c: Campaign, models_dir: Path | None) -> None:
    from hils.bench.busload import bus_load
    from hils.bench.settings import load_bench
    from hils.physics.errors import ModelFileError

    from .safety_config import SafetyConfig

    try:
        bench = load_bench(c.bench.name, models_dir)
    except ModelFileError as exc:
        if exc.key == "file":
            raise CampaignError("bench.name", f"unknown bench {c.bench.name!r}") from exc
        raise CampaignError("bench.name", str(exc)) from exc
    except FileNotFoundError as exc:
        raise CampaignError("bench.name", f"unknown bench {c.bench.name!r}") from exc
    pr = _Problems()
    for err in SafetyConfig.problems(
        c.limits, bench.ratings, bench.feedback_timeout_s, bench.safety
    ):
        pr.add(err.field, err.reason)
    pr.guard(check_realtime, c.realtime, bench.realtime)
    if abs(c.dt_s - bench.command_period_s) > 1e-12:
        pr.add(
            "solver.dt_s",
            f"the HILS step is the bench's command period {bench.command_period_s:g} s "
            "(a 2 kHz loop: the CAN FD bench virtual-bench-fd, dt_s = 0.0005)",
        )
    else:
        refusal = bus_load(bench, c.dt_s).refusal()
        if refusal:
            pr.add("solver.dt_s", refusal)
    pr.raise_any()


def check_realtime(choice: RealtimeChoice, host: Any) -> None:
    """The campaign's real-time placement is one the bench's host allows (``RealtimeHost``):
    the worker CPU is the host's or none (-1), the priority at most the host's (0: none)."""
    pr = _Problems()
    if choice.cpu is not None and choice.cpu not in (-1, host.worker_cpu):
        pr.add(
            "realtime.cpu",
            f"must be {host.worker_cpu} (the bench file's worker_cpu) or -1 for none "
            f"(got {choice.cpu})",
        )
    if choice.fifo_priority is not None and choice.fifo_priority > host.worker_fifo_priority:
        pr.add(
            "realtime.fifo_priority",
            f"must be at most {host.worker_fifo_priority} (the bench file's "
            f"worker_fifo_priority) or 0 for none (got {choice.fifo_priority})",
        )
    pr.raise_any()
