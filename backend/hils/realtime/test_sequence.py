"""A campaign's steps compiled, before arming, into the schedule the worker plays.

The schedule is one input table and a plan per step, all arrays: no Python decision is left for
the loop but reading a row, one comparison of a wait step and, at a step's entry, its fault and
parameter writes (``sequence_player``).

Rows: row 0 holds the initial inputs (zero pilots, zero speed target); row k (k >= 1) the
inputs of plant step k, so a plan covering rows ``[start, start + n)`` lasts ``n dt``.

* cycle: the cycle resampled at dt, its rows 1..m played ``repetitions`` times (row 0 of a
  repetition coincides with the previous end); it must have the machine's input columns.
* hold: pilots 0 Pa, the speed target held, round(duration_s / dt) rows.
* speed_profile: pilots 0 Pa, the target linear in the points at t = k dt, k = 1..n.
* wait, fault: the last row before the step repeated (its inputs held): timeout_s or
  duration_s long; a wait that holds leaves early (the player jumps to the plan's end).
* set_parameter: no row; its writes ``(group, row, column, value)`` into the solver's packed
  element parameters (``physics.solver.compiled.pack``) are found by packing the machine with
  and without the value and taking the entries that differ (the machine's other parameters as
  the campaign set them). A key that changes no packed entry (it acts on the initial state
  only) or that changes the model's structure is refused, naming the step's field.
  Each write is absolute (the value against the campaign's machine): a later step that sets
  the same key to its campaign value undoes it.

A campaign without steps is one cycle step, named "cycle", of the campaign's cycle and
repetitions: its schedule is what the worker played before test sequences existed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .campaign_errors import CampaignError, _Problems
from .sequence_steps import Step

if TYPE_CHECKING:
    from .campaign import Campaign

SPEED_COLUMN = "motor_speed_target_rad_per_s"
DEFAULT_STEP_NAME = "cycle"


@dataclass(frozen=True)
class ParameterWrite:
    """One packed parameter entry: ``Groups[group].P[row, column] = value``."""

    group: int
    row: int
    column: int
    value: float


@dataclass(frozen=True)
class StepPlan:
    """Step ``index`` on the rows ``[start_row, start_row + n_rows)`` of the schedule; a wait
    compares plant signal ``wait_signal`` (-1: none) with ``wait_level`` (``wait_sign`` +1:
    ">", -1: "<") for ``wait_hold_rows`` consecutive rows."""

    index: int
    step: Step
    start_row: int
    n_rows: int
    writes: tuple[ParameterWrite, ...] = ()
    wait_signal: int = -1
    wait_sign: float = 1.0
    wait_level: float = 0.0
    wait_abs: bool = False
    wait_hold_rows: int = 0


@dataclass(frozen=True)
class Schedule:
    """The compiled sequence: ``pilots`` (rows, inputs) [Pa], ``speed_targets`` (rows,)
    [rad/s] of the motor, one ``StepPlan`` per step, ``dt_s``."""

    pilots: np.ndarray
    speed_targets: np.ndarray
    plans: tuple[StepPlan, ...]
    dt_s: float

    @property
    def last_row(self) -> int:
        """The last row a plant step plays (the run's nominal length is ``last_row * dt_s``)."""
        return self.pilots.shape[0] - 1

    def table(self) -> list[dict[str, Any]]:
        """The steps as the run record keeps them: index, name, kind, nominal start/length [s]
        (a wait's length is its timeout)."""
        return [
            {
                "index": p.index,
                "name": p.step.name,
                "kind": p.step.kind,
                "nominal_start_s": (p.start_row - 1) * self.dt_s,
                "nominal_s": p.n_rows * self.dt_s,
            }
            for p in self.plans
        ]


def steps_of(c: Campaign) -> tuple[Step, ...]:
    """The campaign's steps, or its one cycle step when it has none."""
    if c.steps:
        return c.steps
    return (Step(DEFAULT_STEP_NAME, "cycle", cycle=c.cycle, repetitions=c.repetitions),)


def compile_schedule(
    c: Campaign,
    input_names: Sequence[str],
    signal_names: Sequence[str],
    models_dir: Path | None = None,
    machine_mode: str = "hils-plant",
) -> Schedule:
    """The schedule of campaign ``c`` at its ``dt_s`` for a machine with these inputs and
    signals; every invalid step field raises at once (``CampaignErrors``)."""
    from hils.physics.model.cycle import load_cycle

    dt = c.dt_s
    n_in = len(input_names)
    pr = _Problems()
    pilots: list[np.ndarray] = [np.zeros((1, n_in))]
    speeds: list[np.ndarray] = [np.zeros(1)]
    plans: list[StepPlan] = []
    row = 1
    base_groups: list[Any] = []  # packed groups of the campaign's machine, made on first need
    for i, st in enumerate(steps_of(c)):
        at = f"steps[{i}]" if c.steps else "campaign"  # a cycle-only campaign: campaign.cycle
        extra: dict[str, Any] = {}
        last_p, last_w = next(
            (p[-1], w[-1]) for p, w in zip(pilots[::-1], speeds[::-1], strict=True) if len(w)
        )
        if st.kind == "cycle":
            name = st.cycle or c.cycle
            try:
                cyc = load_cycle(name, models_dir)
                _, values = cyc.resample(dt)
                cols = list(cyc.columns)
                missing = [n for n in (*input_names, SPEED_COLUMN) if n not in cols]
                if missing:
                    raise CampaignError(f"{at}.cycle", f"cycle {name!r} lacks {missing}")
            except CampaignError as exc:
                pr.errors.append(exc)
                continue
            except (OSError, ValueError) as exc:
                pr.add(f"{at}.cycle", str(exc))
                continue
            p = values[1:, [cols.index(n) for n in input_names]]
            w = values[1:, cols.index(SPEED_COLUMN)]
            p, w = np.tile(p, (st.repetitions, 1)), np.tile(w, st.repetitions)
        elif st.kind == "hold":
            n = _rows(st.duration_s, dt)
            p, w = np.zeros((n, n_in)), np.full(n, st.speed_rad_per_s)
        elif st.kind == "speed_profile":
            n = _rows(st.points[-1][0], dt)
            t = np.arange(1, n + 1) * dt
            pts = np.array(st.points)
            p, w = np.zeros((n, n_in)), np.interp(t, pts[:, 0], pts[:, 1])
        elif st.kind in ("wait", "fault"):
            n = _rows(st.timeout_s if st.kind == "wait" else st.duration_s, dt)
            p, w = np.tile(last_p, (n, 1)), np.full(n, last_w)
            if st.kind == "wait":
                if st.signal not in signal_names:
                    pr.add(f"{at}.signal", _not_a_signal(st.signal, signal_names))
                    continue
                extra = {
                    "wait_signal": list(signal_names).index(st.signal),
                    "wait_sign": 1.0 if st.op == ">" else -1.0,
                    "wait_level": st.level,
                    "wait_abs": st.use_abs,
                    "wait_hold_rows": max(1, _rows(st.hold_s, dt)) if st.hold_s else 1,
                }
        else:  # set_parameter
            p, w = np.zeros((0, n_in)), np.zeros(0)
            try:
                if not base_groups:
                    base_groups.append(_packed(c, models_dir, machine_mode, {}))
                writes = _writes(c, st, at, base_groups[0], models_dir, machine_mode)
            except CampaignError as exc:
                pr.errors.append(exc)
                continue
            extra = {"writes": writes}
        plans.append(StepPlan(i, st, row, len(w), **extra))
        pilots.append(np.ascontiguousarray(p, dtype=np.float64).reshape(-1, n_in))
        speeds.append(np.asarray(w, dtype=np.float64))
        row += len(w)
    pr.raise_any()
    if row == 1:
        raise CampaignError("steps", "the sequence plays no input (every step takes no time)")
    return Schedule(
        np.ascontiguousarray(np.concatenate(pilots)),
        np.ascontiguousarray(np.concatenate(speeds)),
        tuple(plans),
        dt,
    )


def schedule_table(c: Campaign, models_dir: Path | None = None) -> list[dict[str, Any]]:
    """The steps of ``c`` with their nominal start and length [s] (``Schedule.table``), as the
    run record keeps them under ``sequence.steps`` (the console's progress bar and bands)."""
    from hils.physics.model.machine import load_machine
    from hils.physics.signal_table import build_signal_table

    m = load_machine(c.machine, models_dir, mode="hils-plant", overrides=c.machine_overrides)
    names = build_signal_table(m).names
    return compile_schedule(c, m.model.input_names, names, models_dir).table()


def _not_a_signal(name: str, signal_names: Sequence[str]) -> str:
    """The error of a wait on an unknown signal: the closest names, and how many there are."""
    import difflib

    close = difflib.get_close_matches(name, list(signal_names), n=4, cutoff=0.5)
    hint = f"did you mean {', '.join(close)}? " if close else ""
    return (
        f"not a plant signal of this machine ({hint}{len(signal_names)} signals, e.g. "
        "motor_speed_rad_per_s, shaft_torque_Nm, boom_stroke_m)"
    )


def _rows(duration_s: float, dt_s: float) -> int:
    return max(1, int(round(duration_s / dt_s)))


def _packed(c: Campaign, models_dir: Path | None, mode: str, extra: Mapping[str, float]) -> Any:
    from hils.physics.model.machine import load_machine
    from hils.physics.solver.compiled import pack

    m = load_machine(c.machine, models_dir, mode=mode, overrides={**c.machine_overrides, **extra})
    return pack(m.model)


def _writes(
    c: Campaign, st: Step, at: str, base: Any, models_dir: Path | None, mode: str
) -> tuple[ParameterWrite, ...]:
    """The packed entries that ``st.parameter = st.value`` changes (module docstring). Which
    entries the key acts on is found with a probe value away from both the campaign's and the
    step's, so a step that sets the campaign's value back writes those entries too."""
    from hils.physics.errors import ModelFileError

    try:
        new = _packed(c, models_dir, mode, {st.parameter: st.value})
    except ModelFileError as exc:
        raise CampaignError(f"{at}.value", exc.reason) from exc
    except (KeyError, ValueError) as exc:
        raise CampaignError(f"{at}.parameter", str(exc)) from exc
    probe_value = 1.5 * abs(st.value) + 1.0
    try:
        probe = _packed(c, models_dir, mode, {st.parameter: probe_value})
    except (ModelFileError, KeyError, ValueError):
        probe = new  # the probe left the key's range: the step's own value shows the entries
    writes: list[ParameterWrite] = []
    for g, (a, b, p) in enumerate(zip(base, new, probe, strict=True)):
        for other in (b, p):
            if a.P.shape != other.P.shape or not np.array_equal(a.D, other.D):
                raise CampaignError(
                    f"{at}.parameter",
                    f"{st.parameter} changes the model's structure: not at run time",
                )
        touched = (a.P != b.P) | (a.P != p.P)
        for r, col in zip(*np.nonzero(touched), strict=True):
            writes.append(ParameterWrite(g, int(r), int(col), float(b.P[r, col])))
    if not writes:
        raise CampaignError(
            f"{at}.parameter",
            f"{st.parameter} acts on no element of the running plant (initial state only?)",
        )
    return tuple(writes)
