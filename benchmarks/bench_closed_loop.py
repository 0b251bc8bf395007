"""The gantry X axis' 125 mm servo move in closed loop: pneumanip against solve_ivp restarted every period.

A researcher's comparison: the scene's own move (46 kg, 100 -> 225 mm, 2 s) under the ``servo``
controller at 1 kHz with the valve's 50 Hz dither, pressure-sensor noise and the seeded friction
draw of seed 0, once through ``episode.run`` (MuJoCo's 1 ms step, the scene's default) and once as
a hand-written plant integrated by ``scipy.integrate.solve_ivp``, restarted at every 1 ms control
period under the command the controller computed from the encoder-quantised position.

The hand-written plant is tests/oracles/reversing_move.py's oracle of the same drive (chambers with heat
exchange, ISO 6358 valve edges with leakage in series with the lines, each port seeing the spool a
line delay late, Stribeck dry friction as a hybrid system with solve_ivp events, the continuous
dither through the play), taken period by period: the play and the spool's lag in closed form
(split where the play crosses a zone edge), checked at start-up against the tests' own
``spool_of_time`` on their reversing move; the friction carries the run's drawn scale and map along
the stroke as the layer does. The controller is the servo's own compiled update, called on a
stand-in for its IO (the same encoder, pressure ADC and noise sequence).

The reference is that solve_ivp at Radau rtol 1e-10, checked against pneumanip at a 10 us step.
Each method runs at the coarsest setting whose positions at the control instants stay within
0.15 mm of the reference over the move: pneumanip at 1 ms (or the coarsest step that passes),
solve_ivp with each of RK45, LSODA and Radau at the loosest rtol from 1e-2 down that passes (atol
the rtol times each state's scale). Prints wall times (best of ``--repeat``, after a warm-up that
compiles numba; pneumanip's is ``RunResult.wall_s``, the loop without building the model), errors,
the speed ratio solve_ivp / pneumanip, and one JSON object.

What the errors mean (measured, seed 0): the loop is closed through a 20 um encoder, and a reading
one count off shifts the 40 Hz velocity estimate by 20 um / 1 ms, about 57 mA of valve demand for a
period. So two integrations that differ by nanometres keep agreeing only until one of them sees a
count flip a period earlier. A flip before the servo's braking, which reverses the valve fully from
0.24 to 0.34 s, is carried through it open loop: the two runs part by up to 0.12 mm at 0.36-0.42 s,
then the loop pulls both to the target. pneumanip's runs started 0.05-5 um apart along X part by
0.015-0.112 mm; pneumanip at 10 us (the same equations: within 1 um of the reference until 0.25 s)
by 0.050 mm, at 0.1-1 ms by 0.057-0.116 mm; Radau at rtol 1e-6 to 1e-9 (runs of ``reference_run``
beside this script's) by at most 0.015 mm from 1e-10, RK45 at 1e-2 by 0.029 mm. Every method lands
in that band, so 0.15 mm (7.5 counts) separates only what leaves it (LSODA above rtol 1e-6: 0.154 mm
at 1e-5, 0.36-0.64 mm at 1e-4 to 1e-2); the "1 um until" column says how long each follows the
reference before a flip. The final positions differ by a few um: each run stops, held by the seals,
somewhere inside the hold band. Loosening RK45 and Radau past 1e-2 changes nothing (RK45 at 1e-2 to
1e-5, Radau at 1e-2 and 1e-3: the same errors): RK45 takes one step per piece between restarts, so
its cost is the restart, about 0.8 ms per solve_ivp call and two calls per period (the delayed
spool's kink splits each), not the tolerance.

Run: ``.venv/bin/python benchmarks/bench_closed_loop.py [--repeat 3] [--json out.json]``
(about 100 s on the shared 2-core machine, 23-28 s of it the rtol 1e-10 reference).
"""

import argparse
import bisect
import math
import os
import sys
import time
import types

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

from _made import write_results  # benchmarks/_made.py: how the results were made
from oracles import reversing_move as RM  # noqa: E402

