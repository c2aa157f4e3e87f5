"""Study documents: every bad input is a ``CampaignErrors`` naming its field (parse_study, and
check_study against the campaign's machine declarations); the document round-trips."""

from __future__ import annotations

import copy
import tomllib
from typing import Any

import pytest

from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign
from hils.realtime.campaign_errors import CampaignError, CampaignErrors
from hils.studies.study_check import check_study
from hils.studies.study_spec import Study, parse_study

MODELS = default_models_dir()
STIFFNESS = "reducer.torsional_stiffness_N_m_per_rad"
PAYLOAD = "linkage.bucket.payload_mass_kg"


@pytest.fixture(scope="module")
def campaign():
    return load_campaign(MODELS / "campaigns" / "demo-simulation.toml")


def doc(design: str = "lhs", **space: Any) -> dict[str, Any]:
    d: dict[str, Any] = {
        "study": {"name": "s", "campaign": "demo-simulation"},
        "space": {"design": design, "seed": 1, **space},
        "parameters": [
            {"key": STIFFNESS, "min": 2.5e7, "max": 1e8, "scale": "log"},
            {"key": "cycle.time_scale", "min": 0.8, "max": 1.25},
        ],
    }
    if design in ("lhs", "random", "sobol", "saltelli", "morris") and "samples" not in space:
        d["space"]["samples"] = 8
    return d


def errors_of(fn: Any, *args: Any) -> dict[str, str]:
    """{field: its reasons} of the CampaignErrors ``fn(*args)`` raises."""
    with pytest.raises(CampaignError) as info:
        fn(*args)
    exc = info.value
    errs = exc.errors if isinstance(exc, CampaignErrors) else [exc]
    out: dict[str, str] = {}
    for e in errs:
        out[e.field] = f"{out[e.field]}; {e.reason}" if e.field in out else e.reason
    return out


def test_shipped_demo_studies_parse_check_and_round_trip(campaign):
    for f in sorted((MODELS / "studies").glob("*.toml")):
        s = parse_study(tomllib.loads(f.read_text()))
        check_study(s, campaign, None)
        assert parse_study(s.to_dict()) == s, f.name


@pytest.mark.parametrize(
    "d",
    [
        doc(),
        doc("grid"),
        doc("sobol", samples=16),
        doc("saltelli", samples=8),
        doc("morris", samples=4),
    ],
    ids=["lhs", "grid-values", "sobol", "saltelli", "morris"],
)
def test_to_dict_round_trips(d):
    if d["space"]["design"] == "grid":
        d["parameters"][0] = {"key": STIFFNESS, "min": 2.5e7, "max": 1e8, "levels": 3}
        d["parameters"][1] = {"key": "cycle.time_scale", "values": [0.8, 1.0, 1.25]}
    s = parse_study(d)
    assert isinstance(s, Study)
    assert parse_study(s.to_dict()) == s


def test_montecarlo_round_trips():
    d = doc("montecarlo", samples=16)
    d["parameters"] = [
        {"key": PAYLOAD, "distribution": "normal", "mean": 700.0, "std": 200.0, "min": 0.0},
        {"key": STIFFNESS, "distribution": "lognormal", "median": 5e7, "sigma": 0.2},
        {"key": "cycle.time_scale", "distribution": "triangular", "min": 0.8, "mode": 1.0,
         "max": 1.25},
    ]  # fmt: skip
    s = parse_study(d)
    assert parse_study(s.to_dict()) == s


def test_unknown_key_names_the_field_with_close_names(campaign):
    d = doc()
    d["parameters"][0]["key"] = "reducer.torsional_stifness_N_m_per_rad"
    errs = errors_of(check_study, parse_study(d), campaign, None)
    assert list(errs) == ["parameters[0].key"]
    assert "did you mean" in errs["parameters[0].key"] and STIFFNESS in errs["parameters[0].key"]


def test_wrong_unit_token_names_the_declared_key(campaign):
    d = doc()
    d["parameters"][0]["key"] = "reducer.torsional_stiffness_N_m"
    errs = errors_of(check_study, parse_study(d), campaign, None)
    assert "wrong unit" in errs["parameters[0].key"]
    assert STIFFNESS in errs["parameters[0].key"]


