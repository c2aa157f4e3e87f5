"""Cycle imports over REST: upload (CSV, Parquet, MF4), preview, save, delete, the refusals
naming the mapping's field, the channel and the time, the roles, and the audit entries."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from fielddata_support import (
    MAPPING,
    cycle_channels,
    models_copy,
    write_csv,
    write_mf4,
    write_parquet,
)
from hils.app.core.settings import Settings
from hils.physics.model.cycle import load_cycle

OCTET = {"Content-Type": "application/octet-stream"}


@pytest.fixture
def app_settings(app_settings: Settings, tmp_path: Path) -> Settings:
    """The conftest's settings on a temporary copy of the models directory (imports write)."""
    return app_settings.model_copy(update={"models_dir": models_copy(tmp_path)})


def _channels(rate_hz: float = 1000.0, t0: float = 5.0):
    t = np.arange(0.0, 16.0, 1.0 / rate_hz)
    ch = cycle_channels(load_cycle("digging-90deg"), t)
    ch["s_boom"] = 1000.0 * (0.9 + 0.1 * np.sin(t))
    return t + t0, ch


def _upload(client, headers, path: Path, name: str | None = None):
    return client.post(
        "/api/cycle-imports",
        params={"filename": name or path.name},
        content=path.read_bytes(),
        headers={**headers, **OCTET},
    )


def test_csv_upload_preview_save_and_read_back(client, login, tmp_path):
    eng, viewer, admin = login(client, "engineer"), login(client, "viewer"), login(client, "admin")
    log = write_csv(tmp_path / "field.csv", *_channels())
    r = _upload(client, eng, log)
    assert r.status_code == 201, r.text
    up = r.json()
    assert len(up["id"]) == 32 and up["format"] == "csv" and up["size_bytes"] == log.stat().st_size
    by_name = {c["name"]: c for c in up["channels"]}
    assert by_name["p_boom_up"]["unit"] == "bar" and by_name["p_boom_up"]["samples"] == 16000
    assert by_name["p_boom_up"]["rate_hz"] == pytest.approx(1000.0, rel=1e-6)
    assert by_name["n_swing"]["start_s"] == 5.0 and up["duration_s"] == pytest.approx(15.999)
    assert client.get(f"/api/cycle-imports/{up['id']}", headers=viewer).json() == up
    p = client.post(
        f"/api/cycle-imports/{up['id']}/preview",
        json={"mapping": MAPPING, "max_points": 200},
        headers=eng,
    )
    assert p.status_code == 200, p.text
    pv = p.json()
    assert (
        pv["rows"] == 1600
        and pv["sample_period_s"] == 0.01
        and pv["duration_s"] == pytest.approx(15.99)
    )
    assert len(pv["cycle"]["time_s"]) == 200 and set(pv["cycle"]["columns"]) == {
        "boom_pilot_Pa",
        "arm_pilot_Pa",
        "bucket_pilot_Pa",
        "motor_speed_target_rad_per_s",
    }
    assert max(pv["cycle"]["columns"]["boom_pilot_Pa"]) == pytest.approx(3.2e6, rel=0.01)
    # rpm of the upper structure x 2 pi / 60 x the reducer's 150: the cycle's motor peak
    peak = np.abs(load_cycle("digging-90deg").column("motor_speed_target_rad_per_s")).max()
    motor = pv["cycle"]["columns"]["motor_speed_target_rad_per_s"]
    assert max(motor) == pytest.approx(peak, rel=2e-3) and peak == pytest.approx(134.6, abs=0.1)
    assert pv["reference"]["units"] == {"boom_stroke_m": "m"}
    assert max(pv["reference"]["columns"]["boom_stroke_m"]) == pytest.approx(1.0, abs=1e-3)
    assert pv["bridged_gaps"] == [] and pv["warnings"] == []
    s = client.post(
        f"/api/cycle-imports/{up['id']}/save",
        json={"name": "field-dig", "mapping": MAPPING, "title": "Field dig"},
        headers=eng,
    )
    assert s.status_code == 201, s.text
    detail = s.json()
    assert (
        detail["name"] == "field-dig" and detail["title"] == "Field dig" and detail["rows"] == 1600
    )
    prov = detail["provenance"]
    assert prov["source_file"] == "field.csv" and prov["source_sha256"] == up["sha256"]
    assert prov["imported_by"] == "engineer-user" and prov["reference_signals"] == ["boom_stroke_m"]
    assert 'channel = "p_boom_up"' in prov["mapping"]
    assert client.get("/api/cycles/field-dig", headers=viewer).json() == detail
    assert client.get("/api/cycles/digging-90deg", headers=viewer).json()["provenance"] is None
    ref = client.get("/api/cycles/field-dig/reference", params={"max_points": 100}, headers=viewer)
    assert ref.status_code == 200 and ref.json()["source_file"] == "field.csv"
    assert len(ref.json()["time_s"]) == 100
    assert client.get("/api/cycles/digging-90deg/reference", headers=viewer).status_code == 404
    again = client.post(
        f"/api/cycle-imports/{up['id']}/save",
        json={"name": "field-dig", "mapping": MAPPING},
        headers=eng,
    )
    assert again.status_code == 409 and again.json()["detail"][0]["field"] == "name"
    bad = client.post(
        f"/api/cycle-imports/{up['id']}/save",
        json={"name": "../x", "mapping": MAPPING},
        headers=eng,
    )
    assert bad.status_code == 422 and bad.json()["detail"][0]["field"] == "name"
    assert client.delete(f"/api/cycle-imports/{up['id']}", headers=eng).status_code == 204
    assert client.get(f"/api/cycle-imports/{up['id']}", headers=viewer).status_code == 404
    actions = [
        e["action"]
        for e in client.get(
            "/api/audit", params={"action_prefix": "cycle_import."}, headers=admin
        ).json()
    ]
    assert sorted(actions) == ["cycle_import.delete", "cycle_import.save", "cycle_import.upload"]


