"""The initial state of a machine: chamber pressures that hold the initial pose."""

from __future__ import annotations

import numpy as np

from ..elements.linkage import linkage_force
from .machine import CYLINDERS, Machine


def holding_pressures(m: Machine) -> dict[str, float]:
    """Node pressures [Pa] at t = 0: each cylinder's chambers hold the initial pose against
    gravity (static ``A_h f(p_h) - A_r f(p_r) = dV/dxi`` with the chamber force per unit area
    ``f(p) = p + p^2 / (2 kappa)``, ``signals.piston_force``), the unloaded side at the pose's
    hold pressure; nodes joined to a chamber by a plain line share its pressure. Other nodes
    start at 0 and settle in the Simulation's pre-roll."""
    pose = m.initial_pose
    s = np.array(
        [pose["boom_stroke"], pose["arm_stroke"], pose["bucket_stroke"], pose["swing_angle"]]
    )
    grav = linkage_force(s, np.zeros(4), np.zeros(4), m.geo)
    base = pose["hold_pressure"]
    kappa = m.fluid["bulk_modulus"]

    def f(pr: float) -> float:
        return pr + pr * pr / (2.0 * kappa)

    def f_inv(x: float) -> float:
        return float(kappa * (np.sqrt(1.0 + 2.0 * x / kappa) - 1.0))

    p: dict[str, float] = {}
    for i, c in enumerate(CYLINDERS):
        cs = m.cylinders[c]
        ph = f_inv((grav[i] + cs.rod_area_m2 * f(base)) / cs.head_area_m2)
        pr = base
        if ph < base:
            ph = base
            pr = f_inv((cs.head_area_m2 * f(base) - grav[i]) / cs.rod_area_m2)
        p[f"{c}_head"] = ph
        p[f"{c}_rod"] = pr
    for b in m.netlist.branches.values():
        if set(b.series) == {"line"}:
            for x, y in ((b.from_node, b.to_node), (b.to_node, b.from_node)):
                if y in p and x not in p:
                    p[x] = p[y]
    return p
