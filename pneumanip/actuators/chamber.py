"""Thermodynamics of a cylinder chamber: mass and energy balance.

A chamber of volume ``V(t)`` holding air of mass ``m`` at pressure ``p`` and
temperature ``T = p V / (m R)``, fed through ports with mass flows ``q_e``
(positive in) whose upstream temperature is ``T_e``. Energy balance (ideal
gas, kinetic energy neglected), the default, ``thermo="adiabatic"``::

    dm/dt = sum_e q_e
    dp/dt = (k R / V) sum_e q_e T_up,e - k p V'/V + (k - 1)/V hA (T_w - T)

``T_up,e`` is the source's temperature for inflow and ``T`` for outflow; with
``hA = 0`` this is adiabatic, with ``hA > 0`` heat flows from the wall.
``thermo="polytropic"`` uses ``p = K (m/V)^n`` instead::

    dp/dt = n p (sum_e q_e / m - V'/V)

Scheme, per substep of length ``h`` (the MuJoCo step split in ``nsubstep``):
first the volume change at constant mass, exactly (``p V^k`` constant, or
``p V^n``); then the flows at constant volume by the exponential Euler
method on the flow term linearised in ``p``::

    p+ = p + f(p) h phi1(J h),   phi1(z) = (e^z - 1)/z,   J = df/dp

which is exact for a linear flow law and unconditionally stable for ``J < 0``,
so a nearly empty chamber (tiny dead volume, stiff flow) cannot blow up. The
mass moved through each port in the substep is the integral of its
linearised flow along that same pressure path, so mass and pressure stay
consistent: for inflow at ``T_s`` at fixed volume ``dp = k R T_s dm / V`` holds
to round-off, and the air left behind by outflow expands isentropically
(tests/test_layer.py).
"""

import dataclasses

from pneumanip import _validate as v
from pneumanip.actuators.air import T_ROOM

ADIABATIC = 0
POLYTROPIC = 1


@dataclasses.dataclass(frozen=True)
class Thermodynamics:
    """How a drive's chambers exchange energy.

    Attributes:
      model: "adiabatic" (energy balance; the default, because the chambers of
        a fast axis have no time to exchange heat) or "polytropic".
      polytropic_exponent: n for "polytropic"; 1 isothermal, 1.4 isentropic; assumed 1.2
        by default, the middle value often used for chambers that exchange some heat.
      wall_heat_w_k: hA of each chamber with its wall, W/K; 0 adiabatic.
      wall_temperature_k: T_w; assumed room temperature.
    """

    model: str = "adiabatic"
    polytropic_exponent: float = 1.2
    wall_heat_w_k: float = 0.0
    wall_temperature_k: float = T_ROOM

    def __post_init__(self):
        name = type(self).__name__
        v.one_of(name, "model", self.model, ("adiabatic", "polytropic"))
        v.in_range(name, "polytropic_exponent", self.polytropic_exponent, 1.0, 1.4)
        v.nonnegative(name, "wall_heat_w_k", self.wall_heat_w_k)
        v.positive(name, "wall_temperature_k", self.wall_temperature_k)

    @property
    def code(self) -> int:
        return ADIABATIC if self.model == "adiabatic" else POLYTROPIC
