"""A trajectory controller for the long axis: a jerk-limited reference, force control, flow inversion.

Per simulation, at the start of a move, a rest-to-rest reference ``r(t)`` (position, speed,
acceleration, jerk) is planned: the classic double-S profile (piecewise constant jerk) whose
jerk limit is the force rate the chambers can deliver, divided by the mass, at the start and at
the end position (the smaller of the two: near mid-stroke the chambers are large and the force
builds slowly, and a reference that asks for more makes the short and mid-stroke moves
oscillate), whose acceleration limit is a fraction of the force the measured supply can make
against the seal friction, and whose speed limit is the line's. The last segment lets the braking
force go while the carriage still moves at ``a^2 / (2 j)`` (at most half the cruise speed), and the
motion compresses the braking chamber there at ``k v`` (``k`` the chambers' stiffness at the target):
acceleration and speed are bounded so that ``k v`` stays within the share of full opening's rate the
jerk leaves, ``(1 - jerk_fraction) R``. A short move's acceleration is at most ``4 d / T^2`` for its travel ``d``,
so its reference lasts at least ``T = min_move_s``: the force follows its demand with an error in proportion to
``m a``, which leaves a position error that grows with ``a``, not with ``d``; bounding ``a`` by ``d`` keeps that
error a fixed share of the travel. Every control period::

    x^, v^  observer: encoder corrected, driven by the measured force and the friction model
    F*      = m^ (a_r + w^2 (x_r - x^) + 2 zeta w (v_r - v^)) + F_c sign(v_r) + B v_r + I
    F*'     = m^ j_r + (F* - F) / tau_F                       (inner force loop; F = A_A p_A -
                                                               A_B p_B - p_atm (A_A - A_B) from
                                                               the two pressure sensors)
    q*      = F*' + gamma v^ (A_A^2 p_A / V_A + A_B^2 p_B / V_B)
                                                              (the chamber equations inverted:
                                                               the flow part of F')
    s       = the opening whose valve-plus-line flow makes q* at the measured p_A, p_B and the
              measured supply (ISO 6358 edges in series with the lines: flow_inverse.opening_at), a
              chamber the motion has compressed past the supply (or expanded below the exhaust)
              taken at that bound, where its edge carries no flow
    tau    += lam g                                           (the reference's own time: lam slows it
                                                               for a heavier mass than planned, g for
                                                               a carriage that lags it)

The governor ``g`` is 1 while the carriage lags the reference by at most ``L = (1 - accel_fraction) /
accel_fraction a_max / w^2`` (the lag whose ``w^2 L`` the unplanned share of the force takes up) and falls
to 0 at ``2 L``: where the valve cannot make what the reference asks (a long stroke's chambers that fill
slowly, a supply that the lines throttle at speed), the reference waits for the carriage instead of
running ahead and asking the loop for a catch-up and a braking the valve cannot make either.

``I`` integrates the position error near the target (after the reference, while the carriage
sticks, at least at a fixed rate) and is set back at breakaway to the Coulomb friction the
carriage met, so it slides on the position loop alone instead of hunting in stick-slip; inside the
hold band at rest the valve closes and traps the air, as the servo does. The friction met is
measured, not assumed: each rest-to-rest slide of 1 mm or more gives its Coulomb force from the
momentum balance ``integral F dt = F_c integral sign(v) dt + B dx`` (force from the two pressure
sensors, ``dx`` and the sign from the encoder; no mass needed), and the force at the first count
after rest is the breakaway, which raises the integral's clamp to twice itself. ``m^`` is estimated online
from the acceleration phase of each move by least squares on the integral form
``m v(t) = integral(F - F_friction) dt`` (no differentiation of the encoder), regularised
towards the prior mass. The supply is taken as measured: a supply pressure sensor is standard,
and each simulation's drive gives its own supply.

The module is over 400 lines because the reference planner, the compiled valve-plus-line flow
law and the per-period update it feeds (with the friction it measures) are one design, read
together.
"""

