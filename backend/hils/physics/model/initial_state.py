"""The initial state of a machine: chamber pressures that hold the initial pose."""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..elements.hydraulics import fluid_law
from ..elements.kernels_fluid import chamber_force_per_area
from ..elements.linkage import linkage_force
from .machine import CYLINDERS, Machine


def holding_pressures(m: Machine) -> dict[str, float]:
    """Node pressures [Pa] at t = 0: each cylinder's chambers hold the initial pose against
    gravity (static ``A_h f(p_h) - A_r f(p_r) = dV/dxi`` with the chamber force per unit area
    ``f(p)`` of the fluid law, ``kernels_fluid.chamber_force_per_area``), the unloaded side
    at the pose's hold pressure; nodes joined to a chamber by a line (and its cushion) share
    its pressure. Other nodes start at 0 and settle in the Simulation's pre-roll."""
    pose = m.initial_pose
    s = np.array(
        [pose["boom_stroke"], pose["arm_stroke"], pose["bucket_stroke"], pose["swing_angle"]]
    )
    grav = linkage_force(s, np.zeros(4), np.zeros(4), m.geo)
    base = pose["hold_pressure"]
    kappa, air, s0 = fluid_law(m.fluid)

    def f(pr: float) -> float:
        return float(chamber_force_per_area(pr, kappa, air, s0))

    lo, hi = -0.999 * s0, 1e8  # f rises monotonically from about -s0 at the floor

    def f_inv(x: float) -> float:
        if x <= f(lo):  # no pressure holds it (the caller then loads the other side)
            return lo
        return float(brentq(lambda pr: f(pr) - x, lo, hi, xtol=1e-6, rtol=1e-13))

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
        if set(b.series) <= {"line", "cushion"}:  # at rest neither drops any pressure
            for x, y in ((b.from_node, b.to_node), (b.to_node, b.from_node)):
                if y in p and x not in p:
                    p[x] = p[y]
    return p
