"""Field data in Chromium: a measured log becomes a cycle, a run on it is compared with the log.

The "measured" log is made here from known signals so the comparison has a known answer: the
inputs are the shipped digging-90deg cycle as a logger would write them (pilots in bar, the
upper structure's swing speed in rpm), and the measured boom and arm strokes are a real
simulation run's strokes (demo-simulation, same cycle and machine) in mm, written DELAY_S late.
An engineer uploads the CSV, maps it (a wrong unit comes back at its field), previews, saves it
as a cycle; a simulation of a campaign on that cycle then matches the log: the run page's
"Against measurement" panel shows a delay of DELAY_S (within two samples) and differences of a
fraction of a percent of the strokes' range. A viewer sees the panel and the calibrations but no
import or calibrate control, and the server refuses a viewer's upload.
"""

from __future__ import annotations

import csv
import math
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from .support import ROOT, USER_PASSWORD, ConsoleServer, shot

SIM_TIMEOUT_S = 600.0  # a cold numba cache compiles for minutes on a loaded 2-core machine
NO_3D = "localStorage.setItem('hils.3d', 'off')"
CYCLE = ROOT / "models" / "cycles" / "digging-90deg.csv"
REDUCER = 150.0  # excavator-20t: motor shaft / upper structure (digging-90deg.toml)
RPM = 2.0 * math.pi / 60.0
LOG_PERIOD_S = 0.01  # the logger's 100 Hz
DELAY_S = 0.20  # the logger's channels of the strokes run this late
NAME = "e2e-field-log"
STROKES = ("boom_stroke_m", "arm_stroke_m")


