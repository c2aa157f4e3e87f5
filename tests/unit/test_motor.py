"""Swing PMSM (q-axis circuit with iron loss and inverter drop) and inverter controls.

The element kinds MOTOR / SPEED_PI / CURRENT_PI are not registered in ``element.KERNELS`` yet,
so these tests assemble small models locally (``LocalModel``: the same gather / kernel / scatter
as ``assembly.assemble_reference``) and step them with ``newmark.newmark_step_reference``; the
limiter segment switch is passed as its ``correct`` hook (the twin of the valve switch).

Amplitude-invariant dq scaling: the motor's circuit rows are the circuit equations times 3/2, so
an external voltage ``V`` on the ``Q_q`` row is the generalized force ``1.5 V``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hils.physics.elements import kernels_inverter as kinv
from hils.physics.elements import kernels_motor as kmo
from hils.physics.elements import motor_params as mp
from hils.physics.errors import ModelFileError
from hils.physics.solver.newmark import NewmarkSettings, newmark_step_reference

FRAGMENT = Path(__file__).resolve().parents[2] / "models/machines/excavator-20t/machine.toml"
J_REFLECTED = 0.15 + 1.2e5 / 150.0**2  # rotor + upper structure through the 150:1 reducer [kg m2]
FD_REL = 1e-6


@pytest.fixture(scope="module")
def tables() -> tuple[dict[str, float], dict[str, float]]:
    doc = tomllib.loads(FRAGMENT.read_text())
    return mp.read_motor(doc["motor"], str(FRAGMENT)), mp.read_inverter(
        doc["inverter"], str(FRAGMENT)
    )


# ---------------------------------------------------------------- local model + stepping
class LocalModel:
    """Elements ``(kernel, global indices, params, limiter kind)`` over ``n`` global DOFs.

    ``limiter``: None (smooth element), False (speed PI), True (current PI).
    """

    def __init__(self, n: int, elements: list) -> None:
        self.n = n
        self.els = elements
        self.segs: list = []
        self.state: tuple = ()

    def assemble(self, q, v, a, u):
        n = self.n
        g, M, C, K = np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        self.segs = []
        for ker, idx, p, lim in self.els:
            m = len(idx)
            ge, Me, Ce, Ke = np.zeros(m), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m))
            ker(p, q[idx], v[idx], a[idx], u, ge, Me, Ce, Ke)
            ix = np.ix_(idx, idx)
            g[idx] += ge
            M[ix] += Me
            C[ix] += Ce
            K[ix] += Ke
            self.segs.append(
                None if lim is None else kinv.limiter_segment(lim, p, q[idx], v[idx], u)
            )
        self.state = (q, v, a, u, K)
        return g, M, C, K

    def corrector(self, s: NewmarkSettings):
        """Limiter switch pass for ``newmark_step_reference(correct=...)``."""

        def correct(q_new, v_new, g, C, K):
            q, v, a, u, _ = self.state
            changed = False
            for k, (_, idx, p, lim) in enumerate(self.els):
                if lim is None:
                    continue
                new = kinv.limiter_segment(lim, p, q_new[idx], v_new[idx], u)
                if new == self.segs[k]:
                    continue
                new = kinv.segment_toward(lim, self.segs[k], new)
                m = len(idx)
                ge, Me, Ce, Ke = np.zeros(m), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m))
                kinv.switch_delta(
                    lim, p, q[idx], v[idx], a[idx], u, self.segs[k], new, ge, Me, Ce, Ke
                )
                ix = np.ix_(idx, idx)
                g[idx] += ge
                C[ix] += Ce
                K[ix] += Ke  # the same array the step's solve uses
                self.segs[k] = new
                changed = True
            return changed

        return correct


def simulate(model: LocalModel, dt, t_end, u_of_t, f_of_t=None, prescribed=()):
    """Step from rest; returns t and the (q, v, a) histories."""
    n = model.n
    s = NewmarkSettings(dt_s=dt)
    pres = np.array(prescribed, dtype=np.int64)
    free = np.array([i for i in range(n) if i not in set(prescribed)], dtype=np.int64)
    zp = np.zeros(len(pres))
    q, v, a = np.zeros(n), np.zeros(n), np.zeros(n)
    nst = round(t_end / dt)
    Q, V, A = (np.zeros((nst + 1, n)) for _ in range(3))
    R = np.zeros((nst + 1, len(pres)))
    corr = model.corrector(s)
    for k in range(nst):
        t1 = (k + 1) * dt
        f = f_of_t(t1) if f_of_t else np.zeros(n)
        q, v, a, r = newmark_step_reference(
            model.assemble, q, v, a, u_of_t(t1), f, free, pres, zp, zp, zp, s, correct=corr
        )
        Q[k + 1], V[k + 1], A[k + 1], R[k + 1] = q, v, a, r
    return np.arange(nst + 1) * dt, Q, V, A, R


def motor_only(motor, inverter):
    """DOFs (Q_q, Q_cq, theta_m), voltage applied as an external force on Q_q."""
    return LocalModel(3, [(kmo.motor_kernel, [0, 1, 2], mp.pack_motor(motor, inverter), None)])


def closed_loop(motor, inverter):
    """DOFs (Q_q, Q_cq, theta_m, z_w, z_i); u = [omega_ref]."""
    return LocalModel(
        5,
        [
            (kmo.motor_kernel, [0, 1, 2], mp.pack_motor(motor, inverter), None),
            (kinv.speed_pi_kernel, [3, 2], mp.pack_speed_pi(motor, inverter, 0), False),
            (kinv.current_pi_kernel, [4, 0, 3, 2], mp.pack_current_pi(motor, inverter, 0), True),
        ],
    )


def voltage(V):
    return lambda t: np.array([1.5 * V, 0.0, 0.0])


# ---------------------------------------------------------------- parameters
def test_fragment_reads_and_derived_limits(tables) -> None:
    motor, inv = tables
    imax = mp.current_for_torque(motor, inv["torque_limit"])
    assert mp.torque_of_current(motor, imax) == pytest.approx(510.0, rel=1e-12)
    assert imax == pytest.approx(264.9, abs=0.1)
    assert mp.torque_constant(motor) == pytest.approx(1.5, rel=1e-12)  # 3/2 * 4 * 0.25
    # MTPA at the continuous-torque current is the declared phase (within the 0.1 deg rounding)
    i200 = 124.79
    assert mp.mtpa_phase_deg(motor, i200) == pytest.approx(motor["current_phase"], abs=0.1)
    pc = mp.pack_current_pi(motor, inv, 0)
    assert pc[kinv.CPI_VMAX] == pytest.approx(550.0 / math.sqrt(3.0))
    assert pc[kinv.CPI_KFF] == pytest.approx(1.0)  # P_n Psi_a
    assert pc[kinv.CPI_KDQ] == pytest.approx(4 * 0.8e-3)  # P_n L_d (coupling_feedforward 1)
    pm = mp.pack_motor(motor, inv)  # the decoupling's current-phase law is the motor's
    assert (pc[kinv.CPI_TANB], pc[kinv.CPI_IS]) == (pm[kmo.MOT_TANB], pm[kmo.MOT_IS])
    assert np.array_equal(pc[: kinv.SPI_NPAR], mp.pack_speed_pi(motor, inv, 0))


def test_wrong_unit_is_reported(tables) -> None:
    motor, _ = tables
    table = {mp.MOTOR_PARAMS[i].key: motor[p.name] for i, p in enumerate(mp.MOTOR_PARAMS)}
    table["current_phase_deg"] = 18.5
    table["q_inductance_mH"] = table.pop("q_inductance_H") * 1e3
    with pytest.raises(ModelFileError, match="wrong unit"):
        mp.read_motor(table, "x.toml")


# ---------------------------------------------------------------- linearization vs FD
def fd_check(kernel, p, qe, ve, ae, u, scale):
    """Scaled central differences of g against the kernel's K, C, M (``S J S``, rel. 1e-6)."""
    n = len(qe)
    g, M, C, K = (np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)))
    kernel(p, qe, ve, ae, u, g, M, C, K)
    S = np.diag(scale)
    for which, J in ((0, K), (1, C), (2, M)):
        Jfd = np.zeros((n, n))
        for j in range(n):
            h = 1e-6 * scale[j]
            xs = [np.array(qe, float), np.array(ve, float), np.array(ae, float)]
            xp, xm = [x.copy() for x in xs], [x.copy() for x in xs]
            xp[which][j] += h
            xm[which][j] -= h
            gp, gm = np.zeros(n), np.zeros(n)
            kernel(p, *xp, u, gp, np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)))
            kernel(p, *xm, u, gm, np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)))
            Jfd[:, j] = (gp - gm) / (2 * h)
        ref = max(np.max(np.abs(S @ J @ S)), 1e-300)
        err = np.max(np.abs(S @ (J - Jfd) @ S)) / ref if np.any(J) or np.any(Jfd) else 0.0
        assert err < FD_REL, f"{kernel.__name__} {'KCM'[which]}: {err:.2e}"
    return g


