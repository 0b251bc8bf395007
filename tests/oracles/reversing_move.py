"""The reversing open-loop move of the gantry's X drive, run by the simulator and by an oracle.

The reversing move (46 kg on the Origa P210, the default valve with its dither, hysteresis and
leakage, the default 1 m lines and heat-exchanging chambers, nominal friction): full towards A for
0.3 s, closed, half towards B (700 mA) for 0.4 s, closed, 2 s in all, from x = 0.6 m, sampled on a
1 ms grid. :func:`simulate` runs it through :class:`~pneumanip.sim.simulation.Simulation`; :func:`oracle` is the
same axis written out by hand and integrated by solve_ivp, the oracle of tests/actuators/test_step_accuracy.py
and benchmarks/step_accuracy.py: the same equations as the layer's (valve edges with leakage in
series with the lines, each port seeing the spool through its line's delay, chambers with heat
exchange to the wall, Stribeck dry friction and viscous friction), but none of the layer's numerics: the chambers are an ODE in ``(m, p)``, the dry friction a hybrid
system (sliding either way, or stuck) whose switches are located as solve_ivp events, the valve's
current the DAC's plus the continuous dither, its hysteresis play followed in closed form between
the dither's extremes, and the spool's lag integrated on its own (DOP853, rtol 1e-12) so that each
port can see it a line delay late.
"""

import math

import numpy as np
from conftest import slide_model
from scipy.integrate import solve_ivp

from pneumanip.actuators import _kernel as kernel
from pneumanip.actuators import orifice
from pneumanip.actuators.air import K_AIR, P_ATM, R_AIR
from pneumanip.actuators.cylinders import origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import origa_p210_friction
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.sim.simulation import Simulation

GRID_S = 1e-3
"""The move is sampled at the multiples of 1 ms, which every step it is run at divides."""
PHASES = ((0.3, 0.0), (0.5, None), (0.9, 700.0), (2.0, None))
"""(end time s, current mA; None for the valve's null): full A, closed, half B, closed."""
X0, MASS = 0.6, 46.0


def reversing_drive(dry_friction: bool = True, **changes) -> PneumaticDrive:
    """The X drive of the move: default valve, lines and chambers; nominal friction (no per-run draw),
    or only its viscous part."""
    kw = {} if dry_friction else {"static_n": 0.0, "coulomb_n": 0.0}
    friction = origa_p210_friction(run_scale_sigma=0.0, map_amplitude=0.0, **kw)
    return PneumaticDrive("x", "x", origa_p210(), valve=ProportionalValve(), friction=friction).replace(**changes)


def simulate(dt: float, drive: PneumaticDrive, *, scheme: int = kernel.SCHEME_ALL, phases=PHASES,
             x0: float = X0) -> np.ndarray:
    """``(n, 4)``: time, piston position (m), p_A, p_B (Pa) on the 1 ms grid, by the simulator at step ``dt``
    with the layer's ``scheme``."""
    sim = Simulation(slide_model(dt=dt, x0=x0, mass=MASS), [drive])
    sim.layer.scheme = scheme
    v = drive.valve
    per = int(round(GRID_S / dt))
    assert abs(per * dt - GRID_S) < 1e-12 * GRID_S, "the step must divide 1 ms"
    out = []
    k = 0  # grid index
    for t_end, current in phases:
        code = v.code(v.null_ma if current is None else current)
        while k * GRID_S < t_end - 0.5 * GRID_S:
            sim.layer.cmd[0, 0] = code
            sim.step()  # the layer's chambers and position are now those of this step's start, k * 1 ms
            st = sim.layer
            out.append((k * GRID_S, st.state("x_m")[0, 0], st.state("p_a_pa")[0, 0], st.state("p_b_pa")[0, 0]))
            sim.step(per - 1)
            k += 1
    return np.array(out)


def oracle(drive: PneumaticDrive, phases=PHASES, x0: float = X0, rtol: float = 1e-10) -> np.ndarray:
    """The solve_ivp oracle of the move on the same grid, ``(n, 4)`` as :func:`simulate`."""
    t = np.arange(int(round(phases[-1][0] / GRID_S))) * GRID_S
    return np.column_stack([t, solve_move(drive, MASS, x0, phases, t, rtol)])


