"""Run data routes: signals, decimated trace, export (csv/parquet/mf4), compare, metrics."""

from __future__ import annotations

import io

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from .runs_support import campaign_ids, use_fake_hils, wait_final, wait_live


@pytest.fixture
def runs(client, login, monkeypatch):
    """A finished (stand-in) HILS run and a running one's id factory; viewer headers."""
    use_fake_hils(monkeypatch)
    op, viewer = login(client, "operator"), login(client, "viewer")
    cid = campaign_ids(client, op)["demo-hils"]
    run_id = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
    wait_live(client, run_id, op, 1.0)
    client.post(f"/api/runs/{run_id}/stop", headers=op)
    wait_final(client, run_id, op)
    return {"hils": run_id, "viewer": viewer, "op": op, "cid": cid}


def test_signals_and_trace(client, runs):
    v, rid = runs["viewer"], runs["hils"]
    r = client.get(f"/api/runs/{rid}/signals", headers=v)
    assert r.status_code == 200 and r.json()["source"] == "trace.parquet"
    units = {s["name"]: s["unit"] for s in r.json()["signals"]}
    assert units["shaft_torque_Nm"] == "N m" and units["run_state"] == ""
    r = client.get(
        f"/api/runs/{rid}/trace?signals=shaft_torque_Nm,speed_measured_rad_per_s&max_points=100",
        headers=v,
    )
    assert r.status_code == 200, r.text
    tr = r.json()
    assert tr["decimated"] and len(tr["time_s"]) <= 100
    assert set(tr["signals"]) == {"shaft_torque_Nm", "speed_measured_rad_per_s"}
    assert tr["units"]["shaft_torque_Nm"] == "N m"
    full = client.get(f"/api/runs/{rid}/export?format=parquet", headers=v)
    torque = pq.read_table(io.BytesIO(full.content)).column("shaft_torque_Nm").to_numpy()
    assert max(tr["signals"]["shaft_torque_Nm"]) == torque.max()  # the peak survives
    r = client.get(f"/api/runs/{rid}/trace?signals=shaft_torque_Nm&t0=0.2&t1=0.4", headers=v)
    w = r.json()
    assert not w["decimated"] and w["samples_in_window"] == len(w["time_s"])
    assert w["time_s"][0] >= 0.2 - 1e-9 and w["time_s"][-1] <= 0.4 + 1e-9
    default = client.get(f"/api/runs/{rid}/trace", headers=v).json()
    assert "shaft_torque_Nm" in default["signals"] and "time_s" not in default["signals"]


@pytest.mark.parametrize(
    ("query", "field"),
    [
        ("signals=nope_Nm", "signals"),
        ("signals=,", "signals"),
        ("t0=2&t1=1", "t1"),
        ("max_points=1", "max_points"),
        ("t0=nan", "t0"),
        ("t1=inf", "t1"),
    ],
)
def test_trace_errors_name_the_field(client, runs, query, field):
    r = client.get(f"/api/runs/{runs['hils']}/trace?{query}", headers=runs["viewer"])
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["field"] == field


def test_no_trace_is_404(client, login):
    v = login(client, "viewer")
    for path in ("signals", "trace", "export"):
        assert client.get(f"/api/runs/none/{path}", headers=v).status_code == 404


