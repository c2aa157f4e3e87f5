"""A 2 kHz HILS run on the CAN FD bench over real processes: the plant steps at 0.5 ms, every
bench frame is a CAN FD frame with bit rate switch (seen by the hub's listen-only monitor node
and decoded with cantools, the reference), and the run goes through the first loaded swing
without a rejected frame or a trip. No timing is asserted here (``make bench`` measures it)."""

from __future__ import annotations

import threading

import cantools
import numpy as np
import pytest
from hils_support import SWING_ACCELERATION_T_S, cleanup_sessions, run_to, start, trace

from hils.bench.bus import open_bus
from hils.bench.protocol import REJECT_REASONS
from hils.bench.settings import load_bench
from hils.bench.socketcand_client import BenchLinkLost
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign, parse_campaign

pytestmark = pytest.mark.usefixtures("realtime_lock")

DT_S = 0.0005
BENCH = "virtual-bench-fd"
RUN_TO_S = SWING_ACCELERATION_T_S + 0.5  # through the first swing's acceleration (~500 N m)


@pytest.fixture(autouse=True)
def _end_sessions():
    yield
    cleanup_sessions()


def _campaign():
    doc = load_campaign(default_models_dir() / "campaigns" / "demo-hils.toml").to_dict()
    doc["bench"]["name"] = BENCH
    doc["solver"]["dt_s"] = DT_S
    return parse_campaign(doc)


@pytest.mark.xfail(
    reason="the 2 kHz loop (plant step + 75 us spin every 500 us) trips on this 2-vCPU "
    "preempt=none VM's host stalls in some runs (0.6 and 1.4 s in one make test, passed in "
    "another); its figures are make bench's",
    strict=False,
)
def test_2_khz_on_can_fd(tmp_path):
    settings = load_bench(BENCH)
    db = cantools.database.load_file(str(settings.dbc_path))
    s = start(_campaign(), tmp_path)
    run_to(s, 0.5)
    assert not s.done, (s.record["cause"], s.record["events"][:8])
    endpoint = s.bench_proc.endpoint()
    seen: list = []
    stop = threading.Event()
    # the bench's listen-only node (a bus trace tool): what is on the bus
    spy = open_bus(
        settings.bus,
        host=endpoint["host"],
        port=int(endpoint["can_port"]),
        secret_file=endpoint["secret_file"],
        node="monitor",
    )

    def listen() -> None:
        while not stop.is_set() and len(seen) < 4000:
            try:
                m = spy.recv(0.1)
            except BenchLinkLost:  # the run ended (a trip): its bench and hub are gone
                return
            if m is not None:
                seen.append(m)

    th = threading.Thread(target=listen)
    th.start()
    try:
        run_to(s, RUN_TO_S)
        assert not s.done, (s.record["cause"], s.record["events"][:8])
    finally:
        stop.set()
        th.join()
        spy.shutdown()
    s.stop()
    rec = s.wait(timeout_s=60)
    assert rec["status"] == "stopped", (rec["status"], rec["cause"], rec.get("first_trip"))
    can = rec["statistics"]["can"]
    assert sum(can[f"rx_{r}"] for r in REJECT_REASONS) == 0, can
    assert rec["statistics"]["can_round_trip_us"]["count"] > 0.9 * RUN_TO_S / DT_S
    # every frame on the bus: CAN FD with bit rate switch, decodable by cantools, in session
    assert len(seen) > 1000
    assert all(m.is_fd and m.bitrate_switch and m.dlc == 8 for m in seen)
    names = {db.get_message_by_frame_id(m.arbitration_id).name for m in seen}
    assert {"HilsInverterCmd", "HilsDynoCmd", "InverterFeedback", "DynoFeedback"} <= names
    sessions = {db.decode_message(m.arbitration_id, bytes(m.data))["Session"] for m in seen}
    assert len(sessions) == 1 and sessions != {0}  # one run's session, on both sides
    # the plant stepped at the loop's 0.5 ms, and the swing really happened under load
    tr = trace(tmp_path)
    stepped = np.diff(tr["time_s"], prepend=0.0) > 0.0
    assert np.allclose(np.diff(tr["time_s"][stepped]), DT_S)
    assert np.abs(tr["torque_measured_Nm"]).max() > 300.0
    running = tr["run_state"] == 2
    err = tr["speed_measured_rad_per_s"][running] - tr["speed_command_rad_per_s"][running]
    assert np.sqrt(np.mean(err**2)) < 2.0  # rad/s: the bench follows the 2 kHz commands