def test_motor_kernel_linearization(tables) -> None:
    motor, inv = tables
    p = mp.pack_motor(motor, inv)
    rng = np.random.default_rng(7)
    for iq in (0.0, 1.0, -3.0, 150.0, -260.0):
        ve = np.array([iq, rng.uniform(-2, 2), rng.uniform(-200, 200)])
        ae = rng.uniform(-1e4, 1e4, 3)
        # scales: currents over the drop smoothing current (tanh curvature), speed 100 rad/s
        fd_check(kmo.motor_kernel, p, rng.uniform(-1, 1, 3), ve, ae, np.zeros(1), [1, 5, 100])


CASES = ["linear", "current_limited", "voltage_limited", "torque_mode", "small_current"]


@pytest.mark.parametrize("case", CASES)
def test_controller_linearization(tables, case: str) -> None:
    motor, inv = tables
    ps = mp.pack_speed_pi(motor, inv, 0)
    pc = mp.pack_current_pi(motor, inv, 0, current_ref_index=1 if case == "torque_mode" else -1)
    w = 50.0
    zw = {"linear": 0.02, "current_limited": 0.5, "voltage_limited": 0.02, "torque_mode": 0.0}
    zw = zw.get(case, 0.001)
    # i_ref: 95 A (linear), 264.9 A (limited), u[1] = 120 A or 26.6 A (small current);
    # V_q = 2.0 e + 0.25 + 50 V + V_dq (the decoupling: -0.054 V/A x |i_q| at 50 rad/s)
    iqs = {
        "linear": 90.0,
        "current_limited": 250.0,
        "voltage_limited": -200.0,
        "torque_mode": 110.0,
        "small_current": 3.0,  # the current-phase law's smoothing of |i_q| (i_s = 5 A) in V_dq
    }
    iq = iqs[case]
    u = np.array([w + 0.1, 120.0])
    qe_s, ve_s = np.array([zw, 3.0]), np.array([0.1, w])
    qe_c, ve_c = np.array([0.01, 2.0, zw, 3.0]), np.array([0.5, iq, 0.1, w])
    code = kinv.current_pi_segment(pc, qe_c, ve_c, u)
    expect = {"linear": 4, "current_limited": 7, "voltage_limited": 5, "torque_mode": 4}
    assert code == expect.get(case, 4)  # 3 (seg_i + 1) + (seg_v + 1)
    fd_check(kinv.speed_pi_kernel, ps, qe_s, ve_s, np.zeros(2), u, [0.1, 1.0])
    # piecewise linear but for V_dq's tanh (smooth at the i_s = 5 A scale): a step of 1e-6 A
    fd_check(kinv.current_pi_kernel, pc, qe_c, ve_c, np.zeros(4), u, [0.1, 1.0, 0.1, 1.0])

    # the decoupling term is in the linearization (on a linear voltage segment)
    def damping(row):
        g, M, C, K = np.zeros(4), np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 4))
        kinv.current_pi_kernel(row, qe_c, ve_c, np.zeros(4), u, g, M, C, K)
        return C

    pc0 = pc.copy()
    pc0[kinv.CPI_KDQ] = 0.0
    C, C0 = damping(pc), damping(pc0)
    idd, did = kmo.d_current(mp.pack_motor(motor, inv), iq)
    if code % 3 == 1:
        np.testing.assert_allclose(C[1, 1] - C0[1, 1], -1.5 * 4 * 0.8e-3 * w * did, rtol=1e-9)
        np.testing.assert_allclose(C[1, 3] - C0[1, 3], -1.5 * 4 * 0.8e-3 * idd, rtol=1e-9)


