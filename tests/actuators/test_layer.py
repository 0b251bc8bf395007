"""The pneumatic layer coupled to MuJoCo, against closed forms and a second integrator."""

import math

import numpy as np
import pytest
from conftest import quiet_valve, slide_model
from scipy.integrate import solve_ivp

from pneumanip.actuators import _kernel as kernel
from pneumanip.actuators import orifice
from pneumanip.actuators.air import K_AIR, P_ATM, R_AIR, T_ROOM
from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.columns import Binding, pack
from pneumanip.actuators.cylinders import Cylinder, origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import origa_p210_friction
from pneumanip.actuators.tubes import Tube
from pneumanip.sim.simulation import Simulation


def volumes(drive, x):
    return drive.chamber_volumes(x)


def test_chamber_volumes_count_every_cylinder_and_the_lines_in_one_formula():
    """Two 32 mm cylinders with a 12 mm rod on 2 m and 1 m lines, by hand; the kernel's twin agrees."""
    c = Cylinder(bore_m=0.032, stroke_m=0.1, rod_m=0.012, dead_volume_a_m3=4e-6, dead_volume_b_m3=6e-6, count=2)
    drive = PneumaticDrive("x", "x", c, tube_a=Tube(length_m=2.0), tube_b=Tube(length_m=1.0))
    x = 0.03
    a_a, a_b = math.pi * 0.032**2 / 4, math.pi * (0.032**2 - 0.012**2) / 4
    line = math.pi * Tube().inner_diameter_m**2 / 4
    want_a = 2 * (4e-6 + a_a * x) + 2.0 * line
    want_b = 2 * (6e-6 + a_b * (0.1 - x)) + 1.0 * line
    np.testing.assert_allclose(drive.chamber_volumes(x), (want_a, want_b), rtol=1e-12)
    va, vb = kernel.chamber_volumes(pack(drive, Binding(dt=1e-3, gear=1.0, joint_mode=True)), x)
    np.testing.assert_allclose((va, vb), (want_a, want_b), rtol=1e-12)


def test_blocked_ports_oscillate_at_the_pneumatic_spring_frequency(x_drive):
    """omega = sqrt(k A^2 (p_A/V_A + p_B/V_B) / M), valve at null, no friction."""
    sim = Simulation(slide_model(x0=0.3), [x_drive])
    sim.qvel[0, 0] = 0.005  # 5 mm/s: a small oscillation (amplitude ~1 mm)
    n = 4000
    x = np.empty(n)
    for k in range(n):
        sim.step()
        x[k] = sim.qpos[0, 0]
    p = x_drive.initial_pressures()[0]
    va, vb = volumes(x_drive, 0.3)
    A = x_drive.cylinder.area_a
    omega = math.sqrt(K_AIR * A**2 * (p / va + p / vb) / 46.0)
    # period from interpolated upward zero crossings of x - mean
    y = x - x.mean()
    k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    t_cross = (k + y[k] / (y[k] - y[k + 1])) * sim.dt
    period = np.diff(t_cross).mean()
    assert period == pytest.approx(2 * math.pi / omega, rel=0.01)
    assert np.ptp(x) < 3e-3  # stayed a small oscillation


def test_blocked_ports_keep_pV_to_the_k_constant(x_drive):
    """Adiabatic, no flow: p V^k is constant while MuJoCo moves the piston."""
    sim = Simulation(slide_model(x0=0.5), [x_drive])
    sim.qvel[0, 0] = 0.3
    invariants, pa, x = [], [], []
    for _ in range(1500):
        sim.step()
        va, vb = volumes(x_drive, sim.layer.state("x_m")[0, 0])
        invariants.append((sim.layer.state("p_a_pa")[0, 0] * va**K_AIR, sim.layer.state("p_b_pa")[0, 0] * vb**K_AIR))
        pa.append(sim.layer.state("p_a_pa")[0, 0])
        x.append(sim.layer.state("x_m")[0, 0])
    inv = np.array(invariants)
    np.testing.assert_allclose(inv, np.broadcast_to(inv[0], inv.shape), rtol=1e-6)
    # the piston really moved (centimetres) and the pressure swung by more than a bar
    assert np.ptp(x) > 0.05 and np.ptp(pa) > 1e5


