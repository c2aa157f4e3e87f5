"""Sensitivity indices of a study's outputs to its parameters, where the design allows them
(SALib, https://salib.readthedocs.io):

- ``saltelli`` design -> **Sobol** indices (``SALib.analyze.sobol``, first order S1 and total
  order ST with bootstrap 95 % confidence, Saltelli 2010 / Jansen estimators): the share of
  the output's variance each parameter explains alone (S1) and with its interactions (ST).
- ``morris`` design -> **Morris** elementary effects (``SALib.analyze.morris``): mu* (mean
  absolute effect of moving the parameter across its range, in the output's unit) with its
  confidence, sigma (spread: interactions or nonlinearity).
- ``lhs``, ``random``, ``sobol``, ``montecarlo`` -> first-order S1 by **RBD-FAST**
  (``SALib.analyze.rbd_fast``, Tarantola 2006 / Plischke 2010), which takes any sample: the
  points are sorted along each parameter and the output's spectrum read at the harmonics. Rough
  below a few hundred points (the note says so under ``ROUGH_BELOW`` points). (SALib's delta
  estimator was tried first and dropped: with the same rows and seed it gave other indices on
  each call, some negative.)
- ``grid``, ``list``: none (the points are chosen, not sampled: read the table and the plots).

Sobol and Morris need every point of the design (their estimators pair points): an output with
a failed (NaN) point gets no indices and the note says which; RBD-FAST uses the finite points.
The input is the study's stored rows (``results_store.read_rows``: ``p:<key>``, ``f:<figure>``,
``a:<assessment id>`` columns).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .design import MORRIS_LEVELS, salib_problem, unit_points
from .study_spec import Study, point_count

METHODS = {
    "saltelli": "sobol",
    "morris": "morris",
    "lhs": "rbd_fast",
    "random": "rbd_fast",
    "sobol": "rbd_fast",
    "montecarlo": "rbd_fast",
}
NUM_RESAMPLES = 100  # bootstrap resamples of the confidence intervals
SEED = 0  # the bootstrap's seed: the same rows give the same indices
MIN_SAMPLED_POINTS = 20  # RBD-FAST reads M harmonics of the sorted output: a sample, not a handful
ROUGH_BELOW = 200  # points under which RBD-FAST's S1 can be off by 0.1-0.2 (tests: Ishigami)


def output_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The numeric output columns of the rows (figures, then assessments' measured values)."""
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k.startswith(("f:", "a:")) and k not in cols]
    return sorted(cols, key=lambda c: (not c.startswith("f:"), c))


def _finite(x: Any) -> float:
    return float(x) if isinstance(x, int | float) and math.isfinite(x) else math.nan


def sensitivity_indices(study: Study, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``{"method", "note", "outputs": {column: [{"parameter": key, index: value, ...}]}}``."""
    method = METHODS.get(study.design, "none")
    if method == "none":
        return {
            "method": "none",
            "note": f"a {study.design} design gives no sensitivity indices: the points are "
            "chosen, not sampled",
            "outputs": {},
        }
    n = point_count(study)
    by_index = {int(r["index"]): r for r in rows}
    if method in ("sobol", "morris") and len(by_index) < n:
        return {
            "method": method,
            "note": f"{len(by_index)} of {n} points computed: {method} indices need every "
            "point of the design",
            "outputs": {},
        }
    keys = [p.key for p in study.parameters]
    ordered = [by_index[i] for i in sorted(by_index)]
    notes: list[str] = []
    outputs: dict[str, list[dict[str, Any]]] = {}
    for col in output_columns(ordered):
        y = np.array([_finite(r.get(col)) for r in ordered])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = _analyze(method, study, ordered, keys, y)
        except ValueError as exc:
            notes.append(f"{col}: {exc}")
            continue
        outputs[col] = res
    note = {
        "sobol": "Sobol indices (first order S1, total order ST, 95 % bootstrap confidence)",
        "morris": "Morris elementary effects (mu* in the output's unit, sigma)",
        "rbd_fast": "first-order S1 by RBD-FAST (any sample)",
    }[method]
    if method == "rbd_fast" and len(ordered) < ROUGH_BELOW:
        note += (
            f"; {len(ordered)} points: rough estimates (+-0.1-0.2), a saltelli design gives "
            "numbers to quote"
        )
    if notes:
        note += "; no indices for " + "; ".join(notes)
    return {"method": method, "note": note, "outputs": outputs}


def _analyze(
    method: str, study: Study, rows: Sequence[Mapping[str, Any]], keys: list[str], y: np.ndarray
) -> list[dict[str, Any]]:
    if method == "sobol":
        from SALib.analyze import sobol

        if not np.all(np.isfinite(y)):
            raise ValueError(f"{int(np.sum(~np.isfinite(y)))} points without a value")
        if np.ptp(y) == 0.0:
            raise ValueError("the output does not vary")
        s = sobol.analyze(
            salib_problem(study), y, calc_second_order=False, num_resamples=NUM_RESAMPLES, seed=SEED
        )
        return [
            _entry(k, {f: s[f][j] for f in ("S1", "S1_conf", "ST", "ST_conf")})
            for j, k in enumerate(keys)
        ]
    if method == "morris":
        from SALib.analyze import morris

        if not np.all(np.isfinite(y)):
            raise ValueError(f"{int(np.sum(~np.isfinite(y)))} points without a value")
        x = unit_points(study)
        s = morris.analyze(
            salib_problem(study),
            x,
            y,
            num_resamples=NUM_RESAMPLES,
            num_levels=MORRIS_LEVELS,
            seed=SEED,
        )
        return [
            _entry(k, {f: s[f][j] for f in ("mu", "mu_star", "mu_star_conf", "sigma")})
            for j, k in enumerate(keys)
        ]
    from SALib.analyze import rbd_fast

    x = np.array([[_finite(r.get(f"p:{k}")) for k in keys] for r in rows])
    ok = np.isfinite(y) & np.all(np.isfinite(x), axis=1)
    if ok.sum() < MIN_SAMPLED_POINTS:
        raise ValueError(
            f"{int(ok.sum())} finite points: RBD-FAST needs at least {MIN_SAMPLED_POINTS}"
        )
    if np.ptp(y[ok]) == 0.0:
        raise ValueError("the output does not vary")
    x, y = x[ok], y[ok]
    lo, hi = x.min(axis=0), x.max(axis=0)
    problem = {
        "num_vars": len(keys),
        "names": keys,
        "bounds": [[float(a), float(b if b > a else a + 1.0)] for a, b in zip(lo, hi, strict=True)],
    }
    # M harmonics: SALib's default 10, fewer on a small sample (its bootstrap draws half the
    # points and divides by 1 - 2M/N: M < N/4)
    m = max(2, min(10, len(y) // 8))
    s = rbd_fast.analyze(problem, x, y, M=m, num_resamples=NUM_RESAMPLES, seed=SEED)
    return [_entry(k, {f: s[f][j] for f in ("S1", "S1_conf")}) for j, k in enumerate(keys)]


def _entry(key: str, values: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"parameter": key}
    for f, v in values.items():
        v = float(v)
        out[f] = v if math.isfinite(v) else None
    return out