def test_switch_delta_equals_kernel_on_new_segment(tables) -> None:
    """kernel(old segment) + switch_delta(old -> new) == lines of the new segment."""
    motor, inv = tables
    pc = mp.pack_current_pi(motor, inv, 0)
    qe, ve, u = np.array([0.01, 2.0, 0.02, 3.0]), np.array([0.5, 60.0, 0.1, 50.0]), np.array([50.1])
    old = kinv.current_pi_segment(pc, qe, ve, u)
    n = 4
    a = [np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))]
    kinv.current_pi_kernel(pc, qe, ve, np.zeros(n), u, *a)
    kinv.switch_delta(True, pc, qe, ve, np.zeros(n), u, old, 8, *a)
    b = [np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))]
    kinv.current_pi_on(pc, qe, ve, np.zeros(n), u, 8, 1.0, *b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(y))))
    assert kinv.segment_toward(True, 3 * 2 + 2, 3 * 0 + 0) == 4  # high/high -> linear/linear
    assert kinv.segment_toward(False, 1, -1) == 0


# ---------------------------------------------------------------- analytic circuit checks
def test_locked_rotor_time_constant(tables) -> None:
    """Voltage step, rotor locked, no drop: i_q(t) = V/R_a (1 - e^-t/tau) + V/(R_a+R_c) e^-t/tau.

    The iron-loss branch in parallel with L_q gives ``tau = L_q (R_a + R_c) / (R_a R_c)``, i.e.
    L_q/R_a + L_q/R_c (80.0145 ms, 1.8e-4 above L_q/R_a), and the step first flows through R_c.
    """
    motor, inv = tables
    m = motor_only(motor, dict(inv, voltage_drop=0.0))
    ra, rc, lq = motor["armature_resistance"], motor["iron_loss_resistance"], motor["q_inductance"]
    V = 10.0
    t, Q, Vv, _, R = simulate(m, 1e-4, 0.3, lambda t: np.zeros(1), voltage(V), prescribed=(2,))
    tau = lq * (ra + rc) / (ra * rc)
    i_ss = V / ra
    iq_exact = i_ss * (1 - np.exp(-t / tau)) + V / (ra + rc) * np.exp(-t / tau)
    assert np.max(np.abs(Vv[1:, 0] - iq_exact[1:])) < 1e-3 * i_ss
    # time constant from two points after the start transient (independent of it)
    i1, i2 = Vv[1000, 0], Vv[3000, 0]  # t = 0.1 s, 0.3 s
    tau_fit = (t[3000] - t[1000]) / math.log((i_ss - i1) / (i_ss - i2))
    assert tau_fit == pytest.approx(tau, rel=2e-6)
    assert abs(tau_fit / (lq / ra) - 1.0) > 1e-4  # distinguishable from L_q/R_a alone
    # the iron-loss current ~ di_oq/dt; the trapezoidal rule sees the voltage step as a ramp over
    # the first step, i.e. delays the response by dt/2 (a 6e-4 relative shift here)
    icq_exact = V / (ra + rc) * math.exp(-(t[1000] - 0.5e-4) / tau)
    assert Vv[1000, 1] == pytest.approx(icq_exact, rel=1e-5)


