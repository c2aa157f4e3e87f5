"""The fluid law's cavitation floor and entrained air, element by element (issue 14).

A closed chamber pulled apart holds its pressure just above the vapour pressure and stores no
tension energy; pushed back it returns along the same law (no jump, nothing stored on the
way); its stiffness at low pressure follows the textbook isothermal mixture modulus
``E = 1 / ((1 - x) / (kappa + p) + x / (p - p_floor))`` (``x`` the air's volume fraction at
``p``) within 1 %. Run with 0.5 % air (Simscape's default; the shipped machine keeps 0 for now,
docs/parameters-20t.md, "Fluid").
"""

from __future__ import annotations

import numpy as np
import pytest

from hils.physics.elements import kernels_fluid as kf
from hils.physics.elements import kernels_hydraulic as kh
from hils.physics.model.machine import Machine, load_machine

AIR = 0.005


@pytest.fixture(scope="module")
def aerated() -> Machine:
    return load_machine("excavator-20t", overrides={"fluid.entrained_air_fraction": AIR})


def _law(m: Machine) -> tuple[float, float, float]:
    f = m.fluid
    return (
        f["bulk_modulus"],
        f["entrained_air_fraction"],
        f["atmospheric_pressure"] - f["vapour_pressure"],
    )


def _closed_chamber(m: Machine, name: str, p0: float, xi0: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameter row and local state of a chamber at pressure p0 and stroke xi0, ports shut."""
    el = m.model.element(name)
    par = el.params.copy()
    kappa, air, s0 = _law(m)
    v0 = par[kh.VOL_V_BASE] + par[kh.VOL_V_SLOPE] * xi0
    par[kh.VOL_C0] = kf.fluid_strain(p0, kappa, air, s0) * v0 + par[kh.VOL_V_SLOPE] * xi0
    qe = np.zeros(len(el.dofs))
    qe[0] = xi0
    return par, qe


def test_a_closed_chamber_pulled_apart_holds_the_vapour_floor_and_stores_no_tension(aerated):
    kappa, air, s0 = _law(aerated)
    floor = -s0  # gauge
    par, qe = _closed_chamber(aerated, "node_bucket_head", 2e5, 0.30)
    area = par[kh.VOL_V_SLOPE]
    v0 = par[kh.VOL_V_BASE] + area * 0.30
    u0 = kh.volume_energy(par, qe)
    strokes = 0.30 + np.linspace(0.0, 0.4, 401)  # the volume grows by up to 3x
    p, u = [], []
    for xi in strokes:
        qe[0] = xi
        p.append(kh.volume_pressure(par, qe))
        u.append(kh.volume_energy(par, qe))
    p, u = np.array(p), np.array(u)
    grown = area * (strokes - 0.30)
    assert np.all(p > floor)  # never below the vapour pressure
    # once the volume grew by 20 % the air fills it: within 2.5 kPa of the floor (absolute
    # pressure under 4.5 kPa), as the isothermal air gives p_abs - p_v = air s0 V_fluid / V_gas
    deep = grown > 0.2 * v0
    assert np.all(p[deep] < floor + 2.5e3)
    # no tension energy: what the chamber holds is bounded by the work against the
    # atmosphere (s0 per unit of volume grown); the liquid law would hold 1/2 kappa eps^2 V
    assert np.all(u - u0 <= s0 * grown + 1e-9)
    liquid = 0.5 * kappa * (grown / (v0 + grown)) ** 2 * (v0 + grown)
    assert u[-1] - u0 < 1e-3 * liquid[-1]
    # pushed back: the same curve, continuous, no spike above the starting pressure
    back = []
    for xi in strokes[::-1]:
        qe[0] = xi
        back.append(kh.volume_pressure(par, qe))
    back = np.array(back)[::-1]
    assert np.allclose(back, p, rtol=0, atol=1e-6)
    assert back.max() == pytest.approx(2e5, rel=1e-9)
    assert np.all(np.diff(back) < 0)  # one smooth monotone law: pressure falls as volume grows


# low pressure, where the air matters (at 20 MPa the strain-linear liquid law of the first
# version and the textbook modulus differ by the strain itself, 2.5 %)
@pytest.mark.parametrize("pressure", [-5e4, -1e4, 0.0, 1e5, 3e5, 1e6, 5e6])
def test_stiffness_follows_the_isothermal_mixture_modulus_within_one_percent(aerated, pressure):
    """A plain node's port stiffness ``K = beta / V`` against the textbook mixture modulus."""
    kappa, air, s0 = _law(aerated)
    el = aerated.model.element("node_p1")
    par = el.params.copy()
    V = par[kh.VOL_V_BASE]
    par[kh.VOL_C0] = kf.fluid_strain(pressure, kappa, air, s0) * V
    n = len(el.dofs)
    g, M, C, K = (np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)))
    qe = np.zeros(n)
    kh.volume_kernel(par, qe, qe, qe, np.zeros(3), g, M, C, K)
    s = pressure + s0
    r = (1 - air) * kappa / (kappa + pressure) + air * s0 / s  # mixture volume per unit at 0 Pa
    x = air * s0 / s / r  # the air's volume fraction at this pressure
    e_mix = 1.0 / ((1.0 - x) / (kappa + pressure) + x / s)
    assert K[1, 1] * V == pytest.approx(e_mix, rel=0.01)
    assert g[1] == pytest.approx(par[kh.VOL_LAM0] * pressure, abs=1e-6 * max(1.0, abs(pressure)))
    if pressure == 0.0:  # 0.5 % air makes the node 50x softer than the liquid at the tank
        assert 15e6 < e_mix < 25e6
