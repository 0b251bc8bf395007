"""Compiled step of every pneumatic drive of every simulation.

Layout: parameters ``P`` and states ``S`` are ``(nsim, ndrive, n)`` arrays
indexed by the constants below, so a batch of simulations and a single one
(``nsim = 1``) run the same code. The equations are documented where they are
modelled: :mod:`.chamber`, :mod:`.valves`, :mod:`.tubes`, :mod:`.friction`; the scheme of the
step in :mod:`.layer`.

This module is over 400 lines because numba's cache checks only the file of a compiled function:
a function the step calls, kept in another module, can change without the cached step being
recompiled (a flow substep split out into its own file did, and a single simulation and a batch,
compiled at different times, then differed in the last bits). So the step's own functions live
here. The compiled loop a run uses (:func:`steps_with_mujoco`) is compiled ahead from every source
afresh, never from numba's cache (:mod:`pneumanip._native.objects`, ``dispatchers.compiling_ahead``); only the
layer's Python :meth:`~.layer.PneumaticLayer.step` (linearisation, tests) still loads :func:`step`
from numba's cache, which needs ``__pycache__``'s numba files removed when :func:`.orifice.iso_edge`,
the one function it calls elsewhere, is edited.
"""

import math

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.air import K_AIR, P_ATM, R_AIR
from pneumanip.actuators.friction import NMAP as NMAP_K
from pneumanip.actuators.orifice import iso_edge

# parameter indices
(
    AREA_A, AREA_B, STROKE, VDEAD_A, VDEAD_B, COUNT, X0,
    P_SUP, T_SUP, P_EXH, T_EXH,
    VKIND, C_MAX, B_CRIT, M_SUB, R_LAM, C_LEAK, TAU_SPOOL, HYST, FS_MA, LEVELS,
    DITHER_A, DITHER_HZ, Z1, Z2, Z3, Z4, POSITIONS, SW_DELAY,
    INV_C2_TA, INV_C2_TB, DELAY_STEPS,
    THERMO, NPOLY, HA_WALL, T_WALL,
    F_STATIC, F_COULOMB, V_STRIBECK, B_VISC, F_SCALE, F_GEAR, GEAR, SIGMA0, SIGMA1, DELAY_B,
    H_CONV, AWALL_A, AWALL_B, PERIM,
    SPOOL_DECAY, DECAY_DT, ROOT_SUP, ROOT_EXH, WINDOW_DECAY_A, WINDOW_DECAY_B, SUB_DECAY, SUB_N,
    FCV_A_IN, FCV_A_OUT, FCV_B_IN, FCV_B_OUT, CUSH_A_LEN, CUSH_A_INV2, CUSH_B_LEN, CUSH_B_INV2,
    DAMP_LO_X, DAMP_LO_C, DAMP_HI_X, DAMP_HI_C, DAMP_LO_F, DAMP_LO_K, DAMP_HI_F, DAMP_HI_K, RES_V, RES_C,
    NPAR,
) = range(77)
# derived, packed with the rest (columns.py) so no step recomputes them: SPOOL_DECAY = exp(-DECAY_DT / TAU_SPOOL),
# the spool's decay over one step of DECAY_DT (the timestep); ROOT_SUP, ROOT_EXH = sqrt(T_ISO6358 / T) of the
# supply's and the exhaust's temperature, the ISO 6358 flow's temperature factor of air coming from them;
# WINDOW_DECAY_A, _B = exp(-v0 / rho) of each port's window (:func:`_window`; v0 the fractional part of its line's
# delay in steps); SUB_DECAY = exp(-1 / (SUB_N rho)), the spool's decay over one of SUB_N substeps
# FCV_*: the inverse squared conductances the ports' flow control valves add to their supply (IN) and exhaust
# (OUT) edges; CUSH_*: each end's cushioning length and inverse squared conductance (0: none); DAMP_*: the end
# dampers' positions and damping (0: none), their return springs' preload (_F, N) and rate (_K, N/m); RES_V,
# RES_C: the reservoir's volume (0: none) and its line's conductance (:mod:`.plumbing`)

# columns of the per-drive index table
I_ACT, I_POS, I_VEL, I_FKIND, I_FID, I_SLEEP, I_TREE, NIDX = range(8)
# I_SLEEP: 1 where the drive may sleep (:data:`SLEEP`); I_TREE: 1 where its joint's tree may sleep in MuJoCo
# (:func:`_hold_trees`), else 0

# state indices
(
    PA, MA, PB, MB, XPREV, SPOOL, IPLAY, GOAL, PENDING, TIMER,
    SUPPLY_MASS, EXHAUST_MASS, CUM_A, CUM_B, FORCE, CURRENT, BUFPOS, S_EFF, SREF, Z_LUGRE, S_EFF_B,
    S_BUF_A, S_BUF_B, VPREV, P_RES,
    ASLEEP, SLEEP_T, SLEEP_CMD, QUIET, P_RATE, F_ENV, F_X, F_V,
    NSTATE,
) = range(34)
# DELAY_STEPS and S_EFF are port A's line delay (in steps, fractional) and the mean opening it sees over
# the coming step; DELAY_B and S_EFF_B port B's. S_BUF_A/B: that mean as the spool record gives it (S_EFF
# minus it is an override, e.g. a linearisation's, added to every substep's opening). P_RES: the reservoir's
# pressure (the valve's supply where the drive has one). ASLEEP: 1 while the drive sleeps (:data:`SLEEP`); SLEEP_T: the
# time since its chambers were last integrated, SLEEP_CMD the command it fell asleep under, QUIET the steps its valve
# and carriage have been still, P_RATE the fastest chamber's pressure rate over its last integration (Pa/s). F_ENV: the
# friction envelope last computed, at the clipped position F_X and the velocity F_V it was computed at (a step at the
# same two, a drive held still, reuses it: the same bits; 0 where none was computed)

# the valve record (BUF[..., k, :]) of each step: the spool at the step's start and its goal over the step
REC_S0, REC_GOAL = 0, 1

# scheme flags (PneumaticLayer.scheme): each a correction of the step, all on by default
SPOOL_EXACT = 1
"""Each substep sees the exact mean of the first-order spool over it, not the step's trapezoid mean."""
DELAY_INTERP = 2
"""Line delays are fractional (the spool record is integrated across step boundaries), not rounded."""
STRANG = 4
"""Compression and flow split symmetrically in each substep (second order), not compression first."""
DITHER_MID = 8
"""The hysteresis play also sees the dithered current at the step's middle (the goal holds that value over
the step), not only at its start."""
FLOW2 = 16
"""The flow substep's second-order remainder (:func:`flow_substep`), not the first-order scheme."""
VEL_EXTRAP = 32
"""Velocity-dependent forces (viscous, Stribeck envelope) at the velocity extrapolated to the step's start."""
REVERSAL = 64
"""A dry-friction reversal inside the coming step: its friction impulse split at the zero crossing."""
HALF_KICK = 256
"""The first step after a reset a half kick (``v(dt/2) = v(0) + a(0) dt/2``), so the leapfrog starts at second
order; without it MuJoCo's first step sets ``qvel = v(0) + a(0) dt``, which the next steps read as ``v(dt/2)``."""
SCHEME_ALL = SPOOL_EXACT | DELAY_INTERP | STRANG | DITHER_MID | FLOW2 | VEL_EXTRAP | REVERSAL | HALF_KICK
SLEEP = 512
"""Idle drives sleep (the compiled loop's runs, :attr:`.layer.PneumaticLayer.sleep`; not in :data:`SCHEME_ALL`, so the
layer's own :meth:`~.layer.PneumaticLayer.step` and a linearisation never do). A drive falls asleep once its valve's
goal cannot change under its command (an on/off valve with no switch pending; a proportional valve whose zone is flat
over the whole band the dither and the hysteresis play can reach), its spool and both ports' openings have settled on
that goal, the valve record holds nothing else, and its piston has moved less than :data:`SLEEP_X` a step, for
``nbuf + 1`` steps in a row. Asleep, it skips the chamber integration and the ports' windows: its chambers are
integrated over all the steps slept, with the same substep scheme over the longer step (the exponential flow substep
is exact on a linear relaxation at any length), whenever :data:`SLEEP_MAX_STEPS` steps have passed or its last rate
would move a chamber by more than :data:`SLEEP_P_LAG`. The force, friction, dither and valve record are stepped as
awake. It wakes, its chambers brought to the step first, when its command changes or its piston moves by
:data:`SLEEP_X` from where its chambers were last integrated (MuJoCo moving it: a force past breakaway, another
axis, a contact). Where its joint's tree may sleep in MuJoCo (:data:`I_TREE`), the loop lets the tree sleep only
while every drive on it sleeps and its joint's friction and ends hold it (:func:`_hold_trees`)."""
SLEEP_X = 1e-7
"""m of piston travel that wakes a sleeping drive: assumed, a two-hundredth of the gantry's 20 um encoder count."""
SLEEP_P_LAG = 100.0
"""Pa a sleeping drive's chamber pressure, as the layer's state holds it, may lag its true value by (its rate since its
last integration): under half of the default pressure sensor's 244 Pa step (:class:`.sensors.PressureSensor`), so
the sensor reads the same count or its neighbour."""
SLEEP_MAX_STEPS = 50
"""The most steps a sleeping drive's chambers go unintegrated: assumed, so that a rate that grows is seen within
50 ms."""
SLEEP_SETTLED = 1e-12
"""How close (as a share of full opening) spool and openings must be to the goal for a drive to sleep."""
MEAN_FORCE = 128
"""For the error budget only, not in :data:`SCHEME_ALL`: the pneumatic force extrapolated to the step's
middle, the mean force a predictor-corrector of the chamber states would apply."""

