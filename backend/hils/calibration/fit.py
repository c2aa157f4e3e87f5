"""The fit: the parameters, scaled to [0, 1] by their bounds, moved to minimize the residuals.

``least_squares``: ``scipy.optimize.least_squares`` (trust-region reflective, bounds [0, 1])
with a Jacobian callable that evaluates its n finite-difference columns at once (one batch of n
simulations on the cluster). Forward differences, step ``FD_STEP`` = 1e-3 of each parameter's
range (backward at the upper bound). Why that step: the solver has a fixed step, so a run is a
deterministic, smooth function of its parameters (no step-size control whose choices jump with
the parameters; the floating-point noise of a run is ~1e-12 of a signal), and the truncation
error of a forward difference is O(h) of the curvature: 1e-3 of the range keeps it far below
the noise of a measured log while staying far above the round-off; the switching laws
(Coulomb friction, check valves) are smoothed in the model, so the step does not straddle a
discontinuity.

``differential_evolution``: ``scipy.optimize.differential_evolution`` with ``workers=`` a
map-like that evaluates a whole generation on the cluster (``updating="deferred"``), for
non-smooth or multi-modal cases; then one Jacobian at the best point for the intervals.

Both stop at ``max_evaluations`` simulations or when cancelled (``Cancelled``, raised between
batches); n of the budget are kept back so that a fit stopped by it still gets the Jacobian at
its best point (the intervals). The best point seen is the result.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .calibration_check import CheckedCalibration
from .evaluation import Evaluator
from .residuals import ResidualModel

FD_STEP = 1e-3  # forward-difference step [fraction of each parameter's range]
DE_POPSIZE = 10  # differential evolution: population = DE_POPSIZE x n (at least 10)
LS_TOLERANCE = 1e-6  # ftol and xtol of least_squares (relative cost / step changes)


class BudgetSpent(RuntimeError):
    """The next batch would exceed ``max_evaluations``."""


@dataclass
class FitProgress:
    """Where a fit is (the contract's ``progress``)."""

    max_evaluations: int
    evaluations: int = 0
    iteration: int = 0
    cost: float | None = None
    best_cost: float | None = None
    elapsed_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "evaluations": self.evaluations,
            "max_evaluations": self.max_evaluations,
            "iteration": self.iteration,
            "cost": self.cost,
            "best_cost": self.best_cost,
            "elapsed_s": round(self.elapsed_s, 3),
        }


@dataclass
class Objective:
    """The residuals of scaled points, counted against the budget; the best point kept."""

    checked: CheckedCalibration
    model: ResidualModel
    evaluator: Evaluator
    progress: FitProgress
    on_batch: Callable[[str, FitProgress], None] | None = None
    best_u: np.ndarray | None = None
    best_r: np.ndarray | None = None
    t0: float = field(default_factory=time.perf_counter)
    failures: list[str] = field(default_factory=list)
    reserve: int = 0  # evaluations kept back for the Jacobian at the best point

    def residuals_many(self, points: Sequence[np.ndarray], what: str) -> list[np.ndarray]:
        p = self.progress
        if p.evaluations + len(points) + self.reserve > p.max_evaluations:
            raise BudgetSpent(f"{p.evaluations} of {p.max_evaluations} evaluations used")
        values = [self.checked.values_of(np.clip(u, 0.0, 1.0)) for u in points]
        results = self.evaluator.evaluate(values)
        out = []
        for u, res in zip(points, results, strict=True):
            r = self.model.residuals(res["signals"] if res["ok"] else None)
            if not res["ok"]:
                self.failures.append(str(res["error"]))
            out.append(r)
            cost = 0.5 * float(r @ r)
            if self.best_r is None or cost < 0.5 * float(self.best_r @ self.best_r):
                self.best_u, self.best_r = np.array(u, dtype=np.float64), r
        p.evaluations += len(points)
        p.cost = 0.5 * float(out[-1] @ out[-1])
        assert self.best_r is not None
        p.best_cost = 0.5 * float(self.best_r @ self.best_r)
        p.elapsed_s = time.perf_counter() - self.t0
        if self.on_batch is not None:
            self.on_batch(what, p)
        return out


@dataclass
class FitOutcome:
    """The best scaled point, its residuals, the Jacobian [per scaled unit] there, and why the
    fit stopped (``converged``, ``budget``, the optimizer's message)."""

    u: np.ndarray
    residuals: np.ndarray
    jacobian_scaled: np.ndarray | None
    stopped: str
    message: str