import dataclasses
import math

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.air import P_ATM
from pneumanip.actuators.flow_inverse import P_E, P_S, opening_at, piston_volumes, plant_row, rate_at
from pneumanip.actuators.sensors import PressureSensor, quantise
from pneumanip.controllers.base import (
    EACH,
    AxisIO,
    Controller,
    ControllerSpec,
    bind,
    bind_each,
    chain,
    chain_each,
    demand_to_code,
    valve_table,
)
from pneumanip.controllers.plant import AxisPlant, axis_plant
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class TrajectoryParams:
    """Parameters of the trajectory controller.

    Attributes:
      prior_mass_kg: the mass the reference is planned for and the estimate starts from, kg; None: the
        plant's moved mass at the start (:func:`~pneumanip.controllers.plant.axis_plant`).
      mass_min_kg, mass_max_kg: the estimate's clamp, kg; None: a third of and four times the plant's moved
        mass (assumed, the gantry's 15-200 kg about its 46 kg: its carried assembly to its largest payload).
      mass_prior_weight: weight of the prior in the least-squares estimate, in (m/s)^2 periods;
        assumed 2, the weight of 8 ms of the acceleration phase at 0.5 m/s.
      jerk_fraction: fraction of the chambers' force rate at full opening (at mid-pressure, at the
        start and the end position) the reference may ask for; tuned (0.5 leaves the force loop
        room to correct).
      accel_fraction: fraction of ``(A (p_s - p_atm) - F_c) / m`` the reference may ask for;
        tuned (full opening gives about 60 % of the stall force through the lines). The rest is the
        loop's: the governor lets the carriage lag by the ``L`` whose ``w^2 L`` it is (module docstring).
      min_move_s: the least duration of a move's reference, s: its acceleration is at most ``4 d / T^2`` for a
        travel ``d``; 0.25, tuned on docs/commissioning.md's grid (docs/controllers.md: the overshoot's share of the
        travel goes as ``1 / T^2``, 0.4-0.5 % at 0.25 s on the short moves, 0.6-0.7 % at 0.2 s).
      speed_max_m_s: the reference's speed limit, m/s; 1, tuned on the gantry's moves (docs/controllers.md,
        "How the trajectory controller was tuned"); full opening sustains about 1.8 m/s on the nominal drive.
      bandwidth_hz: the outer loop's natural frequency ``w / 2 pi``, Hz; 5, tuned likewise.
      damping: its damping ratio ``zeta``; assumed 1, no overshoot of the error dynamics.
      force_time_constant_s: ``tau_F`` of the inner force loop, s; tuned, a few times the
        valve's 1.7 ms spool lag and the lines' delay.
      coulomb_n: Coulomb friction fed forward while the reference moves, N; None: the drive's (its scale
        applied); the integral's set-back at breakaway uses the measured one instead (module docstring),
        which starts from this.
      static_n: breakaway force the observer lets the stiction hold, N; None: the drive's.
      viscous_n_s_m: viscous friction fed forward, N s/m; None: the drive's.
      observer_hz: bandwidth of the position-speed observer, Hz; assumed 25, below the encoder's
        count noise at 1 kHz and above the loop.
      ki_n_per_m_s: integral gain on the position error near the target, N/(m s); None: 1e6 N/(m s) per 46 kg
        of moved mass (the gantry's, tuned), so the integral's rate per unit of error is the same acceleration.
      integral_window_m: integrate only this close to the target, m; tuned.
      integral_limit_n: clamp of the integral, N; None: twice the breakaway (assumed; the gantry's 60 N);
        raised to twice the measured Coulomb friction or twice the force at the last breakaway
        where either is larger (friction x1.5 puts the breakaway near 60 N).
      breakaway_cut: factor the integral is multiplied by when the carriage breaks away near the
        target; tuned (0 drops it, 1 keeps it).
      hold_band_m: inside this error, at rest (no count for 20 ms: below 1 mm/s), after the
        reference has ended, the valve closes, and the integral rests inside it; 20 um, one encoder
        count.
      hold_speed_m_s: the observer's "at rest" below this estimated speed, m/s; assumed 2 mm/s (as
        servo). While the encoder shows no count for 5 periods the estimated speed is also bounded by
        one count over that time (the stiction can hold more than ``static_n``).
      stuck_rate_n_s: the least rate of the integral while the carriage sticks after the reference,
        N/s (``ki e`` alone needs seconds to reach the breakaway a few counts off); None: 8.74/s times the
        breakaway, one breakaway in about 0.1 s (the gantry's 300 N/s, assumed, for its 34.3 N).
      breakaway_coulomb: at a breakaway near the target the integral is set to this times the
        Coulomb friction measured on the last slide (module docstring), bounded by ``breakaway_cut``
        times itself and itself; 1, so the carriage then slides on the position loop alone.
    """

    prior_mass_kg: float | None = None
    mass_min_kg: float | None = None
    mass_max_kg: float | None = None
    mass_prior_weight: float = 2.0
    jerk_fraction: float = 0.5
    accel_fraction: float = 0.5
    min_move_s: float = 0.25
    speed_max_m_s: float = 1.0
    bandwidth_hz: float = 5.0
    damping: float = 1.0
    force_time_constant_s: float = 0.01
    coulomb_n: float | None = None
    static_n: float | None = None
    viscous_n_s_m: float | None = None
    observer_hz: float = 25.0
    ki_n_per_m_s: float | None = None
    integral_window_m: float = 1e-3
    integral_limit_n: float | None = None
    breakaway_cut: float = 0.5
    hold_band_m: float = 20e-6
    hold_speed_m_s: float = 2e-3
    stuck_rate_n_s: float | None = None
    breakaway_coulomb: float = 1.0

    def __post_init__(self):
        n = type(self).__name__
        for f in dataclasses.fields(self):
            if getattr(self, f.name) is not None:
                v.nonnegative(n, f.name, getattr(self, f.name))
        for name in ("prior_mass_kg", "mass_min_kg", "jerk_fraction", "accel_fraction", "min_move_s", "speed_max_m_s",
                     "bandwidth_hz", "force_time_constant_s", "observer_hz"):
            if getattr(self, name) is not None:
                v.positive(n, name, getattr(self, name))
        v.in_range(n, "breakaway_cut", self.breakaway_cut, 0.0, 1.0)
        if None not in (self.prior_mass_kg, self.mass_min_kg, self.mass_max_kg):
            v.in_range(n, "prior_mass_kg", self.prior_mass_kg, self.mass_min_kg, self.mass_max_kg)


