"""Air as an ideal gas, and the reference states of the standards in use.

Equation of state: ``p = rho R T``. Isentropic exponent ``k = cp / cv``.

Sources: R and k for dry air (any thermodynamics table); the standard
atmosphere (ISO 2533); normal conditions for normal litres (DIN 1343:
273.15 K, 101325 Pa); the ISO 6358 reference state for sonic conductance
(293.15 K, 1.185 kg/m^3).
"""

import numpy as np

R_AIR = 287.05
"""Specific gas constant of dry air, J/(kg K)."""
K_AIR = 1.4
"""Ratio of specific heats cp/cv of air."""
CV_AIR = R_AIR / (K_AIR - 1.0)
"""Specific heat at constant volume, J/(kg K)."""
CP_AIR = K_AIR * CV_AIR
"""Specific heat at constant pressure, J/(kg K)."""
P_ATM = 101325.0
"""Standard atmosphere, Pa (ISO 2533)."""
T_ROOM = 293.15
"""Room temperature, K (20 degC; assumed for supply and surroundings)."""

T_NORMAL = 273.15
"""DIN 1343 normal temperature, K."""
P_NORMAL = 101325.0
"""DIN 1343 normal pressure, Pa."""
RHO_NORMAL = P_NORMAL / (R_AIR * T_NORMAL)
"""Density of air at DIN 1343 normal conditions, kg/m^3 (about 1.292)."""

T_ISO6358 = 293.15
"""ISO 6358 reference temperature, K."""
RHO_ISO6358 = 1.185
"""ISO 6358 reference density, kg/m^3."""


def density(p, T):
    """Density ``rho = p / (R T)`` in kg/m^3 of air at pressure ``p`` (Pa) and ``T`` (K)."""
    return np.asarray(p) / (R_AIR * np.asarray(T))


def mass_to_normal_litres(mass_kg):
    """Volume in normal litres (DIN 1343) of ``mass_kg`` of air."""
    return np.asarray(mass_kg) / RHO_NORMAL * 1e3
