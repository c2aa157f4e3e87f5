"""The paper's stability comparison (paper 2.2, Figs. 5-7), short version: the first 7 s of the
digging cycle (dig, boom-up, swing start), against the monolithic Newmark step at 0.05 ms.

What the paper claims, and what this model shows:

* Monolithic within 4 % at 1 and 10 ms: reproduced (strokes <= 0.6 %, torque 2.3 % at 10 ms).
* Co-simulation "not accurate enough even at 0.1 ms", and at 1 ms much worse than monolithic
  at 10 ms: NOT reproduced for strokes and torque against a reference of the same model. The
  exchange costs accuracy at first order (0.02 % at 0.1 ms, 0.2-0.3 % at 1 ms: 50-100 times the
  monolithic error at the same step), but the strokes of flow-controlled cylinders follow the
  integrated spool flow and hardly feel a force that lags by one step.
* What is reproduced is the stability half of the claim: the exchange is only conditionally
  stable. At 10 ms, where the monolithic step is within 1 %, the co-simulation diverges within
  0.3 s. Mechanism: the stiff chamber-pressure / cylinder-velocity loop, stiffness
  kappa (A_h^2/V_h + A_r^2/V_r) = 20-60 MN/m against the cylinder's effective load mass
  (bucket 750-4,700 kg): the bucket mode reaches omega ~ 200 rad/s. A force held over a step
  lags the motion, which acts as negative damping ~ k dt on this lightly damped mode; over the
  full 16 s cycle the Jacobi exchange already diverges at 2 ms (t = 10.6 s, bucket at its end of
  stroke during the dump), Gauss-Seidel at 4 ms. The paper's machine (measured, stiffer oil
  columns and lighter damping than this estimated model) sits further into that regime.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from click.testing import CliRunner

from hils.cli import main
from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import load_machine
from hils.physics.verification.study import (
    ACCURATE,
    COMPARED,
    STROKES,
    format_markdown,
    stability_study,
)

DTS = {"monolithic": (1e-3, 1e-2), "cosim": (1e-4, 1e-3, 1e-2)}


@pytest.fixture(scope="module")
def study():
    st = stability_study(
        load_machine("excavator-20t"), load_cycle("digging-90deg"), DTS, duration_s=7.0
    )
    print("\n" + format_markdown(st))
    return st


@pytest.mark.parametrize("dt", DTS["monolithic"])
def test_monolithic_within_four_percent(study, dt):
    r = study.result("monolithic", dt)
    assert r.completed
    for s in COMPARED:
        assert r.max_err[s] < ACCURATE, (dt, s, r.max_err[s])
    assert r.accurate


def test_cosim_diverges_where_monolithic_is_accurate(study):
    assert study.result("monolithic", 1e-2).accurate
    r = study.result("cosim", 1e-2)
    assert r.diverged and r.t_end < 1.0
    assert not r.accurate


def test_cosim_pays_first_order_for_the_exchange(study):
    """At the same 1 ms step the exchange is >= 20x less accurate than the monolithic step,
    and its error drops ~10x per decade of dt (first order), not ~100x (second order)."""
    mono, co1, co01 = (
        study.result("monolithic", 1e-3),
        study.result("cosim", 1e-3),
        study.result("cosim", 1e-4),
    )
    worst = max(co1.max_err[s] / mono.max_err[s] for s in STROKES)
    assert worst > 20.0, worst
    for s in STROKES:
        ratio = co1.max_err[s] / co01.max_err[s]
        assert 4.0 < ratio < 30.0, (s, ratio)


def test_cosim_strokes_stay_accurate_when_stable(study):
    """Not the paper's Fig. 7: against the same model's reference, a stable co-simulation is
    within 4 % at 1 ms and 0.1 ms (flow-controlled strokes; see the module docstring)."""
    for dt in (1e-4, 1e-3):
        r = study.result("cosim", dt)
        assert r.completed and r.accurate, (dt, r.max_err)
    # and, contrary to Fig. 7, better than the monolithic step at 10 times its step
    assert study.result("cosim", 1e-3).worst < study.result("monolithic", 1e-2).worst


def test_cli_writes_csv_markdown_and_png(tmp_path: Path):
    out = tmp_path / "study"
    r = CliRunner().invoke(
        main,
        [
            "study",
            "stability",
            "excavator-20t",
            "digging-90deg",
            "--out",
            str(out),
            "--dt-ms",
            "1,10",
            "--duration",
            "0.2",
        ],
    )
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader((out / "stability.csv").open()))
    assert [(x["scheme"], x["dt_ms"]) for x in rows] == [
        ("monolithic", "1"),
        ("monolithic", "10"),
        ("cosim", "1"),
        ("cosim", "10"),
    ]
    assert "boom_max_pct" in rows[0] and "diverged" in rows[0]
    md = (out / "stability.md").read_text()
    assert "| cosim | 10 |" in md and "Reference: monolithic Newmark at 0.05 ms" in md
    assert (out / "stability.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_rejects_a_step_off_the_reference_grid(tmp_path: Path):
    r = CliRunner().invoke(
        main,
        ["study", "stability", "excavator-20t", "digging-90deg", "--dt-ms", "0.12"],
    )
    assert r.exit_code == 2 and "multiple of the reference" in r.output


def test_simulate_cosim_scheme(tmp_path: Path):
    out = tmp_path / "co.csv"
    args = [
        "simulate",
        "excavator-20t",
        "digging-90deg",
        "--duration",
        "0.3",
        "--out",
        str(out),
        "--mode",
        "hils-plant",
    ]
    r = CliRunner().invoke(main, [*args, "--scheme", "cosim"])
    assert r.exit_code == 0, r.output
    assert "scheme cosim" in r.output and out.exists()
    r = CliRunner().invoke(
        main,
        [*args[:3], "--dt", "0.01", "--duration", "2", "--scheme", "cosim", "--mode", "hils-plant"],
    )
    assert r.exit_code == 1 and "diverged" in r.output
