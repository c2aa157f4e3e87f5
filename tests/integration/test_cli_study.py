"""``hils study run`` / ``hils study check`` end to end: a 4-point study on a LocalCluster writes
its results (exit 0), a rerun resumes with nothing to do, bad input exits 2 naming the field."""

from __future__ import annotations

import csv
import tomllib
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from hils.cli import main
from hils.physics.model.machine import default_models_dir

STUDY = """
[study]
name = "cli-test"
campaign = "demo-simulation"

[space]
design = "grid"

[[parameters]]
key = "reducer.torsional_stiffness_N_m_per_rad"
values = [2.5e7, 1.0e8]

[[parameters]]
key = "{second}"
values = [{values}]

[outputs]
figures = ["shaft_torque_peak_Nm", "swing_energy_recovered_fraction"]
"""


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    """(a campaign file: the demo simulation at 10 ms, the study's directory)."""
    text = (default_models_dir() / "campaigns" / "demo-simulation.toml").read_text()
    assert "dt_s = 0.001" in text
    camp = tmp_path / "demo-10ms.toml"
    camp.write_text(text.replace("dt_s = 0.001", "dt_s = 0.01"))
    return camp, tmp_path


def write_study(d: Path, second: str = "cycle.time_scale", values: str = "0.9, 1.1") -> Path:
    p = d / "study.toml"
    p.write_text(STUDY.format(second=second, values=values))
    tomllib.loads(p.read_text())
    return p


def test_study_run_writes_results_and_a_rerun_resumes(files):
    camp, d = files
    study, out = write_study(d), d / "out"
    args = ["study", "run", str(study), "--campaign", str(camp), "--workers", "1",
            "--out", str(out)]  # fmt: skip
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert "starting a local Dask cluster of 1 workers" in r.stderr
    assert "loading the solver's kernels" in r.stderr
    assert "4/4 points" in r.stderr
    assert "points                 4 of 4" in r.stdout and "failed                 0" in r.stdout
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(x["index"]) for x in rows] == [0, 1, 2, 3]
    assert all(x["status"] == "ok" for x in rows)
    assert float(rows[0]["p:cycle.time_scale"]) == 0.9
    t = pq.read_table(out / "results.parquet")
    assert t.num_rows == 4 and "f:swing_energy_recovered_fraction" in t.column_names
    again = CliRunner().invoke(main, args)  # every point stored: no cluster, nothing computed
    assert again.exit_code == 0, again.output
    assert "all 4 points are stored" in again.stderr
    assert "computed in this run   0" in again.stdout


@pytest.mark.parametrize(
    ("second", "values", "field"),
    [
        ("cycle.time_scale", "0.9, 9.0", "parameters[1].values[1]"),  # declared 0.5..4
        ("reducer.torsional_stiffness_N_m", "1.0", "parameters[1].key"),  # wrong unit
        ("cycle.time_scale", "", "parameters[1].values"),  # empty list
    ],
)
def test_bad_input_exits_2_naming_the_field(files, second, values, field):
    camp, d = files
    study = write_study(d, second, values)
    for cmd in ("run", "check"):
        r = CliRunner().invoke(main, ["study", cmd, str(study), "--campaign", str(camp)])
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith("error: STUDY_FILE: ") and field in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def test_study_check_prints_the_points(files):
    camp, d = files
    r = CliRunner().invoke(main, ["study", "check", str(write_study(d)), "--campaign", str(camp)])
    assert r.exit_code == 0, r.output
    assert "grid design, 4 points over 2 parameter(s)" in r.stdout
    assert "dt 10 ms" in r.stdout and r.stdout.strip().endswith("ok")


def test_a_changed_study_in_the_same_directory_exits_2(files):
    camp, d = files
    out = d / "out"
    out.mkdir()
    (out / "study.json").write_text('{"fingerprint": "0000"}')
    r = CliRunner().invoke(
        main, ["study", "run", str(write_study(d)), "--campaign", str(camp), "--out", str(out)]
    )
    assert r.exit_code == 2 and r.stderr.startswith("error: --out: ") and "--fresh" in r.stderr