PRIOR_FACTOR = 1.5
"""A run whose measured Coulomb friction or mass estimate ends more than this factor off its prior says so
(:meth:`Trajectory.report`): assumed; with the plant's own priors the measured Coulomb friction comes back at
0.80-1.14 times the plant's and the mass estimate within 0.9-1.2 of it (docs/commissioning.md)."""

PLANT_PRIORS = ("prior_mass_kg", "mass_min_kg", "mass_max_kg", "coulomb_n", "static_n", "viscous_n_s_m",
                "integral_limit_n", "ki_n_per_m_s", "stuck_rate_n_s")
"""What :func:`plant_priors` takes from the plant where the parameters leave it None."""


def plant_priors(plant: AxisPlant | None, p: TrajectoryParams) -> dict[str, float]:
    """The priors for ``plant``: those ``p`` gives, the rest from the plant (:class:`TrajectoryParams`)."""
    given = {name: getattr(p, name) for name in PLANT_PRIORS}
    if plant is None:
        return {k: float(x) for k, x in given.items()}
    m = given["prior_mass_kg"] if given["prior_mass_kg"] is not None else plant.mass_kg
    fs = given["static_n"] if given["static_n"] is not None else plant.static_n
    derived = {"prior_mass_kg": m, "mass_min_kg": m / 3.0, "mass_max_kg": 4.0 * m, "coulomb_n": plant.coulomb_n,
               "static_n": fs, "viscous_n_s_m": plant.viscous_n_s_m, "integral_limit_n": 2.0 * fs,
               "ki_n_per_m_s": 1e6 / 46.0 * m, "stuck_rate_n_s": 300.0 / (3.5 * 9.80665) * fs}
    out = {k: float(derived[k] if x is None else x) for k, x in given.items()}
    out["prior_mass_kg"] = min(max(out["prior_mass_kg"], out["mass_min_kg"]), out["mass_max_kg"])
    return out


# --- the reference ------------------------------------------------------------------------------


def double_s(distance: float, jerk: float, accel: float, speed: float) -> list[tuple[float, float]]:
    """The rest-to-rest double-S profile over ``distance > 0``: ``[(duration, jerk), ...]`` segments.

    The limits are met with equality where they bind (Biagiotti and Melchiorri, "Trajectory
    Planning for Automatic Machines and Robots", 2008, section 3.4, zero boundary speeds).
    """
    if distance <= 0.0:
        return []
    J, A, V = jerk, accel, speed
    if V * J >= A * A:
        tj, ta = A / J, A / J + V / A
    else:
        tj = math.sqrt(V / J)
        ta = 2 * tj
    tv = distance / V - ta
    if tv < 0.0:
        tv = 0.0
        if distance >= 2 * A**3 / J**2:
            tj = A / J
            ta = tj / 2 + math.sqrt((tj / 2) ** 2 + distance / A)
        else:
            tj = (distance / (2 * J)) ** (1 / 3)
            ta = 2 * tj
    flat = ta - 2 * tj
    # the jerk that makes the distance exact for these durations (it is J up to rounding)
    segs = [(tj, 1.0), (flat, 0.0), (tj, -1.0), (tv, 0.0), (tj, -1.0), (flat, 0.0), (tj, 1.0)]
    d1 = _integrate([(dt, j) for dt, j in segs], 1.0)[0]
    jl = distance / d1 if d1 > 0 else J
    return [(dt, jl * j) for dt, j in segs if dt > 0.0]


def _integrate(segs, scale):
    x = vv = a = 0.0
    for dt, j in segs:
        j = j * scale
        x += vv * dt + a * dt**2 / 2 + j * dt**3 / 6
        vv += a * dt + j * dt**2 / 2
        a += j * dt
    return x, vv, a