FRICTION_NONE, FRICTION_DOF, FRICTION_TENDON, FRICTION_LUGRE = 0, 1, 2, 3

_FN = {"cache": True, "error_model": "numpy"}
"""How the step's functions compile: numba's cache, and IEEE division (a zero divisor gives inf or nan, which the
step's check of the chambers reports) rather than Python's ZeroDivisionError, tested at every division. Its big
pieces (:func:`_simulation`, :func:`flow_substep`, :func:`_window`, :func:`.orifice.iso_edge`) are inlined into
one function (``inline="always"``), and ``_simulation`` into the compiled loop: numba passes an array as its
fields, and a call of ``step``, ``_simulation`` or ``flow_substep`` spilled some eighty words; the single axis' step
with ``mj_step`` is 20 % faster, the same bits. :func:`_chambers` (both chambers over one step, or over the steps a
sleeping drive slept) is a call, once a drive and step: inlined into the step and the run's end as well, it made
the loop's first compile 2.5 times as long (numba copies an inlined function's code at each place), for 1 % of
the step's time."""


@njit(**_FN)
def chamber_volumes(p, x):
    """Chamber volumes ``(V_A, V_B)``, m^3, at piston position ``x`` for parameters ``p`` (``(..., NPAR)``).

    ``V_A = V_dead,A + n A_A x``, ``V_B = V_dead,B + n A_B (stroke - x)``; the dead volumes
    hold every cylinder's end volume and the line (:meth:`PneumaticDrive.dead_volumes`).
    """
    return (p[..., VDEAD_A] + p[..., COUNT] * p[..., AREA_A] * x,
            p[..., VDEAD_B] + p[..., COUNT] * p[..., AREA_B] * (p[..., STROKE] - x))


@njit(**_FN)
def wall_conductances(p, x):
    """Heat conductances ``(hA_A, hA_B)`` of the two sides with their walls, W/K, at piston position ``x``.

    ``hA = hA_fixed + h (A_fixed + n pi D x)`` for side A (``stroke - x`` for B): the barrel wall
    the air touches follows the piston; ``A_fixed`` holds the end cap, the piston face and the
    line's inner wall (:mod:`.chamber`).
    """
    h = p[..., H_CONV]
    return (p[..., HA_WALL] + h * (p[..., AWALL_A] + p[..., PERIM] * x),
            p[..., HA_WALL] + h * (p[..., AWALL_B] + p[..., PERIM] * (p[..., STROKE] - x)))


@njit(**_FN)
def _phi12(z):
    """phi1(z) = (e^z - 1)/z and phi2(z) = (e^z - 1 - z)/z^2, accurate near 0."""
    if z > 50.0:
        z = 50.0
    if abs(z) < 1e-4:
        return 1.0 + z * (0.5 + z / 6.0), 0.5 + z * (1.0 / 6.0 + z / 24.0)
    e = math.expm1(z)
    return e / z, (e - z) / (z * z)


@njit(**_FN, inline="always")
def flow_substep(p, m, V, h, thermo, n, hA, Tw, p_s, T_s, C_s, p_e, T_e, C_e, b, msub, rlam, second=True,
                 root_s=-1.0, root_e=-1.0):
    """Advance one chamber at fixed volume ``V`` by ``h`` seconds of port flow.

    Two ports: a source (``p_s``, ``T_s``) through conductance ``C_s`` and a
    sink (``p_e``, ``T_e``) through ``C_e``. Returns ``(p_new, dm_s, dm_e)``,
    the new pressure and the masses that came in through each port.

    ``J`` is the slope of ``f`` along the path the chamber takes as air flows
    out (``p/m`` varies as ``p^(1 - 1/n)``: outflow, which leaves at the
    chamber's own temperature, expands the air left behind isentropically),
    not at frozen mass, so a linear flow law is integrated exactly. Where the
    chamber leaves that path (inflow and outflow together, heat exchange),
    the remainder ``r = df/dt - J f`` of the rate's true derivative along the
    state ``(p, m)`` enters as ``h^2 phi2(J h) r`` and each port's mass as
    ``h q + h^2 phi2 dq/dt``: the exponential Rosenbrock-Euler scheme with its
    second-order correction, exact to ``O(h^3)`` per substep. ``second=False``
    is the first-order scheme (``FLOW2`` off: outflow's temperature frozen in
    ``J``, no remainder). ``root_s``, ``root_e``: ``sqrt(T_ISO6358 / T)`` of the
    ports' temperatures where the caller has them (negative: computed here).
    """
    im = 1.0 / m
    T = p * V * im / R_AIR
    q1, d1, Tu1 = iso_edge(p_s, T_s, p, T, C_s, b, msub, rlam, root_s)
    q2, d2, Tu2 = iso_edge(p_e, T_e, p, T, C_e, b, msub, rlam, root_e)
    # each port's flow: its derivatives at fixed mass (qp) and at fixed pressure (qm); outflow leaves at
    # the chamber's temperature T = p V / (m R), and the ISO flow goes as T^(-1/2)
    qp1, qm1, qp2, qm2 = d1, 0.0, d2, 0.0
    qo = 0.0  # the outflow
    if q1 < 0.0:
        qo += q1
        if second:
            qp1 = d1 - 0.5 * q1 / p
            qm1 = 0.5 * q1 * im
    if q2 < 0.0:
        qo += q2
        if second:
            qp2 = d2 - 0.5 * q2 / p
            qm2 = 0.5 * q2 * im
    Q = q1 + q2
    r = 0.0
    if thermo == 0:
        c = K_AIR * R_AIR / V
        kpm = K_AIR * p * im
        f = 0.0
        J = 0.0  # along the isentropic path of outflow: (k p d + (k - 1) q / 2) / m, first order: (k - 1) q
        for q, d, qp, Tu in ((q1, d1, qp1, Tu1), (q2, d2, qp2, Tu2)):
            if q >= 0.0:
                f += c * q * Tu
                J += c * qp * Tu
            else:
                f += kpm * q
                J += (K_AIR * p * d + (0.5 if second else 1.0) * (K_AIR - 1.0) * q) * im
        if hA > 0.0:
            f += (K_AIR - 1.0) / V * hA * (Tw - T)
            J -= (K_AIR - 1.0) * hA * im / R_AIR
        if second:
            # df/dt - J f: the inflow's and the wall's departure from that path
            r = 0.5 * qo * im * (f - kpm * Q)
            if hA > 0.0:
                r += (K_AIR - 1.0) * hA * T * im / V * Q
    else:
        # p ~ (m/V)^n holds along every path: J is the exact slope, no remainder
        f = n * p * Q * im
        if second:
            qp1 += qm1 * m / (n * p)
            qp2 += qm2 * m / (n * p)
            qm1 = qm2 = 0.0
        J = ((n - 1.0) * Q + n * p * (qp1 + qp2)) * im
    ph1, ph2 = _phi12(J * h)
    hh = h * h * ph2
    return (p + f * h * ph1 + hh * r,
            h * q1 + hh * (qp1 * f + qm1 * Q),
            h * q2 + hh * (qp2 * f + qm2 * Q))


