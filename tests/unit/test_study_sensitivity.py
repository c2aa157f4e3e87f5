"""Sensitivity indices against functions whose indices are known analytically.

Ishigami (Ishigami & Homma 1990; a = 7, b = 0.1, inputs uniform on [-pi, pi]):
S1 = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437) (Saltelli et al., Global Sensitivity
Analysis: The Primer, 2008, 4.9). A linear y = 3 x0 with x0 on [0, 10] has Morris mu* = 30 (the
change of y across x0's range) and sigma = 0; a parameter that does not enter has mu* = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hils.studies.design import design_points
from hils.studies.sensitivity import sensitivity_indices
from hils.studies.study_spec import parse_study

ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)


def _study(design: str, n: int, d: int, lo: float, hi: float):
    return parse_study(
        {
            "study": {"name": "sens", "campaign": "demo-simulation"},
            "space": {"design": design, "samples": n, "seed": 3},
            "parameters": [{"key": f"t.k{i}_m", "min": lo, "max": hi} for i in range(d)],
        }
    )


def _rows(study, f):
    x = design_points(study)
    keys = [p.key for p in study.parameters]
    return [
        {"index": i, **{f"p:{k}": x[i, j] for j, k in enumerate(keys)}, "f:y": f(x[i])}
        for i in range(len(x))
    ]


def _ishigami(x: np.ndarray) -> float:
    return math.sin(x[0]) + 7.0 * math.sin(x[1]) ** 2 + 0.1 * x[2] ** 4 * math.sin(x[0])


def test_sobol_indices_of_the_ishigami_function():
    st = _study("saltelli", 1024, 3, -math.pi, math.pi)
    out = sensitivity_indices(st, _rows(st, _ishigami))
    assert out["method"] == "sobol"
    got = out["outputs"]["f:y"]
    for e, s1, st_ in zip(got, ISHIGAMI_S1, ISHIGAMI_ST, strict=True):
        assert e["S1"] == pytest.approx(s1, abs=0.03), e
        assert e["ST"] == pytest.approx(st_, abs=0.05), e
        assert e["S1_conf"] < 0.1


def test_morris_effects_of_a_linear_function():
    st = _study("morris", 20, 2, 0.0, 10.0)
    out = sensitivity_indices(st, _rows(st, lambda x: 3.0 * x[0]))
    assert out["method"] == "morris"
    a, b = out["outputs"]["f:y"]
    assert a["mu_star"] == pytest.approx(30.0, rel=1e-9) and a["sigma"] == pytest.approx(
        0.0, abs=1e-9
    )
    assert b["mu_star"] == pytest.approx(0.0, abs=1e-9)


def test_rbd_fast_first_order_indices_of_the_ishigami_function_from_an_lhs():
    st = _study("lhs", 500, 3, -math.pi, math.pi)
    out = sensitivity_indices(st, _rows(st, _ishigami))
    assert out["method"] == "rbd_fast" and "rough" not in out["note"]
    got = [e["S1"] for e in out["outputs"]["f:y"]]
    for g, s1 in zip(got, ISHIGAMI_S1, strict=True):
        assert g == pytest.approx(s1, abs=0.06), got  # measured 0.302, 0.491, -0.020
    again = sensitivity_indices(st, _rows(st, _ishigami))
    assert again == out  # the same rows: the same indices (SALib's delta failed this)


def test_rbd_fast_on_few_points_says_it_is_rough():
    st = _study("lhs", 40, 2, 0.0, 1.0)
    out = sensitivity_indices(st, _rows(st, lambda x: math.sin(3.0 * x[0])))
    a, b = out["outputs"]["f:y"]
    assert a["S1"] > 0.8 and abs(b["S1"]) < 0.3
    assert "40 points: rough estimates" in out["note"]


def test_a_grid_and_a_partial_sobol_design_give_no_indices_and_say_why():
    grid = parse_study(
        {
            "study": {"name": "g", "campaign": "demo-simulation"},
            "space": {"design": "grid"},
            "parameters": [{"key": "t.k_m", "values": [1.0, 2.0]}],
        }
    )
    assert sensitivity_indices(grid, [])["method"] == "none"
    st = _study("saltelli", 8, 2, 0.0, 1.0)
    out = sensitivity_indices(st, _rows(st, lambda x: x[0])[:10])
    assert out["outputs"] == {} and "10 of 32 points" in out["note"]


def test_a_failed_point_leaves_sobol_without_indices_for_that_output():
    st = _study("saltelli", 8, 2, 0.0, 1.0)
    rows = _rows(st, lambda x: x[0] + x[1])
    rows[3]["f:y"] = math.nan
    out = sensitivity_indices(st, rows)
    assert "f:y" not in out["outputs"] and "1 points without a value" in out["note"]
