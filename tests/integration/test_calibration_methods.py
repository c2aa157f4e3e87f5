"""The calibration's other paths, in this process (``SerialEvaluator``): differential
evolution (a generation per batch, then the Jacobian at the best member for the intervals),
the budget, and a cancel between two batches. The measured reference is the nominal
machine's own run (tests/benchmarks/calibration_bench.py, dt 5 ms) over 0.5 - 4 s, simulated
at the reference's own step (another step is another model: its optimum is elsewhere), ~0.1 s
a simulation; the boom friction is fitted from 4500 N (the machine's 3000 N)."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.benchmarks.calibration_bench import models_with_a_reference

from hils.calibration.calibrate import calibrate
from hils.calibration.calibration_check import CheckedCalibration, check_calibration
from hils.calibration.calibration_spec import parse_calibration
from hils.calibration.evaluation import Cancelled, SerialEvaluator

FRICTION = "cylinders.boom.coulomb_friction_N"


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return models_with_a_reference(tmp_path_factory.mktemp("models"))


def checked(models: Path, **head: object) -> CheckedCalibration:
    doc = {
        "calibration": {
            "name": "m", "machine": "excavator-20t", "cycle": "bench-log", "window_s": [0.5, 4.0],
            "dt_s": 0.005, "delay": 0.0, "write_machine": False, **head,
        },
        "parameters": [{"key": FRICTION, "min": 1000.0, "max": 8000.0, "initial": 4500.0}],
        "signals": [{"name": "boom_head_pressure_Pa"}, {"name": "boom_stroke_m"}],
    }  # fmt: skip
    return check_calibration(parse_calibration(doc), models)


def serial(c: CheckedCalibration) -> SerialEvaluator:
    ref = c.reference
    t = ref.time_s[(ref.time_s >= c.window_s[0]) & (ref.time_s <= c.window_s[1])]
    return SerialEvaluator(c.campaign(), t, [s.name for s in c.spec.signals], c.models_dir)


def test_differential_evolution_finds_the_friction(models: Path) -> None:
    c = checked(models, method="differential_evolution", max_evaluations=80)
    batches: list[tuple[str, int]] = []
    out = calibrate(c, serial(c), lambda what, p: batches.append((what, p.evaluations)))
    res = out.result
    (p,) = res["parameters"]
    # 10 members a generation, 6 generations: the best member within 3 % of the truth
    assert p["fitted"] == pytest.approx(3000.0, rel=0.03), p
    assert res["evaluations"] <= 80 and res["cost_after"] < 0.1 * res["cost_before"]
    assert [w for w, _ in batches][:2] == ["initial", "generation"]
    assert batches[1][1] - batches[0][1] == 10  # one generation: the population at once
    assert batches[-1][0] == "jacobian" and p["ci_low"] is not None
    assert res["machine_written"] is None


def test_a_cancel_stops_between_batches(models: Path) -> None:
    c = checked(models, max_evaluations=50)
    ev = serial(c)
    seen: list[int] = []

    def cancel_after_three(_what: str, p: object) -> None:
        seen.append(p.evaluations)  # type: ignore[attr-defined]
        if p.evaluations >= 3:  # type: ignore[attr-defined]
            ev.cancel()

    with pytest.raises(Cancelled):
        calibrate(c, ev, cancel_after_three)
    assert seen[-1] == 3


def test_the_budget_is_kept(models: Path) -> None:
    c = checked(models, max_evaluations=5)
    res = calibrate(c, serial(c)).result
    assert res["evaluations"] <= 5 and res["cost_after"] <= res["cost_before"]
    assert res["parameters"][0]["ci_low"] is not None  # the kept-back Jacobian
