"""The hydraulic circuit as data: nodes, branches and valves from the machine file.

Topology: *nodes* are volumes (a pipe/passage volume, or a cylinder chamber whose
volume changes with the stroke) or the tank (pressure 0, no volume); *branches* connect two
nodes and carry one flow DOF ``q_<branch>`` [m^3] with any series elements:
``line`` (inertia + loss), ``orifice``, ``land`` (a spool land of a valve), ``check``, ``relief``.
A pump is a branch from the tank whose delivered volume is prescribed.

File format (``[hydraulics]`` of machine.toml)::

    [hydraulics.nodes.p1]
    volume_m3 = 2.0e-3
    [hydraulics.nodes.boom_head]
    cylinder = "boom"          # a chamber: volume = dead volume + area * stroke
    side = "head"
    dead_volume_m3 = 1.6e-3
    [hydraulics.branches.p1_main_relief]
    from = "p1"
    to = "tank"
    [hydraulics.branches.p1_main_relief.relief]
    set_pressure_Pa = 34.3e6
    override_pressure_Pa = 1.5e6
    rated_flow_m3_per_s = 3.6e-3
    [hydraulics.branches.boom_P_A]          # (inline tables work too)
    from = "boom_supply"
    to = "boom_A"
    land = { valve = "boom", land = "P_A" }

Valves (``[valves.<name>]``) give each land a table of the signed pilot pressure -> open area.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..elements.hydraulics import (
    CHECK_PARAMS,
    CUSHION_PARAMS,
    LINE_PARAMS,
    NODE_PARAMS,
    ORIFICE_PARAMS,
    RELIEF_PARAMS,
)
from ..errors import ModelFileError
from ..params import Param, read_params

TANK = "tank"
SERIES_TYPES = ("line", "orifice", "land", "check", "relief", "cushion")
# the declared parameters of each series element a branch table holds (a land names its valve)
BRANCH_PARAMS: dict[str, list[Param]] = {
    "line": LINE_PARAMS,
    "orifice": ORIFICE_PARAMS,
    "check": CHECK_PARAMS,
    "relief": RELIEF_PARAMS,
    "cushion": CUSHION_PARAMS,
}
CHAMBER_PARAMS = [
    Param(
        "dead_volume",
        "m3",
        "chamber volume at the end of its stroke (+ hose)",
        positive=True,
        maximum=0.1,
    )
]


@dataclass
class NodeSpec:
    name: str
    volume_m3: float = 0.0
    cylinder: str | None = None
    side: str | None = None  # "head" | "rod"


@dataclass
class BranchSpec:
    name: str
    from_node: str
    to_node: str
    series: dict[str, Any] = field(default_factory=dict)  # type -> validated values


@dataclass
class LandTable:
    pilot_Pa: list[float]
    area_m2: list[float]


@dataclass
class Netlist:
    nodes: dict[str, NodeSpec]
    branches: dict[str, BranchSpec]
    valves: dict[str, dict[str, LandTable]]  # valve -> land -> table
    valve_inputs: dict[str, str]  # valve -> input name (e.g. "boom_pilot_Pa")


def _table(x: Any, file: str, key: str) -> Mapping[str, Any]:
    if not isinstance(x, Mapping):
        raise ModelFileError(file, key, "must be a table")
    return x


def read_valves(tables: Mapping[str, Any], file: str) -> tuple[dict, dict]:
    valves: dict[str, dict[str, LandTable]] = {}
    inputs: dict[str, str] = {}
    for vname, vt in tables.items():
        vt = _table(vt, file, f"valves.{vname}")
        key = f"valves.{vname}"
        pilot = vt.get("pilot")
        if not isinstance(pilot, str):
            raise ModelFileError(file, key + ".pilot", "missing: the input name of the pilot")
        inputs[vname] = pilot
        lands = _table(vt.get("lands", {}), file, key + ".lands")
        for k in vt:
            if k not in ("pilot", "lands", "description"):
                raise ModelFileError(file, f"{key}.{k}", "unknown key (known: pilot, lands)")
        valves[vname] = {}
        for lname, lt in lands.items():
            lkey = f"{key}.lands.{lname}"
            lt = _table(lt, file, lkey)
            for k in lt:
                if k not in ("pilot_Pa", "area_m2"):
                    raise ModelFileError(
                        file, f"{lkey}.{k}", "unknown key (known: pilot_Pa, area_m2)"
                    )
            xs, ys = lt.get("pilot_Pa"), lt.get("area_m2")
            if not isinstance(xs, list) or not isinstance(ys, list):
                raise ModelFileError(file, lkey, "needs lists pilot_Pa and area_m2")
            if len(xs) != len(ys) or len(xs) < 2:
                raise ModelFileError(file, lkey, "pilot_Pa and area_m2 need the same length >= 2")
            xs = [float(x) for x in xs]
            ys = [float(y) for y in ys]
            if any(b <= a for a, b in itertools.pairwise(xs)):
                raise ModelFileError(file, lkey + ".pilot_Pa", "must be strictly increasing")
            if any(y <= 0 for y in ys):
                raise ModelFileError(
                    file, lkey + ".area_m2", "must be > 0 (a closed land keeps its leakage area)"
                )
            valves[vname][lname] = LandTable(xs, ys)
    return valves, inputs


def read_netlist(
    h: Mapping[str, Any], valves_t: Mapping[str, Any], cylinders: set[str], file: str
) -> Netlist:
    """Validate the ``[hydraulics]`` and ``[valves]`` tables into a Netlist."""
    valves, inputs = read_valves(valves_t, file)
    nodes: dict[str, NodeSpec] = {}
    for nname, nt in _table(h.get("nodes", {}), file, "hydraulics.nodes").items():
        key = f"hydraulics.nodes.{nname}"
        nt = _table(nt, file, key)
        if nname == TANK:
            raise ModelFileError(file, key, "'tank' is reserved (pressure 0, no volume)")
        if "cylinder" in nt:
            cyl, side = nt.get("cylinder"), nt.get("side")
            if cyl not in cylinders:
                raise ModelFileError(
                    file,
                    key + ".cylinder",
                    f"unknown cylinder {cyl!r} (known: {', '.join(sorted(cylinders))})",
                )
            if side not in ("head", "rod"):
                raise ModelFileError(file, key + ".side", "must be 'head' or 'rod'")
            v = read_params(nt, CHAMBER_PARAMS, file, key, extra_keys=("cylinder", "side"))
            nodes[nname] = NodeSpec(nname, v["dead_volume"], str(cyl), str(side))
        else:
            v = read_params(nt, NODE_PARAMS, file, key)
            nodes[nname] = NodeSpec(nname, v["volume"])
    decl = BRANCH_PARAMS
    branches: dict[str, BranchSpec] = {}
    for bname, bt in _table(h.get("branches", {}), file, "hydraulics.branches").items():
        key = f"hydraulics.branches.{bname}"
        bt = _table(bt, file, key)
        ends = []
        for end in ("from", "to"):
            n = bt.get(end)
            if not isinstance(n, str):
                raise ModelFileError(file, f"{key}.{end}", "missing node name")
            if n != TANK and n not in nodes:
                raise ModelFileError(file, f"{key}.{end}", f"unknown node {n!r}")
            ends.append(n)
        if ends[0] == ends[1]:
            raise ModelFileError(file, key, "a branch needs two different nodes")
        spec = BranchSpec(bname, ends[0], ends[1])
        for k, val in bt.items():
            if k in ("from", "to", "description"):
                continue
            if k not in SERIES_TYPES:
                raise ModelFileError(
                    file,
                    f"{key}.{k}",
                    "unknown element type (known: " + ", ".join(SERIES_TYPES) + ")",
                )
            sub = _table(val, file, f"{key}.{k}")
            if k == "land":
                vn, ln = sub.get("valve"), sub.get("land")
                if vn not in valves:
                    raise ModelFileError(file, f"{key}.land.valve", f"unknown valve {vn!r}")
                if ln not in valves[vn]:
                    raise ModelFileError(
                        file, f"{key}.land.land", f"valve {vn!r} has no land {ln!r}"
                    )
                spec.series[k] = (vn, ln)
            else:
                spec.series[k] = read_params(sub, decl[k], file, f"{key}.{k}")
            if k == "cushion":
                chambers = [n for n in ends if n != TANK and nodes[n].cylinder is not None]
                if len(chambers) != 1:
                    raise ModelFileError(
                        file, f"{key}.cushion", "a cushion needs a branch into one cylinder chamber"
                    )
        if not spec.series:
            raise ModelFileError(
                file, key, "a branch needs at least one element (" + ", ".join(SERIES_TYPES) + ")"
            )
        branches[bname] = spec
    return Netlist(nodes, branches, valves, inputs)