def test_torque_current_constant_locked(tables) -> None:
    """Locked-rotor holding torque (reaction on theta_m) = T_e(i_q) incl. reluctance torque."""
    motor, inv = tables
    for beta in (0.0, motor["current_phase"]):
        mot = dict(motor, current_phase=beta)
        m = motor_only(mot, inv)
        V = 4.0  # -> i_q = (4 - V_l) / R_a ~ 100 A
        _, _, Vv, _, R = simulate(m, 1e-3, 1.5, lambda t: np.zeros(1), voltage(V), prescribed=(2,))
        iq = Vv[-1, 0]
        assert iq == pytest.approx((V - inv["voltage_drop"] * math.tanh(iq / 5.0)) / 0.02, rel=1e-6)
        assert -R[-1, 0] == pytest.approx(mp.torque_of_current(mot, iq), rel=1e-6)
        if beta == 0.0:
            assert -R[-1, 0] / iq == pytest.approx(1.5 * 4 * 0.25, rel=1e-6)  # 3/2 P_n Psi_a


def test_no_load_speed_and_iron_loss(tables) -> None:
    """Constant V_q, no load, C_m = 0: T_e = 0 so i_oq = 0 and i_q = i_cq = omega_e Psi'/R_c;
    V = R_a i_q + V_l(i_q) + omega_e Psi'. Iron loss = 3/2 R_c i_cq^2 = 3/2 V i_q - copper - drop.

    beta = 0 here: with i_d = -i_q tan(beta) imposed, the q back-EMF omega_e (Psi_a - L_d tan(beta)
    i_q) falls as i_q rises, a negative resistance omega_e L_d tan(beta) that exceeds R_a above
    omega_m = R_a / (P_n L_d tan(beta)) = 18.6 rad/s: the open-loop voltage-fed motor is unstable
    there (``test_open_loop_negative_resistance``); only the closed current loop makes it usable.
    """
    motor, inv = tables
    mot = dict(motor, viscous_coefficient=0.0, current_phase=0.0)
    m = motor_only(mot, inv)
    V = 100.0
    _, _, Vv, _, _ = simulate(m, 2e-4, 2.5, lambda t: np.zeros(1), voltage(V))
    p = mp.pack_motor(mot, inv)
    pn, psi, ld, ra, rc = 4, 0.25, 0.8e-3, 0.02, 110.0
    tb = math.tan(math.radians(mot["current_phase"]))
    w = V / (pn * psi)
    for _ in range(100):  # fixed point of the steady state
        flux = psi - ld * tb * (pn * w * psi / rc)
        iq = pn * w * flux / rc
        w = (V - ra * iq - 2.0 * math.tanh(iq / 5.0)) / (pn * flux)
    ve = Vv[-1]
    assert ve[2] == pytest.approx(w, rel=1e-6)  # 99.72 rad/s
    assert ve[0] == pytest.approx(iq, rel=1e-5)
    assert ve[1] == pytest.approx(iq, rel=1e-5)  # all terminal current feeds the iron branch
    p_fe = kmo.motor_iron_loss(p, ve)
    assert p_fe == pytest.approx(1.5 * rc * iq * iq, rel=1e-5)
    p_in = 1.5 * V * ve[0]  # d-axis power: v_d i_d with i_oq = 0 is R_a i_d^2 (copper)
    p_in += 1.5 * kmo.motor_d_voltage(p, ve, 0.0) * kmo.d_current(p, ve[0])[0]
    assert p_in == pytest.approx(
        p_fe + kmo.motor_copper_loss(p, ve) + kmo.inverter_loss(p, ve), rel=1e-6
    )


