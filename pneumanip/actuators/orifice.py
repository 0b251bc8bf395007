"""Mass flow through an orifice: ISO 6358 and the seed's nozzle form, eq. (20).

ISO 6358 (sonic conductance ``C`` in m^3/(s Pa), critical pressure ratio ``b``,
subsonic index ``m``; ``r = p_d / p_u``)::

    q_m = C p_u rho0 sqrt(T0 / T_u)                                r <= b   (choked)
    q_m = C p_u rho0 sqrt(T0 / T_u) [1 - ((r - b)/(1 - b))^2]^m    b < r <= r_lam
    q_m = q_m(r_lam) (1 - r) / (1 - r_lam)                         r_lam < r <= 1

with ``rho0 = 1.185 kg/m^3`` and ``T0 = 293.15 K``. The last line is a laminar
region: the ISO curve has an infinite slope at ``r = 1``, which real flow does
not (it turns laminar) and which an implicit integrator cannot use. It keeps the
flow continuous at ``r_lam`` and makes it vanish linearly as ``r -> 1``.

The seed's eq. (20), a nozzle of area ``S`` (``Y`` its flow function)::

    q_m = S p_u sqrt(2 / (R T_u)) Y(r)
    Y = sqrt(k/(k-1) (r^(2/k) - r^((k+1)/k)))          r > r_c = (2/(k+1))^(k/(k-1))
    Y = sqrt(k/(k+1) (2/(k+1))^(2/(k-1)))              r <= r_c  (choked)

Both reverse continuously: :func:`signed_mass_flow` is positive from side 1 to
side 2 and takes the upstream temperature of whichever side is higher.
"""

import functools
import math

import numpy as np

from pneumanip._native.jit import njit, vectorize
from pneumanip.actuators.air import K_AIR, P_ATM, R_AIR, RHO_ISO6358, T_ISO6358

R_LAMINAR = 0.999
"""Default pressure ratio where the flow turns laminar (assumed; the value
Simscape's pneumatic orifice blocks use by default)."""
B_SEED_CRITICAL = (2.0 / (K_AIR + 1.0)) ** (K_AIR / (K_AIR - 1.0))
"""Critical pressure ratio of an ideal nozzle, about 0.528."""
_Y_CHOKED = math.sqrt(K_AIR / (K_AIR + 1.0) * (2.0 / (K_AIR + 1.0)) ** (2.0 / (K_AIR - 1.0)))


@njit(cache=True, error_model="numpy")
def iso_psi(r, b, m, r_lam):
    """ISO 6358 flow factor ``psi(r)`` and its slope ``d psi / d r``."""
    if r <= b:
        return 1.0, 0.0
    if r < r_lam:
        z = (r - b) / (1.0 - b)
        base = 1.0 - z * z
        if m == 0.5:  # the ISO's usual index: sqrt, not pow (to the last bit where pow is correctly rounded)
            psi = math.sqrt(base)
            return psi, -z / ((1.0 - b) * psi)
        psi = base**m
        return psi, -m * base ** (m - 1.0) * 2.0 * z / (1.0 - b)
    zl = (r_lam - b) / (1.0 - b)
    psi_l = math.sqrt(1.0 - zl * zl) if m == 0.5 else (1.0 - zl * zl) ** m
    slope = -psi_l / (1.0 - r_lam)
    return psi_l * (1.0 - r) / (1.0 - r_lam), slope


@njit(cache=True, error_model="numpy", inline="always")
def iso_edge(p_src, T_src, p_c, T_c, C, b, m, r_lam, root_src=-1.0):
    """Flow into a chamber from a source through an ISO 6358 restriction.

    Returns ``(q, dq/dp_c, T_up)``: mass flow in kg/s (positive into the
    chamber), its derivative with respect to the chamber pressure, and the
    upstream temperature, which the energy balance needs. ``root_src``:
    ``sqrt(T_ISO6358 / T_src)`` where the caller has it (a supply's fixed
    temperature), else negative.
    """
    if p_src >= p_c:
        r = p_c / p_src
        psi, dpsi = iso_psi(r, b, m, r_lam)
        g = C * RHO_ISO6358 * (root_src if root_src >= 0.0 else math.sqrt(T_ISO6358 / T_src))
        return g * p_src * psi, g * dpsi, T_src
    r = p_src / p_c
    psi, dpsi = iso_psi(r, b, m, r_lam)
    g = C * RHO_ISO6358 * math.sqrt(T_ISO6358 / T_c)
    return -g * p_c * psi, -g * (psi - r * dpsi), T_c


@njit(cache=True)
def _iso_flow(p_u, p_d, T_u, C, b, m, r_lam):
    if p_u <= 0.0:
        return 0.0
    psi, _ = iso_psi(p_d / p_u, b, m, r_lam)
    return C * RHO_ISO6358 * math.sqrt(T_ISO6358 / T_u) * p_u * psi


@vectorize(["f8(f8, f8, f8, f8, f8, f8, f8)"], cache=True)
def iso6358_mass_flow(p_u, p_d, T_u, C, b, m, r_lam):
    """ISO 6358 mass flow (kg/s) from ``p_u`` to ``p_d <= p_u`` (Pa), upstream ``T_u`` (K)."""
    return _iso_flow(p_u, p_d, T_u, C, b, m, r_lam)