from pneumanip.actuators import orifice  # noqa: E402
from pneumanip.actuators.air import K_AIR, P_ATM, R_AIR  # noqa: E402
from pneumanip.actuators.friction import NMAP  # noqa: E402
from pneumanip.controllers.base import AxisIO  # noqa: E402
from pneumanip.controllers.servo import Servo  # noqa: E402
from pneumanip.episode.loop import run, start_episode  # noqa: E402
from pneumanip.scenes import get_scene  # noqa: E402

TOL_M = 0.15e-3
"""Equal accuracy: positions at the control instants within 0.15 mm of the reference, above the 0.12 mm two exact
integrations part by after an encoder count read a period apart (module docstring)."""
PERIOD_S = 1e-3
SEED = 0


# ---------------------------------------------------------------- the valve, one control period at a time

class Valve:
    """The tests' proportional valve (tests/oracles/reversing_move.py: ``play_of_time``, ``spool_of_time``), advanced
    one control period at a time: DAC current plus the continuous dither, the play in closed form between
    the dither's extremes, the spool's first-order lag in closed form on every piece inside one zone."""

    def __init__(self, valve):
        self.v = valve
        self.half = 0.5 * valve.hysteresis_ma
        self.a = valve.dither_amplitude_ma
        self.w = 2.0 * math.pi * valve.dither_hz
        self.tau = valve.spool_time_constant_s
        self.edges = valve.zones_ma
        self.P = valve.null_ma  # the play's output, mA (the layer's reset)
        self.s = 0.0  # the spool, closed
        self.starts = []  # each segment's start time
        self.segs = []  # (t0, alpha, beta, c0): s(t) = alpha + beta (sin w t - w tau cos w t)/(1 + (w tau)^2) + c0 e^..

    def _opening(self, i):
        return float(self.v.opening(i))

    def period(self, code: float, t0: float, t1: float) -> None:
        """The valve over ``[t0, t1)`` under DAC ``code``: appends the spool's segments."""
        a, w, half = self.a, self.w, self.half
        c = float(self.v.current_of_code(code))

        def i(t):
            return c + a * math.sin(w * t)

        P, t = self.P, t0
        it = i(t)
        slope = a * math.cos(w * t)  # at a dither extreme (a period boundary every 10 ms) neither way
        rising, falling = slope > 1e-9, slope < -1e-9
        mode = 0  # 0 holds P, +1 follows i - h/2, -1 follows i + h/2
        tol = 1e-9  # mA: a play that followed the current up to the period's end still follows it
        if it >= P + half - tol:
            P, mode = max(P, it - half), (1 if rising else 0)
        elif it <= P - half + tol:
            P, mode = min(P, it + half), (-1 if falling else 0)
        pieces = []
        while True:
            if mode != 0:  # follow to the dither's next extreme, then hold
                k = math.floor(w * t / math.pi - 0.5) + 1
                t_next = (math.pi / 2 + k * math.pi) / w
                if t_next <= t + 1e-15:
                    t_next += math.pi / w
                te = min(t_next, t1)
                pieces.append((t, te, mode, P))
                P = i(te) - mode * half
                if t_next >= t1:
                    break
                t, mode = t_next, 0
                continue
            best = RM.next_play_event(P, half, c, a, w, t)  # hold until the current reaches P + h/2 or P - h/2
            te = t1 if best is None else min(best[0], t1)
            pieces.append((t, te, 0, P))
            if best is None or best[0] >= t1:
                break
            t, mode = best
        self.P = P
        for ta, tb, m, value in pieces:
            if tb <= ta:
                continue
            if m == 0:
                self._segment(ta, tb, self._opening(value), 0.0)
                continue
            # following: P(t) = value + a (sin w t - sin w ta), monotone over the piece; split at zone edges
            s0 = math.sin(w * ta)

            def play(t, value=value, s0=s0):
                return value + a * (math.sin(w * t) - s0)

            p_end = play(tb)
            lo, hi = min(value, p_end), max(value, p_end)
            cuts = sorted(brentq(lambda t, z=z: play(t) - z, ta, tb, xtol=1e-15) for z in self.edges if lo < z < hi)
            for u, ub in zip([ta, *cuts], [*cuts, tb], strict=True):
                pu, pv = play(u), play(ub)
                if pv == pu:
                    slope = 0.0
                else:
                    pm = 0.5 * (pu + pv)  # the zone the sub-piece lies in
                    h = 1e-6
                    slope = (self._opening(pm + h) - self._opening(pm - h)) / (2 * h)
                beta = slope * a
                alpha = self._opening(pu) - beta * math.sin(w * u)
                self._segment(u, ub, alpha, beta)

    def _segment(self, ta, tb, alpha, beta):
        """tau s' + s = alpha + beta sin(w t) over ``[ta, tb)`` from the spool at ``ta``."""
        wt = self.w * self.tau
        part = alpha + beta * (math.sin(self.w * ta) - wt * math.cos(self.w * ta)) / (1.0 + wt * wt)
        c0 = self.s - part
        self.starts.append(ta)
        self.segs.append((ta, alpha, beta, c0))
        self.s = self._eval(self.segs[-1], tb)

    def _eval(self, seg, t):
        ta, alpha, beta, c0 = seg
        wt = self.w * self.tau
        part = alpha + beta * (math.sin(self.w * t) - wt * math.cos(self.w * t)) / (1.0 + wt * wt)
        return part + c0 * math.exp(-(t - ta) / self.tau)

    def spool(self, t: float) -> float:
        """The spool opening at ``t`` (closed before 0); ``t`` within the periods advanced so far."""
        if t <= 0.0:
            return 0.0
        k = bisect.bisect_right(self.starts, t) - 1
        return self._eval(self.segs[k], t)


