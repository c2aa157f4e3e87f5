"""The points of a study's design: an (n, d) array in the parameters' own units, the same for
the same study document (seeded), so that a resumed study computes the same points.

- ``grid``: the Cartesian product of each parameter's values (listed, or ``levels`` values
  spaced linearly or logarithmically over [min, max]), the last parameter varying fastest.
- ``list``: the i-th values of every parameter together.
- ``random``: independent uniform samples over each range (log-uniform on a log scale).
- ``lhs``: a Latin hypercube (``scipy.stats.qmc.LatinHypercube``), ``sobol``: a scrambled Sobol
  sequence (``scipy.stats.qmc.Sobol``), both mapped onto the ranges like ``random``.
- ``montecarlo``: each parameter drawn from its distribution (``scipy.stats``; normal and
  lognormal truncated at min/max when given) through a Latin hypercube of probabilities.
- ``saltelli``: Saltelli's extension of a Sobol sequence (``SALib.sample.sobol``, first and
  total order, N (D + 2) points), the design of Sobol indices (``sensitivity.py``).
- ``morris``: r Morris trajectories on a 4-level grid (``SALib.sample.morris``, r (D + 1)
  points), the design of Morris elementary effects.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from .study_spec import Study, StudyParameter

MORRIS_LEVELS = 4


def salib_problem(study: Study) -> dict[str, Any]:
    """SALib's problem dict over the unit cube of the parameters' (log-)ranges."""
    return {
        "num_vars": len(study.parameters),
        "names": [p.key for p in study.parameters],
        "bounds": [[0.0, 1.0]] * len(study.parameters),
    }


def _levels(p: StudyParameter) -> np.ndarray:
    if p.values:
        return np.asarray(p.values, dtype=np.float64)
    assert p.minimum is not None and p.maximum is not None and p.levels
    if p.scale == "log":
        return np.geomspace(p.minimum, p.maximum, p.levels)
    return np.linspace(p.minimum, p.maximum, p.levels)


def _to_range(p: StudyParameter, u: np.ndarray) -> np.ndarray:
    """Unit-cube coordinates onto [min, max] (log-uniformly on a log scale)."""
    assert p.minimum is not None and p.maximum is not None
    if p.scale == "log":
        lo, hi = math.log(p.minimum), math.log(p.maximum)
        return np.exp(lo + u * (hi - lo))
    return p.minimum + u * (p.maximum - p.minimum)


def _from_distribution(p: StudyParameter, u: np.ndarray) -> np.ndarray:
    """Probabilities u in (0, 1) through the inverse CDF of the parameter's distribution."""
    from scipy import stats

    s = p.shape
    if p.distribution == "uniform":
        return _to_range(StudyParameter(p.key, minimum=p.minimum, maximum=p.maximum), u)
    if p.distribution == "triangular":
        lo, hi = float(p.minimum or 0.0), float(p.maximum or 0.0)
        return np.asarray(stats.triang.ppf(u, (s["mode"] - lo) / (hi - lo), loc=lo, scale=hi - lo))
    if p.distribution == "normal":
        dist = stats.norm(loc=s["mean"], scale=s["std"])
    else:  # lognormal: median e^mu, sigma of the log
        dist = stats.lognorm(s=s["sigma"], scale=s["median"])
    lo = dist.cdf(p.minimum) if p.minimum is not None else 0.0
    hi = dist.cdf(p.maximum) if p.maximum is not None else 1.0
    return np.asarray(dist.ppf(lo + u * (hi - lo)))


def unit_points(study: Study) -> np.ndarray:
    """The sampled designs' points in the unit cube (n, d) (SALib's designs included)."""
    d, n, seed = len(study.parameters), study.samples or 0, study.seed
    if study.design == "random":
        return np.random.default_rng(seed).random((n, d))
    if study.design in ("lhs", "montecarlo"):
        from scipy.stats import qmc

        return np.asarray(qmc.LatinHypercube(d=d, seed=seed).random(n))
    if study.design == "sobol":
        from scipy.stats import qmc

        return np.asarray(qmc.Sobol(d=d, scramble=True, seed=seed).random(n))
    if study.design == "saltelli":
        from SALib.sample import sobol as salib_sobol

        return np.asarray(
            salib_sobol.sample(salib_problem(study), n, calc_second_order=False, seed=seed)
        )
    if study.design == "morris":
        from SALib.sample import morris as salib_morris

        return np.asarray(
            salib_morris.sample(salib_problem(study), n, num_levels=MORRIS_LEVELS, seed=seed)
        )
    raise ValueError(f"{study.design}: not a sampled design")


def design_points(study: Study) -> np.ndarray:
    """Every point of the study, (n, d) float64 in the parameters' units."""
    params = study.parameters
    if study.design == "grid":
        grid = list(itertools.product(*(_levels(p) for p in params)))
        return np.asarray(grid, dtype=np.float64).reshape(len(grid), len(params))
    if study.design == "list":
        return np.column_stack([np.asarray(p.values, dtype=np.float64) for p in params])
    u = unit_points(study)
    if study.design == "montecarlo":
        u = np.clip(u, 1e-12, 1.0 - 1e-12)
        cols = [_from_distribution(p, u[:, j]) for j, p in enumerate(params)]
    else:
        cols = [_to_range(p, u[:, j]) for j, p in enumerate(params)]
    return np.ascontiguousarray(np.column_stack(cols), dtype=np.float64)