def test_open_loop_negative_resistance(tables) -> None:
    """Eigenvalues of the linearized voltage-fed motor (free rotor): stable at rest, unstable at
    100 rad/s with beta = 18.5 deg (see ``test_no_load_speed_and_iron_loss``)."""
    import scipy.linalg as sl

    motor, inv = tables

    def growth(mot, ve):
        p = mp.pack_motor(mot, inv)
        g, M, C, K = np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
        kmo.motor_kernel(p, np.zeros(3), np.array(ve), np.zeros(3), np.zeros(1), g, M, C, K)
        lam = sl.eigvals(-C, M)
        return np.max(lam[np.isfinite(lam)].real)

    assert growth(motor, [0.0, 0.0, 0.0]) < 0.0
    assert growth(motor, [10.0, 0.9, 100.0]) > 0.0
    assert growth(dict(motor, current_phase=0.0), [10.0, 0.9, 100.0]) < 0.0


# ---------------------------------------------------------------- closed loop
def speed_profile(t: float) -> float:
    """0 -> 150 rad/s in 1 s (torque-limited: 822 N m would be needed), hold, back to 0 in 2 s
    (411 N m, within the limit)."""
    return float(np.interp(t, [0.0, 0.2, 1.2, 2.0, 4.0], [0.0, 0.0, 150.0, 150.0, 0.0]))