def check_valve_against_the_tests() -> float:
    """Largest difference of :class:`Valve`, fed 1 ms periods, from the tests' ``spool_of_time`` on their
    reversing move (full A, closed, half B, closed; 2 s): the same valve model, period by period."""
    drive = RM.reversing_drive()
    v = drive.valve
    ref = RM.spool_of_time(drive, RM.PHASES, RM.PHASES[-1][0])
    mine = Valve(v)
    k = 0
    for t_end, cur in RM.PHASES:
        code = float(v.code(v.null_ma if cur is None else cur))
        while (k + 0.5) * PERIOD_S < t_end:
            mine.period(code, k * PERIOD_S, (k + 1) * PERIOD_S)
            k += 1
    ts = np.linspace(1e-5, RM.PHASES[-1][0] - 1e-5, 20011)
    return max(abs(mine.spool(t) - ref(t)) for t in ts)


# ---------------------------------------------------------------- the plant, hand-written

class Plant:
    """tests/oracles/reversing_move.py's ``solve_move`` equations of the X axis, restartable at every period.

    State ``y = (x, v, m_A, p_A, m_B, p_B)``; the dry friction is a hybrid system (stuck, or sliding
    either way) switched by solve_ivp events; its envelope carries the run's scale and its map along
    the stroke (linear between ``NMAP`` knots), as the layer applies them.
    """

    def __init__(self, drive, mass_kg, fscale, fmap, x0):
        c, f, v, th = drive.cylinder, drive.friction, drive.valve, drive.thermo
        assert c.count == 1
        self.drive, self.mass = drive, mass_kg
        self.valve = Valve(v)
        self.A_a, self.A_b, self.stroke = c.area_a, c.area_b, c.stroke_m
        self.va0, self.vb0 = drive.dead_volumes()
        self.ps, self.Ts, self.pe = drive.supply_pa, drive.supply_temperature_k, drive.exhaust_pa
        self.Tw = th.wall_temperature_k
        self.cmax, self.cleak = v.conductance, v.leak_conductance
        self.inv_line = tuple(0.0 if math.isinf(t.conductance) else 1.0 / t.conductance**2
                              for t in (drive.tube_a, drive.tube_b))
        self.td = (drive.tube_a.delay_s, drive.tube_b.delay_s)
        self.kw = (v.critical_ratio, v.subsonic_index, v.laminar_ratio)
        self.h_conv, self.fixed_ha = th.convective_coefficient, th.wall_heat_w_k
        self.wall_a, self.wall_b = drive.fixed_wall_areas()
        self.perim = math.pi * c.bore_m
        self.fs, self.fc, self.vs, self.B = f.static_n, f.coulomb_n, f.stribeck_velocity_m_s, f.viscous_n_s_m
        self.fscale, self.fmap = fscale, np.asarray(fmap, float)
        p0a, p0b = drive.initial_pressures()
        va, vb = drive.chamber_volumes(x0)
        self.y = np.array([x0, 0.0, p0a * va / (R_AIR * self.Ts), p0a, p0b * vb / (R_AIR * self.Ts), p0b])
        self.scale = np.array([0.1, 0.1, self.y[2], 1e5, self.y[4], 1e5])  # atol = rtol x scale
        self.mode = 0 if f.static_n > 0 else 1  # stuck, or sliding +1 / -1
        self.t = 0.0
        self.nfev = 0  # right-hand side calls
        self.ncall = 0  # solve_ivp calls

    def map_at(self, x):
        """The friction's scale times its map at ``x``."""
        u = min(max(x, 0.0), self.stroke) / self.stroke * (NMAP - 1)
        k0 = min(int(u), NMAP - 2)
        w = u - k0
        return self.fscale * (self.fmap[k0] * (1.0 - w) + self.fmap[k0 + 1] * w)

    def _edge(self, p_up, T_up, p_dn, T_dn, C):
        q = float(orifice.signed_mass_flow(p_up, T_up, p_dn, T_dn, C, *self.kw))
        return q, (T_up if q >= 0.0 else T_dn)

    def _chamber(self, p, m, V, dV, hA, s_in, s_out, inv_line):
        T = p * V / (m * R_AIR)
        c_in = 1.0 / math.sqrt((self.cmax * s_in + self.cleak) ** -2 + inv_line)
        c_out = 1.0 / math.sqrt((self.cmax * s_out + self.cleak) ** -2 + inv_line)
        q_in, T_in = self._edge(self.ps, self.Ts, p, T, c_in)
        q_out, T_out = self._edge(p, T, self.pe, self.Tw, c_out)
        hA_tot = self.fixed_ha + self.h_conv * hA
        dp = (K_AIR * R_AIR / V * (q_in * T_in - q_out * T_out) - K_AIR * p * dV / V
              + (K_AIR - 1.0) / V * hA_tot * (self.Tw - T))
        return q_in - q_out, dp

    def _pneumatics(self, t, x, vel, ma, pa, mb, pb):
        self.nfev += 1
        sa, sb = self.valve.spool(t - self.td[0]), self.valve.spool(t - self.td[1])
        xc = min(max(x, 0.0), self.stroke)
        va, vb = self.va0 + self.A_a * xc, self.vb0 + self.A_b * (self.stroke - xc)
        dma, dpa = self._chamber(pa, ma, va, self.A_a * vel, self.wall_a + self.perim * xc, max(sa, 0.0),
                                 max(-sa, 0.0), self.inv_line[0])
        dmb, dpb = self._chamber(pb, mb, vb, -self.A_b * vel, self.wall_b + self.perim * (self.stroke - xc),
                                 max(-sb, 0.0), max(sb, 0.0), self.inv_line[1])
        force = self.A_a * (pa - P_ATM) - self.A_b * (pb - P_ATM)
        return dma, dpa, dmb, dpb, force

    def _sliding(self, direction):
        def rhs(t, y):
            x, vel, ma, pa, mb, pb = y
            dma, dpa, dmb, dpb, force = self._pneumatics(t, x, vel, ma, pa, mb, pb)
            env = self.map_at(x) * (self.fc + (self.fs - self.fc) * math.exp(-((vel / self.vs) ** 2)))
            return [vel, (force - self.B * vel - direction * env) / self.mass, dma, dpa, dmb, dpb]

        def stops(t, y):
            return y[1]

        stops.terminal = True
        stops.direction = -direction
        return rhs, stops

    def _stuck_rhs(self, t, y):
        x, _, ma, pa, mb, pb = y
        dma, dpa, dmb, dpb, _ = self._pneumatics(t, x, 0.0, ma, pa, mb, pb)
        return [0.0, 0.0, dma, dpa, dmb, dpb]

    def _net_force(self, t, y):
        return self._pneumatics(t, y[0], 0.0, y[2], y[3], y[4], y[5])[4]

    def _breaks_away(self, t, y):
        return abs(self._net_force(t, y)) - self.map_at(y[0]) * self.fs

    _breaks_away.terminal = True
    _breaks_away.direction = 1

    def advance(self, code, t1, method, rtol):
        """The valve under ``code`` and the plant from ``self.t`` to ``t1``: solve_ivp from a restart on
        every piece between the delayed spool's kinks (a command change seen a line delay later) and the
        friction's switches."""
        t0 = self.t
        self.valve.period(code, t0, t1)
        kinks = sorted({k * PERIOD_S + d for d in self.td
                        for k in range(math.floor((t0 - d) / PERIOD_S), math.ceil((t1 - d) / PERIOD_S) + 1)
                        if t0 + 1e-12 < k * PERIOD_S + d < t1 - 1e-12} | {t1})
        opts = dict(method=method, rtol=rtol, atol=rtol * self.scale)
        breaks_away = self._breaks_away
        t, y = t0, self.y
        while t < t1 - 1e-15:
            t_stop = next(k for k in kinks if k > t + 1e-15)
            if self.mode == 0:
                f = self._net_force(t, y)
                if abs(f) > self.map_at(y[0]) * self.fs:
                    self.mode = 1 if f > 0 else -1
                    continue
                sol = solve_ivp(self._stuck_rhs, (t, t_stop), y, events=breaks_away, **opts)
            else:
                rhs, stops = self._sliding(self.mode)
                sol = solve_ivp(rhs, (t, t_stop), y, events=stops, **opts)
            assert sol.success, sol.message
            self.ncall += 1
            t, y = sol.t[-1], sol.y[:, -1].copy()
            if sol.status == 1:  # an event: the friction switches
                if self.mode == 0:
                    self.mode = 1 if self._net_force(t, y) > 0 else -1
                else:
                    y[1] = 0.0
                    f = self._net_force(t, y)
                    self.mode = 0 if abs(f) <= self.map_at(y[0]) * self.fs else (1 if f > 0 else -1)
        self.t, self.y = t1, y


