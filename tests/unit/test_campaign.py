"""Campaign files: parsing, validation errors that name the field, round trip."""

from __future__ import annotations

import pytest

from hils.bench.settings import load_bench
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import CampaignError, check_campaign, load_campaign, parse_campaign

CAMPAIGNS = default_models_dir() / "campaigns"


def _demo() -> dict:
    return load_campaign(CAMPAIGNS / "demo-hils.toml").to_dict()


@pytest.mark.parametrize("name", ["demo-hils", "demo-simulation", "demo-test"])
def test_shipped_campaigns_load_check_and_round_trip(name):
    c = load_campaign(CAMPAIGNS / f"{name}.toml")
    check_campaign(c)
    assert parse_campaign(c.to_dict()) == c


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["solver"].update(dt_s=0.05), "solver.dt_s"),
        (lambda d: d["solver"].update(dt_s="fast"), "solver.dt_s"),
        (lambda d: d["solver"].update(scheme="cosim"), "solver.scheme"),  # hils: monolithic only
        (lambda d: d["campaign"].update(mode="hybrid"), "campaign.mode"),
        (lambda d: d["campaign"].update(name="bad name!"), "campaign.name"),
        (lambda d: d["campaign"].update(repetitions=0), "campaign.repetitions"),
        (lambda d: d["campaign"].pop("machine"), "campaign.machine"),
        (lambda d: d["campaign"].update(colour="red"), "campaign.colour"),
        (lambda d: d["bench"].update(delay_compensation_s=-1.0), "bench.delay_compensation_s"),
        (lambda d: d["realtime"].update(fifo_priority=120), "realtime.fifo_priority"),
        (
            lambda d: d["machine_overrides"].update({"motor.rotor_inertia_kg_m2": "x"}),
            "machine_overrides.motor.rotor_inertia_kg_m2",
        ),
        (lambda d: d.update(extra={}), "campaign file.extra"),
    ],
)
def test_structure_errors_name_the_field(edit, field):
    d = _demo()
    edit(d)
    with pytest.raises(CampaignError) as e:
        parse_campaign(d)
    assert e.value.field == field, str(e.value)


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (lambda d: d["campaign"].update(machine="excavator-99t"), "campaign.machine", "unknown"),
        (lambda d: d["campaign"].update(cycle="no-such-cycle"), "campaign.cycle", "unknown"),
        (lambda d: d["bench"].update(name="no-bench"), "bench.name", "unknown"),
        (
            lambda d: d["machine_overrides"].update({"motor.rotor_mass_kg": 3.0}),
            "machine_overrides.motor.rotor_mass_kg",
            "no such parameter",
        ),
        (
            lambda d: d["machine_overrides"].update({"motor.rotor_inertia_kg_m2": -1.0}),
            "machine_overrides.motor.rotor_inertia_kg_m2",
            "",
        ),
        (
            lambda d: d["limits"]["shaft_torque"].update(trip_Nm=900.0),
            "limits.shaft_torque.trip_Nm",
            "rating",
        ),
        (lambda d: d["solver"].update(dt_s=0.002), "solver.dt_s", "command period"),
    ],
)
def test_model_file_errors_name_the_field(edit, field, words):
    d = _demo()
    edit(d)
    with pytest.raises(CampaignError) as e:
        check_campaign(parse_campaign(d))
    assert e.value.field == field, str(e.value)
    assert words in e.value.reason


def test_override_changes_the_loaded_machine():
    from hils.physics.model.machine import load_machine

    m = load_machine("excavator-20t", overrides={"motor.rotor_inertia_kg_m2": 0.2})
    assert m.motor["rotor_inertia"] == 0.2


@pytest.mark.parametrize(
    ("realtime", "field"),
    [({"fifo_priority": 99}, "realtime.fifo_priority"), ({"cpu": 0}, "realtime.cpu")],
)
def test_real_time_placement_comes_from_the_bench_file(realtime, field):
    """An engineer cannot raise the worker above the bench's priority or move it off its CPU;
    lower priority, none, or unpinned are allowed."""
    doc = _demo()
    doc["realtime"] = realtime
    with pytest.raises(CampaignError) as exc:
        check_campaign(parse_campaign(doc))
    assert exc.value.field == field and "bench file" in exc.value.reason
    for ok in ({"fifo_priority": 10}, {"fifo_priority": 0, "cpu": -1}, {}):
        doc["realtime"] = ok
        c = parse_campaign(doc)
        check_campaign(c)
    assert parse_campaign(doc).realtime.resolve(load_bench("virtual-bench").realtime) == (1, 80)


def test_every_error_is_reported_at_once():
    """Structure, machine declarations and supervisor rules: one CampaignErrors with all."""
    from hils.realtime.campaign import CampaignErrors

    d = _demo()
    d["campaign"]["repetitions"] = 0
    d["campaign"]["colour"] = "red"
    d["bench"]["delay_compensation_s"] = 1.0
    with pytest.raises(CampaignErrors) as e:
        parse_campaign(d)
    assert [x.field for x in e.value.errors] == [
        "campaign.colour",
        "campaign.repetitions",
        "bench.delay_compensation_s",
    ]
    assert e.value.field == "campaign.colour"  # the first, for callers that show one
    d = _demo()
    d["machine_overrides"] = {
        "linkage.bucket.payload_mass_kg": 1e12,
        "motor.rotor_mass_kg": 3.0,
        "motor.rotor_inertia_kg_m2": 0.2,  # valid: applied, no error
    }
    d["limits"]["shaft_torque"]["trip_Nm"] = 900.0
    d["limits"]["stop_ramp_Nm_per_s"] = 10.0
    d["realtime"] = {"cpu": 0}
    with pytest.raises(CampaignErrors) as e:
        check_campaign(parse_campaign(d))
    by = {x.field: x.reason for x in e.value.errors}
    assert set(by) == {
        "machine_overrides.linkage.bucket.payload_mass_kg",
        "machine_overrides.motor.rotor_mass_kg",
        "limits.shaft_torque.trip_Nm",
        "limits.stop_ramp_Nm_per_s",
        "realtime.cpu",
    }
    assert by["machine_overrides.linkage.bucket.payload_mass_kg"] == (
        "must be >= 0 and <= 5000 kg (got 1e+12)"
    )


def test_the_shipped_cycles_check_in_a_campaign():
    d = _demo()
    d["campaign"]["cycle"] = "truck-loading-180deg"
    check_campaign(parse_campaign(d))