def test_energy_balance_closed_loop_speed_step(tables) -> None:
    """Speed step 0 -> 100 rad/s on the reflected inertia, through the current limit and back to
    linear control: DC-link energy = kinetic + copper + iron + inverter + friction + magnetic."""
    motor, inv = tables
    mot = dict(motor, rotor_inertia=J_REFLECTED, viscous_coefficient=0.005)
    m = closed_loop(mot, inv)
    u = lambda t: np.array([100.0])  # noqa: E731
    dt = 1e-4
    t, Q, Vv, A, _ = simulate(m, dt, 1.6, u)
    pm, pc = m.els[0][2], m.els[2][2]
    loc = [4, 0, 3, 2]
    vq = np.array(
        [kinv.current_pi_voltage(pc, q[loc], v[loc], u(0)) for q, v in zip(Q, Vv, strict=True)]
    )
    p_qs = np.array(
        [kmo.motor_electrical_power(pm, v, x, 0.0) for v, x in zip(Vv, vq, strict=True)]
    )
    idd = np.array([kmo.d_current(pm, v[0])[0] for v in Vv])
    # d-axis inductive power 3/2 L_d i_d di_d/dt integrates exactly to the d-axis energy change
    w_d = np.array([kmo.motor_magnetic_energy_d(pm, v) for v in Vv])
    e_in = np.trapezoid(p_qs, t) + (w_d[-1] - w_d[0])
    losses = sum(
        np.trapezoid(np.array([f(pm, v) for v in Vv]), t)
        for f in (
            kmo.motor_copper_loss,
            kmo.motor_iron_loss,
            kmo.inverter_loss,
            kmo.motor_friction_loss,
        )
    )
    kin = kmo.motor_kinetic_energy(pm, Vv[-1])
    mag = kmo.motor_magnetic_energy(pm, Vv[-1])
    assert Vv[-1, 2] == pytest.approx(100.0, abs=0.05)
    assert np.max(Vv[:, 2]) < 100.5  # anti-windup: < 0.5 % overshoot after 1.1 s at the limit
    assert np.max(Vv[:, 0]) < 1.02 * pc[kinv.SPI_IMAX]
    assert np.all(np.abs(vq) <= pc[kinv.CPI_VMAX] + 1e-9)
    balance = kin + losses + mag
    assert balance == pytest.approx(e_in, rel=1e-5)  # asked: 0.5 %; measured 2.5e-7
    assert kin == pytest.approx(0.5 * J_REFLECTED * 100.0**2, rel=2e-3)
    assert np.abs(idd).max() > 50.0  # the d-axis terms were exercised


