"""A study of a test campaign: each point plays the test's sequence in the offline loop inside a
Dask worker (which may not start processes) and is judged there; the verdict and every
assessment's measured value and result are columns of the study (docs/studies.md).

The demo test's feedback-loss fault must trip within 40 ms (REQ-FB-01): the offline loop
measures 22 ms whatever the reducer, and the peak load torque (REQ-LT-01) moves with the
reducer's stiffness (a stiffer reducer passes more of the bucket's jerk to the motor).
"""

from __future__ import annotations

import math

import pytest

from hils.physics.model.cycle import default_models_dir
from hils.realtime.campaign import load_campaign
from hils.studies import results_store
from hils.studies.cluster import dask_client
from hils.studies.executor import StudyRunner
from hils.studies.study_check import check_study
from hils.studies.study_spec import parse_study

STIFFNESS = "reducer.torsional_stiffness_N_m_per_rad"


def test_a_test_campaign_study_records_each_points_verdict_and_assessments(tmp_path):
    campaign = load_campaign(default_models_dir() / "campaigns" / "demo-test.toml")
    study = parse_study(
        {
            "study": {"name": "of-a-test", "campaign": "demo-test"},
            "space": {"design": "list"},
            "parameters": [{"key": STIFFNESS, "values": [3e7, 8e7]}],
        }
    )
    check_study(study, campaign, None)
    with dask_client(workers=1) as client:
        outcome = StudyRunner(study, campaign, tmp_path).run(client)
    assert outcome.state == "completed", outcome.error
    rows = results_store.read_rows(tmp_path)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert [r["verdict"] for r in rows] == ["pass", "pass"]
    for r in rows:
        assert r["a:REQ-FB-01"] == pytest.approx(0.022, abs=0.002)  # the trip, 22 ms
        assert r["r:REQ-FB-01"] == "pass"
        assert r["a:REQ-LT-01"] == pytest.approx(r["f:shaft_torque_peak_Nm"], rel=1e-9)
        assert 0.6 < r["a:REQ-EN-01"] < 0.8  # the recovered fraction, 0.71 measured
        assert math.isnan(r["f:electrical_energy_drawn_J"])  # the motor is the bench's here
    soft, stiff = rows
    assert stiff["a:REQ-LT-01"] > soft["a:REQ-LT-01"] + 5.0  # 602 against 589 N m measured