def test_a_range_outside_the_declared_range(campaign):
    d = doc()
    d["parameters"][0].update(min=-1.0, scale="linear")  # the stiffness is declared positive
    d["parameters"][1].update(max=9.0)  # the time scale: at most 4
    errs = errors_of(check_study, parse_study(d), campaign, None)
    assert set(errs) == {"parameters[0].min", "parameters[1].max"}
    assert "declared range" in errs["parameters[0].min"]


def test_a_normal_reaching_outside_a_bounded_declaration_needs_min(campaign):
    d = doc("montecarlo", samples=16)
    d["parameters"] = [
        {"key": PAYLOAD, "distribution": "normal", "mean": 700.0, "std": 200.0},  # 0..5000 kg
    ]
    errs = errors_of(check_study, parse_study(d), campaign, None)
    assert list(errs) == ["parameters[0].min", "parameters[0].max"]
    assert "give min" in errs["parameters[0].min"] and "give max" in errs["parameters[0].max"]
    d["parameters"][0].update(min=0.0, max=1440.0)  # cut inside the declared range: fine
    check_study(parse_study(d), campaign, None)
    d["parameters"][0].update(max=6000.0)  # a cut outside it: that field
    assert list(errors_of(check_study, parse_study(d), campaign, None)) == ["parameters[0].max"]


def test_an_unknown_figure(campaign):
    d = doc()
    d["outputs"] = {"figures": ["shaft_torque_peek_Nm"]}
    errs = errors_of(check_study, parse_study(d), campaign, None)
    assert "shaft_torque_peak_Nm" in errs["outputs.figures"]


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (lambda d: d.update(parameters=[]), "parameters", "at least one"),
        (lambda d: d.pop("parameters"), "parameters", "at least one"),
        (lambda d: d["space"].update(design="sobol", samples=12), "space.samples", "power of 2"),
        (lambda d: d["space"].update(design="lhs", samples=0), "space.samples", "whole number"),
        (lambda d: d["space"].pop("samples"), "space.samples", "required"),
        (lambda d: d["space"].update(design="taguchi"), "space.design", "one of"),
        (lambda d: d.update(colour={}), "colour", "unknown key"),
        (lambda d: d["study"].update(owner="me"), "study.owner", "unknown key"),
        (lambda d: d["parameters"][0].update(step=1.0), "parameters[0].step", "unknown key"),
        (lambda d: d["parameters"][1].update(min=2.0), "parameters[1].max", "above min"),
        (lambda d: d["parameters"][1].update(min="x"), "parameters[1].min", "finite number"),
        (lambda d: d["parameters"][1].pop("max"), "parameters[1].min", "min and max"),
        (lambda d: d["parameters"][0].update(min=0.0), "parameters[0].min", "log scale"),
        (lambda d: d["parameters"][1].update(key=STIFFNESS), "parameters[1].key", "twice"),
        (lambda d: d["study"].update(name="bad name!"), "study.name", "required"),
        (lambda d: d["outputs"].update(trace_every_s=5.0), "outputs.trace_every_s", "between"),
        (lambda d: d["execution"].update(points_per_task=-1), "execution.points_per_task", "whole"),
    ],
)
def test_bad_input_names_the_field(edit, field, words):
    d = doc()
    d["outputs"], d["execution"] = {}, {}
    edit(d)
    errs = errors_of(parse_study, d)
    assert field in errs, errs
    assert words in errs[field]


def test_every_error_is_reported_at_once():
    d = doc()
    d["study"]["name"] = ""
    d["parameters"][0]["min"] = "low"
    d["parameters"][1]["max"] = 0.5
    errs = errors_of(parse_study, d)
    assert {"study.name", "parameters[0].min", "parameters[1].max"} <= set(errs)


def test_list_lengths_differ():
    d = doc("list")
    d["parameters"] = [
        {"key": STIFFNESS, "values": [2.5e7, 5e7, 1e8]},
        {"key": "cycle.time_scale", "values": [0.8, 1.0]},
    ]
    errs = errors_of(parse_study, d)
    assert "as many" in errs["parameters"]


def test_distributions_belong_to_montecarlo():
    d = doc()
    d["parameters"][1].update(distribution="normal", mean=1.0, std=0.1)
    assert "montecarlo" in errors_of(parse_study, d)["parameters[1].distribution"]


def test_an_edit_of_the_document_does_not_change_the_parsed_study():
    d = doc()
    s = parse_study(d)
    d2 = copy.deepcopy(s.to_dict())
    d2["parameters"][0]["min"] = 3e7
    assert parse_study(d2) != s and parse_study(s.to_dict()) == s