def _fixed_volume(p0, n_steps, *, thermo=0, n=1.2, supply=True, exhaust=False, V=1e-4, h=5e-4):
    """A chamber of fixed volume V through the layer's own substep, from p0 at room temperature."""
    C = 2.75e-8
    m = p0 * V / (R_AIR * T_ROOM)
    p, out = p0, [(p0, m)]
    for _ in range(n_steps):
        p, dm_s, dm_e = kernel.flow_substep(p, m, V, h, thermo, n, 0.0, T_ROOM, 7.01325e5, T_ROOM, C if supply else 0.0,
                                       P_ATM, T_ROOM, C if exhaust else 0.0, 0.3, 0.5, orifice.R_LAMINAR)
        m += dm_s + dm_e
        out.append((p, m))
    return np.array(out), V


def test_charging_obeys_the_energy_balance():
    """Adiabatic inflow at T_s into a fixed volume: dp = k R T_s dm / V, whatever the flow did."""
    pm, V = _fixed_volume(P_ATM, 400)
    p, m = pm.T
    assert p[-1] > 6e5  # it filled
    np.testing.assert_allclose(p - p[0], K_AIR * R_AIR * T_ROOM / V * (m - m[0]), rtol=1e-9)


def test_discharge_is_isentropic_for_the_gas_left_behind():
    """Outflow only: the air left in the chamber expands isentropically, T/T0 = (p/p0)^((k-1)/k)."""
    pm, V = _fixed_volume(6e5, 400, supply=False, exhaust=True)
    p, m = pm.T
    T = p * V / (m * R_AIR)
    assert p[-1] < 2e5  # it emptied
    np.testing.assert_allclose(T / T_ROOM, (p / p[0]) ** ((K_AIR - 1) / K_AIR), rtol=1e-4)


def test_polytropic_chamber_follows_its_law():
    """The polytropic model at fixed volume: p/p0 = (m/m0)^n while it fills."""
    pm, _ = _fixed_volume(P_ATM, 400, thermo=1, n=1.2)
    p, m = pm.T
    np.testing.assert_allclose(p / p[0], (m / m[0]) ** 1.2, rtol=5e-4)  # the scheme's error at h = 0.5 ms


def test_charging_a_fixed_volume_matches_solve_ivp():
    """A 0.1 l volume filled from atmosphere at 6 bar gauge through the valve's edge."""
    V, C, b, m = 1e-4, 2.75e-8, 0.3, 0.5
    ps, Ts = 7.01325e5, T_ROOM
    dt, n = 1e-3, 300

    def rhs(t, y):
        mass, p = y
        q = orifice.signed_mass_flow(ps, Ts, p, p * V / (mass * R_AIR), C, b, m, orifice.R_LAMINAR)
        return [q, K_AIR * R_AIR / V * q * Ts]

    p0 = P_ATM
    m0 = p0 * V / (R_AIR * Ts)
    sol = solve_ivp(rhs, (0, n * dt), [m0, p0], method="Radau", rtol=1e-10, atol=[1e-16, 1e-6],
                    t_eval=np.arange(1, n + 1) * dt)
    p, mass = p0, m0
    ours = []
    for _ in range(n):
        for _ in range(2):  # the layer's default two substeps
            p, dm_s, dm_e = kernel.flow_substep(p, mass, V, dt / 2, 0, 1.2, 0.0, Ts, ps, Ts, C, P_ATM, Ts, 0.0,
                                           b, m, orifice.R_LAMINAR)
            mass += dm_s + dm_e
        ours.append(p)
    assert sol.y[1, -1] > 6.9e5  # it did fill
    np.testing.assert_allclose(ours, sol.y[1], atol=100.0)  # 0.1 kPa


