"""A proportional valve's flow law as a pressure-difference rate, and its inverse: the opening for a rate.

With opening ``s >= 0`` (supply to A, B to exhaust; the other two edges leak) the chamber
balances (:mod:`pneumanip.actuators.chamber`) give for ``p = p_A - p_B``::

    p' - (compression) = gamma R T [q_A / V_A - q_B / V_B]
                       = G+(p_A, p_B) C_ser(C_max s + C_leak) + L+(p_A, p_B),
    G+ = gamma R T [phi(p_s, p_A) / V_A + phi(p_B, p_e) / V_B],

with ``phi(p_u, p_d)`` the ISO 6358 mass flow per unit sonic conductance
(:func:`~pneumanip.actuators.orifice.iso6358_mass_flow`), ``C_ser`` the valve edge in series
with the line (``C^-2 = C_edge^-2 + C_tube^-2``) and ``L+`` the leaking edges; the mirror
image for ``s < 0``. :meth:`FlowLaw.opening` solves this for ``s``; a controller then turns
the opening into a current inside the valve's linear zones
(:meth:`~pneumanip.actuators.valves.ProportionalValve.current_for_opening`) and a DAC code.
``T`` is the supply temperature (the chambers' is not measured), ``gamma`` the chambers'
exponent (``k = 1.4`` adiabatic, else the polytropic ``n``).

The volumes are the drive's own, :meth:`~pneumanip.actuators.drive.PneumaticDrive.chamber_volumes`,
at the piston position the joint coordinate gives (:func:`volumes_at_joint`).

The formulas are compiled once, per simulation on a row of numbers (:func:`plant_row`:
:func:`opening_at`, :func:`rate_at`, :func:`chamber_rates_at`), for the controllers' compiled
updates; :class:`FlowLaw` runs the same functions over arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.air import R_AIR
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.orifice import _iso_flow
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.errors import ConfigError


def volumes_at_joint(drive: PneumaticDrive, gear: float, q) -> tuple[np.ndarray, np.ndarray]:
    """``(V_A, V_B)`` of ``drive`` (m^3) with its actuator's joint at ``q`` (rad or m), as the layer counts them.

    The piston is at ``x = gear q - length_at_zero`` clipped to the stroke (as the layer clips
    it), and the volumes are :meth:`PneumaticDrive.chamber_volumes` there.

    Args:
      drive: the drive.
      gear: the actuator's gear (the lever ``l`` of a hinge, 1 for a slide).
      q: joint coordinate(s), any shape.
    """
    x = np.clip(gear * np.asarray(q, dtype=float) - drive.length_at_zero_m, 0.0, drive.cylinder.stroke_m)
    return drive.chamber_volumes(x)


def _inv2(c: float) -> float:
    return 0.0 if math.isinf(c) else 1.0 / c**2


# --- the flow law compiled, one simulation's row of numbers -----------------------------------
P_S, P_E, T_S, GRT, C_MAX, C_LEAK, INV2_A, INV2_B, B_ISO, M_ISO, R_LAM = range(11)
NPLANT = 11


def plant_row(drive: PneumaticDrive) -> np.ndarray:
    """``(NPLANT,)`` what the flow law reads of ``drive``: supply, exhaust, temperature, ``gamma R T``, the
    valve's conductances and ISO 6358 parameters, the lines' ``C_tube^-2``."""
    va = drive.valve
    return np.array([drive.supply_pa, drive.exhaust_pa, drive.supply_temperature_k,
                     drive.thermo.gamma * R_AIR * drive.supply_temperature_k, va.conductance, va.leak_conductance,
                     _inv2(drive.tube_a.conductance), _inv2(drive.tube_b.conductance), va.critical_ratio,
                     va.subsonic_index, va.laminar_ratio])


@njit(cache=True)
def piston_volumes(va0, vb0, area_a, area_b, stroke, x):
    """``(V_A, V_B)``, m^3, at piston position ``x`` of a cylinder with dead volumes ``va0``, ``vb0`` (its lines'
    included) and piston areas ``area_a``, ``area_b`` (times its count): the rule of
    :meth:`~pneumanip.actuators.drive.PneumaticDrive.chamber_volumes`, compiled for the controllers."""
    return va0 + area_a * x, vb0 + area_b * (stroke - x)


@njit(cache=True)
def _phi(p_u, p_d, T, b, m, r_lam):
    """ISO 6358 mass flow per unit sonic conductance from ``p_u`` to ``p_d``, kg/s per m^3/(s Pa); negative where
    ``p_d > p_u`` (a chamber past its supply or exhaust flows back, as :func:`.orifice.signed_mass_flow`)."""
    if p_u >= p_d:
        return _iso_flow(p_u, p_d, T, 1.0, b, m, r_lam)
    return -_iso_flow(p_d, p_u, T, 1.0, b, m, r_lam)


@njit(cache=True)
def _series(c, inv2):
    """Edge in series with a line: ``(c^-2 + inv2)^-1/2``, written to be exact at c = 0."""
    return c / math.sqrt(1.0 + inv2 * c * c)


@njit(cache=True)
def _flows(s, pa, pb, P):
    """Mass flows (kg/s) into A and B at opening ``s``."""
    ps, pe, T, cm, cl = P[P_S], P[P_E], P[T_S], P[C_MAX], P[C_LEAK]
    i2a, i2b, b, m, rl = P[INV2_A], P[INV2_B], P[B_ISO], P[M_ISO], P[R_LAM]
    up, dn = max(s, 0.0), max(-s, 0.0)
    qa = _series(cm * up + cl, i2a) * _phi(ps, pa, T, b, m, rl) - _series(cm * dn + cl, i2a) * _phi(pa, pe, T, b, m, rl)
    qb = _series(cm * dn + cl, i2b) * _phi(ps, pb, T, b, m, rl) - _series(cm * up + cl, i2b) * _phi(pb, pe, T, b, m, rl)
    return qa, qb


@njit(cache=True)
def chamber_rates_at(s, pa, pb, va, vb, P):
    """Rates of ``p_A`` and ``p_B`` (Pa/s) the flows make at opening ``s``, volumes ``va``, ``vb``."""
    qa, qb = _flows(s, pa, pb, P)
    return P[GRT] * qa / va, P[GRT] * qb / vb


@njit(cache=True, any_layout=True)  # planning calls it from Python (compiled ahead), updates from compiled code
def rate_at(s, pa, pb, va, vb, P):
    """Pressure-difference rate (Pa/s) the flows make at opening ``s``."""
    qa, qb = _flows(s, pa, pb, P)
    return P[GRT] * (qa / va - qb / vb)


@njit(cache=True)
def opening_at(u, pa, pb, va, vb, P):
    """``(s, saturated)``: the opening in [-1, 1] that makes the rate ``u`` (Pa/s), and whether ``u`` is past
    full opening (:meth:`FlowLaw.opening`)."""
    if not (u == u and pa == pa and pb == pb and va == va and vb == vb):
        return math.nan, False  # an input that is not a number: neither is the opening (no comparison hides it)
    ps, pe, T, grt, cm, cl = P[P_S], P[P_E], P[T_S], P[GRT], P[C_MAX], P[C_LEAK]
    i2a, i2b, b, m, rl = P[INV2_A], P[INV2_B], P[B_ISO], P[M_ISO], P[R_LAM]
    lk_a, lk_b = _series(cl, i2a), _series(cl, i2b)
    ps_a, ps_b = _phi(ps, pa, T, b, m, rl), _phi(ps, pb, T, b, m, rl)
    pe_a, pe_b = _phi(pa, pe, T, b, m, rl), _phi(pb, pe, T, b, m, rl)
    # s >= 0: P->A and B->E open, A->E and P->B leak; s < 0: P->B and A->E open, P->A and B->E leak
    ga_p, gb_p = grt * ps_a / va, grt * pe_b / vb
    l_p = -grt * (lk_a * pe_a / va + lk_b * ps_b / vb)
    ga_n, gb_n = grt * pe_a / va, grt * ps_b / vb
    l_n = grt * (lk_a * ps_a / va + lk_b * pe_b / vb)
    r0 = (ga_p * lk_a + gb_p * lk_b) + l_p  # the rate at s = 0
    if u >= r0:
        ga, gb, want, sign = ga_p, gb_p, u - l_p, 1.0
    else:
        ga, gb, want, sign = ga_n, gb_n, l_n - u, -1.0
    g = ga + gb
    if not g > 1e-300:
        # opening moves the rate away from the demand or not at all (a chamber past the supply or below the
        # exhaust, so an edge flows backwards, or no pressure difference across the edges): closed, and
        # saturated if the demand is past what the leaks make
        return 0.0 * sign, want > 0.0
    i2 = (ga * i2a + gb * i2b) / g  # exact when the lines are equal
    cs = want / g
    if cs < 0.0:
        cs = 0.0
    d = 1.0 - i2 * cs * cs
    c = cs / math.sqrt(d if d > 1e-300 else 1e-300) if d > 0.0 else math.inf
    if i2a != i2b:  # refined by Newton's method (the rate is monotone in c while both flows run forward)
        closed_form, c_full = c, 10.0 * (cm + cl)
        if c > c_full:
            c = c_full
        for _ in range(3):
            fa, fb = 1.0 + i2a * c * c, 1.0 + i2b * c * c
            f = ga * c / math.sqrt(fa) + gb * c / math.sqrt(fb) - want
            df = ga / fa**1.5 + gb / fb**1.5
            c = c - f / (df if df > 1e-300 else 1e-300)
            if c < 0.0:
                c = 0.0
        if c != c:  # a chamber past the supply or below the exhaust (a flow backwards): Newton ran off
            c = closed_form
    mag = (c - cl) / cm
    saturated = mag >= 1.0
    if mag < 0.0:
        mag = 0.0
    elif mag > 1.0:
        mag = 1.0
    return sign * mag, saturated


@njit(cache=True, any_layout=True)  # FlowLaw's methods call it from Python: compiled ahead
def _over(what, a, b_, c, va, vb, rows, P, out0, out1):
    """:func:`opening_at` (``what`` 0: out0 the opening, out1 1.0 where saturated), :func:`rate_at` (1) or
    :func:`chamber_rates_at` (2) of each element, with row ``rows[k]`` of ``P``."""
    for k in range(a.shape[0]):
        row = P[rows[k]]
        if what == 0:
            out0[k], sat = opening_at(a[k], b_[k], c[k], va[k], vb[k], row)
            out1[k] = 1.0 if sat else 0.0
        elif what == 1:
            out0[k] = rate_at(a[k], b_[k], c[k], va[k], vb[k], row)
        else:
            out0[k], out1[k] = chamber_rates_at(a[k], b_[k], c[k], va[k], vb[k], row)


def _geometry(d: PneumaticDrive):
    """What :func:`volumes_at_joint` reads of a drive."""
    return d.cylinder, d.tube_a.volume_m3, d.tube_b.volume_m3, d.length_at_zero_m


class FlowLaw:
    """The pressure-difference rate a proportional valve makes, and the opening for a demand.

    Rate of ``p = p_A - p_B`` from the flows at opening ``s`` (module docstring)::

        r(s) = gamma R T [(q_PA - q_AE) / V_A - (q_PB - q_BE) / V_B],
        q_edge = C_ser(C_edge(s)) phi(p_up, p_down),   C_edge = C_max max(+-s, 0) + C_leak.

    ``FlowLaw(drive, lever_m)`` has scalar parameters and takes inputs of any (broadcastable)
    shape; :meth:`from_drives` one drive per simulation, with ``(nsim,)`` parameters, and
    inputs ``(nsim,)``. With equal drives both give bit-identical results.

    Args:
      drive: the drive; its valve must be a :class:`ProportionalValve`.
      lever_m: the actuator's gear (``actuator_length = l phi``), for the volumes.

    Attributes:
      drives: the drives, one (scalar law) or ``nsim``.
      c_max, c_leak: full-opening and leakage conductance of one edge, m^3/(s Pa).
      b, m, r_lam: ISO 6358 critical ratio, subsonic index, laminar ratio.
      inv2_a, inv2_b: the lines' ``C_tube^-2``, (s Pa / m^3)^2 (0 for no line).
      p_s, p_e: supply and exhaust pressure, Pa absolute.
      T: supply temperature, K.
      gamma: the chambers' exponent.
      gRT: ``gamma R T``, J/kg.
      (each a float, or ``(nsim,)`` from :meth:`from_drives`: the drives' numbers, for reading)
      P: ``(ndrive, NPLANT)`` what the compiled law reads, a :func:`plant_row` per drive.

    Raises:
      ConfigError: the drive's valve is not a :class:`ProportionalValve`.
    """

    def __init__(self, drive: PneumaticDrive, lever_m: float):
        self._bind((drive,), lever_m, per_sim=False)

    @classmethod
    def from_drives(cls, drives: Sequence[PneumaticDrive], lever_m: float) -> FlowLaw:
        """The flow law of ``nsim`` simulations, simulation i with ``drives[i]``; parameters ``(nsim,)``.

        Raises:
          ConfigError: no drives, or a drive whose valve is not a :class:`ProportionalValve`.
        """
        law = cls.__new__(cls)
        law._bind(tuple(drives), lever_m, per_sim=True)
        return law

    def _bind(self, drives: tuple[PneumaticDrive, ...], lever_m: float, *, per_sim: bool) -> None:
        if not drives:
            raise ConfigError("FlowLaw.from_drives: drives must hold one drive per simulation, got none")
        for d in drives:
            if not isinstance(d.valve, ProportionalValve):
                raise ConfigError(f"drive {d.name!r}: the arm's LQR needs a ProportionalValve, "
                                  f"got {type(d.valve).__name__} (FlowLaw inverts a proportional valve's flow)")
        self.drives, self.lever_m, self.nsim, self._per_sim = drives, float(lever_m), len(drives), per_sim

        def values(f):
            return np.array([f(d) for d in drives], dtype=float) if per_sim else float(f(drives[0]))

        self.c_max = values(lambda d: d.valve.conductance)
        self.c_leak = values(lambda d: d.valve.leak_conductance)
        self.b = values(lambda d: d.valve.critical_ratio)
        self.m = values(lambda d: d.valve.subsonic_index)
        self.r_lam = values(lambda d: d.valve.laminar_ratio)
        self.inv2_a = values(lambda d: _inv2(d.tube_a.conductance))
        self.inv2_b = values(lambda d: _inv2(d.tube_b.conductance))
        self.p_s = values(lambda d: d.supply_pa)
        self.p_e = values(lambda d: d.exhaust_pa)
        self.T = values(lambda d: d.supply_temperature_k)
        self.gamma = values(lambda d: d.thermo.gamma)
        self.gRT = self.gamma * R_AIR * self.T
        self.P = np.array([plant_row(d) for d in drives])  # what the compiled law reads, a row per drive
        # the volumes: one drive's formula per distinct geometry (usually one for the whole batch)
        geometry: dict = {}
        for i, d in enumerate(drives):
            geometry.setdefault(_geometry(d), (d, []))[1].append(i)
        self._volume_groups = [(d, np.array(idx)) for d, idx in geometry.values()]

    def _each(self, what: int, a, pa, pb, angle_rad) -> tuple[np.ndarray, np.ndarray]:
        """The compiled law (``_over``'s ``what``) of every element, the inputs broadcast with the drives' rows."""
        va, vb = self.volumes(angle_rad)
        rows = np.arange(self.nsim) if self._per_sim else np.zeros((), np.int64)
        arrays = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, pa, pb, va, vb)), rows)
        flat = [np.array(x).ravel() for x in arrays]  # copies: broadcast views are not to be written
        out0, out1 = np.empty(flat[0].size), np.empty(flat[0].size)
        _over(what, *flat, self.P, out0, out1)
        shape = arrays[0].shape
        return out0.reshape(shape)[()], out1.reshape(shape)[()]  # numbers for numbers, as numpy gives

    def volumes(self, angle_rad) -> tuple[np.ndarray, np.ndarray]:
        """``(V_A, V_B)`` at ``angle_rad``, m^3 (:func:`volumes_at_joint`); ``(nsim,)`` for several geometries."""
        if len(self._volume_groups) == 1:
            return volumes_at_joint(self._volume_groups[0][0], self.lever_m, angle_rad)
        q = np.asarray(angle_rad, dtype=float)
        if q.ndim > 1 or q.size not in (1, self.nsim):
            raise ConfigError(f"FlowLaw.volumes: angle_rad must be a scalar or ({self.nsim},), got shape {q.shape}")
        q = np.broadcast_to(q, (self.nsim,))
        va, vb = np.empty(self.nsim), np.empty(self.nsim)
        for d, idx in self._volume_groups:
            va[idx], vb[idx] = volumes_at_joint(d, self.lever_m, q[idx])
        return va, vb

    def chamber_rates(self, s, pa, pb, angle_rad) -> tuple[np.ndarray, np.ndarray]:
        """Rates of ``p_A`` and ``p_B`` (Pa/s) the flows make at opening ``s``; all ``(nsim,)``."""
        return self._each(2, s, pa, pb, angle_rad)

    def rate(self, s, pa, pb, angle_rad) -> np.ndarray:
        """Pressure-difference rate (Pa/s) the flows make at opening ``s``; all ``(nsim,)``."""
        return self._each(1, s, pa, pb, angle_rad)[0]

    def opening(self, u, pa, pb, angle_rad) -> tuple[np.ndarray, np.ndarray]:
        """Opening ``s`` in [-1, 1] that makes the rate ``u`` (Pa/s) at these pressures.

        For ``s >= 0`` the rate is ``G_A C_ser,A(c) + G_B C_ser,B(c) + L`` with ``c = C_max s +
        C_leak`` (``G`` the active edges' rate per unit conductance, ``L`` the leaking edges');
        solved for ``c`` in closed form when both lines are equal, refined by Newton's method
        where they are not (the rate is monotone in ``c``); the mirror image for ``s < 0``
        (:func:`opening_at`).

        Returns:
          ``(s, saturated)``: ``(nsim,)`` openings and whether the demand exceeded full opening.
        """
        s, saturated = self._each(0, u, pa, pb, angle_rad)
        return s, saturated != 0.0