@njit(**_FN)
def _exp_neg(x):
    """``exp(-x)``, the same bits, without libm's slow underflow path (errno) where the result is 0: from
    ``x = 745.14`` (``exp(-x)`` below half the least subnormal) it is exactly 0, as libm returns."""
    if x > 746.0:
        return 0.0
    return math.exp(-x)


@njit(**_FN)
def _series(C, inv2):
    if C <= 0.0:
        return 0.0
    if inv2 <= 0.0:
        return C
    return C / math.sqrt(1.0 + inv2 * C * C)  # = (C^-2 + inv2)^-1/2, without overflow for tiny C


@njit(**_FN)
def _zone(i, z1, z2, z3, z4):
    a = (z2 - i) / (z2 - z1)
    a = min(max(a, 0.0), 1.0)
    c = (i - z3) / (z4 - z3)
    c = min(max(c, 0.0), 1.0)
    return a - c


@njit(**_FN)
def _trapezoid(s0, goal, decay):
    """A step's mean spool by the trapezoid of its ends (``SPOOL_EXACT`` off)."""
    return 0.5 * (s0 + (goal + (s0 - goal) * decay))


@njit(**_FN, inline="always")
def _window(BUF, i, j, w0, nbuf, start, rho, exact, decay, e_frac):
    """The valve records a port sees over one step that starts ``start <= 0`` steps from the start of
    the record at ring index ``w0`` (``-start`` is the line delay, ``L / (c dt)``).

    Returns ``(v0, a0, g0, a1, g1, base, whole, e0, moving)``: the start within the first record, the
    first and second records' start spool and goal, the first record's integral (in steps) up to
    ``v0`` and over all of it, ``exp(-v0 / rho)``, and whether either record's spool moves (else no
    exponential is needed). Each record's spool is ``goal + (s0 - goal) exp(-u / rho)``, ``u`` in
    steps from its start, ``rho = tau / dt``: its integral to ``v`` is
    ``goal v + (s0 - goal) rho (1 - exp(-v / rho))``. ``e_frac``: ``exp(-v0 / rho)`` where the caller has it
    (:data:`WINDOW_DECAY_A`), else negative.
    """
    m0 = math.floor(start)
    v0 = start - m0
    r0 = (w0 + int(m0)) % nbuf
    a0, g0 = BUF[i, j, r0, REC_S0], BUF[i, j, r0, REC_GOAL]
    a1, g1 = a0, g0
    if m0 < 0.0:
        r1 = r0 + 1 if r0 + 1 < nbuf else 0
        a1, g1 = BUF[i, j, r1, REC_S0], BUF[i, j, r1, REC_GOAL]
    moving = exact and (a0 != g0 or a1 != g1)
    e0 = 1.0
    if moving and v0 > 0.0:
        e0 = e_frac if e_frac >= 0.0 else math.exp(-v0 / rho)
    if exact:
        base = g0 * v0 + (a0 - g0) * rho * (1.0 - e0)
        whole = g0 + (a0 - g0) * rho * (1.0 - decay)
    else:
        base = _trapezoid(a0, g0, decay) * v0
        whole = _trapezoid(a0, g0, decay)
    return v0, a0, g0, a1, g1, base, whole, e0, moving


@njit(**_FN)
def _window_integral(v, ev, v0, a0, g0, a1, g1, base, whole, rho, exact, decay):
    """Integral of the spool a port sees from the window's start ``v0`` to ``v <= v0 + 1`` (steps from the
    first record's start); ``ev = exp(-v_loc / rho)`` at ``v``'s offset in its own record."""
    if v <= 1.0:
        if exact:
            return g0 * v + (a0 - g0) * rho * (1.0 - ev) - base
        return _trapezoid(a0, g0, decay) * v - base
    if exact:
        return whole - base + g1 * (v - 1.0) + (a1 - g1) * rho * (1.0 - ev)
    return whole - base + _trapezoid(a1, g1, decay) * (v - 1.0)


@njit(**_FN)
def _next_e(ev, v_prev, v, q, rho, decay, moving):
    """``exp(-v_loc / rho)`` at ``v`` from its value at ``v_prev`` (``q = exp(-(v - v_prev) / rho)``), the
    local offset restarting in the second record."""
    if not moving:
        return 1.0
    if v_prev <= 1.0 < v:
        if decay > 1e-200:
            return ev * q / decay
        return math.exp(-(v - 1.0) / rho)
    return ev * q


@njit(**_FN, inline="always")
def _spool_constants(p, h, scheme):
    """The spool's constants over a step of ``h`` s: ``(decay, rho, da, db, ewa, ewb, packed)``, its decay
    ``exp(-h / tau)``, ``rho = tau / h``, the ports' line delays in steps (rounded where ``DELAY_INTERP`` is off),
    their windows' packed exponentials (:data:`WINDOW_DECAY_A`; -1: computed where needed) and whether ``h`` is the
    step the packed exponentials hold for."""
    packed = h == p[DECAY_DT]
    decay = p[SPOOL_DECAY] if packed else math.exp(-h / p[TAU_SPOOL])
    rho = p[TAU_SPOOL] / h
    da, db = p[DELAY_STEPS], p[DELAY_B]
    ewa, ewb = (p[WINDOW_DECAY_A], p[WINDOW_DECAY_B]) if packed else (-1.0, -1.0)
    if (scheme & DELAY_INTERP) == 0:
        da = math.floor(da + 0.5)
        db = math.floor(db + 0.5)
        ewa = ewb = -1.0
    return decay, rho, da, db, ewa, ewb, packed