def test_exports(client, runs):
    from asammdf import MDF

    v, rid = runs["viewer"], runs["hils"]
    client.post(f"/api/runs/{rid}/notes", json={"text": "swing", "t_s": 0.5}, headers=runs["op"])
    csv = client.get(f"/api/runs/{rid}/export?format=csv", headers=v)
    assert csv.status_code == 200 and csv.headers["content-type"].startswith("text/csv")
    assert f'filename="{rid}.csv"' in csv.headers["content-disposition"]
    table = pacsv.read_csv(io.BytesIO(csv.content))
    par = client.get(f"/api/runs/{rid}/export?format=parquet", headers=v)
    assert f'filename="{rid}.parquet"' in par.headers["content-disposition"]
    ptable = pq.read_table(io.BytesIO(par.content))
    assert table.num_rows == ptable.num_rows > 500 and table.column_names == ptable.column_names
    mf4 = client.get(f"/api/runs/{rid}/export?format=mf4", headers=v)
    assert mf4.status_code == 200 and f'filename="{rid}.mf4"' in mf4.headers["content-disposition"]
    with MDF(io.BytesIO(mf4.content)) as mdf:
        s = mdf.get("shaft_torque_Nm")
        assert s.unit == "N m" and len(s.samples) == ptable.num_rows
        np.testing.assert_array_equal(s.samples, ptable.column("shaft_torque_Nm").to_numpy())
        assert "swing" in mdf.header.comment
    r = client.get(f"/api/runs/{rid}/export?format=xls", headers=v)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "format"
    data_dir = client.app.state.settings.data_dir
    assert list((data_dir / "exports").iterdir()) == []  # temporary files removed


def test_export_and_trace_of_a_run_still_going(client, runs):
    v, op = runs["viewer"], runs["op"]
    rid = client.post(f"/api/campaigns/{runs['cid']}/runs", headers=op).json()["id"]
    wait_live(client, rid, op, 0.5)
    r = client.get(f"/api/runs/{rid}/signals", headers=v)
    assert r.json()["source"] == "trace.arrow"
    tr = client.get(f"/api/runs/{rid}/trace?signals=shaft_torque_Nm", headers=v).json()
    assert tr["source"] == "trace.arrow" and tr["samples_in_window"] > 100
    par = client.get(f"/api/runs/{rid}/export?format=parquet", headers=v)
    assert pq.read_table(io.BytesIO(par.content)).num_rows > 100
    client.post(f"/api/runs/{rid}/stop", headers=op)
    wait_final(client, rid, op)


def test_compare(client, runs):
    v, rid = runs["viewer"], runs["hils"]
    op = runs["op"]
    cid = runs["cid"]
    other = client.post(f"/api/campaigns/{cid}/runs", headers=op).json()["id"]
    wait_live(client, other, op, 1.0)
    client.post(f"/api/runs/{other}/stop", headers=op)
    wait_final(client, other, op)
    r = client.get(f"/api/runs/compare?ids={rid},{other}", headers=v)
    assert r.status_code == 200, r.text
    c = r.json()
    assert c["reference_run_id"] == rid and c["signals"] == [
        "motor_speed_rad_per_s",
        "shaft_torque_Nm",
    ]
    speed, torque = c["differences"]
    assert speed["column"] == "speed_measured_rad_per_s" and speed["unit"] == "rad/s"
    assert torque["rms_difference"] == pytest.approx(0.0, abs=1e-9)  # the same stand-in signal
    r = client.get(f"/api/runs/compare?ids={rid},{other}&signals=torque_command_Nm", headers=v)
    assert r.status_code == 200 and r.json()["differences"][0]["signal"] == "torque_command_Nm"
    for query, field in [
        (f"ids={rid}", "ids"),
        (f"ids={rid},{other}&signals=nope_Nm", "signals"),
    ]:
        r = client.get(f"/api/runs/compare?{query}", headers=v)
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == field, r.text
    assert client.get(f"/api/runs/compare?ids={rid},nope", headers=v).status_code == 404


def test_metrics(client, runs):
    r = client.get("/metrics", headers=runs["viewer"])
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    text = r.text
    for name in (
        "hils_run_state",
        "hils_steps_total",
        "hils_missed_periods_total",
        "hils_step_time_p99_us",
        "hils_can_rx_rejected",
        "hils_can_tx_errors",
        "hils_live_viewers",
        'hils_runs_total{status="stopped"} 1.0',
        'hils_runs_active{mode="hils"} 0.0',
    ):
        assert name in text, name
    steps = [ln for ln in text.splitlines() if ln.startswith("hils_steps_total")]
    assert float(steps[0].split()[-1]) > 500