def test_closed_loop_stable_at_10ms_and_converges(tables) -> None:
    """Speed tracking at 1 ms and 10 ms against 0.1 ms (profile through the current limit)."""
    motor, inv = tables
    mot = dict(motor, rotor_inertia=J_REFLECTED)
    u = lambda t: np.array([speed_profile(t)])  # noqa: E731
    res = {}
    for dt in (1e-4, 1e-3, 1e-2):
        t, _, Vv, _, _ = simulate(closed_loop(mot, inv), dt, 4.5, u)
        res[dt] = (t, Vv)
    t0, v0 = res[1e-4]
    err = {dt: np.max(np.abs(np.interp(t0, res[dt][0], res[dt][1][:, 2]) - v0[:, 2])) for dt in res}
    assert err[1e-3] < 0.02  # rad/s, measured 0.002
    # 10 ms: within 2 % of the 150 rad/s peak (measured 2.27 rad/s: after the ramp-down corner the
    # 10 ms run touches the current limit for 0.2 s where the 0.1 ms run peaks at -243 A)
    assert err[1e-2] < 3.0
    t10, v10 = res[1e-2]
    assert np.max(np.abs(v10[:, 0])) < 1.1 * 264.9  # no runaway current
    # the stiff current-loop mode (pole 2 pi 1 kHz, trapezoidal factor -0.96 per 10 ms step) rings
    # after the ramp-down corner at 4.0 s and dies down
    tail = v10[t10 > 4.0, 0]
    assert np.ptp(tail[-10:]) < 0.5 and np.ptp(tail[-10:]) < 0.5 * np.ptp(tail[:10])
    # the reference is tracked where the current limit is not reached
    lag = np.abs(v0[:, 2] - np.array([speed_profile(x) for x in t0]))
    assert np.max(lag[(t0 > 2.3) & (t0 < 4.0)]) < 1.0  # rad/s during the 75 rad/s2 ramp down
    assert abs(v0[-1, 2]) < 0.05


# ---------------------------------------------------------------- decoupling feed-forward
def test_decoupling_cancels_the_coupling_in_the_q_row(tables) -> None:
    """Motor + current PI (linear segments): the q row's force and its ``d/di_q``, ``d/dthetad_m``
    do not depend on L_d, i.e. the feed-forward ``P_n thetad_m L_d i_d`` cancels the motor's
    ``omega_e L_d i_d`` exactly, and with it the coupling's negative resistance."""
    motor, inv = tables
    qe, ve = np.array([0.01, 2.0, 0.02, 0.0]), np.array([0.5, 90.0, 0.1, 150.0])
    ae, u = np.array([0.0, 3e3, 0.0, 0.0]), np.array([150.1])
    rows = []
    for ld in (0.8e-3, 1.6e-3):
        mot = dict(motor, d_inductance=ld)
        pm, pc = mp.pack_motor(mot, inv), mp.pack_current_pi(mot, inv, 0)
        assert kinv.current_pi_segment(pc, qe, ve, u) == 4  # both limiters linear
        g, M, C, K = np.zeros(4), np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 4))
        kinv.current_pi_kernel(pc, qe, ve, ae, u, g, M, C, K)
        gm, Mm, Cm, Km = np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
        # motor DOFs (Q_q, Q_cq, theta_m): Q_cq's rate 0.8 A, its acceleration 0
        vm, am = np.array([ve[1], 0.8, ve[3]]), np.array([ae[1], 0.0, 0.0])
        kmo.motor_kernel(pm, np.zeros(3), vm, am, u, gm, Mm, Cm, Km)
        rows.append((gm[0] + g[1], Cm[0, 0] + C[1, 1], Cm[0, 2] + C[1, 3]))
        assert abs(Cm[0, 0]) > 0.0 and abs(gm[0] - g[1]) > 100.0  # terms of size
    np.testing.assert_allclose(rows[0], rows[1], rtol=1e-12)
    pm = mp.pack_motor(motor, inv)
    _, dvl = kmo.inverter_drop(pm, ve[1])
    # d/di_q of the q row: 3/2 (R_a + dV_l/di_q + K_p), positive at any speed
    assert rows[0][1] == pytest.approx(1.5 * (0.02 + dvl + inv["current_gain"]), rel=1e-12)