@njit(**_FN)
def _chambers(p, s, BUF, i, j, nbuf, xc, h_int, nsub, scheme):
    """Both chambers of drive ``j`` of simulation ``i`` (parameters ``p``, state ``s``) over the ``h_int`` s since
    its last integration, the piston going from ``XPREV`` to ``xc`` (clipped to the stroke): one step, or the steps
    a sleeping drive slept, every record the ports see then holding its settled goal."""
    stroke = p[STROKE]
    exact = (scheme & SPOOL_EXACT) != 0
    decay, rho, da, db, ewa, ewb, packed = _spool_constants(p, h_int, scheme)
    off_a = s[S_EFF] - s[S_BUF_A]  # an override of the opening seen (0 unless written)
    off_b = s[S_EFF_B] - s[S_BUF_B]
    w_last = int(s[BUFPOS]) - 1  # the record of the previous call's step (a ring: no division, it is slow)
    if w_last < 0:
        w_last = nbuf - 1
    cmax = p[C_MAX]
    cl = p[C_LEAK]
    x_old = min(max(s[XPREV], 0.0), stroke)
    pa_from, pb_from = s[PA], s[PB]
    h = h_int / nsub
    thermo = int(p[THERMO])
    gam = K_AIR if thermo == 0 else p[NPOLY]
    strang = (scheme & STRANG) != 0
    flow2 = (scheme & FLOW2) != 0
    npoly, t_wall, p_sup, t_sup, p_exh, t_exh = p[NPOLY], p[T_WALL], p[P_SUP], p[T_SUP], p[P_EXH], p[T_EXH]
    b_crit, m_sub, r_lam, root_sup, root_exh = p[B_CRIT], p[M_SUB], p[R_LAM], p[ROOT_SUP], p[ROOT_EXH]
    va_old, vb_old = chamber_volumes(p, x_old)
    # what each port sees of the spool over this step: its line delay back along the records
    # (lines of one length: one window for both)
    same = da == db
    va0, aa0, ga0, aa1, ga1, basea, wholea, ea, mova = _window(BUF, i, j, w_last, nbuf, -da, rho, exact,
                                                               decay, ewa)
    vb0, ab0, gb0, ab1, gb1, baseb, wholeb, eb, movb = va0, aa0, ga0, aa1, ga1, basea, wholea, ea, mova
    if not same:
        vb0, ab0, gb0, ab1, gb1, baseb, wholeb, eb, movb = _window(BUF, i, j, w_last, nbuf, -db, rho, exact,
                                                                   decay, ewb)
    q = 1.0
    if mova or movb:
        q = p[SUB_DECAY] if packed and nsub == p[SUB_N] else math.exp(-1.0 / (nsub * rho))
    ia = ib = 0.0
    pa, ma, pb, mb = s[PA], s[MA], s[PB], s[MB]
    cum_a, cum_b, sup, exh = s[CUM_A], s[CUM_B], s[SUPPLY_MASS], s[EXHAUST_MASS]
    # the edges' series restrictions: line, flow control valve; cushions below, by position
    inv_pa, inv_ae = p[INV_C2_TA] + p[FCV_A_IN], p[INV_C2_TA] + p[FCV_A_OUT]
    inv_pb, inv_be = p[INV_C2_TB] + p[FCV_B_IN], p[INV_C2_TB] + p[FCV_B_OUT]
    cush_a, cush_b = p[CUSH_A_LEN], p[CUSH_B_LEN]
    res_v = p[RES_V]
    p_res = s[P_RES] if res_v > 0.0 else p_sup
    for k in range(nsub):
        if exact or k == 0:
            u0 = k / nsub if exact else 0.0
            u1 = (k + 1) / nsub if exact else 1.0
            ea = _next_e(ea, va0 + u0, va0 + u1, q, rho, decay, mova)
            ia1 = _window_integral(va0 + u1, ea, va0, aa0, ga0, aa1, ga1, basea, wholea, rho, exact, decay)
            mean_a = (ia1 - ia) / (u1 - u0)
            mean_b = mean_a
            if not same:
                eb = _next_e(eb, vb0 + u0, vb0 + u1, q, rho, decay, movb)
                ib1 = _window_integral(vb0 + u1, eb, vb0, ab0, gb0, ab1, gb1, baseb, wholeb, rho, exact,
                                       decay)
                mean_b = (ib1 - ib) / (u1 - u0)
                ib = ib1
            ia = ia1
            se = off_a + mean_a
            se_b = off_b + mean_b
            o_ae, o_be = cmax * max(-se, 0.0) + cl, cmax * max(se_b, 0.0) + cl
            c_pa = _series(cmax * max(se, 0.0) + cl, inv_pa)
            c_ae = _series(o_ae, inv_ae)
            c_pb = _series(cmax * max(-se_b, 0.0) + cl, inv_pb)
            c_be = _series(o_be, inv_be)
        if strang:  # the flow at the substep's middle volume: compress there, flow, compress on
            xk = x_old + (xc - x_old) * (k + 0.5) / nsub
        else:
            xk = x_old + (xc - x_old) * (k + 1) / nsub
        va, vb = chamber_volumes(p, xk)
        ha, hb = wall_conductances(p, xk)
        if va != va_old:  # a piston at rest compresses nothing (and pow is the substep's dearest call)
            pa *= (va_old / va) ** gam
        if vb != vb_old:
            pb *= (vb_old / vb) ** gam
        va_old = va
        vb_old = vb
        c_ae_k, c_be_k = c_ae, c_be
        if cush_a > 0.0 and xk < cush_a:  # air leaving an end within its cushion passes the cushion
            c_ae_k = _series(o_ae, inv_ae + p[CUSH_A_INV2])
        if cush_b > 0.0 and xk > stroke - cush_b:
            c_be_k = _series(o_be, inv_be + p[CUSH_B_INV2])
        pa, dsa, dea = flow_substep(
            pa, ma, va, h, thermo, npoly, ha, t_wall, p_res, t_sup, c_pa, p_exh, t_exh, c_ae_k,
            b_crit, m_sub, r_lam, flow2, root_sup, root_exh,
        )
        pb, dsb, deb = flow_substep(
            pb, mb, vb, h, thermo, npoly, hb, t_wall, p_res, t_sup, c_pb, p_exh, t_exh, c_be_k,
            b_crit, m_sub, r_lam, flow2, root_sup, root_exh,
        )
        if res_v > 0.0:  # the reservoir: refilled from the supply, drawn by both supply edges
            q_res = iso_edge(p_sup, t_sup, p_res, t_sup, p[RES_C], b_crit, m_sub, r_lam, root_sup)[0]
            p_res += R_AIR * t_sup / res_v * (q_res * h - dsa - dsb)
        ma += dsa + dea
        mb += dsb + deb
        cum_a += dsa + dea
        cum_b += dsb + deb
        sup += dsa + dsb
        exh -= dea + deb
    if strang:
        va, vb = chamber_volumes(p, xc)
        if va != va_old:
            pa *= (va_old / va) ** gam
        if vb != vb_old:
            pb *= (vb_old / vb) ** gam
    s[PA], s[MA], s[PB], s[MB] = pa, ma, pb, mb
    s[CUM_A], s[CUM_B], s[SUPPLY_MASS], s[EXHAUST_MASS] = cum_a, cum_b, sup, exh
    if res_v > 0.0:
        s[P_RES] = p_res
    s[P_RATE] = max(abs(pa - pa_from), abs(pb - pb_from)) / h_int


