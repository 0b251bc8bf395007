"""Thermodynamics of a cylinder chamber: mass and energy balance.

A chamber of volume ``V(t)`` holding air of mass ``m`` at pressure ``p`` and
temperature ``T = p V / (m R)``, fed through ports with mass flows ``q_e``
(positive in) whose upstream temperature is ``T_e``. Energy balance (ideal
gas, kinetic energy neglected; ``model="heat-exchange"``, the default, and
``"adiabatic"``)::

    dm/dt = sum_e q_e
    dp/dt = (k R / V) sum_e q_e T_up,e - k p V'/V + (k - 1)/V hA (T_w - T)

``T_up,e`` is the source's temperature for inflow and ``T`` for outflow;
``hA = h A_wall(x) + hA_fixed`` with the wall the air touches (end cap, piston,
the barrel up to the piston, the line), ``hA = 0`` for "adiabatic". A blocked
chamber's temperature then relaxes to the wall as ``exp(-t / tau)``,
``tau = m c_v / (h A)`` (tests/actuators/test_heat.py). ``"polytropic"`` (and
``"isothermal"``, ``n = 1``) use ``p = K (m/V)^n`` instead::

    dp/dt = n p (sum_e q_e / m - V'/V)

Scheme, per substep of the MuJoCo step: the volume change at constant mass, exactly, to the
substep's middle volume, the flows at that constant volume by the exponential Euler method with its
second-order remainder, and after the last substep the compression on to the step's end volume (a
symmetric splitting, second order in the substep). The derivation and its checks: docs/physics.md,
"Chambers".
"""

import dataclasses

from pneumanip.actuators.air import K_AIR, T_ROOM
from pneumanip.params import checks as v

ENERGY = 0
"""Kernel code of the energy balance (``heat-exchange`` and ``adiabatic``)."""
POLYTROPIC = 1
"""Kernel code of ``p = K (m/V)^n`` (``polytropic`` and ``isothermal``)."""
MODELS = ("heat-exchange", "adiabatic", "isothermal", "polytropic")


@dataclasses.dataclass(frozen=True)
class Thermodynamics:
    """How a drive's chambers exchange energy.

    Attributes:
      model: "heat-exchange" (the default: the energy balance with convection to the walls,
        ``hA = h A_wall(x)``, the wall area the air touches following the piston), "adiabatic"
        (the energy balance, no exchange), "isothermal" (``p V = m R T_w``) or "polytropic".
        The chambers of the gantry's X axis swing between about 240 and 360 K on a fast move, and
        their thermal time constant ``m c_v / (h A)`` is of the order of a second, the length of
        the moves and holds themselves: neither limit holds (docs/physics.md).
      heat_transfer_w_m2_k: h, the convective coefficient between the air and the walls, W/(m^2 K),
        for "heat-exchange"; assumed 25, the boundary between free (2-25) and forced (25-250)
        convection of gases in Incropera and DeWitt's table of typical coefficients (Fundamentals
        of Heat and Mass Transfer, Table 1.1): the inflow jets and the piston stir the air. No
        measurement on an industrial cylinder was at hand; the values identified in the
        literature and this one's leverage on the moves: docs/physics.md.
      polytropic_exponent: n for "polytropic"; 1 isothermal, 1.4 isentropic; assumed 1.2
        by default, the middle value often used for chambers that exchange some heat.
      wall_heat_w_k: a further fixed hA of each chamber with its wall, W/K, for the energy balance
        models (0: none); e.g. a measured conductance.
      wall_temperature_k: T_w; assumed room temperature.
    """

    model: str = "heat-exchange"
    heat_transfer_w_m2_k: float = 25.0
    polytropic_exponent: float = 1.2
    wall_heat_w_k: float = 0.0
    wall_temperature_k: float = T_ROOM

    def __post_init__(self):
        name = type(self).__name__
        v.one_of(name, "model", self.model, MODELS)
        v.in_range(name, "heat_transfer_w_m2_k", self.heat_transfer_w_m2_k, 0.0, 1000.0)
        v.in_range(name, "polytropic_exponent", self.polytropic_exponent, 1.0, 1.4)
        v.nonnegative(name, "wall_heat_w_k", self.wall_heat_w_k)
        v.positive(name, "wall_temperature_k", self.wall_temperature_k)

    @property
    def code(self) -> int:
        """The kernel's branch: :data:`ENERGY` or :data:`POLYTROPIC`."""
        return ENERGY if self.model in ("heat-exchange", "adiabatic") else POLYTROPIC

    @property
    def convective_coefficient(self) -> float:
        """h as the kernel uses it, W/(m^2 K): 0 unless ``model`` is "heat-exchange"."""
        return self.heat_transfer_w_m2_k if self.model == "heat-exchange" else 0.0

    @property
    def exponent(self) -> float:
        """The polytropic exponent of ``p = K (m/V)^n``: 1 for "isothermal"."""
        return 1.0 if self.model == "isothermal" else self.polytropic_exponent

    @property
    def gamma(self) -> float:
        """Exponent of a fast compression, ``dp/p = -gamma dV/V``: k for the energy balance, else n."""
        return K_AIR if self.code == ENERGY else self.exponent