def _oracle_move(drive, x0, s_ref, t_end):
    """The same axis written out by hand and integrated by solve_ivp (Radau, rtol 1e-10)."""
    c, f, v = drive.cylinder, drive.friction, drive.valve
    A, M = c.area_a, 46.0
    ps, Ts, Te = drive.supply_pa, drive.supply_temperature_k, drive.thermo.wall_temperature_k
    tau, td = v.spool_time_constant_s, drive.tube_a.delay_s
    cvalve = v.conductance
    kw = dict(b=v.critical_ratio, m=v.subsonic_index)

    def spool(t):
        return 0.0 if t < td else s_ref * (1 - math.exp(-(t - td) / tau))

    def chambers(t, x, vel, ma, mb, pa, pb):
        s = spool(t)
        va, vb = volumes(drive, x)
        if s > 0:
            cpa = orifice.series_conductance(cvalve * s, drive.tube_a.conductance)
            cbe = orifice.series_conductance(cvalve * s, drive.tube_b.conductance)
        else:
            cpa = cbe = 0.0
        ta, tb = pa * va / (ma * R_AIR), pb * vb / (mb * R_AIR)
        qa = orifice.signed_mass_flow(ps, Ts, pa, ta, cpa, kw["b"], kw["m"], orifice.R_LAMINAR) if cpa else 0.0
        qb = -orifice.signed_mass_flow(pb, tb, P_ATM, Te, cbe, kw["b"], kw["m"], orifice.R_LAMINAR) if cbe else 0.0
        dpa = K_AIR * R_AIR / va * qa * (Ts if qa >= 0 else ta) - K_AIR * pa * A * vel / va
        dpb = K_AIR * R_AIR / vb * qb * (Te if qb >= 0 else tb) + K_AIR * pb * A * vel / vb
        return qa, qb, dpa, dpb

    def stuck(t, y):
        x, ma, mb, pa, pb = y
        qa, qb, dpa, dpb = chambers(t, x, 0.0, ma, mb, pa, pb)
        return [0.0, qa, qb, dpa, dpb]

    def breakaway(t, y):
        return A * (y[3] - y[4]) - f.static_n

    breakaway.terminal = True

    def sliding(t, y):
        x, vel, ma, mb, pa, pb = y
        qa, qb, dpa, dpb = chambers(t, x, vel, ma, mb, pa, pb)
        env = f.coulomb_n + (f.static_n - f.coulomb_n) * math.exp(-((vel / f.stribeck_velocity_m_s) ** 2))
        # moving forward throughout (checked below): friction is -env(v), no sign switch
        # for the implicit solver to chatter on at v = 0
        acc = (A * (pa - pb) - f.viscous_n_s_m * vel - env) / M
        return [vel, acc, qa, qb, dpa, dpb]

    p0a, p0b = drive.initial_pressures()
    va, vb = volumes(drive, x0)
    y0 = [x0, p0a * va / (R_AIR * Ts), p0b * vb / (R_AIR * Ts), p0a, p0b]
    tight = dict(method="Radau", rtol=1e-10, atol=1e-12, dense_output=True)
    first = solve_ivp(stuck, (0, t_end), y0, events=breakaway, **tight)
    t1 = first.t_events[0][0]
    y1 = first.y_events[0][0]
    second = solve_ivp(sliding, (t1, t_end), [y1[0], 0.0, *y1[1:]], **tight)
    assert np.all(second.y[1] >= 0)  # never stuck again: the two phases suffice

    def state(t):
        t = np.atleast_1d(t)
        out = np.empty((t.size, 3))
        for i, ti in enumerate(t):
            if ti < t1:
                y = first.sol(ti)
                out[i] = y[0], y[3], y[4]
            else:
                y = second.sol(ti)
                out[i] = y[0], y[4], y[5]
        return out

    return state, t1