@njit(**_FN, inline="always")
def _simulation(i, P, S, MAP, BUF, cmd, pos, vel_src, ctrl, fdof, ften, idx, t, dt, nsub, scheme):
    """Every drive of simulation ``i``; returns 0, or 1 + the flat index of its first failed drive.

    The piston position is ``GEAR * pos[i, I_POS] - X0`` and its velocity ``GEAR * vel_src[i, I_VEL]``:
    ``pos, vel_src`` are ``qpos, qvel`` for joint transmissions (GEAR the actuator's gear), else
    MuJoCo's ``actuator_length, actuator_velocity`` (GEAR 1).
    """
    ndrive = S.shape[1]
    nmap = MAP.shape[2]
    nbuf = BUF.shape[2]
    bad = 0
    hz_last, sin_t, sin_mid = math.nan, 0.0, 0.0  # the dither's phase at t and t + dt/2: one per frequency
    for j in range(ndrive):
        p = P[i, j]
        s = S[i, j]
        a = idx[j, I_ACT]
        x = p[GEAR] * pos[i, idx[j, I_POS]] - p[X0]
        vel = p[GEAR] * vel_src[i, idx[j, I_VEL]]
        stroke = p[STROKE]
        xc = min(max(x, 0.0), stroke)
        cnt = p[COUNT]
        # 1. chambers from the previous call to t
        exact = (scheme & SPOOL_EXACT) != 0
        decay, rho, da, db, ewa, ewb, _ = _spool_constants(p, dt, scheme)
        c = cmd[i, j]
        sleeps = (scheme & SLEEP) != 0 and idx[j, I_SLEEP] != 0
        h_int = dt  # the time this call integrates the chambers over: one step, or (asleep) every step slept
        off_a = s[S_EFF] - s[S_BUF_A]  # an override of the opening seen (0 unless written)
        off_b = s[S_EFF_B] - s[S_BUF_B]
        integrate = not math.isnan(s[XPREV])
        if s[ASLEEP] != 0.0:
            pend = s[SLEEP_T] + dt
            wake = c != s[SLEEP_CMD] or abs(x - s[XPREV]) > SLEEP_X or off_a != 0.0 or off_b != 0.0 \
                or not sleeps  # a step that does not sleep (the layer's own, a state's copy) wakes it
            if wake or pend > (SLEEP_MAX_STEPS - 0.5) * dt or s[P_RATE] * (pend + dt) > SLEEP_P_LAG:
                h_int, s[SLEEP_T] = pend, 0.0
                if wake:
                    s[ASLEEP], s[QUIET] = 0.0, 0.0
            else:
                s[SLEEP_T], integrate = pend, False
        x_from = s[XPREV]
        if integrate:
            _chambers(p, s, BUF, i, j, nbuf, xc, h_int, nsub, scheme)
        # 2. force at t, friction envelope for the coming step
        force = cnt * (s[PA] * p[AREA_A] - s[PB] * p[AREA_B] - P_ATM * (p[AREA_A] - p[AREA_B]))
        v_at_t = vel
        vp = s[VPREV]
        if (scheme & VEL_EXTRAP) != 0 and not math.isnan(vp):
            v_at_t = 1.5 * vel - 0.5 * vp
        s[VPREV] = vel
        f_applied = force
        if (scheme & MEAN_FORCE) != 0 and s[FORCE] != 0.0:
            f_applied = 1.5 * force - 0.5 * s[FORCE]
        s[FORCE] = force
        ctrl[i, a] = f_applied - p[B_VISC] * v_at_t
        if p[DAMP_HI_C] > 0.0 and x > p[DAMP_HI_X] and v_at_t > 0.0:  # end dampers, towards their ends only
            ctrl[i, a] -= p[DAMP_HI_C] * v_at_t
        if p[DAMP_LO_C] > 0.0 and x < p[DAMP_LO_X] and v_at_t < 0.0:
            ctrl[i, a] -= p[DAMP_LO_C] * v_at_t
        if x > p[DAMP_HI_X] and (p[DAMP_HI_F] > 0.0 or p[DAMP_HI_K] > 0.0):  # their return springs, either way
            ctrl[i, a] -= p[DAMP_HI_F] + p[DAMP_HI_K] * (x - p[DAMP_HI_X])
        if x < p[DAMP_LO_X] and (p[DAMP_LO_F] > 0.0 or p[DAMP_LO_K] > 0.0):
            ctrl[i, a] += p[DAMP_LO_F] + p[DAMP_LO_K] * (p[DAMP_LO_X] - x)
        fk = idx[j, I_FKIND]
        if fk != 0:
            v_env = vel if fk == FRICTION_LUGRE else v_at_t
            if s[F_ENV] != 0.0 and xc == s[F_X] and v_env == s[F_V]:  # held still: the envelope as computed
                env = s[F_ENV]
            else:
                u = xc / stroke * (nmap - 1)
                k0 = min(int(u), nmap - 2)
                w = u - k0
                mp = MAP[i, j, k0] * (1.0 - w) + MAP[i, j, k0 + 1] * w
                r = v_env / p[V_STRIBECK]
                env = p[F_SCALE] * mp * (p[F_COULOMB] + (p[F_STATIC] - p[F_COULOMB]) * _exp_neg(r * r))
                s[F_ENV], s[F_X], s[F_V] = env, xc, v_env
            if (scheme & REVERSAL) != 0 and fk != FRICTION_LUGRE and vel * vp > 0.0 and abs(vel) < abs(vp) \
                    and abs(vp) > 1e-4 * p[V_STRIBECK]:
                theta = vel / (vp - vel)
                if theta < 1.0:
                    ctrl[i, a] -= 2.0 * theta * math.copysign(env, vel)
            if fk == FRICTION_DOF:
                fdof[i, idx[j, I_FID]] = p[F_GEAR] * env
            elif fk == FRICTION_TENDON:
                ften[i, idx[j, I_FID]] = p[F_GEAR] * env
            else:  # LuGre: bristle deflection z over the coming step at this velocity, exactly
                z = s[Z_LUGRE]
                rate = p[SIGMA0] * abs(vel) / max(env, 1e-12)
                if rate * dt > 1e-12:
                    z_ss = math.copysign(env / p[SIGMA0], vel)
                    z_new = z_ss + (z - z_ss) * _exp_neg(rate * dt)
                else:
                    z_new = z + vel * dt
                s[Z_LUGRE] = z_new
                ctrl[i, a] -= p[SIGMA0] * z_new + p[SIGMA1] * (z_new - z) / dt
        # 3. the valve under the new command, for the coming step
        goal_before = s[SREF]
        constant = True  # the goal cannot change under this command
        if p[VKIND] == 0.0:
            levels = p[LEVELS]
            code = min(max(math.floor(c + 0.5), 0.0), levels)
            cur0 = code * p[FS_MA] / levels
            hz = p[DITHER_HZ]
            if hz != hz_last:  # drives dithered at one frequency share its sines
                hz_last = hz
                sin_t = math.sin(2.0 * math.pi * hz * t)
                sin_mid = math.sin(2.0 * math.pi * hz * (t + 0.5 * dt))
            cur = cur0 + p[DITHER_A] * sin_t
            half = 0.5 * p[HYST]
            if cur > s[IPLAY] + half:
                s[IPLAY] = cur - half
            elif cur < s[IPLAY] - half:
                s[IPLAY] = cur + half
            s[CURRENT] = cur
            if (scheme & DITHER_MID) != 0:
                # the play at the step's middle too: its goal holds for the step, centred on the dither
                cur = cur0 + p[DITHER_A] * sin_mid
                if cur > s[IPLAY] + half:
                    s[IPLAY] = cur - half
                elif cur < s[IPLAY] - half:
                    s[IPLAY] = cur + half
            if s[ASLEEP] != 0.0:  # the zone is flat over every play the current can reach: the goal it slept on
                goal = s[SREF]
            else:
                goal = _zone(s[IPLAY], p[Z1], p[Z2], p[Z3], p[Z4])
            if sleeps and s[ASLEEP] == 0.0:  # the play stays within the current's swing, widened by half its width
                reach = abs(p[DITHER_A]) + half
                constant = _zone(cur0 - reach, p[Z1], p[Z2], p[Z3], p[Z4]) == _zone(cur0 + reach, p[Z1], p[Z2],
                                                                                     p[Z3], p[Z4])
        else:
            want = 1.0 if c > 0.5 else (-1.0 if c < -0.5 else 0.0)
            if p[POSITIONS] == 2.0 and want == 0.0:
                want = s[PENDING]
            if want != s[PENDING]:
                s[PENDING] = want
                s[TIMER] = p[SW_DELAY]
            rest = s[TIMER]
            if rest < 1e-9 * dt:  # the delay has run out: the spool moves in the coming step
                s[GOAL] = s[PENDING]
            s[TIMER] -= dt
            goal = s[GOAL]
            if rest < (1.0 - 1e-9) * dt and goal != s[PENDING]:  # it runs out within the step: the goal's mean
                goal += (s[PENDING] - goal) * (1.0 - rest / dt)  # over the step, so the delay is not rounded
            constant = s[PENDING] == goal
        s[SREF] = goal
        s_old = s[SPOOL]
        s_new = goal + (s_old - goal) * decay
        s[SPOOL] = s_new
        # the step's record; each port sees the spool through its own line's transport delay
        w = int(s[BUFPOS])
        BUF[i, j, w, REC_S0] = s_old
        BUF[i, j, w, REC_GOAL] = goal
        # the mean each port will see over the coming step; at its end the offset in the second record is
        # v0 again, so exp(-v0 / rho) serves (or the decay, when the window is one record). Asleep, every record
        # in the window holds the settled goal: the means stay as they are
        asleep = s[ASLEEP] != 0.0
        if not asleep:
            va0, aa0, ga0, aa1, ga1, basea, wholea, ea, mova = _window(BUF, i, j, w, nbuf, -da, rho, exact, decay, ewa)
            ea = ea if va0 > 0.0 else decay
            s[S_EFF] = s[S_BUF_A] = _window_integral(va0 + 1.0, ea, va0, aa0, ga0, aa1, ga1, basea, wholea, rho, exact,
                                                     decay)
            if da == db:
                s[S_EFF_B] = s[S_BUF_B] = s[S_EFF]
            else:
                vb0, ab0, gb0, ab1, gb1, baseb, wholeb, eb, movb = _window(BUF, i, j, w, nbuf, -db, rho, exact, decay,
                                                                           ewb)
                eb = eb if vb0 > 0.0 else decay
                s[S_EFF_B] = s[S_BUF_B] = _window_integral(vb0 + 1.0, eb, vb0, ab0, gb0, ab1, gb1, baseb, wholeb, rho,
                                                           exact, decay)
        s[BUFPOS] = w + 1 if w + 1 < nbuf else 0  # the ring's next record (no division: every step's)
        if integrate or s[ASLEEP] == 0.0:  # asleep, XPREV stays where the chambers were last integrated
            s[XPREV] = x
        if sleeps and not asleep:
            still = integrate and abs(x - x_from) <= SLEEP_X and off_a == 0.0 and off_b == 0.0
            s[QUIET] = s[QUIET] + 1.0 if still and constant and goal == goal_before else 0.0
            if s[QUIET] > nbuf and abs(s_new - goal) <= SLEEP_SETTLED and abs(s[S_EFF] - goal) <= SLEEP_SETTLED \
                    and abs(s[S_EFF_B] - goal) <= SLEEP_SETTLED:
                s[ASLEEP], s[SLEEP_T], s[SLEEP_CMD] = 1.0, 0.0, c
        # 4. physically possible?
        if bad == 0:
            pmax = 10.0 * p[P_SUP]
            if not (s[PA] > 0.0 and s[PA] < pmax and s[PB] > 0.0 and s[PB] < pmax
                    and s[MA] > 0.0 and s[MB] > 0.0 and math.isfinite(x) and math.isfinite(vel)):
                bad = 1 + i * ndrive + j
    return bad



