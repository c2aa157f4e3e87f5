"""End-of-stroke cushion as a throttle (issue 14): a piston driven into its cushion at 0.5 m/s.

A head chamber (the boom's cylinders: 2 x 120 mm bore) drains through its cushion to tank; a
20 t mass on the rod retracts it into the cushion at 0.5 m/s. The cushion closes the outlet
from the port's area to the throttle's over its length, so the chamber's pressure rises and
brakes the piston: at every step in the cushion the chamber pressure must be what the orifice
equation gives for the simulated flow and area, ``p = rho Q^2 / (2 Cd^2 A^2)``, within 5 %
(the rest is the oil's compressibility and the branch's inertance). Before issue 14 the
cushion was a damper on the rod: the outgoing chamber's pressure did not rise at all.
"""

from __future__ import annotations

import math

import numpy as np

from hils.physics.elements import hydraulics as hy
from hils.physics.elements import kernels_hydraulic as kh
from hils.physics.elements.element import Element, Kind
from hils.physics.model.machine import load_machine
from hils.physics.solver.assembly import Model, assemble_reference
from hils.physics.solver.newmark import NewmarkSettings, newmark_step_reference

MASS_KG = 20_000.0
SPEED_M_PER_S = 0.5
CUSHION_M = 0.03


def _model():
    m = load_machine("excavator-20t")
    fluid = m.fluid
    area = m.cylinders["boom"].head_area_m2
    cushion = dict(m.netlist.branches["boom_A_line"].series["cushion"])
    model = Model(dof_names=["x", "q"])
    # the head chamber at 0 Pa at x = 0.032 m, 0.3 L dead volume; its branch flows out (lambda -1)
    dead = 3e-4
    head = hy.pack_volume(fluid["bulk_modulus"], dead, area, area * 0.032, [-1.0])
    model.add(Element("head", Kind.VOLUME, ("x", "q"), head))
    mass = np.zeros(kh.LINE_NPAR)
    mass[kh.LINE_INERTANCE], mass[kh.LINE_QT] = MASS_KG, 1.0
    model.add(Element("mass", Kind.LINE, ("x",), mass))
    # the branch's oil: 0.3 m of a 25 mm port as an inertance only (no line loss)
    oil = np.zeros(kh.LINE_NPAR)
    oil[kh.LINE_INERTANCE] = fluid["density"] * 0.3 / (math.pi * 0.025**2 / 4)
    oil[kh.LINE_QT] = 1.0
    model.add(Element("oil", Kind.LINE, ("q",), oil))
    cush = hy.pack_cushion(fluid, cushion, CUSHION_M, -1.0, CUSHION_M)
    model.add(Element("cushion", Kind.CUSHION, ("q", "x"), cush))
    return model, area, cushion, fluid


def test_a_piston_into_its_cushion_raises_the_outgoing_chamber_pressure_by_the_orifice_law():
    model, area, cushion, fluid = _model()
    n = model.n
    q = np.array([0.032, 0.0])  # 2 mm before the cushion
    v = np.array([-SPEED_M_PER_S, SPEED_M_PER_S * area])  # retracting: oil leaves the head
    asm = lambda q, v, a, u: assemble_reference(model, q, v, a, u)  # noqa: E731
    e = np.zeros(0)
    g, M, _, _ = asm(q, v, np.zeros(n), e)
    a = np.linalg.solve(M, -g)
    free, pres = model.free_and_prescribed()
    st = NewmarkSettings(1e-4)
    head = model.element("head")
    cush = model.element("cushion").params
    rho, cd = fluid["density"], fluid["discharge_coefficient"]
    checked, peak, entry_speed, worst = 0, 0.0, None, 0.0
    for _ in range(4000):
        q, v, a, _ = newmark_step_reference(asm, q, v, a, e, np.zeros(n), free, pres, e, e, e, st)
        x, flow = q[0], v[1]
        depth = (CUSHION_M - x) / CUSHION_M
        if depth < 0.0:
            continue
        if entry_speed is None:
            entry_speed = -v[0]
        p = kh.volume_pressure(head.params, q)
        A, _ = kh.cushion_area(cush, x)
        orifice = rho * flow * abs(flow) / (2 * cd**2 * A**2)
        peak = max(peak, p)
        if orifice > 1e6:  # where the pressure has risen (1 MPa and up)
            assert abs(p - orifice) < 0.05 * orifice, (x, p, orifice)
            worst = max(worst, abs(p - orifice) / orifice)
            checked += 1
        if -v[0] < 0.05 or x <= 0.0:
            break
    print(f"cushion: {checked} steps checked, worst {100 * worst:.2f} %, peak {peak / 1e6:.1f} MPa")
    assert entry_speed is not None and entry_speed > 0.49  # it arrived at 0.5 m/s
    assert checked > 20
    assert -v[0] < 0.5 * entry_speed  # the throttle braked it
    # the outgoing chamber's pressure rose far above the tank's (tens of MPa at 0.5 m/s)
    assert peak > 10e6