@vectorize(["f8(f8, f8, f8, f8, f8, f8, f8, f8)"], cache=True)
def signed_mass_flow(p1, T1, p2, T2, C, b, m, r_lam):
    """ISO 6358 mass flow (kg/s) from side 1 to side 2; negative when ``p2 > p1``."""
    if p1 >= p2:
        return _iso_flow(p1, p2, T1, C, b, m, r_lam)
    return -_iso_flow(p2, p1, T2, C, b, m, r_lam)


@njit(cache=True)
def _nozzle_Y(r):
    if r <= B_SEED_CRITICAL:
        return _Y_CHOKED
    return math.sqrt(K_AIR / (K_AIR - 1.0) * (r ** (2.0 / K_AIR) - r ** ((K_AIR + 1.0) / K_AIR)))


@vectorize(["f8(f8, f8, f8, f8, f8)"], cache=True)
def nozzle_mass_flow(p_u, p_d, T_u, area, r_lam):
    """The seed's eq. (20) mass flow (kg/s) through a nozzle of ``area`` (m^2).

    ``S p_u sqrt(2/(R T_u)) Y(p_d/p_u)``, with a laminar region above ``r_lam``
    so the flow vanishes linearly, not with an infinite slope, as ``r -> 1``.
    """
    if p_u <= 0.0:
        return 0.0
    r = p_d / p_u
    g = area * p_u * math.sqrt(2.0 / (R_AIR * T_u))
    if r < r_lam:
        return g * _nozzle_Y(r)
    return g * _nozzle_Y(r_lam) * (1.0 - r) / (1.0 - r_lam)


REFERENCE_DENSITY = {"ANR": RHO_ISO6358, "DIN 1343": P_ATM / (R_AIR * 273.15)}
"""Density of air in the reference states flows are stated in, kg/m^3: ANR (ISO 8778: 20 degC,
1 bar, 65 % RH; the ISO 6358 reference, 1.185) and DIN 1343 (0 degC, 1.01325 bar, dry: 1.292)."""


def sonic_conductance_from_nominal_flow(qn_lpm: float, b: float, m: float = 0.5, *,
                                        reference: str = "ANR") -> float:
    """Sonic conductance ``C`` (m^3/(s Pa)) from a data sheet's standard nominal flow.

    The standard nominal flow ``qnN`` is a volume flow in the data sheet's ``reference`` state
    at 6 bar gauge upstream and 5 bar gauge downstream (VDI 3290); the mass flow is
    ``rho_ref qnN = rho_0 C p1 psi(p2/p1)`` with ``p1 = 7.013 bar``, ``p2 = 6.013 bar``
    (absolute) and ``rho_0`` ISO 6358's reference density.
    """
    p1 = 6e5 + 101325.0
    p2 = 5e5 + 101325.0
    z = (p2 / p1 - b) / (1.0 - b)
    psi = (1.0 - z * z) ** m if p2 / p1 > b else 1.0
    return qn_lpm / 60e3 * (REFERENCE_DENSITY[reference] / RHO_ISO6358) / (p1 * psi)


@functools.lru_cache(maxsize=1024)  # a root search (20 us) for every drive of every simulation a batch packs
def leak_conductance(leak_lpm: float, supply_pa: float, b: float, m: float, r_lam: float, *,
                     reference: str = "DIN 1343") -> float:
    """Sonic conductance of each of a closed-centre 5/3 valve's four edges from its stated leakage.

    The leakage ``Q_L`` is the supply's flow into the valve at null with both working ports
    blocked: P->A and P->B each feed their port, which empties through A->E and B->E. With
    four equal edges each port settles where inflow equals outflow, ``p*``, and ``Q_L`` is
    twice one edge's flow from supply to ``p*`` (isothermal, room temperature).
    """
    if leak_lpm == 0.0:
        return 0.0
    from pneumanip._roots import brentq  # scipy's, without importing scipy.optimize

    def unit(p_u, p_d):  # mass flow per unit conductance at T0: _iso_flow's formula in Python (nothing to compile)
        return RHO_ISO6358 * p_u * iso_psi.py_func(p_d / p_u, b, m, r_lam)[0]

    p_star = brentq(lambda p: unit(supply_pa, p) - unit(p, P_ATM), P_ATM * (1 + 1e-9), supply_pa * (1 - 1e-9),
                    xtol=1e-6)
    mass = leak_lpm / 60e3 * REFERENCE_DENSITY[reference]
    return mass / (2.0 * unit(supply_pa, p_star))


def sonic_conductance_of_nozzle(area: float, T: float = T_ISO6358) -> float:
    """Sonic conductance of an ideal nozzle of ``area`` (m^2): equal choked flow."""
    choked = area * math.sqrt(2.0 / (R_AIR * T)) * _Y_CHOKED
    return float(choked / (RHO_ISO6358 * math.sqrt(T_ISO6358 / T)))


def series_conductance(*C: float) -> float:
    """Sonic conductance of restrictions in series, ``C^-2 = sum C_i^-2``.

    The usual approximation for elements of small critical ratio (ISO 6358-3
    gives it for lines and fittings); exact when all are choked nozzles of
    equal ``b = 0``.
    """
    c = np.asarray(C, dtype=float)
    return float(1.0 / math.sqrt(float(np.sum(1.0 / c**2))))