def errors(run: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Largest position error (mm) and pressure error of either chamber (kPa) of ``run`` against ``ref``."""
    ex = np.max(np.abs(run[:, 1] - ref[:, 1])) * 1e3
    ep = np.max(np.abs(run[:, 2:] - ref[:, 2:])) * 1e-3
    return float(ex), float(ep)



def next_play_event(P, half, c, a, w, t):
    """The first time after ``t`` the current ``c + a sin(w t)`` reaches a held play ``P``'s edge, ``P + half``
    (rising, +1) or ``P - half`` (falling, -1): ``(time, direction)``, or None if it never does."""
    best = None
    for target, m in ((P + half, 1), (P - half, -1)):
        z = (target - c) / a if a > 0 else 2.0
        if abs(z) >= 1.0:
            continue
        base = math.asin(z)  # i = target at w t = base + 2 pi k (rising) or pi - base + 2 pi k (falling)
        phase = base if m == 1 else math.pi - base
        k = math.ceil((w * t - phase) / (2 * math.pi) - 1e-12)
        tt = (phase + 2 * math.pi * k) / w
        if tt <= t + 1e-15:
            tt += 2 * math.pi / w
        if best is None or tt < best[0]:
            best = (tt, m)
    return best

def play_of_time(drive: PneumaticDrive, phases):
    """The hysteresis play's output ``P(t)`` (mA) under the DAC current of each phase plus the dither,
    and its pieces ``(t_from, mode, value)``: ``(P, pieces)``. The play follows ``i -/+ h/2`` while the current pushes it and
    holds otherwise; with ``i = c + a sin(w t)`` that is closed-form between the dither's extremes."""
    v = drive.valve
    half, a, w = 0.5 * v.hysteresis_ma, v.dither_amplitude_ma, 2.0 * math.pi * v.dither_hz
    pieces = []  # (t_from, mode, value): mode 0 holds value, +1 follows i - h/2, -1 follows i + h/2
    P = v.null_ma
    t0 = 0.0
    for t1, cur in phases:
        c = float(v.current_of_code(v.code(v.null_ma if cur is None else cur)))

        def i(t, c=c):
            return c + a * math.sin(w * t)

        t = t0
        rising = a > 0 and math.cos(w * t) > 0.0
        mode = 0
        if i(t) > P + half:  # the new current takes the play along at once, and on while it climbs
            P = i(t) - half
            mode = 1 if rising else 0
        elif i(t) < P - half:
            P = i(t) + half
            mode = -1 if (a > 0 and not rising) else 0
        while t < t1:
            pieces.append((t, mode, P))
            if mode != 0:  # follow to the dither's next extreme (i' = 0), then hold
                k = math.floor(w * t / math.pi - 0.5) + 1  # next w t = pi/2 + k pi
                t_next = (math.pi / 2 + k * math.pi) / w
                if t_next <= t + 1e-15:
                    t_next += math.pi / w
                if t_next >= t1:
                    P = i(t1) - mode * half  # where the next phase finds the play
                    break
                t, P, mode = t_next, i(t_next) - mode * half, 0
                continue
            best = next_play_event(P, half, c, a, w, t)  # hold until the current climbs to P + h/2 or falls to P - h/2
            if best is None or best[0] >= t1:
                break
            t, mode = best
        t0 = t1
    starts = np.array([q[0] for q in pieces])

    def play(t):
        k = max(int(np.searchsorted(starts, t, side="right")) - 1, 0)
        t_from, mode, value = pieces[k]
        if mode == 0:
            return value
        # a following piece: i(t) minus or plus the half width, with the phase's own current
        return value + (a * math.sin(w * t) - a * math.sin(w * t_from))

    return play, pieces


def spool_of_time(drive: PneumaticDrive, phases, t_end: float):
    """The spool opening ``s(t)``: the first-order lag under ``zone(P(t))`` from closed at t = 0, in closed
    form (a constant or a sinusoidal goal inside one zone), else by DOP853 (rtol 1e-12)."""
    v = drive.valve
    play, pieces = play_of_time(drive, phases)
    tau = v.spool_time_constant_s
    a, w = v.dither_amplitude_ma, 2.0 * math.pi * v.dither_hz
    edges = v.zones_ma
    segs = []
    s = 0.0
    for k, (t, mode, value) in enumerate(pieces):
        tb = pieces[k + 1][0] if k + 1 < len(pieces) else t_end
        if tb <= t:
            continue
        p_end = value + a * (math.sin(w * tb) - math.sin(w * t)) if mode else value
        lo, hi = min(value, p_end), max(value, p_end)
        if any(lo < z < hi for z in edges):  # the goal bends inside the piece: integrate it
            sol = solve_ivp(lambda tt, y: [(float(v.opening(play(tt))) - y[0]) / tau], (t, tb), [s],
                            method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
            segs.append((t, ("ode", sol.sol)))
            s = float(sol.y[0, -1])
            continue
        # goal = alpha + beta sin(w t) inside one zone: tau s' + s = goal in closed form
        slope = 0.0 if hi == lo else (float(v.opening(hi)) - float(v.opening(lo))) / (hi - lo)
        beta = slope * a if mode else 0.0
        alpha = float(v.opening(value)) - beta * math.sin(w * t)
        wt = w * tau

        def particular(tt, alpha=alpha, beta=beta, wt=wt):
            return alpha + beta * (math.sin(w * tt) - wt * math.cos(w * tt)) / (1.0 + wt * wt)

        c0 = s - particular(t)
        segs.append((t, ("closed", particular, c0)))
        s = particular(tb) + c0 * math.exp(-(tb - t) / tau)
    starts = np.array([q for q, _ in segs])

    def spool(tt):
        if tt <= 0.0:
            return 0.0
        k = max(int(np.searchsorted(starts, tt, side="right")) - 1, 0)
        t0, seg = segs[k]
        if seg[0] == "ode":
            return float(seg[1](tt)[0])
        return seg[1](tt) + seg[2] * math.exp(-(tt - t0) / tau)

    return spool


def solve_move(drive: PneumaticDrive, mass_kg: float, x0: float, phases, t_eval, rtol: float = 1e-10):
    """``(len(t_eval), 3)`` array: piston position, p_A, p_B of the move; ``phases`` as (end s, current mA or None).

    Radau at ``rtol``; the spool's and the lines' kinks and the friction's switches are segment
    boundaries, so the integrator never steps across one.
    """
    c, f, v, th = drive.cylinder, drive.friction, drive.valve, drive.thermo
    assert c.count == 1
    A_a, A_b, stroke = c.area_a, c.area_b, c.stroke_m
    ps, Ts, pe = drive.supply_pa, drive.supply_temperature_k, drive.exhaust_pa
    Tw = Te = th.wall_temperature_k  # air drawn in from the exhaust comes at the wall's (room) temperature
    cmax, cleak = v.conductance, v.leak_conductance
    ta_line, tb_line = drive.tube_a.conductance, drive.tube_b.conductance
    td = (drive.tube_a.delay_s, drive.tube_b.delay_s)
    kw = (v.critical_ratio, v.subsonic_index, v.laminar_ratio)
    h_conv = th.convective_coefficient
    wall_a, wall_b = drive.fixed_wall_areas()
    perim = math.pi * c.bore_m
    fixed_ha = th.wall_heat_w_k
    ends = [e for e, _ in phases]
    spool = spool_of_time(drive, phases, ends[-1])

    def series(cv, line):
        return cv if math.isinf(line) else 1.0 / math.sqrt(1.0 / cv**2 + 1.0 / line**2)

    def edge(p_up, T_up, p_dn, T_dn, C):
        """Mass flow from the first side to the second and the upstream temperature."""
        q = float(orifice.signed_mass_flow(p_up, T_up, p_dn, T_dn, C, *kw))
        return q, (T_up if q >= 0.0 else T_dn)

    def chamber(p, m, V, dV, hA, s_open_in, s_open_out, line):
        """dm/dt, dp/dt of one chamber: supply edge opened by s_open_in, exhaust edge by s_open_out."""
        T = p * V / (m * R_AIR)
        q_in, T_in = edge(ps, Ts, p, T, series(cmax * s_open_in + cleak, line))
        q_out, T_out = edge(p, T, pe, Te, series(cmax * s_open_out + cleak, line))
        hA_tot = fixed_ha + h_conv * hA
        dp = (K_AIR * R_AIR / V * (q_in * T_in - q_out * T_out) - K_AIR * p * dV / V
              + (K_AIR - 1.0) / V * hA_tot * (Tw - T))
        return q_in - q_out, dp

    def pneumatics(t, x, vel, ma, pa, mb, pb):
        sa, sb = spool(t - td[0]), spool(t - td[1])
        va, vb = drive.chamber_volumes(x)
        dma, dpa = chamber(pa, ma, va, A_a * vel, wall_a + perim * x, max(sa, 0.0), max(-sa, 0.0), ta_line)
        dmb, dpb = chamber(pb, mb, vb, -A_b * vel, wall_b + perim * (stroke - x), max(-sb, 0.0), max(sb, 0.0),
                           tb_line)
        force = A_a * (pa - P_ATM) - A_b * (pb - P_ATM)
        return dma, dpa, dmb, dpb, force

    def envelope(vel):
        return f.coulomb_n + (f.static_n - f.coulomb_n) * math.exp(-((vel / f.stribeck_velocity_m_s) ** 2))

    def sliding(direction):
        def rhs(t, y):
            x, vel, ma, pa, mb, pb = y
            dma, dpa, dmb, dpb, force = pneumatics(t, x, vel, ma, pa, mb, pb)
            acc = (force - f.viscous_n_s_m * vel - direction * envelope(vel)) / mass_kg
            return [vel, acc, dma, dpa, dmb, dpb]

        def stops(t, y):
            return y[1]

        stops.terminal = True
        stops.direction = -direction
        return rhs, stops

    def stuck_rhs(t, y):
        x, _, ma, pa, mb, pb = y
        dma, dpa, dmb, dpb, _ = pneumatics(t, x, 0.0, ma, pa, mb, pb)
        return [0.0, 0.0, dma, dpa, dmb, dpb]

    def breaks_away(t, y):
        *_, force = pneumatics(t, y[0], 0.0, y[2], y[3], y[4], y[5])
        return abs(force) - f.static_n

    breaks_away.terminal = True
    breaks_away.direction = 1

    def net_force(t, y):
        return pneumatics(t, y[0], 0.0, y[2], y[3], y[4], y[5])[4]

    p0a, p0b = drive.initial_pressures()
    va, vb = drive.chamber_volumes(x0)
    y = np.array([x0, 0.0, p0a * va / (R_AIR * Ts), p0a, p0b * vb / (R_AIR * Ts), p0b])
    t_end = ends[-1]
    kinks = sorted({t for t in ends[:-1]} | {t + d for t in ends[:-1] for d in td if t + d < t_end} | {d for d in td})
    kinks = [k for k in kinks if 0.0 < k < t_end] + [t_end]
    t_eval = np.asarray(t_eval, dtype=float)
    out = np.full((t_eval.size, 3), np.nan)
    tight = dict(method="Radau", rtol=rtol, atol=1e-12, dense_output=True)
    mode = 0 if f.static_n > 0 else 1  # stuck, or sliding: direction +1 / -1 (no dry friction: free)
    t = 0.0
    while t < t_end - 1e-15:
        t_stop = next(k for k in kinks if k > t + 1e-15)
        if mode == 0:
            if abs(net_force(t, y)) > f.static_n:
                mode = 1 if net_force(t, y) > 0 else -1
                continue
            sol = solve_ivp(stuck_rhs, (t, t_stop), y, events=breaks_away, **tight)
        else:
            rhs, stops = sliding(mode)
            sol = solve_ivp(rhs, (t, t_stop), y, events=stops if f.static_n > 0 or f.coulomb_n > 0 else None,
                            **tight)
        assert sol.success, sol.message
        sel = (t_eval >= t) & (t_eval <= sol.t[-1])
        out[sel] = sol.sol(t_eval[sel])[[0, 3, 5]].T
        t, y = sol.t[-1], sol.y[:, -1].copy()
        if sol.status == 1:  # an event: the friction switches
            if mode == 0:
                mode = 1 if net_force(t, y) > 0 else -1
            else:
                y[1] = 0.0
                force = net_force(t, y)
                mode = 0 if abs(force) <= f.static_n else (1 if force > 0 else -1)
    assert not np.isnan(out).any()
    return out
