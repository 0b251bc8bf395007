"""The lines between valve and cylinder: added volume, resistance, delay.

A tube of inner diameter ``d`` and length ``L`` adds ``pi d^2 L / 4`` to its
chamber's volume, a series restriction, and a transport delay ``L / c`` with
``c = sqrt(k R T)`` the speed of sound.

The restriction is Fanno flow: steady, adiabatic, constant-area flow with wall
friction (Bar-Meir, *Fundamentals of Compressible Fluid Mechanics*, chapter
"Fanno Flow"; Shapiro, *The Dynamics and Thermodynamics of Compressible Fluid
Flow*, vol. 1, ch. 6). Air enters from a reservoir at ``p0, T0`` through an
isentropic entry at Mach ``M1``; the flow chokes (exit Mach 1) when the tube's
friction parameter equals Fanno's ``f L*/D`` of ``M1``::

    f L / d + K = (1 - M1^2)/(k M1^2) + (k+1)/(2k) ln[(k+1) M1^2 / (2 (1 + (k-1)/2 M1^2))]

``f`` the Darcy factor, ``K`` the fittings' loss (an equivalent length ``K d / f``).
The choked mass flow is the isentropic entry's, and the exit (critical) pressure
follows from Fanno's ``p/p* = (1/M) sqrt((k+1) / (2 + (k-1) M^2))``::

    q_m* = A p0 sqrt(k / (R T0)) M1 (1 + (k-1)/2 M1^2)^(-(k+1)/(2(k-1)))
    p*   = p0 (1 + (k-1)/2 M1^2)^(-k/(k-1)) M1 sqrt((2 + (k-1) M1^2) / (k+1))

They give the line's ISO 6358 characteristics: sonic conductance
``C = q_m* / (rho_0 p0 sqrt(T_0 / T0))`` and critical pressure ratio ``b = p* / p0``.
A line of zero length is the ideal nozzle (``M1 = 1``: ``C`` of
:func:`~.orifice.sonic_conductance_of_nozzle`, ``b = 0.528``); a long one passes
``M1 ~ (k f L/d)^-1/2``, so ``C ~ (L/d)^-1/2`` at a fixed ``f``.

The friction factor is the smooth tube's at the flow's own Reynolds number
``Re = 4 q_m* / (pi d mu)`` (so it is iterated with the flow): ``64/Re`` below
``Re = 2300``, Blasius ``0.316 Re^-1/4`` above 4000, linear in between (assumed:
a bridge that keeps ``f`` continuous, the usual choice of 1-D pipe models).
``mu`` is air's viscosity at ``T0`` by Sutherland's law (White, *Viscous Fluid
Flow*, Table 1-2: 1.716e-5 Pa s at 273.15 K, S = 110.4 K; 1.81e-5 Pa s at 20 degC).
Along the line the static temperature falls to ``2 T0/(k+1)`` at the exit; taking
``mu`` there instead, point by point, changes ``C`` by 0.3 % on the 4 mm x 1 m line
(tests/actuators/test_lines.py). Blasius is fitted to ``Re`` up to about 1e5; that line runs
at ``Re ~ 1.9e5``, where the Prandtl-Karman smooth-tube law gives a 4 % larger ``f``
and a 1.5 % smaller ``C``.

It combines with the valve's edge as ``C^-2 = C_valve^-2 + C_line^-2`` with the
valve's ``b`` (the kernel's series rule; docs/physics.md, "Lines").
Wave dynamics beyond the pure delay are left out. The delay acts on what each port
sees of the spool, exactly: the layer keeps each step's spool record (start and
goal of its first-order lag) and integrates it across step boundaries ``L / c``
back, a fractional number of steps (rounded to whole MuJoCo steps it would be 0.085
ms off for the 1 m line at 1 ms), so lines of different lengths give each
chamber its own delay.
"""

import dataclasses
import functools
import math
from typing import NamedTuple

from pneumanip.actuators.air import K_AIR, P_ATM, R_AIR, RHO_ISO6358, T_ISO6358, T_ROOM
from pneumanip.params import checks as v

SUTHERLAND_MU_REF = 1.716e-5
"""Viscosity of air at :data:`SUTHERLAND_T_REF`, Pa s (White, Viscous Fluid Flow, Table 1-2)."""
SUTHERLAND_T_REF = 273.15
"""Reference temperature of Sutherland's law for air, K."""
SUTHERLAND_S = 110.4
"""Sutherland's constant of air, K."""
RE_LAMINAR = 2300.0
"""Reynolds number below which the flow in the tube is laminar, ``f = 64/Re``."""
RE_TURBULENT = 4000.0
"""Reynolds number above which Blasius holds; linear in ``Re`` in between (assumed)."""


