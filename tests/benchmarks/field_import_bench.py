"""Importing a measured log (``make bench``): a 10-minute 1 kHz MF4 log with 40 channels.

The log is generated once by this bench with asammdf (the digging cycle played back to back:
the four pilot channels in bar/MPa/kPa, the upper structure's swing speed in rpm, five measured
outputs in mm and rpm, and 30 more channels a logger records besides, all at 1 kHz in one
channel group, about 190 MB of float64). Rows, medians of 3 in this one run:

* asammdf's own read of the file: ``MDF(path)`` and ``select`` of every channel (what the
  import's reader asks asammdf for);
* the full import (``hils.fielddata.importer.import_log``): read, map, zero-phase anti-aliasing
  filter (1 kHz -> 100 Hz, 183 taps forward-backward), resampling onto the 10 ms grid, and
  the cycle CSV, sidecar and reference Parquet written;
* their ratio: what the import costs beyond reading the file.

    python -m tests.benchmarks.field_import_bench [--quick]
"""

from __future__ import annotations

import argparse
import copy
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tests.fielddata_support import MAPPING, cycle_channels

from hils.physics.model.cycle import default_models_dir, load_cycle

DURATION_S = 600.0
RATE_HZ = 1000.0
CHANNELS = 40
REPEATS = 3


def write_log(path: Path, duration_s: float) -> Path:
    """The bench's MF4 log (module docstring)."""
    from asammdf import MDF, Signal

    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    cycle = load_cycle("digging-90deg")
    ch = cycle_channels(cycle, np.mod(t, cycle.duration_s))
    rng = np.random.default_rng(1)
    units = {"p_boom_up": "bar", "p_boom_down": "bar", "p_arm": "MPa", "p_bucket": "kPa"}
    units["n_swing"] = "rpm"
    outputs = {f"s_{c}": "mm" for c in ("boom", "arm", "bucket")} | {
        "n_motor": "rpm",
        "T_motor": "Nm",
    }
    for k, name in enumerate(outputs):
        ch[name] = 1000.0 + 100.0 * np.sin(0.3 * t + k) + rng.normal(0.0, 0.3, t.shape)
    units |= outputs
    for k in range(CHANNELS - len(ch)):
        ch[f"aux_{k:02d}"] = rng.normal(0.0, 1.0, t.shape)
        units[f"aux_{k:02d}"] = "V"
    mdf = MDF(version="4.10")
    mdf.append([Signal(v, t, name=n, unit=units[n]) for n, v in ch.items()])
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


def bench_mapping() -> dict:
    m = copy.deepcopy(MAPPING)
    del m["source"]  # MF4: each channel's own master
    m["outputs"] = {
        "boom_stroke_m": {"channel": "s_boom", "unit": "mm"},
        "arm_stroke_m": {"channel": "s_arm", "unit": "mm"},
        "bucket_stroke_m": {"channel": "s_bucket", "unit": "mm"},
        "motor_speed_rad_per_s": {"channel": "n_motor", "unit": "rpm"},
        "shaft_torque_Nm": {"channel": "T_motor", "unit": "Nm"},
    }
    return m


def asammdf_read(path: Path) -> None:
    from asammdf import MDF

    mdf = MDF(str(path))
    refs = [
        (ch.name, gi, ci)
        for gi, group in enumerate(mdf.groups)
        for ci, ch in enumerate(group.channels)
        if ci != mdf.masters_db.get(gi)
    ]
    signals = mdf.select(refs)
    assert len(signals) == CHANNELS
    mdf.close()


def _median_s(fn: Callable[[], object], repeats: int) -> float:
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def print_section(table: Callable[[str, list[str], list[list[str]]], None], quick: bool) -> None:
    from hils.fielddata.importer import import_log

    duration = 60.0 if quick else DURATION_S
    with tempfile.TemporaryDirectory(prefix="hils-field-bench-") as tmp:
        d = Path(tmp)
        models = d / "models"
        shutil.copytree(default_models_dir() / "machines", models / "machines")
        t0 = time.perf_counter()
        log = write_log(d / "field.mf4", duration)
        made_s = time.perf_counter() - t0
        size_mb = log.stat().st_size / 1e6
        mapping = bench_mapping()
        names = iter(range(100))
        read_s = _median_s(lambda: asammdf_read(log), REPEATS)

        def full() -> None:
            r = import_log(log, mapping, models, f"bench-{next(names)}")
            expected = int(np.floor((duration - 1.0 / RATE_HZ) / 0.01 + 1e-9)) + 1
            assert r.rows == expected, (r.rows, expected)

        import_s = _median_s(full, REPEATS)
    rows = [
        ["asammdf read (MDF + select every channel)", f"{read_s:.2f}", "1.00"],
        [
            "full import (read, map, filter, resample, write)",
            f"{import_s:.2f}",
            f"{import_s / read_s:.2f}",
        ],
    ]
    table(
        f"Field import: {duration / 60:g} min at {RATE_HZ:g} Hz, {CHANNELS} channels, MF4 "
        f"{size_mb:.0f} MB (written in {made_s:.1f} s); median of {REPEATS}",
        ["what", "wall [s]", "x read"],
        rows,
    )


def main() -> None:
    from tests.benchmarks.run_all import table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 1-minute log instead of 10")
    print_section(table, parser.parse_args().quick)


if __name__ == "__main__":
    main()