def speed_step(motor, inverter, reverse_at_s=None):
    """Step speed demand on the bare rotor (J_m = 0.15 kg m^2, no load): standstill to the
    speed limit at t = 0, and to minus the limit at ``reverse_at_s``. The speed PI saturates at
    once, so the rotor accelerates on the current limit (3,400 rad/s^2, 0.04 s). 0.1 ms steps.
    Returns peak |T_e| [N m], peak |i_q| [A], the current limit [A] and the history."""
    w_max = inverter["speed_limit"]
    if reverse_at_s is None:
        u = lambda t: np.array([w_max])  # noqa: E731
    else:
        u = lambda t: np.array([w_max if t < reverse_at_s else -w_max])  # noqa: E731
    m = closed_loop(motor, inverter)
    t, _, Vv, _, _ = simulate(m, 1e-4, 0.3 + (reverse_at_s or 0.0), u)
    te = np.array([kmo.motor_torque(m.els[0][2], v) for v in Vv])
    return np.max(np.abs(te)), np.max(np.abs(Vv[:, 0])), m.els[1][2][kinv.SPI_IMAX], (t, Vv)


@pytest.mark.parametrize("reverse_at_s", [None, 0.15], ids=["start", "reverse"])
def test_speed_step_stays_within_the_current_and_torque_limits(tables, reverse_at_s) -> None:
    """With the decoupling feed-forward a step speed demand stays within 1 % of the 510 N m torque
    limit and of the q-current limit (measured: 507.6 N m on the start, 508.3 N m on the reversal,
    264.3 A of 264.9 A on both; the torque stays under 510 because the iron-loss branch takes
    0.1-1.9 A of i_q). Without it:
    ``test_speed_step_without_decoupling_overshoots``."""
    motor, inv = tables
    t_peak, i_peak, i_max, (t, Vv) = speed_step(motor, inv, reverse_at_s)
    assert t_peak <= 1.01 * inv["torque_limit"]
    assert i_peak <= 1.01 * i_max
    assert i_peak > 0.99 * i_max  # the acceleration was current-limited
    w_end = inv["speed_limit"] if reverse_at_s is None else -inv["speed_limit"]
    # the demand is reached (208.1 and -205.1 rad/s at the end: the speed PI, tuned for the
    # reflected 5.5 kg m^2, closes the last rad/s slowly on the bare rotor)
    assert Vv[-1, 2] == pytest.approx(w_end, rel=0.03)


def test_speed_step_without_decoupling_overshoots(tables) -> None:
    """``coupling_feedforward = 0`` is the controller before the decoupling (the paper's back-EMF
    feed-forward alone): the uncancelled ``omega_e L_d i_d`` ramps at -960 V/s while the rotor
    accelerates, faster than the integrator follows, and the same step overshoots.

    Measured before the change (0.1 ms steps): peak torque 541.6 N m, +6.2 % over 510 N m;
    peak q current 278.8 A, +5.3 % over 264.9 A; above 1.01 x 510 N m for 28 ms.
    With the decoupling: 507.6 N m (-0.5 %), 264.3 A (-0.2 %).
    """
    motor, inv = tables
    t_peak, i_peak, i_max, _ = speed_step(motor, dict(inv, coupling_feedforward=0.0))
    assert t_peak == pytest.approx(541.6, abs=0.1)
    assert i_peak == pytest.approx(278.8, abs=0.1)
    assert t_peak > 1.05 * inv["torque_limit"] and i_peak > 1.05 * i_max
