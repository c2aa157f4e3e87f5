"""The designs' points (design_points): the grid's order and spacing, the Latin hypercube's
strata, Sobol balance, Monte Carlo moments and truncation, the sensitivity designs' sizes, and
the same points for the same seed (a resumed study computes the same points)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hils.studies.design import design_points, unit_points
from hils.studies.study_spec import parse_study, point_count

STIFFNESS = "reducer.torsional_stiffness_N_m_per_rad"
PAYLOAD = "linkage.bucket.payload_mass_kg"
SCALE = "cycle.time_scale"


def study(design: str, parameters: list[dict[str, Any]], **space: Any):
    return parse_study(
        {
            "study": {"name": "s", "campaign": "demo-simulation"},
            "space": {"design": design, **space},
            "parameters": parameters,
        }
    )


RANGES = [
    {"key": STIFFNESS, "min": 2.5e7, "max": 1e8, "scale": "log"},
    {"key": PAYLOAD, "min": 0.0, "max": 1440.0},
    {"key": SCALE, "min": 0.8, "max": 1.25},
]


def test_grid_is_the_cartesian_product_last_fastest():
    s = study(
        "grid",
        [
            {"key": STIFFNESS, "values": [1.0, 2.0]},
            {"key": PAYLOAD, "values": [10.0, 20.0, 30.0]},
            {"key": SCALE, "min": 0.8, "max": 1.2, "levels": 2},
        ],
    )
    pts = design_points(s)
    assert pts.shape == (12, 3) == (point_count(s), 3)
    expected = [(a, b, c) for a in (1.0, 2.0) for b in (10.0, 20.0, 30.0) for c in (0.8, 1.2)]
    assert np.array_equal(pts, np.array(expected))


def test_grid_log_levels_are_geometric_linear_levels_even():
    s = study(
        "grid",
        [
            {"key": STIFFNESS, "min": 1e6, "max": 1e9, "levels": 4, "scale": "log"},
            {"key": PAYLOAD, "min": 0.0, "max": 1200.0, "levels": 4},
        ],
    )
    pts = design_points(s)
    log_levels = np.unique(pts[:, 0])
    assert np.allclose(log_levels, [1e6, 1e7, 1e8, 1e9], rtol=1e-12)
    ratios = log_levels[1:] / log_levels[:-1]
    assert np.allclose(ratios, ratios[0], rtol=1e-12)
    assert np.allclose(np.unique(pts[:, 1]), [0.0, 400.0, 800.0, 1200.0])


def test_list_pairs_the_ith_values():
    s = study(
        "list", [{"key": STIFFNESS, "values": [1.0, 2.0, 3.0]}, {"key": SCALE, "values": [4, 5, 6]}]
    )
    assert np.array_equal(design_points(s), [[1.0, 4.0], [2.0, 5.0], [3.0, 6.0]])


@pytest.mark.parametrize("n", [7, 32, 100])
def test_lhs_hits_each_stratum_once_per_dimension(n):
    s = study("lhs", RANGES, samples=n, seed=3)
    u = unit_points(s)
    assert u.shape == (n, 3)
    for j in range(3):
        strata = np.floor(u[:, j] * n).astype(int)
        assert sorted(strata) == list(range(n)), j
    pts = design_points(s)  # mapped onto the ranges (log-uniformly on a log scale)
    assert np.all((pts[:, 0] >= 2.5e7) & (pts[:, 0] <= 1e8))
    log_strata = np.floor(np.log(pts[:, 0] / 2.5e7) / math.log(4.0) * n).astype(int)
    assert sorted(np.minimum(log_strata, n - 1)) == list(range(n))
    lin_strata = np.floor(pts[:, 1] / 1440.0 * n).astype(int)
    assert sorted(np.minimum(lin_strata, n - 1)) == list(range(n))


def test_sobol_is_balanced():
    n = 256
    u = unit_points(study("sobol", RANGES, samples=n, seed=5))
    # a scrambled Sobol sequence of 2^m points: every dyadic interval of 1/16 holds n/16 points
    for j in range(3):
        counts = np.bincount(np.floor(u[:, j] * 16).astype(int), minlength=16)
        assert np.all(counts == n // 16), (j, counts)
    # and in two dimensions: each 1/4 x 1/4 box holds n/16 points
    boxes = np.floor(u[:, 0] * 4).astype(int) * 4 + np.floor(u[:, 1] * 4).astype(int)
    assert np.all(np.bincount(boxes, minlength=16) == n // 16)


def test_montecarlo_normal_moments_within_standard_errors():
    n, mean, std = 4096, 700.0, 50.0
    s = study(
        "montecarlo",
        [{"key": PAYLOAD, "distribution": "normal", "mean": mean, "std": std}],
        samples=n,
        seed=11,
    )
    x = design_points(s)[:, 0]
    se_mean, se_std = std / math.sqrt(n), std / math.sqrt(2 * (n - 1))
    assert abs(x.mean() - mean) < 4 * se_mean
    assert abs(x.std(ddof=1) - std) < 4 * se_std


def test_montecarlo_truncation_is_respected():
    s = study(
        "montecarlo",
        [
            {"key": PAYLOAD, "distribution": "normal", "mean": 100.0, "std": 400.0, "min": 0.0,
             "max": 1440.0},
            {"key": STIFFNESS, "distribution": "lognormal", "median": 5e7, "sigma": 0.5,
             "min": 2.5e7, "max": 1e8},
            {"key": SCALE, "distribution": "triangular", "min": 0.8, "mode": 1.0, "max": 1.25},
        ],
        samples=2048,
        seed=2,
    )  # fmt: skip
    pts = design_points(s)
    assert np.all((pts[:, 0] >= 0.0) & (pts[:, 0] <= 1440.0))
    assert np.all((pts[:, 1] >= 2.5e7) & (pts[:, 1] <= 1e8))
    assert np.all((pts[:, 2] >= 0.8) & (pts[:, 2] <= 1.25))
    assert pts[:, 0].min() < 10.0  # the cut is where the mass piles up, not a resampling
    assert abs(np.median(pts[:, 2]) - 1.0) < 0.05


@pytest.mark.parametrize(("design", "n", "size"), [("saltelli", 16, 16 * 5), ("morris", 6, 6 * 4)])
def test_sensitivity_design_sizes(design, n, size):
    s = study(design, RANGES, samples=n, seed=1)
    pts = design_points(s)
    assert pts.shape == (size, 3) == (point_count(s), 3)
    assert np.all((pts[:, 2] >= 0.8) & (pts[:, 2] <= 1.25))


@pytest.mark.parametrize("design", ["random", "lhs", "sobol", "saltelli", "morris", "montecarlo"])
def test_same_seed_same_points_bit_for_bit(design):
    params = (
        [{"key": PAYLOAD, "distribution": "uniform", "min": 0.0, "max": 1440.0},
         {"key": SCALE, "distribution": "triangular", "min": 0.8, "mode": 1.0, "max": 1.25}]
        if design == "montecarlo"
        else RANGES
    )  # fmt: skip
    a = design_points(study(design, params, samples=16, seed=7))
    b = design_points(study(design, params, samples=16, seed=7))
    assert a.tobytes() == b.tobytes()
    c = design_points(study(design, params, samples=16, seed=8))
    assert not np.array_equal(a, c)
