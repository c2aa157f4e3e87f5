"""A study checked against its campaign: every varied key is a declared parameter of the
machine (or one of the campaign's own study keys), every value, range and distribution lies in
its declared range, every figure is one the run summary has. Errors name the study's field.

The campaign's own keys a study may vary (``CAMPAIGN_KEYS``):

- ``solver.dt_s`` [s]: the plant step, in the simulation-mode bound of the campaign form.
- ``cycle.time_scale`` [1]: the cycle played this many times slower (> 1) or faster (< 1):
  every sample time multiplied by it (``point_run.scaled_cycle``).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path

from hils.physics.errors import ModelFileError
from hils.physics.params import Param
from hils.realtime.campaign import Campaign
from hils.realtime.campaign_bounds import bound_of
from hils.realtime.campaign_errors import _Problems

from .study_spec import Study, StudyParameter

_DT = bound_of("solver.dt_s", "simulation")
CAMPAIGN_KEYS: dict[str, Param] = {
    "solver.dt_s": Param("dt", "s", _DT.description, _DT.default, _DT.minimum, _DT.maximum, True),
    "cycle.time_scale": Param(
        "time_scale",
        "1",
        "the cycle played this many times slower (> 1) or faster (< 1)",
        1.0,
        0.5,  # twice the recorded speed: the operator's pilot rates are at their maximum already
        4.0,  # a quarter of the speed: slower is a different task, not the same cycle
    ),
}
# run summary figures every machine has (``physics.summary.summarize``, ``point_run``)
FIGURES = (
    "duration_s",
    "shaft_torque_peak_Nm",
    "shaft_torque_rms_Nm",
    "swing_energy_in_J",
    "swing_energy_recovered_J",
    "swing_energy_recovered_fraction",
    "electrical_energy_drawn_J",
    "electrical_energy_regenerated_J",
    "boom_stroke_max_m",
    "boom_stroke_min_m",
    "arm_stroke_max_m",
    "arm_stroke_min_m",
    "bucket_stroke_max_m",
    "bucket_stroke_min_m",
)
FIGURE_SUFFIXES = ("_pressure_max_Pa", "_loss_J")


def declared_parameters(campaign: Campaign, models_dir: Path | None) -> dict[str, Param]:
    """Every key a study of ``campaign`` may vary, with its declaration (unit, range)."""
    from hils.physics.model.declarations import declarations_by_key
    from hils.physics.model.machine import resolve_machine

    doc = tomllib.loads(resolve_machine(campaign.machine, models_dir).read_text())
    return {**declarations_by_key(doc), **CAMPAIGN_KEYS}


def check_study(study: Study, campaign: Campaign, models_dir: Path | None) -> None:
    """Raise ``CampaignErrors`` naming each field of ``study`` that does not fit ``campaign``'s
    machine (``parameters[i].key``, ``parameters[i].min``, ``outputs.figures``, ...)."""
    pr = _Problems()
    declared = declared_parameters(campaign, models_dir)
    for i, p in enumerate(study.parameters):
        at = f"parameters[{i}]"
        decl = declared.get(p.key)
        if decl is None:
            pr.add(f"{at}.key", _unknown_key(p.key, declared))
            continue
        _check_values(p, decl, at, pr)
    for name in study.outputs.figures:
        if (
            name not in FIGURES
            and not name.endswith(FIGURE_SUFFIXES)
            and not name.startswith("swing")
        ):
            close = difflib.get_close_matches(name, FIGURES, 3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            pr.add("outputs.figures", f"{name}: not a run summary figure{hint}")
    pr.raise_any()


def _unknown_key(key: str, declared: dict[str, Param]) -> str:
    table, _, leaf = key.rpartition(".")
    for k, p in declared.items():  # the right parameter with another unit token
        t = k.rpartition(".")[0]
        if t == table and (leaf == p.name or leaf.startswith(p.name + "_")) and k != key:
            return f"wrong unit: expected key {k!r} (unit {p.unit})"
    close = difflib.get_close_matches(key, list(declared), 3, 0.6)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return f"{key}: not a parameter of the campaign's machine nor a study key{hint}"


def _in_range(decl: Param, key: str, v: float, field: str, pr: _Problems) -> None:
    try:
        decl.check(v, "study", field)
    except ModelFileError as exc:
        pr.add(field, f"{exc.reason} (the declared range of {key})")


def _check_values(p: StudyParameter, decl: Param, at: str, pr: _Problems) -> None:
    for j, v in enumerate(p.values):
        _in_range(decl, p.key, v, f"{at}.values[{j}]", pr)
    if p.distribution is None or p.distribution in ("uniform", "triangular"):
        if p.minimum is not None:
            _in_range(decl, p.key, p.minimum, f"{at}.min", pr)
        if p.maximum is not None:
            _in_range(decl, p.key, p.maximum, f"{at}.max", pr)
        if p.distribution == "triangular" and "mode" in p.shape:
            _in_range(decl, p.key, p.shape["mode"], f"{at}.mode", pr)
        return
    # unbounded distributions: their support, cut at min / max, must lie in the declared range
    low = -math.inf if p.distribution == "normal" else 0.0
    lo = p.minimum if p.minimum is not None else low
    hi = p.maximum if p.maximum is not None else math.inf
    centre = p.shape.get("mean", p.shape.get("median", math.nan))
    _in_range(decl, p.key, centre, f"{at}.{'mean' if p.distribution == 'normal' else 'median'}", pr)
    floor = decl.minimum if decl.minimum is not None else (0.0 if decl.positive else -math.inf)
    if lo < floor or (decl.positive and lo <= 0.0 and p.distribution == "normal"):
        pr.add(
            f"{at}.min",
            f"the {p.distribution} distribution reaches {lo:g}, outside the "
            f"declared range {decl.range_text()}: give min to cut it",
        )
    ceiling = decl.maximum if decl.maximum is not None else math.inf
    if hi > ceiling:
        pr.add(
            f"{at}.max",
            f"the {p.distribution} distribution reaches {hi:g}, outside the "
            f"declared range {decl.range_text()}: give max to cut it",
        )
    if p.minimum is not None:
        _in_range(decl, p.key, p.minimum, f"{at}.min", pr)
    if p.maximum is not None:
        _in_range(decl, p.key, p.maximum, f"{at}.max", pr)
