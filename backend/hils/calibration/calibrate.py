"""One calibration from start to end, on an evaluator (a Dask cluster or this process):

1. the initial model simulated (evaluation 1); the delay estimated on it by cross-correlation
   (``delay.estimate_delay``) unless the document gives it, then the residuals it is compared
   with fixed (``residuals.residual_model``);
2. the fit (``fit``: least squares or differential evolution), at most ``max_evaluations``
   simulations, cancellable between batches;
3. the statistics at the best point (``confidence``), the best point simulated once more for
   the overlay when the fit's last run was elsewhere (within the budget: the fit keeps its
   residuals, so only the signals are fetched again);
4. unless ``write_machine`` is false: the new machine version (``machine_version``).

The result is plain data (JSON-ready), the contract's ``CalibrationResult`` plus ``overlay``
(the window's measured, before and after signals at the reference times).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .calibration_check import CheckedCalibration
from .confidence import parameter_statistics
from .delay import estimate_delay
from .evaluation import Evaluator
from .fit import (
    FitOutcome,
    FitProgress,
    Objective,
    fit_differential_evolution,
    fit_least_squares,
)
from .machine_version import FittedValue, write_machine_version
from .residuals import ResidualModel, residual_model

BOUND_TOL = 1e-3  # a fitted value within this fraction of the range of a bound is "at it"


class CalibrationFailed(RuntimeError):
    """The fit could not run (the initial model fails on the cycle, every point failed)."""


@dataclass
class CalibrationOutcome:
    result: dict[str, Any]
    stopped: str
    message: str


def _jsonable(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def finite_list(x: Any) -> list[float | None]:
    """Values as JSON numbers, NaN as null."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(x, dtype=np.float64)]


def calibrate(
    checked: CheckedCalibration,
    evaluator: Evaluator,
    on_batch: Callable[[str, FitProgress], None] | None = None,
    write_machine: bool | None = None,
) -> CalibrationOutcome:
    """Run ``checked`` on ``evaluator``; ``write_machine`` None: as the document says."""
    spec = checked.spec
    ref = checked.reference
    a, b = checked.window_s
    times = ref.time_s[(ref.time_s >= a) & (ref.time_s <= b)]
    u0 = np.array([p.scaled(p.initial) for p in checked.parameters])
    first = evaluator.evaluate([checked.values_of(u0)])[0]
    if not first["ok"]:
        raise CalibrationFailed(f"the initial model fails on the cycle: {first['error']}")
    delay = spec.delay_s
    if delay is None:
        delay = estimate_delay(checked, first["signals"], times)
    model = residual_model(checked, delay)
    progress = FitProgress(max_evaluations=spec.max_evaluations, evaluations=1)
    obj = Objective(checked, model, evaluator, progress, on_batch)
    r0 = model.residuals(first["signals"])
    obj.best_u, obj.best_r = u0.copy(), r0
    progress.cost = progress.best_cost = 0.5 * float(r0 @ r0)
    if on_batch is not None:
        on_batch("initial", progress)
    fit = fit_differential_evolution if spec.method == "differential_evolution" else None
    outcome: FitOutcome = (fit or fit_least_squares)(obj, u0, r0)
    after = _after_signals(obj, outcome, first)
    result = _result(checked, model, outcome, r0, progress.evaluations)
    result["overlay"] = {
        "time_s": times.tolist(),
        "units": dict(model.units),
        "measured": {s: finite_list(model.measured[s]) for s in model.signals},
        "before": {s: finite_list(first["signals"][s]) for s in model.signals},
        "after": {s: finite_list(after[s]) for s in model.signals} if after else {},
    }
    result["failures"] = obj.failures[:20]
    write = spec.write_machine if write_machine is None else write_machine
    if write:
        values = [
            FittedValue(p["key"], p["fitted"], p["ci_low"], p["ci_high"])
            for p in result["parameters"]
        ]
        target = write_machine_version(
            spec.machine, checked.models_dir, values, ref.source_file or ref.cycle, spec.cycle
        )
        result["machine_written"] = target.name
    return CalibrationOutcome(result, outcome.stopped, outcome.message)


def _after_signals(obj: Objective, outcome: FitOutcome, first: dict[str, Any]) -> Any:
    """The signals at the best point: the initial run's when nothing improved on it, else one
    more simulation (not counted against the budget: the fit is over)."""
    u0 = np.array([p.scaled(p.initial) for p in obj.checked.parameters])
    if np.array_equal(outcome.u, u0):
        return first["signals"]
    res = obj.evaluator.evaluate([obj.checked.values_of(outcome.u)])[0]
    return res["signals"] if res["ok"] else None


def _result(
    checked: CheckedCalibration,
    model: ResidualModel,
    outcome: FitOutcome,
    r0: np.ndarray,
    evaluations: int,
) -> dict[str, Any]:
    params = checked.parameters
    spans = np.array([p.upper - p.lower for p in params])
    fitted = [p.unscaled(u) for p, u in zip(params, outcome.u, strict=True)]
    if outcome.jacobian_scaled is not None:
        stats = parameter_statistics(outcome.jacobian_scaled / spans, outcome.residuals)
        std, half, corr = stats.std, stats.half_width_95, stats.correlation
    else:
        std, half = [None] * len(params), [None] * len(params)
        corr = [[None] * len(params) for _ in params]
    rows = []
    for i, p in enumerate(params):
        h = half[i]
        rows.append(
            {
                "key": p.key,
                "unit": p.unit,
                "initial": p.initial,
                "fitted": float(fitted[i]),
                "std": _jsonable(std[i]),
                "ci_low": _jsonable(fitted[i] - h) if h is not None else None,
                "ci_high": _jsonable(fitted[i] + h) if h is not None else None,
                "at_bound": bool(outcome.u[i] <= BOUND_TOL or outcome.u[i] >= 1.0 - BOUND_TOL),
            }
        )
    before, after = model.rms_pct(r0), model.rms_pct(outcome.residuals)
    return {
        "parameters": rows,
        "signals": [
            {
                "signal": s,
                "unit": model.units[s],
                "weight": model.weights[s],
                "rms_before_pct": _jsonable(before[s]),
                "rms_after_pct": _jsonable(after[s]),
            }
            for s in model.signals
        ],
        "cost_before": 0.5 * float(r0 @ r0),
        "cost_after": 0.5 * float(outcome.residuals @ outcome.residuals),
        "evaluations": int(evaluations),
        "delay_s": model.delay_s,
        "machine_written": None,
        "correlation": [[_jsonable(x) for x in row] for row in corr],
        "stopped": outcome.stopped,
        "message": outcome.message,
        "residual_samples": model.size,
    }