def sample_profile(segs: list[tuple[float, float]], dt: float) -> np.ndarray:
    """``(n, 4)`` position, speed, acceleration and jerk of the profile at ``k dt``, ``k = 0..n-1``."""
    total = sum(d for d, _ in segs)
    n = int(math.ceil(total / dt)) + 1
    t = np.arange(n) * dt
    # each segment's start (time, position, speed, acceleration), then the end's rest
    t0, x0, v0, a0 = np.zeros(len(segs) + 1), np.zeros(len(segs) + 1), np.zeros(len(segs) + 1), np.zeros(len(segs) + 1)
    x = vv = a = start = 0.0
    for k, (d, j) in enumerate(segs):
        t0[k], x0[k], v0[k], a0[k] = start, x, vv, a
        x += vv * d + a * d**2 / 2 + j * d**3 / 6
        vv += a * d + j * d**2 / 2
        a += j * d
        start += d
    t0[-1], x0[-1] = start, x
    jerk = np.array([j for _, j in segs] + [0.0])
    # the segment each sample falls in: start <= t < start + d (a segment of no length holds none)
    k = np.searchsorted(t0, t, side="right") - 1
    out = np.zeros((n, 4))
    inside = k < len(segs)
    k_in = k[inside]
    tau = t[inside] - t0[k_in]
    j_in = jerk[k_in]
    out[inside, 0] = x0[k_in] + v0[k_in] * tau + a0[k_in] * tau**2 / 2 + j_in * tau**3 / 6
    out[inside, 1] = v0[k_in] + a0[k_in] * tau + j_in * tau**2 / 2
    out[inside, 2] = a0[k_in] + j_in * tau
    out[inside, 3] = j_in
    out[~inside, 0] = x
    return out


# --- the per-period update ----------------------------------------------------------------------
# state columns
XH, VH, INTEG, STARTED, XPREV, STILL, SXX, SXY, YINT, VF, YF, MHAT, WAS_STUCK, TAU, LAM = range(15)
# the friction met: a slide's momentum balance (from rest to rest, integral(F) = F_c integral(sign v) + B dx)
SEG, SX0, SFI, SSI, SDIR, SNAP_FI, SNAP_SI, SNAP_X, FCH, FBH = range(15, 25)
# the reference's governor: the lag it allows (m) and the move's direction
LAG_OK, DIRECTION = 25, 26
NMEASURED = 27  # slides whose Coulomb friction was measured
NSTATE = 28