@pytest.fixture(scope="module")
def server(
    prerequisites: None, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[ConsoleServer]:
    """The console on a copy of models/: the saved cycle (models/cycles/NAME.*) is the copy's,
    not left in the checkout (where a second run would find its name taken)."""
    base = tmp_path_factory.mktemp("console")
    models = base / "models"
    shutil.copytree(ROOT / "models", models)
    srv = ConsoleServer(base, extra_env={"HILS_MODELS_DIR": str(models)}).start()
    try:
        yield srv
    finally:
        srv.stop()


def _cycle_columns() -> dict[str, np.ndarray]:
    with CYCLE.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _write_log(path: Path, strokes_t_s: np.ndarray, strokes_m: dict[str, np.ndarray]) -> Path:
    """The CSV a logger would write (units in the headers): the cycle and the late strokes."""
    cyc = _cycle_columns()
    t = np.arange(0.0, cyc["time_s"][-1] + 1e-9, LOG_PERIOD_S)
    at = lambda name: np.interp(t, cyc["time_s"], cyc[name])  # noqa: E731
    late = np.clip(t - DELAY_S, strokes_t_s[0], strokes_t_s[-1])
    cols = {
        "t [s]": t,
        "p_boom [bar]": at("boom_pilot_Pa") / 1e5,
        "p_arm [bar]": at("arm_pilot_Pa") / 1e5,
        "p_bucket [bar]": at("bucket_pilot_Pa") / 1e5,
        "n_swing [rpm]": at("motor_speed_target_rad_per_s") / REDUCER / RPM,
        "s_boom [mm]": np.interp(late, strokes_t_s, strokes_m["boom_stroke_m"]) * 1e3,
        "s_arm [mm]": np.interp(late, strokes_t_s, strokes_m["arm_stroke_m"]) * 1e3,
    }
    lines = [",".join(cols)]
    lines += [",".join(f"{v:.9g}" for v in row) for row in np.column_stack(list(cols.values()))]
    path.write_text("\n".join(lines) + "\n")
    return path


def _simulate(server, token: str, campaign_id: int) -> str:
    run = server.api("POST", f"/api/campaigns/{campaign_id}/runs", token=token)
    final = server.wait_run_final(run["id"], timeout_s=SIM_TIMEOUT_S)
    assert final["status"] == "completed", final.get("cause")
    return str(run["id"])


def test_a_measured_log_becomes_a_cycle_and_a_run_on_it_matches_it(page_as, server, tmp_path):
    server.add_user("engineer")
    token = server.token("engineer-user", USER_PASSWORD)

    # the "measurement": a real simulation's strokes on the shipped cycle, written late
    ref_run = _simulate(server, token, server.campaign_id("demo-simulation"))
    trace = server.api(
        "GET",
        f"/api/runs/{ref_run}/trace?signals={','.join(STROKES)}&max_points=100000",
        token=token,
    )
    assert not trace["decimated"]
    t_s = np.array(trace["time_s"], dtype=float)
    strokes = {s: np.array(trace["signals"][s], dtype=float) for s in STROKES}
    boom_range_m = float(np.ptp(strokes["boom_stroke_m"]))
    assert boom_range_m > 0.1, boom_range_m  # the boom moves: a delay is measurable on it
    log = _write_log(tmp_path / f"{NAME}.csv", t_s, strokes)

    # -- upload: the channel table
    page = page_as("engineer", {"width": 1400, "height": 1100})
    page.add_init_script(NO_3D)
    page.goto(f"{server.base}/campaigns")
    page.get_by_role("link", name="Import log").click()
    page.wait_for_url(f"{server.base}/cycles/import")
    page.get_by_test_id("log-file").set_input_files(str(log))
    table = page.get_by_test_id("channel-table")
    table.wait_for(timeout=60_000)
    assert "upload=" in page.url
    row = table.locator('tr[data-channel="p_boom"]')
    assert "bar" in row.inner_text(), row.inner_text()
    # the time column is the log's time axis, not a channel: the server names it
    # (LogUpload.time_channel)
    assert table.locator("tbody tr").count() == 6
    assert page.locator('input[name="source.time_channel"]').input_value() == "t"

    # -- the mapping, with a wrong unit first
    def select(name: str, value: str) -> None:
        page.locator(f'select[name="{name}"]').select_option(value)

    for column, channel in (
        ("boom_pilot_Pa", "p_boom"),
        ("arm_pilot_Pa", "p_arm"),
        ("bucket_pilot_Pa", "p_bucket"),
        ("motor_speed_target_rad_per_s", "n_swing"),
    ):
        select(f"inputs.{column}.channel", channel)
    select("inputs.motor_speed_target_rad_per_s.at", "upper_structure")
    page.locator('input[name="inputs.boom_pilot_Pa.unit"]').fill("bars")
    for i, (signal, channel) in enumerate((("boom_stroke_m", "s_boom"), ("arm_stroke_m", "s_arm"))):
        page.get_by_test_id("add-output").click()
        page.locator(f'input[name="output-signal-{i}"]').fill(signal)
        select(f"outputs.{signal}.channel", channel)
    assert page.locator('input[name="outputs.boom_stroke_m.unit"]').input_value() == "mm"

    page.get_by_test_id("preview-import").click()
    err = page.locator('[data-field-error="inputs.boom_pilot_Pa.unit"]')
    err.wait_for(timeout=30_000)
    assert "bars" in err.inner_text(), err.inner_text()
    shot(page, "field-import-unit-error")

    # -- fixed: the preview
    page.locator('input[name="inputs.boom_pilot_Pa.unit"]').fill("bar")
    page.get_by_test_id("preview-import").click()
    preview = page.get_by_test_id("import-preview")
    preview.wait_for(timeout=60_000)
    assert err.count() == 0
    facts = page.get_by_test_id("preview-facts").inner_text()
    assert "16.00 s" in facts, facts
    assert preview.locator("figure.plot").count() >= 3  # pilots, speed target, strokes
    shot(page, "field-import-preview")

    # -- saved as a cycle: its provenance, the link to a campaign on it
    page.locator('input[name="name"]').fill(NAME)
    page.get_by_test_id("save-cycle").click()
    saved = page.get_by_test_id("saved-cycle")
    saved.wait_for(timeout=60_000)
    prov = saved.get_by_test_id("cycle-provenance").inner_text()
    assert f"{NAME}.csv" in prov and "engineer-user" in prov, prov
    assert "boom_stroke_m" in prov and "arm_stroke_m" in prov, prov
    cycle = server.api("GET", f"/api/cycles/{NAME}", token=token)
    assert sorted(cycle["provenance"]["reference_signals"]) == sorted(STROKES)
    assert abs(cycle["duration_s"] - 16.0) < 0.02

    page.get_by_test_id("new-campaign-with-cycle").click()
    page.wait_for_url(f"{server.base}/campaigns/new?cycle={NAME}")
    picker = page.get_by_test_id("cycle-picker")
    picker.get_by_test_id("cycle-provenance").wait_for()
    assert picker.locator('select[name="campaign.cycle"]').input_value() == NAME

    # -- a simulation of a campaign on the measured cycle, against the measurement
    demo = server.api("GET", f"/api/campaigns/{server.campaign_id('demo-simulation')}", token=token)
    doc = demo["document"]
    doc["campaign"] = {**doc["campaign"], "name": f"{NAME}-sim", "cycle": NAME}
    made = server.api("POST", "/api/campaigns", doc, token=token)
    run_id = _simulate(server, token, int(made["id"]))

    page.goto(f"{server.base}/runs/{run_id}")
    panel = page.get_by_test_id("measured-panel")
    panel.wait_for(timeout=60_000)
    delay = panel.get_by_test_id("measured-delay")
    delay_s = float(delay.get_attribute("data-delay-s"))
    # the strokes were logged DELAY_S late; the sign is the server's convention, the size is not
    assert abs(abs(delay_s) - DELAY_S) <= 2 * LOG_PERIOD_S, delay_s
    assert "ms" in delay.inner_text()
    assert panel.get_by_test_id("measured-delay-signal").inner_text() in STROKES
    table = panel.get_by_test_id("measured-table")
    boom = table.locator('tr[data-signal="boom_stroke_m"]')
    boom.wait_for()
    assert "mm" in boom.inner_text()
    # one click to the paper's figure: both strokes, model vs experiment
    panel.get_by_test_id("measured-strokes").click()
    table.locator('tr[data-signal="arm_stroke_m"]').wait_for()
    assert panel.locator("figure.plot").count() == 2
    shot(page, "field-run-against-measurement")

    cmp = server.api(
        "GET",
        f"/api/runs/{run_id}/measured?signals={','.join(STROKES)}&max_points=1000",
        token=token,
    )
    by_signal = {s["signal"]: s for s in cmp["signals"]}
    # the same model on the same inputs: what is left is the resampling to 100 Hz
    assert by_signal["boom_stroke_m"]["rms_pct_of_range"] < 1.0, by_signal
    assert by_signal["arm_stroke_m"]["rms_pct_of_range"] < 1.0, by_signal
    shown = float(boom.get_by_test_id("rms-pct").inner_text().rstrip(" %"))
    assert abs(shown - by_signal["boom_stroke_m"]["rms_pct_of_range"]) < 0.01

    # -- the calibration form takes the measured cycle and its reference signals
    asked: list[str] = []
    page.on("request", lambda r: asked.append(r.url) if "/api/cycles/" in r.url else None)
    page.goto(f"{server.base}/calibrations/new?cycle={NAME}")
    form_cycle = page.locator('select[name="calibration.cycle"]')
    form_cycle.wait_for()
    # a function, not an expression: the console's CSP has no 'unsafe-eval'
    page.wait_for_function(
        f"() => document.querySelector('select[name=\"calibration.cycle\"]')?.value === '{NAME}'"
    )
    assert page.get_by_test_id("cal-signal-row").count() == len(STROKES)
    page.get_by_test_id("cycle-provenance").wait_for()
    # the measured cycles come from the list's reference_signals: one detail, the chosen one's
    assert [u.split("/api/cycles/", 1)[1] for u in asked] == [NAME], asked
    page.get_by_test_id("cal-add-param").click()
    prow = page.get_by_test_id("cal-param-row").first
    key = prow.locator('select[name="parameters[0].key"]').input_value()
    declared = next(
        p
        for p in server.api("GET", "/api/calibration-parameters?machine=excavator-20t", token=token)
        if p["key"] == key
    )
    assert (
        float(prow.locator('input[name="parameters[0].initial"]').input_value())
        == declared["value"]
    )
    shot(page, "field-calibration-form")

    # -- a viewer: the panel and the calibrations, no import or calibrate control
    viewer = page_as("viewer")
    viewer.add_init_script(NO_3D)
    viewer.goto(f"{server.base}/runs/{run_id}")
    viewer.get_by_test_id("measured-panel").wait_for(timeout=60_000)
    nav = viewer.get_by_role("navigation", name="Pages")
    assert nav.get_by_role("link", name="Calibrations").count() == 1
    assert nav.get_by_role("link", name="Import log").count() == 0
    viewer.goto(f"{server.base}/calibrations")
    viewer.get_by_role("heading", name="Calibrations").wait_for()
    assert viewer.get_by_test_id("new-calibration").count() == 0
    assert viewer.get_by_test_id("import-log-link").count() == 0
    viewer.goto(f"{server.base}/cycles/import")
    viewer.get_by_test_id("refused").wait_for()
    assert viewer.get_by_test_id("log-file").count() == 0
    r = viewer.request.post(
        f"{server.base}/api/cycle-imports?filename=x.csv",
        headers={"Origin": server.base, "Content-Type": "application/octet-stream"},
        data=log.read_bytes(),
    )
    assert r.status == 403
