"""``hils calibrate`` (cli/calibrate_command.py): a bad document is one ``error:`` line naming
the field and exit 2; a calibration on a 1-worker LocalCluster prints a line per evaluation
batch, the parameters' table and the residuals, writes calibration.json, and with
``--no-write`` no machine. The measured reference is the nominal machine's own run
(tests/benchmarks/calibration_bench.py), fitted from an initial friction of 4500 N."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from tests.benchmarks.calibration_bench import models_with_a_reference

from hils.cli import main

CAL = """\
[calibration]
name = "cli"
machine = "excavator-20t"
cycle = "{cycle}"
window_s = [0.5, 6.0]
dt_s = 0.005
max_evaluations = 12

[[parameters]]
key = "cylinders.boom.coulomb_friction_N"
min = 1000.0
max = 8000.0
initial = 4500.0

[[signals]]
name = "boom_head_pressure_Pa"
"""


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return models_with_a_reference(tmp_path_factory.mktemp("models"))


def test_bad_input_names_the_field(models: Path, tmp_path: Path) -> None:
    f = tmp_path / "cal.toml"
    f.write_text(CAL.format(cycle="bench-log").replace("min = 1000.0", "min = -1.0"))
    r = CliRunner().invoke(main, ["calibrate", str(f), "--models-dir", str(models)])
    assert r.exit_code == 2
    assert "error: CAL_FILE:" in r.output and "parameters[0].min: below the declared" in r.output
    f.write_text(CAL.format(cycle="nope"))
    r = CliRunner().invoke(main, ["calibrate", str(f), "--models-dir", str(models)])
    assert r.exit_code == 2 and "calibration.cycle" in r.output


def test_a_calibration_through_the_cli(models: Path, tmp_path: Path) -> None:
    f = tmp_path / "cal.toml"
    f.write_text(CAL.format(cycle="bench-log"))
    out = tmp_path / "out"
    args = ["calibrate", str(f), "--models-dir", str(models), "--workers", "1"]
    r = CliRunner().invoke(main, [*args, "--out", str(out), "--no-write"])
    assert r.exit_code == 0, r.output
    assert "evaluations    1/12  initial" in r.output and "jacobian" in r.output
    assert "cylinders.boom.coulomb_friction_N" in r.output and "no machine written" in r.output
    doc = json.loads((out / "calibration.json").read_text())
    (p,) = doc["result"]["parameters"]
    assert p["fitted"] == pytest.approx(3000.0, rel=1e-3) and p["initial"] == 4500.0
    assert (
        doc["result"]["machine_written"] is None and doc["document"]["calibration"]["name"] == "cli"
    )
    assert not [d for d in (models / "machines").iterdir() if "-fit-" in d.name]
