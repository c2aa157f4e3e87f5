"""``hils cycle channels`` and ``hils cycle import`` (click's CliRunner, a temporary models dir)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner

from fielddata_support import MAPPING, cycle_channels, write_mf4
from hils.cli import main
from hils.physics.model.cycle import default_models_dir, load_cycle


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path, Path]:
    models = tmp_path / "models"
    shutil.copytree(
        default_models_dir() / "machines" / "excavator-20t", models / "machines" / "excavator-20t"
    )
    (models / "cycles").mkdir()
    digging = load_cycle("digging-90deg")
    fast = np.arange(0.0, 16.0, 1e-3)  # pilots at 1 kHz
    slow = np.arange(0.0, 16.0, 0.02)  # swing speed and stroke at 50 Hz
    ch_fast, ch_slow = cycle_channels(digging, fast), cycle_channels(digging, slow)
    log = write_mf4(
        tmp_path / "log.mf4",
        [
            (fast, {k: ch_fast[k] for k in ("p_boom_up", "p_boom_down", "p_arm", "p_bucket")}),
            (slow, {"n_swing": ch_slow["n_swing"], "s_boom": 1000.0 + 100.0 * np.sin(slow)}),
        ],
    )
    mapping = {k: v for k, v in MAPPING.items() if k != "source"}  # MF4: each channel's master
    mapping_file = tmp_path / "map.toml"
    mapping_file.write_text(tomli_w.dumps(mapping))
    return log, mapping_file, models


def test_channels_lists_units_rates_and_spans(files):
    log, _, _ = files
    r = CliRunner().invoke(main, ["cycle", "channels", str(log)])
    assert r.exit_code == 0, r.output
    rows = {line.split()[0]: line.split() for line in r.output.splitlines()[1:]}
    assert rows["p_boom_up"][1:] == ["bar", "16000", "1000", "0.000", "15.999"]
    assert rows["n_swing"][1:] == ["rpm", "800", "50", "0.000", "15.980"]


def test_import_dry_run_then_import_then_refuse_the_name(files):
    log, mapping_file, models = files
    args = [
        "cycle",
        "import",
        str(log),
        "--map",
        str(mapping_file),
        "--name",
        "mf4-dig",
        "--models-dir",
        str(models),
    ]
    dry = CliRunner().invoke(main, [*args, "--dry-run"])
    assert dry.exit_code == 0, dry.output
    assert "rows: 1599 every 0.01 s, duration 15.980 s" in dry.output
    assert "dry run: nothing written" in dry.output and not list((models / "cycles").iterdir())
    r = CliRunner().invoke(main, [*args, "--title", "MF4 dig"])
    assert r.exit_code == 0, r.output
    assert "channels used: p_boom_up, p_boom_down, p_arm, p_bucket, n_swing, s_boom" in r.output
    assert f"wrote {models / 'cycles' / 'mf4-dig.csv'}" in r.output
    c = load_cycle("mf4-dig", models)
    assert c.metadata["provenance"]["source_format"] == "mf4" and c.metadata["title"] == "MF4 dig"
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 2 and "error: --name: cycle 'mf4-dig' exists" in again.output


def test_bad_mapping_exits_2_naming_the_field(files, tmp_path):
    log, _, models = files
    bad = {k: v for k, v in MAPPING.items() if k != "source"}
    bad["inputs"] = dict(bad["inputs"], arm_pilot_Pa={"channel": "p_arm", "unit": "rpm"})
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(bad))
    r = CliRunner().invoke(
        main,
        ["cycle", "import", str(log), "--map", str(f), "--name", "x", "--models-dir", str(models)],
    )
    assert r.exit_code == 2
    assert (
        "error: inputs.arm_pilot_Pa.unit: unit 'rpm' is an angular speed, arm_pilot_Pa needs Pa"
        in r.output
    )
