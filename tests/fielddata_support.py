"""Measured logs for the field-data tests, made from known signals (no file is shipped).

``model_log(...)``: a log of the digging cycle as a test machine's logger would write it: the
boom pilot split in two directions in bar, arm in MPa, bucket in kPa, the upper structure's
swing speed in rpm, and (optionally) measured outputs (a simulation's strokes in mm, its motor
speed in rpm), each shifted by ``delay_s`` (the logger late by that much) and with Gaussian
noise. ``write_csv``, ``write_parquet``, ``write_mf4`` write such channels; ``MAPPING`` maps
them back onto the cycle. ``models_copy(root)``: the shipped models directory copied under
``root`` (imports write cycles into it).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

RPM = 2.0 * math.pi / 60.0
REDUCER = 150.0  # excavator-20t's reducer ratio

MAPPING: dict = {
    "source": {"time_channel": "t", "time_unit": "s"},
    "resample": {"sample_period_s": 0.01},
    "machine": {"name": "excavator-20t"},
    "inputs": {
        "boom_pilot_Pa": {"channel": "p_boom_up", "minus_channel": "p_boom_down", "unit": "bar"},
        "arm_pilot_Pa": {"channel": "p_arm", "unit": "MPa"},
        "bucket_pilot_Pa": {"channel": "p_bucket", "unit": "kPa"},
        "motor_speed_target_rad_per_s": {
            "channel": "n_swing",
            "unit": "rpm",
            "at": "upper_structure",
        },
    },
    "outputs": {"boom_stroke_m": {"channel": "s_boom", "unit": "mm"}},
}
UNITS = {
    "t": "s",
    "p_boom_up": "bar",
    "p_boom_down": "bar",
    "p_arm": "MPa",
    "p_bucket": "kPa",
    "n_swing": "rpm",
    "s_boom": "mm",
    "n_motor": "rpm",
    "s_arm": "mm",
}


def cycle_channels(cycle, t: np.ndarray) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    """The cycle's inputs at times ``t`` [s] as the logger's channels (units of ``UNITS``)."""
    from hils.physics.model.cycle import interpolate

    v = interpolate(cycle.time_s, cycle.values, np.clip(t, 0.0, cycle.duration_s))
    boom_bar = v[:, 0] / 1e5
    return {
        "p_boom_up": np.maximum(boom_bar, 0.0),
        "p_boom_down": np.maximum(-boom_bar, 0.0),
        "p_arm": v[:, 1] / 1e6,
        "p_bucket": v[:, 2] / 1e3,
        "n_swing": v[:, 3] / REDUCER / RPM,
    }


def write_csv(
    path: Path, t: np.ndarray, channels: dict[str, np.ndarray], units_row: bool = True
) -> Path:
    names = ["t", *channels]
    cols = [t, *channels.values()]
    lines = [",".join(names)]
    if units_row:
        lines.append(",".join(UNITS.get(n, "") for n in names))
    data = np.column_stack(cols)
    for row in data.tolist():
        lines.append(",".join("" if math.isnan(x) else f"{x:.9g}" for x in row))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_parquet(path: Path, t: np.ndarray, channels: dict[str, np.ndarray]) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields = [pa.field("t", pa.float64(), metadata={"unit": "s"})]
    fields += [pa.field(n, pa.float64(), metadata={"unit": UNITS.get(n, "")}) for n in channels]
    table = pa.Table.from_arrays(
        [pa.array(t), *(pa.array(v) for v in channels.values())], schema=pa.schema(fields)
    )
    pq.write_table(table, path)
    return path


def write_mf4(path: Path, groups: list[tuple[np.ndarray, dict[str, np.ndarray]]]) -> Path:
    """An MF4 file with one channel group per (time [s], channels) entry: its own rate."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    for t, channels in groups:
        mdf.append([Signal(v, t, name=n, unit=UNITS.get(n, "")) for n, v in channels.items()])
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


def models_copy(root: Path) -> Path:
    """``root/models``: a copy of the shipped models directory (without its generator scripts)."""
    from hils.physics.model.cycle import default_models_dir

    models = root / "models"
    shutil.copytree(default_models_dir(), models, ignore=shutil.ignore_patterns("*.py"))
    return models