def air_viscosity(T: float) -> float:
    """Dynamic viscosity of air, Pa s, at ``T`` (K): Sutherland's law."""
    return SUTHERLAND_MU_REF * (T / SUTHERLAND_T_REF) ** 1.5 * (SUTHERLAND_T_REF + SUTHERLAND_S) / (T + SUTHERLAND_S)


def smooth_tube_friction(Re: float) -> float:
    """Darcy friction factor of a smooth tube at Reynolds number ``Re``.

    ``64/Re`` (laminar) below :data:`RE_LAMINAR`, Blasius ``0.316 Re^-1/4`` above
    :data:`RE_TURBULENT`, linear in ``Re`` between them.
    """
    if Re <= RE_LAMINAR:
        return 64.0 / Re
    if Re >= RE_TURBULENT:
        return 0.316 * Re**-0.25
    w = (Re - RE_LAMINAR) / (RE_TURBULENT - RE_LAMINAR)
    return (1.0 - w) * 64.0 / RE_LAMINAR + w * 0.316 * RE_TURBULENT**-0.25


def fanno_parameter(M: float, k: float = K_AIR) -> float:
    """Fanno's ``f L*/D`` at Mach ``M``: the friction length that takes the flow from ``M`` to Mach 1."""
    M2 = M * M
    x = 1.0 + (k - 1.0) / 2.0 * M2
    return (1.0 - M2) / (k * M2) + (k + 1.0) / (2.0 * k) * math.log((k + 1.0) * M2 / (2.0 * x))


def fanno_entry_mach(fld: float, k: float = K_AIR) -> float:
    """The subsonic entry Mach ``M1`` with ``fanno_parameter(M1) = fld`` (the flow chokes at the exit)."""
    if fld <= 0.0:
        return 1.0
    from pneumanip._roots import brentq  # scipy's, without importing scipy.optimize

    lo = 0.5 / math.sqrt(k * (fld + 1.0))  # there fanno_parameter ~ 4 fld + 2 - 0.86 ln(fld + 1) > fld
    return brentq(lambda M: fanno_parameter(M, k) - fld, lo, 1.0, xtol=1e-15, rtol=1e-15)


class LineFlow(NamedTuple):
    """The choked state of a line fed from a reservoir (:func:`choked_line_flow`)."""

    mass_flow_kg_s: float
    """Choked (maximum) mass flow."""
    entry_mach: float
    """Mach number just inside the entry."""
    exit_pressure_pa: float
    """Static pressure at the exit when the flow chokes there (Mach 1)."""
    reynolds: float
    """``4 q_m / (pi d mu(T0))``."""
    friction_factor: float
    """The Darcy factor used."""
    conductance: float
    """ISO 6358 sonic conductance, m^3/(s Pa)."""
    critical_ratio: float
    """ISO 6358 critical pressure ratio ``b = p* / p0``."""


def _choked(area: float, p0: float, T0: float, fld: float) -> tuple[float, float, float]:
    """``(q_m*, M1, p*)`` of a Fanno line with friction parameter ``fld`` (``f L/d + K``)."""
    k = K_AIR
    M1 = fanno_entry_mach(fld)
    x = 1.0 + (k - 1.0) / 2.0 * M1 * M1
    q = area * p0 * math.sqrt(k / (R_AIR * T0)) * M1 * x ** (-(k + 1.0) / (2.0 * (k - 1.0)))
    p_star = p0 * x ** (-k / (k - 1.0)) * M1 * math.sqrt(2.0 * x / (k + 1.0))
    return q, M1, p_star


@functools.lru_cache(maxsize=4096)
def choked_line_flow(inner_diameter_m: float, length_m: float, minor_loss: float, friction_factor: float,
                     upstream_pa: float, upstream_k: float = T_ISO6358) -> LineFlow:
    """Choked Fanno flow of a line fed from a reservoir at ``upstream_pa``, ``upstream_k``.

    ``friction_factor`` 0: the smooth tube's factor at the flow's own Reynolds
    number, found with the flow (the fixed point ``q = q*(f(Re(q)))``, unique: ``q*``
    grows at most as ``f^-1/2`` and ``f`` at most as fast as ``1/Re``).
    """
    d, L, K, p0, T0 = inner_diameter_m, length_m, minor_loss, upstream_pa, upstream_k
    area = math.pi * d * d / 4.0
    mu = air_viscosity(T0)

    def reynolds(q):
        return 4.0 * q / (math.pi * d * mu)

    if friction_factor > 0.0:
        f = friction_factor
    else:
        from pneumanip._roots import brentq

        q_nozzle = _choked(area, p0, T0, 0.0)[0]

        def residual(log_q):
            q = math.exp(log_q)
            return log_q - math.log(_choked(area, p0, T0, smooth_tube_friction(reynolds(q)) * L / d + K)[0])

        lo, hi = math.log(q_nozzle) - 60.0, math.log(q_nozzle)
        log_q = lo if residual(lo) >= 0.0 else brentq(residual, lo, hi, xtol=1e-14, rtol=1e-14)
        f = smooth_tube_friction(reynolds(math.exp(log_q)))
    q, M1, p_star = _choked(area, p0, T0, f * L / d + K)
    C = q / (RHO_ISO6358 * p0 * math.sqrt(T_ISO6358 / T0))
    return LineFlow(q, M1, p_star, reynolds(q), f, C, p_star / p0)