# one compiled version for every caller: qpos, qvel and ctrl are strided views in a batch and contiguous rows
# for one simulation; typed as any layout, both run the same machine code (and numba compiles it once)
_STEP_ARRAYS = ("float64[:, :, ::1], float64[:, :, ::1], float64[:, :, ::1], float64[:, :, :, ::1], float64[:, ::1], "
                "float64[:, :], float64[:, :], float64[:, :], float64[:, :], float64[:, :], int64[:, ::1]")
_STEP_SIGNATURE = f"int64({_STEP_ARRAYS}, float64, float64, int64, int64)"


@njit(_STEP_SIGNATURE, **_FN)
def step(P, S, MAP, BUF, cmd, pos, vel, ctrl, fdof, ften, idx, t, dt, nsub, scheme):
    """One MuJoCo step of every drive; returns 0, or 1 + the flat index of a failed drive.

    Called after the positions and velocities of time ``t`` are known and
    before MuJoCo integrates to ``t + dt``: it brings the chambers from the
    previous call to ``t`` (volumes follow the piston from the previous
    position to this one), writes the force of the pressures at ``t`` and the
    friction envelope, then moves the valve under the new command for the
    coming step.
    """
    bad = 0
    for i in range(S.shape[0]):
        b = _simulation(i, P, S, MAP, BUF, cmd, pos, vel, ctrl, fdof, ften, idx, t, dt, nsub, scheme)
        if bad == 0:
            bad = b
    return bad


@njit(**_FN)
def _catch_up(P, S, BUF, nsub, scheme):
    """Every sleeping drive's chambers of the loop's simulation brought to the last step, as an awake drive's are
    (:func:`steps_with_mujoco` called for no step: the end of a run; integrated in two pieces rather than one, steps
    that followed would differ in their last bits). Its piston is where its chambers were last integrated (it moved
    less than :data:`SLEEP_X` since, else it had woken)."""
    nbuf = BUF.shape[2]
    for j in range(S.shape[1]):  # the loop's one simulation, row 0 (a literal 0, as the step passes: one compile)
        s = S[0, j]
        if s[ASLEEP] != 0.0 and s[SLEEP_T] > 0.0:
            p = P[0, j]
            _chambers(p, s, BUF, 0, j, nbuf, min(max(s[XPREV], 0.0), p[STROKE]), s[SLEEP_T], nsub, scheme)
            s[SLEEP_T] = 0.0


# MuJoCo's C functions and raw-memory access for compiled code, bound by bind_mujoco() before the loop below compiles
_mj_step = _mj_fwd_position = _mj_fwd_velocity = _mj_integrate_pos = _mj_solve_m = None
_f64_at = _i64_at = _f64_pointer_at = _i32_pointer_at = _i64_pointer_at = carray = None


def mujoco_library() -> tuple[str]:
    """The path of MuJoCo's C library, whose functions :func:`steps_with_mujoco` calls by name."""
    from pathlib import Path

    import mujoco

    return (str(next(Path(mujoco.__file__).parent.glob("libmujoco.so*"))),)


def bind_mujoco() -> None:
    """Make MuJoCo's C ``mj_step``, ``mj_fwdPosition``, ``mj_fwdVelocity``, ``mj_integratePos`` and ``mj_solveM``
    callable from compiled code
    (its library's symbols loaded into numba's JIT and each declared by name, not by address, so the compiled
    loop can be cached), and define the reads of raw memory :func:`steps_with_mujoco` needs: an address as
    a ``float64*`` or ``int64*``, and the ``float64*``, ``int32*`` or ``int64*`` stored at an address (a pointer field
    of ``mjData``; ``int64*`` to read doubles as their bits)."""
    global _mj_step, _mj_fwd_position, _mj_fwd_velocity, _mj_integrate_pos, _mj_solve_m
    global _f64_at, _i64_at, _f64_pointer_at, _i32_pointer_at, _i64_pointer_at, carray
    if _mj_step is not None:
        return
    import llvmlite.binding as llvm
    from numba import carray, types
    from numba.extending import intrinsic

    llvm.load_library_permanently(mujoco_library()[0])
    _mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))
    _mj_fwd_position = types.ExternalFunction("mj_fwdPosition", types.void(types.intp, types.intp))
    _mj_fwd_velocity = types.ExternalFunction("mj_fwdVelocity", types.void(types.intp, types.intp))
    _mj_integrate_pos = types.ExternalFunction("mj_integratePos",
                                               types.void(types.intp, types.intp, types.intp, types.float64))
    _mj_solve_m = types.ExternalFunction("mj_solveM",
                                         types.void(types.intp, types.intp, types.intp, types.intp, types.int32))

    def cast_to(target, load_first):
        @intrinsic
        def at(typingctx, address):
            def codegen(context, builder, signature, args):
                pointer_type = context.get_value_type(target)
                if load_first:  # the word at the address is itself the pointer
                    word = builder.load(builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.intp))))
                    return builder.inttoptr(word, pointer_type)
                return builder.inttoptr(args[0], pointer_type)

            return target(types.intp), codegen

        return at

    _f64_at = cast_to(types.CPointer(types.float64), False)
    _i64_at = cast_to(types.CPointer(types.int64), False)
    _f64_pointer_at = cast_to(types.CPointer(types.float64), True)
    _i32_pointer_at = cast_to(types.CPointer(types.int32), True)
    _i64_pointer_at = cast_to(types.CPointer(types.int64), True)


# the frame steps_with_mujoco reads (int64[NFRAME]): the layer's arrays by address, sizes, the step, the offsets
# of the mjData and mjModel fields it uses (pneumanip._native.mjbatch.field_offsets), and its results' arrays
(
    FR_P, FR_S, FR_MAP, FR_BUF, FR_CMD, FR_IDX, FR_DT, FR_BAD, FR_DONE,
    FR_NSIM, FR_NDRIVE, FR_NBUF, FR_NQ, FR_NV, FR_NU, FR_NTENDON,
    FR_NSTEP, FR_NSUB, FR_SCHEME, FR_JOINT_MODE,
    FR_D_TIME, FR_D_QPOS, FR_D_QVEL, FR_D_CTRL, FR_D_ALEN, FR_D_AVEL, FR_M_FDOF, FR_M_FTEN,
    FR_FAILED, FR_KICK, FR_SCRATCH, FR_STOPS,
    FR_TREES, FR_D_APPLIED, FR_D_BIAS, FR_D_PASSIVE,
    FR_FROZEN, FR_FRESH, FR_NTREE, FR_NBODY, FR_D_TREE_ASLEEP, FR_D_XFRC,
    NFRAME,
) = range(43)
# FR_FAILED: set to 1 by any simulation that failed (each writes the same value), cleared by the caller.
# FR_KICK: (nsim,) int64, 1 where the next step is the first after a reset (cleared by it); FR_SCRATCH: (nsim, nv)
# float64, the loop's own; FR_STOPS: (nsim, ndrive, NSTOP) float64, each drive's joint's end stops (:func:`_end_stops`;
# ST_LO, ST_HI the joint's range wherever it has one, -inf and inf where not, ST_RIGID 1 where the loop stops it
# there); FR_TREES: 1 where some drive's tree may sleep in MuJoCo (:func:`_hold_trees`). FR_FROZEN: 1 where a step
# of the model with every tree asleep may be taken without MuJoCo (:func:`_frozen`; the caller's to set before each
# call), FR_FRESH: (nsim,) int64, 1 where no step has been taken since the caller set it (the loop clears it);
# FR_NTREE, FR_NBODY the model's trees and bodies, FR_D_TREE_ASLEEP and FR_D_XFRC the offsets of mjData's
# ``tree_asleep`` and ``xfrc_applied``
ST_LO, ST_HI, ST_RIGID, ST_X, ST_R, NSTOP = range(6)