def test_parquet_with_field_units_and_mf4_with_two_rates(client, login, tmp_path):
    eng = login(client, "engineer")
    t, ch = _channels()
    pq_log = write_parquet(tmp_path / "field.parquet", t, ch)
    up = _upload(client, eng, pq_log).json()
    assert {c["name"]: c["unit"] for c in up["channels"]}["s_boom"] == "mm"
    unitless = copy.deepcopy(MAPPING)  # the units come from the file's field metadata
    for spec in [*unitless["inputs"].values(), *unitless["outputs"].values()]:
        spec.pop("unit")
    p = client.post(
        f"/api/cycle-imports/{up['id']}/preview", json={"mapping": unitless}, headers=eng
    )
    assert p.status_code == 200, p.text
    assert p.json()["rows"] == 1600
    slow = np.arange(0.0, 16.0, 0.02)
    slow_ch = cycle_channels(load_cycle("digging-90deg"), slow)
    mf4 = write_mf4(
        tmp_path / "field.mf4",
        [
            (t - 5.0, {k: ch[k] for k in ("p_boom_up", "p_boom_down", "p_arm", "p_bucket")}),
            (slow, {"n_swing": slow_ch["n_swing"], "s_boom": 1000.0 * (0.9 + 0.1 * np.sin(slow))}),
        ],
    )
    up = _upload(client, eng, mf4).json()
    rates = {c["name"]: round(c["rate_hz"]) for c in up["channels"]}
    assert up["format"] == "mf4" and rates == {
        "p_boom_up": 1000,
        "p_boom_down": 1000,
        "p_arm": 1000,
        "p_bucket": 1000,
        "n_swing": 50,
        "s_boom": 50,
    }
    mf4_map = {k: v for k, v in unitless.items() if k != "source"}
    p = client.post(
        f"/api/cycle-imports/{up['id']}/preview", json={"mapping": mf4_map}, headers=eng
    )
    assert p.status_code == 200, p.text
    assert p.json()["rows"] == 1599  # the 50 Hz channels end at 15.98 s


def _spoil(kind: str, path: Path) -> Path:
    t, ch = _channels(rate_hz=100.0)
    if kind == "time":
        t[731], t[732] = t[732], t[731]
    elif kind == "gap":
        ch["p_arm"][(t > 12.125) & (t < 12.325)] = np.nan
    elif kind == "pilot":
        ch["p_boom_up"][(t >= 12.34 - 1e-9) & (t < 12.6)] = 56.0
    return write_csv(path, t, ch)