class _StandInIO:
    """What :class:`~pneumanip.controllers.servo.Servo` reads of its :class:`AxisIO`, on the hand-written
    plant: the measured position and pressures, the noise sequence (AxisIO's own ``sample``), the command."""

    sample, _channels = AxisIO.sample, AxisIO._channels

    def __init__(self, drive, encoder, pressure, seed, sim):
        self._drive = drive
        self.axis, self.qi, self.j, self.joint, self.drives = "x", sim.qpos_index("x"), 0, "x", [drive]
        self.encoder, self.pressure = encoder, pressure
        # the model and its start for the controller's design (controllers.plant.axis_plant), the qpos written here
        self.sim = types.SimpleNamespace(qpos=sim.qpos[:1].copy(), model=sim.model, expand=sim.expand, batch=None,
                                         layer=types.SimpleNamespace(cmd=np.zeros((1, 1))))
        self.p_a, self.p_b = np.zeros(1), np.zeros(1)
        self.seeds = np.array([seed], dtype=np.uint64)
        self.channel, self.noise, self._count = 0, np.zeros((1, 3)), np.zeros(1, np.int64)  # AxisIO's counter cell

    def shared(self, what, value):
        return value(self._drive)


def scene_setup(seed=SEED):
    """The gantry's move as ``episode.run`` builds it: the X drive, moved mass, friction draw, sensors, task."""
    scene = get_scene("gantry")
    cfg = scene.tree()
    configs = scene.per_sim_configs(cfg, None, 1)
    starts, targets = scene.default_task()
    ep = start_episode(scene, configs, cfg, "servo", starts, targets, np.array([seed]))
    sim = ep.sim
    drive = sim.layer.drive("x", 0)
    import mujoco

    bid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "x_carriage")
    mass = float(sim.model.body_subtreemass[bid])
    rng = np.random.default_rng([seed, 0x5EED])  # the layer's draw (PneumaticLayer.reseed), x the first drive
    run_scale, fmap = drive.friction.sample(rng)
    assert sim.layer.index("x") == 0 and np.isclose(run_scale, sim.layer.run_scale[0, 0])
    fscale = float(sim.layer.param("friction_scale", "x")[0])  # run scale x the drive's own scale
    enc, ps = scene.sensors(cfg, "x")
    return dict(drive=drive, mass=mass, fscale=fscale, fmap=fmap, x0=starts["x"], target=targets["x"],
                encoder=enc, pressure=ps, params=cfg["servo"], duration=scene.duration_s, sim=sim)