@njit("void(intp, intp, int32, intp)", cfunc=True, cache=True, before=bind_mujoco, libraries=mujoco_library)
def steps_with_mujoco(model, data, sim, frame_address):
    """``nstep`` times :func:`step` on simulation ``sim``'s rows of the layer's arrays, then MuJoCo's
    ``mj_step`` on its ``mjData``, as a C function ``void(const mjModel*, mjData*, int, void*)``.

    One function for one simulation (called with its ``MjData``, ``sim = 0``) and for a batch (MuJoCo's
    ``mjfBatchFunc``, which ``mjb_apply`` runs on the batch's threads with each simulation's state loaded
    into ``data``): the same calls, so the same bits. The time is MuJoCo's ``d->time``. Where a drive fails
    it stops before that step's ``mj_step``; ``bad[sim]`` is then :func:`step`'s flag for the whole batch
    (``1 + sim * ndrive + drive``) and ``done[sim]`` the steps it did. Without ``joint_mode`` the positions
    are the actuators' lengths, made current after each step by MuJoCo's position and velocity stages (a
    batch must then be persistent to keep them between calls). ``model`` is the simulation's own model
    (its friction loss is written here; a batch expands that field, so no other simulation sees it)."""
    fr = carray(_i64_at(frame_address), (NFRAME,))
    nsim, ndrive, nbuf = fr[FR_NSIM], fr[FR_NDRIVE], fr[FR_NBUF]
    P = carray(_f64_at(fr[FR_P] + 8 * sim * ndrive * NPAR), (1, ndrive, NPAR))
    S = carray(_f64_at(fr[FR_S] + 8 * sim * ndrive * NSTATE), (1, ndrive, NSTATE))
    MAP = carray(_f64_at(fr[FR_MAP] + 8 * sim * ndrive * NMAP_K), (1, ndrive, NMAP_K))
    BUF = carray(_f64_at(fr[FR_BUF] + 8 * sim * ndrive * nbuf * 2), (1, ndrive, nbuf, 2))
    cmd = carray(_f64_at(fr[FR_CMD] + 8 * sim * ndrive), (1, ndrive))
    idx = carray(_i64_at(fr[FR_IDX]), (ndrive, NIDX))
    bad_out = carray(_i64_at(fr[FR_BAD]), (nsim,))
    done_out = carray(_i64_at(fr[FR_DONE]), (nsim,))
    dt = carray(_f64_at(fr[FR_DT]), (1,))[0]
    joint_mode = fr[FR_JOINT_MODE] != 0
    if joint_mode:
        pos = carray(_f64_pointer_at(data + fr[FR_D_QPOS]), (1, fr[FR_NQ]))
        vel = carray(_f64_pointer_at(data + fr[FR_D_QVEL]), (1, fr[FR_NV]))
    else:
        pos = carray(_f64_pointer_at(data + fr[FR_D_ALEN]), (1, fr[FR_NU]))
        vel = carray(_f64_pointer_at(data + fr[FR_D_AVEL]), (1, fr[FR_NU]))
    ctrl = carray(_f64_pointer_at(data + fr[FR_D_CTRL]), (1, fr[FR_NU]))
    fdof = carray(_f64_pointer_at(model + fr[FR_M_FDOF]), (1, fr[FR_NV]))
    ften = carray(_f64_pointer_at(model + fr[FR_M_FTEN]), (1, fr[FR_NTENDON]))
    time = carray(_f64_at(data + fr[FR_D_TIME]), (1,))
    nsub, scheme = fr[FR_NSUB], fr[FR_SCHEME]
    kick = carray(_i64_at(fr[FR_KICK]), (nsim,))
    nv = fr[FR_NV]
    qvel = carray(_f64_pointer_at(data + fr[FR_D_QVEL]), (nv,))
    half = fr[FR_SCRATCH] + 8 * sim * nv  # the half kick's correction, (nv,)
    dv = carray(_f64_at(half), (nv,))
    stops = carray(_f64_at(fr[FR_STOPS] + 8 * sim * ndrive * NSTOP), (ndrive, NSTOP))
    trees = fr[FR_TREES] != 0
    applied = carray(_f64_pointer_at(data + fr[FR_D_APPLIED]), (nv,))
    bias = carray(_f64_pointer_at(data + fr[FR_D_BIAS]), (nv,))
    passive = carray(_f64_pointer_at(data + fr[FR_D_PASSIVE]), (nv,))
    frozen_ok = fr[FR_FROZEN] != 0
    fresh = carray(_i64_at(fr[FR_FRESH]), (nsim,))
    tree_asleep = carray(_i32_pointer_at(data + fr[FR_D_TREE_ASLEEP]), (fr[FR_NTREE] if frozen_ok else 0,))
    # qfrc_applied and xfrc_applied as their bits, for _frozen
    applied_bits = carray(_i64_pointer_at(data + fr[FR_D_APPLIED]), (nv if frozen_ok else 0,))
    xfrc_bits = carray(_i64_pointer_at(data + fr[FR_D_XFRC]), (6 * fr[FR_NBODY] if frozen_ok else 0,))
    if fr[FR_NSTEP] == 0:  # no step: the sleeping drives' chambers brought to the last one (the run's end)
        _catch_up(P, S, BUF, nsub, scheme)
    for k in range(fr[FR_NSTEP]):
        # step()'s one simulation, inlined (0.2 us a step less than a call, the same bits; and step's own version, for
        # Python's calls, is not compiled for this loop)
        bad = _simulation(0, P, S, MAP, BUF, cmd, pos, vel, ctrl, fdof, ften, idx, time[0], dt, nsub, scheme)
        if bad:
            bad_out[sim] = bad + sim * ndrive
            done_out[sim] = k
            fr[FR_FAILED] = 1
            return
        if trees:
            _hold_trees(P, S, idx, stops, pos, ctrl, fdof, applied, bias, passive)
        first = kick[sim] != 0 and (scheme & HALF_KICK) != 0
        kick[sim] = 0
        if first:
            for d in range(nv):
                dv[d] = qvel[d]
        if joint_mode:
            for j in range(ndrive):
                stops[j, ST_X] = pos[0, idx[j, I_POS]]
        if frozen_ok and fresh[sim] == 0 and not first and _frozen(tree_asleep, applied_bits, xfrc_bits):
            time[0] += dt  # MuJoCo's step of a model whose every tree sleeps, and stays asleep: its time alone
        else:
            _mj_step(model, data)
        fresh[sim] = 0
        if first:  # v(dt/2) = v(0) + dt a(0) / 2, x(dt) = x(0) + dt v(dt/2): half of MuJoCo's kick taken back
            for d in range(nv):
                dv[d] = 0.5 * (dv[d] - qvel[d])
                qvel[d] += dv[d]
            _mj_integrate_pos(model, carray(_i64_at(data + fr[FR_D_QPOS]), (1,))[0], half, dt)
        if not joint_mode:
            _mj_fwd_position(model, data)
            _mj_fwd_velocity(model, data)
        if first:  # the velocity history: v(-dt/2) = 2 v(0) - v(dt/2), for the extrapolation to v(dt)
            for j in range(ndrive):
                S[0, j, VPREV] = 2.0 * S[0, j, VPREV] - P[0, j, GEAR] * vel[0, idx[j, I_VEL]]
        if joint_mode:
            _end_stops(model, data, P, S, stops, idx, pos, qvel, half, dv, dt)
    done_out[sim] = fr[FR_NSTEP]


@njit(**_FN, inline="always")
def _frozen(tree_asleep, applied_bits, xfrc_bits):
    """Whether MuJoCo's next step would only advance the time: every tree asleep, and nothing that wakes one
    (``qfrc_applied`` and ``xfrc_applied`` bytewise zero, as MuJoCo compares them: a ``-0.0`` wakes; read here as
    the doubles' bits, ``int64``, which are zero for ``0.0`` alone).

    Such a step changes no other field of ``mjData`` (its stage timers' counts aside): a sleeping tree's
    positions, velocities and every quantity computed from them stay frozen, whatever the controls, until a
    tree wakes. The caller takes it only where the model can hold nothing else that moves (no plugin, no
    callback, no sensor but of frozen quantities, :meth:`~pneumanip.actuators.layer.PneumaticLayer.frozen_steps`)
    and never as the first step since Python last ran (which may have changed anything)."""
    if tree_asleep.shape[0] == 0:
        return False
    for t in range(tree_asleep.shape[0]):
        if tree_asleep[t] < 0:
            return False
    bits = 0
    for d in range(applied_bits.shape[0]):
        bits |= applied_bits[d]
    for k in range(xfrc_bits.shape[0]):  # no early exit: the loop vectorises
        bits |= xfrc_bits[k]
    return bits == 0