@pytest.mark.parametrize(
    ("kind", "edit", "loc", "msg"),
    [
        (
            "channel",
            ("boom_pilot_Pa", "channel", "p_boom"),
            ["inputs", "boom_pilot_Pa", "channel"],
            "no channel 'p_boom' in the log (channels: p_boom_up, p_boom_down, p_arm, p_bucket, "
            "n_swing, s_boom)",
        ),
        (
            "unit",
            ("arm_pilot_Pa", "unit", "furlong"),
            ["inputs", "arm_pilot_Pa", "unit"],
            "unknown unit 'furlong'",
        ),
        (
            "quantity",
            ("arm_pilot_Pa", "unit", "rpm"),
            ["inputs", "arm_pilot_Pa", "unit"],
            "unit 'rpm' is an angular speed, arm_pilot_Pa needs Pa",
        ),
        (
            "time",
            None,
            ["inputs", "boom_pilot_Pa", "channel"],
            "channel 'p_boom_up': time goes back at t = 12.310 s (sample 732)",
        ),
        (
            "gap",
            None,
            ["inputs", "arm_pilot_Pa", "channel"],
            "gap of 0.210 s in 'p_arm' at t = 12.120 s (20 NaN samples: a dropout)",
        ),
        (
            "pilot",
            None,
            ["inputs", "boom_pilot_Pa"],
            "boom_pilot_Pa (channel 'p_boom_up'): 5.6 MPa at t = 12.340 s is above the maximum "
            "5 MPa",
        ),
    ],
)
def test_refusals_name_the_field_the_channel_and_the_time(
    client, login, tmp_path, kind, edit, loc, msg
):
    eng = login(client, "engineer")
    up = _upload(client, eng, _spoil(kind, tmp_path / "log.csv")).json()
    mapping = copy.deepcopy(MAPPING)
    if edit:
        mapping["inputs"][edit[0]][edit[1]] = edit[2]
    r = client.post(
        f"/api/cycle-imports/{up['id']}/preview", json={"mapping": mapping}, headers=eng
    )
    assert r.status_code == 422, r.text
    items = r.json()["detail"]
    # a CSV's one time column: every channel used has the time going back, each says so
    assert len(items) == (6 if kind == "time" else 1)
    item = items[0]
    assert item["loc"] == ["body", "mapping", *loc] and item["field"] == ".".join(["mapping", *loc])
    assert item["msg"].startswith(msg)


def test_bad_uploads_and_unknown_ids(client, login, tmp_path):
    eng = login(client, "engineer")
    r = client.post(
        "/api/cycle-imports",
        params={"filename": "log.txt"},
        content=b"t\n1\n",
        headers={**eng, **OCTET},
    )
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "filename"
    r = client.post(
        "/api/cycle-imports",
        params={"filename": "log.mf4"},
        content=b"not an MDF file" * 10,
        headers={**eng, **OCTET},
    )
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "body"
    assert "not a readable MDF file" in r.json()["detail"][0]["msg"]
    assert not any((Path(client.app.state.settings.data_dir) / "imports").iterdir())  # nothing kept
    unknown = "0" * 32
    assert client.get(f"/api/cycle-imports/{unknown}", headers=eng).status_code == 404
    assert client.delete(f"/api/cycle-imports/{unknown}", headers=eng).status_code == 404
    assert (
        client.post(
            f"/api/cycle-imports/{unknown}/preview", json={"mapping": MAPPING}, headers=eng
        ).status_code
        == 404
    )


def test_uploads_are_private_to_the_server_and_a_larger_limit_applies_to_the_upload_only(
    client, login, tmp_path
):
    eng = login(client, "engineer")
    big = write_csv(tmp_path / "big.csv", *_channels(rate_hz=10000.0))  # > 1 MiB
    assert big.stat().st_size > 2 * 1024 * 1024
    r = _upload(client, eng, big)
    assert r.status_code == 201, r.text
    d = Path(client.app.state.settings.data_dir) / "imports" / r.json()["id"]
    assert d.stat().st_mode & 0o777 == 0o700
    huge = client.post(
        f"/api/cycle-imports/{r.json()['id']}/preview",
        content=b"{" + b" " * (2 * 1024 * 1024) + b"}",
        headers={**eng, "Content-Type": "application/json"},
    )
    assert huge.status_code == 413


def test_roles(client, login, tmp_path):
    viewer, eng = login(client, "viewer"), login(client, "engineer")
    log = write_csv(tmp_path / "field.csv", *_channels(rate_hz=100.0))
    assert _upload(client, viewer, log).status_code == 403
    assert (
        client.post("/api/cycle-imports", params={"filename": "x.csv"}, content=b"t\n").status_code
        == 401
    )
    uid = _upload(client, eng, log).json()["id"]
    assert client.get(f"/api/cycle-imports/{uid}", headers=viewer).status_code == 200
    assert (
        client.post(
            f"/api/cycle-imports/{uid}/preview", json={"mapping": MAPPING}, headers=viewer
        ).status_code
        == 403
    )
    assert (
        client.post(
            f"/api/cycle-imports/{uid}/save", json={"name": "x", "mapping": MAPPING}, headers=viewer
        ).status_code
        == 403
    )
    assert client.delete(f"/api/cycle-imports/{uid}", headers=viewer).status_code == 403
    assert client.get("/api/cycles/digging-90deg/reference").status_code == 401


def test_an_upload_older_than_24_h_is_gone(client, login, tmp_path):
    import os
    import time

    eng = login(client, "engineer")
    uid = _upload(client, eng, write_csv(tmp_path / "f.csv", *_channels(rate_hz=100.0))).json()[
        "id"
    ]
    d = Path(client.app.state.settings.data_dir) / "imports" / uid
    old = time.time() - 25 * 3600
    os.utime(d, (old, old))
    assert client.get(f"/api/cycle-imports/{uid}", headers=eng).status_code == 404
    assert not d.exists()