@dataclasses.dataclass(frozen=True)
class Tube:
    """One line, valve port to cylinder port.

    Attributes:
      inner_diameter_m: 4 mm, the seed's nylon tubes (section 3.1).
      length_m: assumed 1.0 m, a valve mounted at one end of the axis.
      friction_factor: Darcy f; 0 (the default) for the smooth tube's at the flow's
        own Reynolds number (64/Re laminar, Blasius 0.316 Re^-1/4 turbulent: see
        :mod:`.tubes`); a positive number fixes it.
      minor_loss: loss coefficient K of the fittings, in velocity heads of the tube,
        added to Fanno's f L/d; 0.5, the textbook sharp-edged entrance (e.g. White,
        Fluid Mechanics, 7th ed., section 6.9, minor losses) where the air enters the
        line from the valve's port (or, flowing back, from the cylinder's). The exit
        into the other port loses the line's dynamic head, which Fanno's exit state
        already counts; the push-in fittings' bores are assumed no narrower than the
        tube (no data at hand on the seed's fittings), so they add nothing more.
      upstream_pa: absolute upstream pressure at which C and b are evaluated (the
        friction factor depends on it through Re); 7.013 bar, the seed's 6 bar gauge
        supply and the valve rating's upstream pressure.
      enabled: False removes volume, resistance and delay.
    """

    inner_diameter_m: float = 0.004
    length_m: float = 1.0
    friction_factor: float = 0.0
    minor_loss: float = 0.5
    upstream_pa: float = 6e5 + P_ATM
    enabled: bool = True

    def __post_init__(self):
        name = type(self).__name__
        v.in_range(name, "inner_diameter_m", self.inner_diameter_m, 0.0, 0.1, lo_open=True)
        v.in_range(name, "length_m", self.length_m, 0.0, 100.0, lo_open=True)
        v.in_range(name, "friction_factor", self.friction_factor, 0.0, 1.0)
        v.in_range(name, "minor_loss", self.minor_loss, 0.0, 100.0)
        v.in_range(name, "upstream_pa", self.upstream_pa, 1e4, 1e7)

    @property
    def flow(self) -> LineFlow:
        """The line's choked Fanno flow at ``upstream_pa`` and room temperature (whether or not enabled)."""
        return choked_line_flow(float(self.inner_diameter_m), float(self.length_m), float(self.minor_loss),
                                float(self.friction_factor), float(self.upstream_pa), T_ROOM)

    @property
    def wall_area_m2(self) -> float:
        """Inner wall area ``pi d L``, m^2 (0 when disabled): the air in the line exchanges heat there."""
        if not self.enabled:
            return 0.0
        return math.pi * self.inner_diameter_m * self.length_m

    @property
    def volume_m3(self) -> float:
        """Internal volume, m^3 (0 when disabled)."""
        if not self.enabled:
            return 0.0
        return math.pi * self.inner_diameter_m**2 / 4.0 * self.length_m

    @property
    def conductance(self) -> float:
        """ISO 6358 sonic conductance of the line (Fanno flow), m^3/(s Pa); inf when disabled."""
        if not self.enabled:
            return math.inf
        return self.flow.conductance

    @property
    def critical_ratio(self) -> float:
        """ISO 6358 critical pressure ratio ``b = p*/p0`` of the line (Fanno flow), whether or not enabled.

        The kernel's series rule keeps the valve's ``b`` (docs/physics.md, "Lines").
        """
        return self.flow.critical_ratio

    @property
    def delay_s(self) -> float:
        """Transport delay ``L / c`` at room temperature, s (0 when disabled)."""
        if not self.enabled:
            return 0.0
        return self.length_m / math.sqrt(K_AIR * R_AIR * T_ROOM)