def reference_run(setup, method, rtol, seed=SEED):
    """The hand-written closed loop: ``(t, x, wall_s, rhs calls, solve_ivp calls)``, ``x`` at the control
    instants."""
    plant = Plant(setup["drive"], setup["mass"], setup["fscale"], setup["fmap"], setup["x0"])
    io = _StandInIO(setup["drive"], setup["encoder"], setup["pressure"], seed, setup["sim"])
    servo = Servo(setup["params"], io, PERIOD_S)
    servo.reset(np.array([setup["x0"]]), np.array([setup["target"]]))
    n = int(round(setup["duration"] / PERIOD_S))
    xs = np.empty(n + 1)
    xs[0] = plant.y[0]
    t0 = time.perf_counter()
    for k in range(n):
        io.sim.qpos[0, io.qi], io.p_a[0], io.p_b[0] = plant.y[0], plant.y[3], plant.y[5]
        servo.update(k * PERIOD_S)
        plant.advance(float(io.sim.layer.cmd[0, 0]), (k + 1) * PERIOD_S, method, rtol)
        xs[k + 1] = plant.y[0]
    wall = time.perf_counter() - t0
    return np.arange(n + 1) * PERIOD_S, xs, wall, plant.nfev, plant.ncall


def pneumanip_run(dt, seed=SEED):
    """``episode.run`` of the gantry's move under the servo at MuJoCo step ``dt``: ``(t, x, loop wall_s,
    whole call wall_s)``."""
    t0 = time.perf_counter()
    r = run(get_scene("gantry"), controller="servo", seed=seed, overrides={"timestep_s": dt})
    whole = time.perf_counter() - t0
    assert r.error is None, r.error
    return r.t, r.position[:, 0, 0], r.wall_s, whole