@pytest.mark.parametrize("dt, tol_mm", [(1e-4, 0.02), (1e-3, 0.05)])
def test_open_loop_move_matches_solve_ivp(dt, tol_mm):
    """46 kg on the 1200 mm rodless cylinder, with Stribeck friction, 2 s open loop.

    At 0.1 ms the layer stays within one encoder count (0.02 mm) and 1 kPa of
    the oracle; at the scenes' 1 ms, within 0.05 mm and 2.5 kPa (measured: 0.0004 mm, 1.1 Pa; 0.035 mm and
    79 Pa before the step was made second order, tests/actuators/test_step_accuracy.py).
    """
    friction = origa_p210_friction(run_scale_sigma=0.0, map_amplitude=0.0)
    drive = PneumaticDrive("x", "x", origa_p210(), valve=quiet_valve(), friction=friction,
                           thermo=Thermodynamics(model="adiabatic"))  # the reference's energy balance
    code = drive.valve.code(490.0)  # inside the linear A zone
    s_ref = float(drive.valve.opening(drive.valve.current_of_code(code)))
    x0, t_end = 0.2, 2.0
    sim = Simulation(slide_model(dt=dt, x0=x0), [drive], nsubstep=2)
    sim.layer.cmd[0, 0] = code
    n = int(round(t_end / dt))
    ts, xs, pa, pb = [], [], [], []
    for _ in range(n):
        sim.step()
        ts.append(sim.time - dt)  # the layer's state is that of the step's start
        xs.append(sim.layer.state("x_m")[0, 0])
        pa.append(sim.layer.state("p_a_pa")[0, 0])
        pb.append(sim.layer.state("p_b_pa")[0, 0])
    oracle, t_break = _oracle_move(drive, x0, s_ref, t_end)
    ref = oracle(np.array(ts))
    assert ref[-1, 0] - x0 > 0.2 and ref[-1, 0] < 1.15  # a real move, clear of the end stop
    err_x = np.max(np.abs(np.array(xs) - ref[:, 0]))
    err_p = max(np.max(np.abs(np.array(pa) - ref[:, 1])), np.max(np.abs(np.array(pb) - ref[:, 2])))
    assert err_x < tol_mm * 1e-3, f"position error {err_x * 1e3:.4f} mm"
    assert err_p < tol_mm / 0.02 * 1e3, f"pressure error {err_p:.1f} Pa"


def test_the_compiled_chamber_volumes_are_the_drives_own():
    """``flow_inverse.piston_volumes`` (what the compiled controllers use) against
    ``PneumaticDrive.chamber_volumes``, the package's rule: the same bits, rod and rodless."""
    from pneumanip.actuators.cylinders import Cylinder
    from pneumanip.actuators.drive import PneumaticDrive
    from pneumanip.actuators.flow_inverse import piston_volumes

    for cyl in (Cylinder(bore_m=0.025, stroke_m=1.2), Cylinder(bore_m=0.032, stroke_m=0.3, rod_m=0.012, count=2)):
        d = PneumaticDrive("x", "x", cyl)
        va0, vb0 = d.dead_volumes()
        for x in np.linspace(0.0, cyl.stroke_m, 7):
            got = piston_volumes(va0, vb0, cyl.area_a * cyl.count, cyl.area_b * cyl.count, cyl.stroke_m, x)
            assert got == d.chamber_volumes(x)


@pytest.mark.parametrize("pa, pb", [(8.2e5, 3.0e5), (4.0e5, 0.8e5), (7.5e5, 0.9e5)])
def test_the_flow_law_past_supply_or_exhaust_flows_back_as_the_kernels_signed_edge(pa, pb):
    """A chamber above the supply (or below the exhaust) sends air back through its open edge: the controllers'
    flow law (``flow_inverse._flows``) against the signed ISO 6358 edge (``orifice.signed_mass_flow``) summed by
    hand over the four edges, each in series with its line."""
    from pneumanip.actuators import flow_inverse as fi
    from pneumanip.actuators.orifice import signed_mass_flow
    from pneumanip.scenes.gantry import gantry_drives

    drive = gantry_drives()["x"]
    P = fi.plant_row(drive)
    ps, pe, T = P[fi.P_S], P[fi.P_E], P[fi.T_S]
    b, m, rl = P[fi.B_ISO], P[fi.M_ISO], P[fi.R_LAM]

    def edge(c, inv2):
        return c / math.sqrt(1.0 + inv2 * c * c)

    for s in (1.0, 0.4, -0.6):
        up, dn = max(s, 0.0), max(-s, 0.0)
        cm, cl = P[fi.C_MAX], P[fi.C_LEAK]
        qa = (signed_mass_flow(ps, T, pa, T, edge(cm * up + cl, P[fi.INV2_A]), b, m, rl)
              - signed_mass_flow(pa, T, pe, T, edge(cm * dn + cl, P[fi.INV2_A]), b, m, rl))
        qb = (signed_mass_flow(ps, T, pb, T, edge(cm * dn + cl, P[fi.INV2_B]), b, m, rl)
              - signed_mass_flow(pb, T, pe, T, edge(cm * up + cl, P[fi.INV2_B]), b, m, rl))
        got = fi._flows.py_func(s, pa, pb, P)
        assert got == pytest.approx((qa, qb), rel=1e-12, abs=1e-15), s