@njit(cache=True, any_layout=True)  # one version for one simulation's qpos and a batch's
def _update(qpos, qi, res, p_a, p_b, j, sens, noise, target, ref, nref, st, P, geo, g, vt, cmd, out):
    (wn, zeta, tau_f, fc, fs, bv, lo1, lo2, ki, win, ilim, cut, hband, hspeed, dt, m0w, mlo, mhi,
     alpha, hold_periods, m0, beta, rstuck, seg_min, kc, fg) = (
        g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8], g[9], g[10], g[11], g[12], g[13], g[14], g[15],
        g[16], g[17], g[18], g[19], g[20], g[21], g[22], g[23], g[24], g[25])
    area, va0, vb0, stroke, gamma, gear, x_zero, area_b = (geo[0], geo[1], geo[2], geo[3], geo[4], geo[5], geo[6],
                                                           geo[7])
    enc_sigma, p_res, p_sigma = sens[0], sens[1], sens[2]
    span = vt[1] - vt[0]
    for i in range(qpos.shape[0]):
        x = quantise(qpos[i, qi] + enc_sigma * noise[i, 0], res)
        pa = quantise(p_a[i] + p_sigma * noise[i, 1], p_res)
        pb = quantise(p_b[i] + p_sigma * noise[i, 2], p_res)
        force = area * pa - area_b * pb - P_ATM * (area - area_b)  # on the piston, the rod's atmosphere taken
        s = st[i]
        n_i = nref[i]
        if s[STARTED] == 0.0:
            s[XH], s[VH], s[XPREV], s[STARTED], s[TAU], s[LAM] = x, 0.0, x, 1.0, 0.0, 1.0
        # the reference at its own time tau, slowed by lam = sqrt(m_plan / m^) when the mass is
        # heavier than planned (the same force then follows the slowed reference)
        tau = min(s[TAU], n_i - 1.0)
        kk = min(int(tau), n_i - 2) if n_i > 1 else 0
        w = tau - kk if n_i > 1 else 0.0
        kn = min(kk + 1, n_i - 1)
        lam = s[LAM]
        xr = ref[i, kk, 0] + w * (ref[i, kn, 0] - ref[i, kk, 0])
        vr = lam * (ref[i, kk, 1] + w * (ref[i, kn, 1] - ref[i, kk, 1]))
        ar = lam * lam * (ref[i, kk, 2] + w * (ref[i, kn, 2] - ref[i, kk, 2]))
        moving = tau < n_i - 1.0
        jr = lam * lam * lam * ref[i, kk, 3] if moving else 0.0  # the last segment's jerk ends with it
        m = s[MHAT]
        # observer: predict with the measured force less the friction model, correct by the encoder
        vh = s[VH]
        fd = force - fg  # the force the load leaves (fg holds it at rest: its weight)
        if abs(vh) > hspeed:
            fnet = fd - fc * math.copysign(1.0, vh) - bv * vh
        else:
            fnet = fd - min(max(fd, -fs), fs)
        eo = x - s[XH]
        s[XH] += vh * dt + lo1 * eo
        s[VH] += fnet / m * dt + lo2 * eo
        if s[STILL] >= hold_periods:  # the encoder bounds the speed: not a count in STILL periods
            vb_max = res / (s[STILL] * dt)
            s[VH] = min(max(s[VH], -vb_max), vb_max)
        # the mass: least squares on m v = integral(F - friction) over the acceleration phase
        vraw = (x - s[XPREV]) / dt
        s[VF] += alpha * (vraw - s[VF])
        ff = fc * math.copysign(1.0, s[VF]) + bv * s[VF] if abs(s[VF]) > hspeed else 0.0
        s[YINT] += (force - fg - ff) * dt
        s[YF] += alpha * (s[YINT] - s[YF])
        if moving and ar * vr > 0.0 and abs(s[VF]) > 0.05:
            s[SXX] += s[VF] * s[VF]
            s[SXY] += s[VF] * s[YF]
            s[MHAT] = min(max((s[SXY] + m0w * m0) / (s[SXX] + m0w), mlo), mhi)
        # the governor: a carriage behind the reference by more than the lag the loop can take up with the
        # unplanned share of the force holds the reference back (none at twice that lag)
        gov = 1.0
        if moving and s[LAG_OK] > 0.0:
            gov = min(max(2.0 - s[DIRECTION] * (xr - s[XH]) / s[LAG_OK], 0.0), 1.0)
        s[LAM] += beta * (min(1.0, math.sqrt(m0 / s[MHAT])) * gov - s[LAM])
        s[TAU] += s[LAM]
        # the slide's momentum balance: integrals of F and sign(v) since it broke away, kept at each count
        if s[SEG] == 1.0:
            s[SFI] += (force - fg) * dt
            s[SSI] += s[SDIR] * dt
        # stuck: the encoder unchanged for hold_periods periods
        if x == s[XPREV]:
            s[STILL] += 1.0
        else:
            if s[WAS_STUCK] == 1.0 or s[SEG] == 0.0:  # breakaway: the force it took, a new slide
                s[FBH] = abs(force - fg)
                s[SEG], s[SX0], s[SFI], s[SSI] = 1.0, s[XPREV], 0.0, 0.0
            if s[WAS_STUCK] == 1.0 and not moving:  # breakaway near the target: the integral back to the
                # sliding friction met (at least cut times itself, at most itself)
                a_i = abs(s[INTEG])
                s[INTEG] = math.copysign(min(a_i, max(cut * a_i, kc * s[FCH])), s[INTEG])
            s[SDIR] = math.copysign(1.0, x - s[XPREV])
            s[SNAP_FI], s[SNAP_SI], s[SNAP_X] = s[SFI], s[SSI], x
            s[STILL] = 0.0
            s[WAS_STUCK] = 0.0
        if s[STILL] >= hold_periods:
            if s[WAS_STUCK] == 0.0 and s[SEG] == 1.0:  # it stopped: the slide's Coulomb friction
                dx = s[SNAP_X] - s[SX0]
                if abs(dx) >= seg_min and abs(s[SNAP_SI]) > 0.0:
                    s[FCH] = min(max((s[SNAP_FI] - bv * dx) / s[SNAP_SI], 0.0), 3.0 * fs)
                    s[NMEASURED] += 1.0
                s[SEG] = 0.0
            s[WAS_STUCK] = 1.0
        s[XPREV] = x
        m = s[MHAT]
        e = xr - x
        in_band = (not moving) and abs(target[i] - x) <= hband
        hold = in_band and s[STILL] >= 4.0 * hold_periods  # below a count in 4 hold periods: at rest
        # the integral: near the target while the reference moves; after it, only while the
        # carriage sticks (the integral then meets no dynamics, only the seals' breakaway)
        if not in_band and ((moving and abs(target[i] - x) <= win) or (not moving and s[STILL] >= 2.0)):
            rate = ki * e
            if not moving and abs(rate) < rstuck:
                rate = math.copysign(rstuck, e)
            lim = max(ilim, 2.0 * s[FBH], 2.0 * s[FCH])
            s[INTEG] = min(max(s[INTEG] + rate * dt, -lim), lim)
        if hold:
            u = 0.0
        else:
            fw = m * (ar + wn * wn * (xr - s[XH]) + 2.0 * zeta * wn * (vr - s[VH])) + s[INTEG] + fg
            if moving and vr != 0.0:
                fw += fc * math.copysign(1.0, vr) + bv * vr
            fdot = m * jr + (fw - force) / tau_f
            xp = min(max(gear * x - x_zero, 0.0), stroke)
            va, vb = piston_volumes(va0, vb0, area, area_b, stroke, xp)
            q = fdot + gamma * s[VH] * (area * area * pa / va + area_b * area_b * pb / vb)
            # a chamber the motion has compressed above the supply (or expanded below the exhaust) is taken at
            # that bound: its edge to the supply (exhaust) then carries no flow in the inversion, which the flow
            # law holds only downstream of the source (ISO 6358)
            ps_i, pe_i = P[i, P_S], P[i, P_E]
            pa_v, pb_v = min(max(pa, pe_i), ps_i), min(max(pb, pe_i), ps_i)
            u = opening_at(q, pa_v, pb_v, va / area, vb / area_b, P[i])[0] * span  # the flow part of F', N/s
        out[i, 0] = u
        out[i, 1] = s[VH]
        out[i, 2] = s[MHAT]
        cmd[i, j] = demand_to_code(u, vt, True)