def fd_jacobian(obj: Objective, u: np.ndarray, r0: np.ndarray) -> np.ndarray:
    """The forward-difference Jacobian at ``u`` (r0 = r(u)): its n columns in one batch."""
    n = len(u)
    steps = np.where(u + FD_STEP <= 1.0, FD_STEP, -FD_STEP)
    points = [u + steps[j] * np.eye(n)[j] for j in range(n)]
    cols = obj.residuals_many(points, "jacobian")
    return np.column_stack([(c - r0) / steps[j] for j, c in enumerate(cols)])


def fit_least_squares(obj: Objective, u0: np.ndarray, r0: np.ndarray) -> FitOutcome:
    """Trust-region reflective least squares from ``u0`` (whose residuals are ``r0``)."""
    from scipy.optimize import least_squares

    obj.reserve = len(u0)  # a budget stop still leaves the Jacobian at the best point
    cache: dict[bytes, np.ndarray] = {np.asarray(u0, dtype=np.float64).tobytes(): r0}
    jacobians: dict[bytes, np.ndarray] = {}

    def fun(u: np.ndarray) -> np.ndarray:
        key = np.asarray(u, dtype=np.float64).tobytes()
        if key not in cache:
            cache[key] = obj.residuals_many([np.array(u)], "step")[0]
        return cache[key]

    def jac(u: np.ndarray, *_args: Any) -> np.ndarray:
        key = np.asarray(u, dtype=np.float64).tobytes()
        obj.progress.iteration += 1
        jacobians[key] = fd_jacobian(obj, np.array(u, dtype=np.float64), fun(u))
        return jacobians[key]

    try:
        res = least_squares(
            fun,
            u0,
            jac=jac,
            bounds=(0.0, 1.0),
            method="trf",
            ftol=LS_TOLERANCE,
            xtol=LS_TOLERANCE,
            max_nfev=obj.progress.max_evaluations,
        )
        stopped, message = ("converged" if res.status > 0 else "budget"), str(res.message)
    except BudgetSpent as exc:
        stopped, message = "budget", str(exc)
    assert obj.best_u is not None and obj.best_r is not None
    jb = jacobians.get(obj.best_u.tobytes())
    if jb is None:
        jb = _jacobian_if_budget(obj)
    return FitOutcome(obj.best_u, obj.best_r, jb, stopped, message)


def _jacobian_if_budget(obj: Objective) -> np.ndarray | None:
    """A Jacobian at the best point, from the evaluations the fit kept back (``reserve``)."""
    assert obj.best_u is not None and obj.best_r is not None
    obj.reserve = 0
    try:
        return fd_jacobian(obj, obj.best_u, obj.best_r)
    except BudgetSpent:
        return None


class GenerationMap:
    """The ``workers=`` map-like of differential evolution: a generation's members evaluated
    in one batch on the cluster. scipy hands it its wrapper of the cost function and the
    members; the cost is the same ``0.5 * sum r^2`` computed from the batch."""

    def __init__(self, obj: Objective) -> None:
        self.obj = obj

    def __call__(self, _func: Any, members: Any) -> list[float]:
        points = [np.asarray(m, dtype=np.float64) for m in members]
        self.obj.progress.iteration += 1
        return [0.5 * float(r @ r) for r in self.obj.residuals_many(points, "generation")]


def fit_differential_evolution(obj: Objective, u0: np.ndarray, r0: np.ndarray) -> FitOutcome:
    """Differential evolution over [0, 1]^n (``u0`` one of the initial members), then the
    Jacobian at the best point."""
    from scipy.optimize import differential_evolution

    n = len(u0)
    pop = DE_POPSIZE * n
    obj.reserve = n  # the Jacobian at the best point, for the intervals
    left = obj.progress.max_evaluations - obj.progress.evaluations - n
    generations = max(0, left // pop - 1)  # the initial population is one generation
    stopped, message = "budget", "no generation fits the budget"
    if generations >= 1:
        rng = np.random.default_rng(1)
        init = rng.uniform(0.0, 1.0, size=(pop, n))
        init[0] = u0
        try:
            res = differential_evolution(
                lambda u: 0.5 * float(np.sum(np.square(u))),  # never called: GenerationMap
                bounds=[(0.0, 1.0)] * n,
                maxiter=generations,
                popsize=DE_POPSIZE,
                init=init,
                polish=False,
                updating="deferred",
                workers=GenerationMap(obj),
                seed=1,
                tol=1e-3,
            )
            stopped = "converged" if res.success else "budget"
            message = str(res.message)
        except BudgetSpent as exc:
            message = str(exc)
    assert obj.best_u is not None and obj.best_r is not None
    return FitOutcome(obj.best_u, obj.best_r, _jacobian_if_budget(obj), stopped, message)