def errors(x, ref, t, target, band=0.3e-3):
    """Against the reference: max |x - ref| over the whole move and over the motion (until the reference
    first enters the 0.3 mm settling band), the final-position difference (m), and the time the two
    first part by more than 1 um (s; the move's end if never)."""
    inside = np.nonzero(np.abs(ref - target) <= band)[0]
    k = inside[0] if inside.size else len(ref) - 1
    d = np.abs(x - ref)
    apart = np.nonzero(d > 1e-6)[0]
    return (float(d.max()), float(d[: k + 1].max()), float(abs(x[-1] - ref[-1])),
            float(t[apart[0]] if apart.size else t[-1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed rounds of each method (best kept)")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    ap.add_argument("--ref-rtol", type=float, default=1e-10, help="the reference's Radau rtol")
    a = ap.parse_args()

    valve_diff = check_valve_against_the_tests()
    assert valve_diff < 1e-9, f"the period-by-period valve is {valve_diff:g} off the tests' spool_of_time"
    setup = scene_setup()
    target = setup["target"]
    pneumanip_run(1e-3)  # warm-up: numba's caches, MuJoCo
    t_ref0 = time.perf_counter()
    t, ref, ref_wall, ref_nfev, ref_ncall = reference_run(setup, "Radau", a.ref_rtol)
    print(f"reference: solve_ivp Radau rtol {a.ref_rtol:g}, {time.perf_counter() - t_ref0:.1f} s, {ref_ncall} "
          f"solve_ivp calls, {ref_nfev} rhs calls; the valve period by period against the tests' spool_of_time: "
          f"{valve_diff:.1e}")
    tc, fine, _, _ = pneumanip_run(1e-5)
    assert np.allclose(tc, t)
    e_fine = errors(fine, ref, t, target)
    print(f"check: pneumanip at 10 us against the reference: within 1 um until {e_fine[3]:.3f} s, max "
          f"{e_fine[0] * 1e3:.4f} mm, final {e_fine[2] * 1e3:.4f} mm")

    rows = []
    # pneumanip: the default 1 ms step, else the coarsest that passes
    for dt in (1e-3, 5e-4, 2.5e-4, 1e-4):
        walls, wholes = [], []
        for _ in range(a.repeat):
            tp, xp, wall, whole = pneumanip_run(dt)
            walls.append(wall)
            wholes.append(whole)
        e = errors(xp, ref, t, target)
        rows.append(dict(method="pneumanip", setting=f"step {dt * 1e3:g} ms", dt_s=dt, wall_s=min(walls),
                         walls_s=walls, run_call_s=min(wholes), err_m=e[0], err_motion_m=e[1], final_diff_m=e[2],
                         within_1um_until_s=e[3], passes=e[0] <= TOL_M))
        if e[0] <= TOL_M:
            break
    # solve_ivp: each method at the loosest rtol that passes
    for method in ("RK45", "LSODA", "Radau"):
        for rtol in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
            _, xs, wall, nfev, ncall = reference_run(setup, method, rtol)
            e = errors(xs, ref, t, target)
            print(f"  {method} rtol {rtol:g}: {wall:.2f} s, max error {e[0] * 1e3:.4f} mm")
            if e[0] <= TOL_M:
                walls = [wall] + [reference_run(setup, method, rtol)[2] for _ in range(a.repeat - 1)]
                rows.append(dict(method=f"solve_ivp {method}", setting=f"rtol {rtol:g}", rtol=rtol,
                                 wall_s=min(walls), walls_s=walls, rhs_calls=nfev, solve_ivp_calls=ncall,
                                 err_m=e[0], err_motion_m=e[1], final_diff_m=e[2], within_1um_until_s=e[3],
                                 passes=True))
                break
        else:
            rows.append(dict(method=f"solve_ivp {method}", setting="none passes to rtol 1e-8", passes=False))

    layer = next((r for r in rows if r["method"] == "pneumanip" and r["passes"]), None)
    if layer is None:
        sys.exit(f"bench_closed_loop: no pneumanip step down to 0.1 ms stays within {TOL_M * 1e3:g} mm of the "
                 "reference")
    best = min((r for r in rows if r["method"].startswith("solve_ivp") and r["passes"]), key=lambda r: r["wall_s"])
    print()
    print(f"{'method':<18} {'setting':<12} {'wall s':>8} {'max err mm':>11} {'in motion mm':>13} "
          f"{'final diff mm':>14} {'1 um until s':>13}  ratio")
    for r in rows:
        if "wall_s" not in r:
            print(f"{r['method']:<18} {r['setting']}")
            continue
        ratio = r["wall_s"] / layer["wall_s"]
        print(f"{r['method']:<18} {r['setting']:<12} {r['wall_s']:8.3f} {r['err_m'] * 1e3:11.4f} "
              f"{r['err_motion_m'] * 1e3:13.4f} {r['final_diff_m'] * 1e3:14.4f} {r['within_1um_until_s']:13.3f}  "
              f"{ratio:5.1f}")
    ratio = best["wall_s"] / layer["wall_s"]
    print(f"speed ratio solve_ivp ({best['method'][10:]}, {best['setting']}) / pneumanip ({layer['setting']}): "
          f"{ratio:.1f} (above 1: pneumanip is faster); pneumanip's whole run() call {layer['run_call_s']:.3f} s")
    out = dict(benchmark="closed_loop", tolerance_m=TOL_M, seed=SEED, duration_s=setup["duration"],
               reference=dict(method="Radau", rtol=a.ref_rtol, wall_s=ref_wall, rhs_calls=ref_nfev,
                              solve_ivp_calls=ref_ncall),
               fine_check=dict(dt_s=1e-5, err_m=e_fine[0], final_diff_m=e_fine[2], within_1um_until_s=e_fine[3]),
               valve_check=valve_diff, rows=rows, ratio=ratio, ratio_method=best["method"])
    write_results(a.json, out)


if __name__ == "__main__":
    main()