def plant_table(io: AxisIO) -> np.ndarray:
    """``(nsim, NPLANT)`` each simulation's valve, line and supply numbers (the supply as measured)."""
    return np.array([plant_row(d) for d in io.drives])


class Trajectory(Controller):
    """Jerk-limited reference, force loop on the pressures, flow inversion; mass estimated online."""

    def __init__(self, params: TrajectoryParams, io: AxisIO, period_s: float):
        self.params, self.io, self.period_s = params, io, period_s
        self.axes = (io.axis,)
        if io.pressure is None:
            io.pressure = PressureSensor()
        c = io.shared("cylinder", lambda d: d.cylinder)
        va0, vb0 = io.shared("dead volumes", lambda d: d.dead_volumes())
        gamma = io.shared("chamber exponent", lambda d: d.thermo.gamma)
        x_zero = io.shared("length at zero", lambda d: d.length_at_zero_m)
        self.area, self.area_b = c.area_a * c.count, c.area_b * c.count
        self.geo = np.array([self.area, va0, vb0, c.stroke_m, gamma, 1.0, x_zero, self.area_b])
        self.P = plant_table(io)
        self.vt = io.shared("valve zones and DAC", lambda d: valve_table(d.valve))
        self.sens = np.array([io.encoder.noise_m, io.pressure.resolution_pa, io.pressure.noise_pa])
        self.plant: AxisPlant | None = None
        self.priors: dict[str, float] = {}

    def _gains(self, p: TrajectoryParams) -> None:
        """The priors and gains for the plant as the first simulation stands (at its start, on a reset)."""
        self.plant = axis_plant(self.io)
        self.geo[5] = self.plant.gear
        self.priors = pr = plant_priors(self.plant, p)
        dt = self.period_s
        wn = 2 * math.pi * p.bandwidth_hz
        wo = 2 * math.pi * p.observer_hz
        alpha = 1.0 - math.exp(-2 * math.pi * 40.0 * dt)
        self.g = np.array([wn, p.damping, p.force_time_constant_s, pr["coulomb_n"], pr["static_n"],
                           pr["viscous_n_s_m"], 2 * wo * dt, wo * wo * dt, pr["ki_n_per_m_s"], p.integral_window_m,
                           pr["integral_limit_n"], p.breakaway_cut, p.hold_band_m, p.hold_speed_m_s, dt,
                           p.mass_prior_weight, pr["mass_min_kg"], pr["mass_max_kg"], alpha, 5.0, pr["prior_mass_kg"],
                           1.0 - math.exp(-dt / 0.02), pr["stuck_rate_n_s"], 1e-3, p.breakaway_coulomb,
                           self.plant.bias_n / self.plant.gear])

    def volumes(self, x: float) -> tuple[float, float]:
        """``(V_A, V_B)``, m^3, with the joint at ``x`` (the rule of :func:`piston_volumes`, in Python: planning
        runs without the compiler)."""
        xp = min(max(self.geo[5] * x - self.geo[6], 0.0), self.geo[3])
        return self.geo[1] + self.area * xp, self.geo[2] + self.area_b * (self.geo[3] - xp)

    def force_rate_full(self, x: float, i: int) -> float:
        """The force rate (N/s) full opening makes at rest at ``x`` with both chambers at mid-pressure."""
        pm = 0.5 * (self.P[i, P_S] + P_ATM)
        va, vb = self.volumes(x)
        return rate_at(1.0, pm, pm, va / self.area, vb / self.area_b, self.P[i])

    def limits(self, start: float, target: float, i: int) -> tuple[float, float, float]:
        """The reference's jerk, acceleration and speed limits (m/s^3, m/s^2, m/s) for simulation ``i``'s move
        from ``start`` to ``target`` (module docstring)."""
        p, pr = self.params, self.priors
        m = pr["prior_mass_kg"]
        rate = min(self.force_rate_full(start, i), self.force_rate_full(target, i))
        jerk = p.jerk_fraction * rate / m
        d = target - start
        push = self.area if d * self.geo[5] >= 0 else self.area_b  # extending pushes on A, retracting on B
        f_avail = push * (self.P[i, P_S] - P_ATM) - pr["coulomb_n"] - abs(self.g[25])
        accel = p.accel_fraction * max(f_avail, 1.0) / m
        # the last segment lets the braking force go at the speed a^2 / (2 j) (at most half the cruise): the
        # motion still compresses the braking chamber there, at k v, which the valve must outrun as well
        v_last = (1.0 - p.jerk_fraction) * rate / self.stiffness(target, i)
        accel = min(accel, math.sqrt(2.0 * jerk * v_last))
        # a short move lasts at least min_move_s: the force's tracking error, a share of m a for a time the force
        # loop and the lines set, leaves a position error that grows with a, not with the travel
        accel = min(accel, 4.0 * abs(d) / p.min_move_s**2)
        return jerk, accel, min(p.speed_max_m_s, 2.0 * v_last)

    def stiffness(self, x: float, i: int) -> float:
        """``k g``: the chambers' stiffness ``k = gamma p_m (A_A^2 / V_A + A_B^2 / V_B)`` at ``x`` at mid-pressure
        through the gear ``g``, N/s of piston force per m/s of the joint."""
        pm = 0.5 * (self.P[i, P_S] + P_ATM)
        va, vb = self.volumes(x)
        return self.geo[4] * pm * (self.area**2 / va + self.area_b**2 / vb) * self.geo[5]

    def plan(self, start: float, target: float, i: int, limits: tuple[float, float, float] | None = None,
             profiles: dict | None = None) -> np.ndarray:
        """The reference ``(n, 4)`` of simulation ``i`` from ``start`` to ``target`` under ``limits`` (default: its
        :meth:`limits`); ``profiles`` holds the sampled profiles of segments already planned, by their segments
        (a batch's simulations with one move and one plant sample one)."""
        jerk, accel, speed = self.limits(start, target, i) if limits is None else limits
        d = target - start
        segs = double_s(abs(d), jerk, accel, speed)
        if not segs:
            prof = np.zeros((1, 4))
        elif profiles is None:
            prof = sample_profile(segs, self.period_s)
        else:
            key = tuple(segs)
            if key not in profiles:
                profiles[key] = sample_profile(segs, self.period_s)
            prof = profiles[key].copy()
        sign = 1.0 if d >= 0 else -1.0
        prof[:, 0] = start + sign * prof[:, 0]
        prof[:, 1:] *= sign
        prof[-1, 0] = target
        return prof

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        self.start = np.array(start, dtype=float)
        self.target = np.array(target, dtype=float)
        self._gains(self.params)
        n = self.target.shape[0]
        self.st = np.zeros((n, NSTATE))
        self.st[:, MHAT] = self.priors["prior_mass_kg"]
        self.st[:, FCH] = self.priors["coulomb_n"]
        self.out = np.zeros((n, 3))
        self.ref, self.nref = np.zeros((n, 1, 4)), np.ones(n, dtype=np.int64)
        self._replan(np.arange(n), self.start)

    def _replan(self, sims, start) -> None:
        """New references for simulations ``sims`` from ``start``, beginning this period; simulations with one move
        and one plant (:meth:`limits` and :meth:`plan` read of a simulation its row of ``P`` alone) share one."""
        planned: dict = {}
        profiles: dict = {}
        limits, profs = [], []
        for i, s in zip(sims, start, strict=True):
            move = (float(s), float(self.target[i]))
            key = (*move, self.P[i].tobytes())
            if key not in planned:
                lim = self.limits(*move, int(i))
                planned[key] = lim, self.plan(*move, int(i), lim, profiles)
            limits.append(planned[key][0])
            profs.append(planned[key][1])
        n = self.target.shape[0]
        length = max([self.ref.shape[1]] + [pr.shape[0] for pr in profs])
        ref = np.zeros((n, length, 4))
        ref[:, :, 0] = self.ref[:, -1:, 0]
        ref[:, : self.ref.shape[1]] = self.ref
        wn = self.g[0]
        for i, pr, s, (_, accel, _) in zip(sims, profs, start, limits, strict=True):
            # the lag the governor allows: where the loop asks w^2 lag, the unplanned share of the force
            self.st[i, LAG_OK] = (1.0 - self.params.accel_fraction) / self.params.accel_fraction * accel / wn**2
            self.st[i, DIRECTION] = 1.0 if self.target[i] >= s else -1.0
            ref[i] = 0.0
            ref[i, :, 0] = self.target[i]
            ref[i, : pr.shape[0]] = pr
            self.nref[i] = pr.shape[0]
            self.st[i, TAU] = 0.0
        self.ref = ref

    def retarget(self, sims, target) -> None:
        """New set-points for simulations ``sims``: a new reference from the estimated position
        (planned from rest); the integral starts afresh."""
        sims = np.atleast_1d(np.asarray(sims))
        self.target[sims] = target
        self.st[sims, INTEG] = 0.0
        self._replan(sims, self.st[sims, XH].copy())

    def update(self, t: float) -> None:
        self.io.sample()
        _update(*self._args())

    def _args(self, i: slice | None = None) -> tuple:
        """The update's arguments, the per-simulation ones of simulations ``i`` (None: all)."""
        r = self.rows_of(i)
        io = self.io
        return (r(io.sim.qpos), io.qi, io.encoder.resolution_m, r(io.p_a), r(io.p_b), io.j, self.sens, r(io.noise),
                r(self.target), r(self.ref), r(self.nref), r(self.st), r(self.P), self.geo, self.g, self.vt,
                r(io.sim.layer.cmd), r(self.out))

    def native_calls(self) -> list | None:
        return chain(self.io.native_calls(), bind(_update, *self._args()))

    def native_calls_of(self, sim: int) -> list | None:
        return chain(self.io.native_calls_of(sim), bind(_update, *self._args(slice(sim, sim + 1))))

    def native_calls_each(self, nsim: int) -> list | None:
        return chain_each(self.io.native_calls_each(nsim), bind_each(_update, nsim, *self._args(EACH)))

    def signals(self) -> dict[str, np.ndarray]:
        return {"demand_ma": self.out[:, 0], "velocity_m_s": self.out[:, 1], "mass_kg": self.out[:, 2]}

    def report(self, sim: int = 0) -> dict:
        """The estimates at the end, the priors and gains the run used and the plant they came from."""
        p = self.params
        gains = {**self.priors, "bandwidth_hz": p.bandwidth_hz, "damping": p.damping,
                 "force_time_constant_s": p.force_time_constant_s,
                 "gravity_n": float(self.g[25])}
        out = {"mass_estimate_kg": float(self.st[sim, MHAT]), "coulomb_estimate_n": float(self.st[sim, FCH]),
               "breakaway_n": float(self.st[sim, FBH]), "gains": gains, "plant": self.plant.as_dict()}
        warnings = self._prior_warnings(sim)
        return {**out, "warnings": warnings} if warnings else out

    def _prior_warnings(self, sim: int) -> list[str]:
        """Where what the axis showed is more than :data:`PRIOR_FACTOR` times off the priors the controller used:
        which, by how much, and what to set. The Coulomb friction first: measured from the slides' momentum balance
        it needs no mass, while the mass estimate takes the friction prior as true."""
        axis, pr, st = self.io.axis, self.priors, self.st[sim]
        fc, m = float(st[FCH]), float(st[MHAT])
        fc_off = st[NMEASURED] > 0 and not 1 / PRIOR_FACTOR <= fc / pr["coulomb_n"] <= PRIOR_FACTOR
        if fc_off:
            return [f"trajectory: axis {axis} met {fc:.3g} N of Coulomb friction, {fc / pr['coulomb_n']:.2g} times the "
                    f"{pr['coulomb_n']:.3g} N its feed-forward and observer assumed (trajectory.coulomb_n; its mass "
                    f"estimate, {m:.3g} kg, takes that as true): --set trajectory.coulomb_n={fc:.3g}, or fit the "
                    "axis (excite, identify, --params)"]
        m0 = pr["prior_mass_kg"]
        if st[SXX] > 0 and not 1 / PRIOR_FACTOR <= m / m0 <= PRIOR_FACTOR:
            return [f"trajectory: axis {axis} moved {m:.3g} kg by its estimate, {m / m0:.2g} times the {m0:.3g} kg its "
                    f"reference was planned for (trajectory.prior_mass_kg): --set trajectory.prior_mass_kg={m:.3g}, "
                    "or fit the axis (excite, identify, --params)"]
        return []


SPEC = ControllerSpec(
    "trajectory", "jerk-limited reference, force loop on the chamber pressures, flow inversion, online mass",
    lambda io, config, period_s: Trajectory(config["trajectory"], io, period_s),
    params=TrajectoryParams, valve="proportional", unit="m", pressure=True,
    gains=lambda plant, params: {**plant_priors(plant, params), "gravity_n": plant.bias_n / plant.gear})