@njit(**_FN, inline="always")
def _hold_trees(P, S, idx, stops, qpos, ctrl, fdof, applied, bias, passive):
    """Keep awake in MuJoCo the tree of every drive that is awake or whose joint its friction and its ends may not
    hold, before ``mj_step``: ``-0.0`` in ``qfrc_applied`` at the joint's dof, which wakes a sleeping tree in that
    step's position stage and keeps an awake one from falling asleep (MuJoCo compares the field bytewise to zero),
    and adds nothing to any force; ``0.0`` lets it sleep. A dof whose ``qfrc_applied`` is not zero (the user's) is
    left as it is: MuJoCo keeps its tree awake itself.

    A sleeping drive's joint is held while the net force on it ``N = qfrc_passive - qfrc_bias + gear ctrl`` (every
    drive on the dof; at rest, with the tree frozen, only the drives' forces change) keeps within its dry friction
    ``F`` (its ``frictionloss``, the envelope at rest) less the most the sleeping drives' forces may lag their
    chambers, ``m = |gear| n (A_A + A_B)`` :data:`SLEEP_P_LAG`: ``|N| <= F - m``; at the lower end of its range
    ``N <= F - m`` (the end takes the rest), at the upper ``N >= m - F``. So the tree wakes before the force
    could break the joint away, which a frozen tree would not show the layer."""
    ndrive = idx.shape[0]
    for j in range(ndrive):
        if idx[j, I_TREE] == 0:
            continue
        d = idx[j, I_VEL]
        hold = S[0, j, ASLEEP] == 0.0
        if not hold:
            net = passive[d] - bias[d]
            room = fdof[0, d]
            for i in range(ndrive):
                if idx[i, I_VEL] == d:
                    p = P[0, i]
                    net += p[GEAR] * ctrl[0, idx[i, I_ACT]]
                    room -= abs(p[GEAR]) * p[COUNT] * (p[AREA_A] + p[AREA_B]) * SLEEP_P_LAG
            x = qpos[0, idx[j, I_POS]]
            held = abs(net) <= room or (x <= stops[j, ST_LO] and net <= room) or (x >= stops[j, ST_HI]
                                                                                  and net >= -room)
            hold = not held
        if applied[d] == 0.0:
            applied[d] = -0.0 if hold else 0.0


@njit(**_FN, inline="always")
def _end_stops(model, data, P, S, stops, idx, qpos, qvel, scratch, col, dt):
    """Rigid, perfectly inelastic end stops on the drives' joints, after ``mj_step`` (``stops``: ``(ndrive,
    NSTOP)``, the joint's range, whether it is a stop, its ``qpos`` before the step and the pending rest of
    an impact's step).

    A joint past its range hit the stop a fraction ``theta`` into the step's drift: it ends the step at rest at
    the stop, ``r = (1 - theta) dt`` after the impact. The next step starts it from rest under that step's
    forces (MuJoCo's dry friction holding it, or not), ``qvel = a dt``; when that pushes it off, the impact's
    rest ``r`` is added: ``qvel = a (r + dt/2)``, ``x = stop + a r^2/2 + dt qvel``, the motion from rest at the
    impact's instant. Velocities change by impulses along the joint's dof, ``qvel += lambda M^-1 e_d`` (``M``
    factorised at the step's start; ``col`` the ``(nv,)`` scratch at address ``scratch``); other dofs keep the
    step's positions (exact where their inertia is decoupled from the joint's).
    """
    nv = col.shape[0]
    for j in range(stops.shape[0]):
        if stops[j, ST_RIGID] == 0.0:
            continue
        q, d = idx[j, I_POS], idx[j, I_VEL]
        lo, hi = stops[j, ST_LO], stops[j, ST_HI]
        r = stops[j, ST_R]
        stops[j, ST_R] = -1.0
        x = qpos[0, q]
        if r >= 0.0 and lo <= x <= hi:  # pushed off the stop by this step's forces: from the impact's instant
            edge = lo if stops[j, ST_X] <= lo else hi
            a = qvel[d] / dt
            _unit_response(model, data, scratch, col, d)
            target = a * (r + 0.5 * dt)
            qpos[0, q] = edge + 0.5 * a * r * r + dt * target
            lam = (target - qvel[d]) / col[d]
            for k in range(nv):
                qvel[k] += lam * col[k]
            for i in range(stops.shape[0]):  # its velocity history as if it had left the stop smoothly
                if idx[i, I_VEL] == d:
                    S[0, i, VPREV] = P[0, i, GEAR] * a * (r - 0.5 * dt)
            continue
        if lo <= x <= hi:
            continue
        edge, away = (lo, 1.0) if x < lo else (hi, -1.0)
        x0 = stops[j, ST_X]
        theta = (edge - x0) / (x - x0) if (x0 - edge) * away > 0.0 else 0.0
        qpos[0, q] = edge
        if qvel[d] != 0.0:
            _unit_response(model, data, scratch, col, d)
            lam = -qvel[d] / col[d]
            for k in range(nv):
                qvel[k] += lam * col[k]
            qvel[d] = 0.0
        stops[j, ST_R] = (1.0 - min(max(theta, 0.0), 1.0)) * dt
        for i in range(stops.shape[0]):  # every drive on this joint: at rest
            if idx[i, I_VEL] == d:
                S[0, i, VPREV] = 0.0


@njit(**_FN, inline="always")
def _unit_response(model, data, scratch, col, d):
    """``col = M^-1 e_d``: the velocities a unit impulse along dof ``d`` gives (``col`` the array at ``scratch``)."""
    for k in range(col.shape[0]):
        col[k] = 0.0
    col[d] = 1.0
    _mj_solve_m(model, data, scratch, scratch, np.int32(1))


def loop_frame(P, S, MAP, BUF, cmd, idx, dt_cell, bad, done, kick, scratch, stops, model, nsub: int, joint_mode: bool,
                offsets: dict, fresh) -> np.ndarray:
    """The frame :func:`steps_with_mujoco` reads: the addresses of the layer's arrays (C-contiguous, kept
    alive by the caller), ``dt_cell`` (``(1,)``: the step), the ``(nsim,)`` int64 ``bad`` and ``done`` it
    writes, the ``(nsim,)`` int64 ``kick`` (1: the next step is a first, :data:`HALF_KICK`) and its ``(nsim, nv)``
    float64 ``scratch``, the ``(nsim, ndrive, NSTOP)`` float64 ``stops``, the model's sizes and ``offsets`` of the
    ``mjData``/``mjModel`` fields (``pneumanip._native.mjbatch``), the ``(nsim,)`` int64 ``fresh``.
    ``FR_NSTEP`` and ``FR_SCHEME`` are the caller's to set before each call."""
    arrays = {FR_P: P, FR_S: S, FR_MAP: MAP, FR_BUF: BUF, FR_CMD: cmd, FR_IDX: idx, FR_DT: dt_cell, FR_BAD: bad,
              FR_DONE: done, FR_KICK: kick, FR_SCRATCH: scratch, FR_STOPS: stops, FR_FRESH: fresh}
    frame = np.zeros(NFRAME, np.int64)
    for k, a in arrays.items():
        if not a.flags.c_contiguous:
            raise ValueError("steps_with_mujoco reads C-contiguous arrays")
        frame[k] = a.ctypes.data
    frame[[FR_NSIM, FR_NDRIVE, FR_NBUF]] = S.shape[0], S.shape[1], BUF.shape[2]
    frame[[FR_NQ, FR_NV, FR_NU, FR_NTENDON]] = model.nq, model.nv, model.nu, model.ntendon
    frame[FR_NSUB], frame[FR_JOINT_MODE] = nsub, int(joint_mode)
    frame[FR_TREES] = int(joint_mode and bool(np.any(idx[:, I_TREE])))
    frame[FR_NTREE], frame[FR_NBODY] = model.ntree, model.nbody
    for k, name in ((FR_D_TIME, "d.time"), (FR_D_QPOS, "d.qpos"), (FR_D_QVEL, "d.qvel"), (FR_D_CTRL, "d.ctrl"),
                    (FR_D_ALEN, "d.actuator_length"), (FR_D_AVEL, "d.actuator_velocity"),
                    (FR_M_FDOF, "m.dof_frictionloss"), (FR_M_FTEN, "m.tendon_frictionloss"),
                    (FR_D_APPLIED, "d.qfrc_applied"), (FR_D_BIAS, "d.qfrc_bias"), (FR_D_PASSIVE, "d.qfrc_passive"),
                    (FR_D_TREE_ASLEEP, "d.tree_asleep"), (FR_D_XFRC, "d.xfrc_applied")):
        frame[k] = offsets[name]
    return frame


def empty_state(nsim: int, ndrive: int) -> np.ndarray:
    """A zeroed state array with no previous position (first call skips integration)."""
    S = np.zeros((nsim, ndrive, NSTATE))
    S[:, :, XPREV] = np.nan
    S[:, :, VPREV] = np.nan
    return S
