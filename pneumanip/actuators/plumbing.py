"""The parts between the supply and the piston besides valve and line: flow control, cushioning, reservoir.

**One-way flow control valve** (a throttle with a bypass check valve, on one cylinder port). In the
controlled direction the air passes the throttle alone; in the free direction throttle and check
valve together. Meter-out controls the air leaving the chamber, meter-in the air entering it. It is
in series with its port's line and the valve's metering edge (ISO 6358-3's rule for restrictions in
series, as the lines' :func:`~.orifice.series_conductance`)::

    C_edge^-2 = C_valve^-2 + C_line^-2 + C_fcv^-2

with ``C_fcv`` the throttle's conductance on the controlled edge (exhaust edge for meter-out,
supply edge for meter-in) and the free conductance on the other: the direction is the edge's (a
chamber above the supply, whose air would flow back through the supply edge, still sees that edge's).
The setting ``n`` (0 open to 10 closed) is mapped to the throttle's flow at 6 -> 0 bar gauge by a
table, linear between its points, and that choked flow to a conductance:
``rho_ref q(n) = rho_0 C p1`` at ``p1 = 7.013 bar``.

**Pneumatic end cushioning** of one end of the cylinder (the DSNU's PPS, the Origa P210's
adjustable cushioning): over the last ``length_m`` of the stroke the air leaving that end passes
the cushioning restriction as well, in series with the exhaust edge as above; air entering passes
the cushion's check seal unrestricted.

**End damper** (an adjustable shock absorber met over its own stroke): a force ``-c v`` while the
piston is past ``start_m`` towards its end and moves towards it, and its return spring's
``F_0 + k d`` back towards the stroke while the piston is past ``start_m`` whichever way it
moves (``d`` the depth past ``start_m``, ``F_0`` the preload at first contact).

**Reservoir**: an isothermal volume ``V`` between the regulator (the drive's supply pressure) and
the valve, fed through a line of conductance ``C_r``::

    dp_r/dt = R T_s / V (q_line(p_s -> p_r) - q_valve)

integrated explicitly in each chamber substep (first order in the step).
"""

import dataclasses

import numpy as np

from pneumanip.actuators.air import RHO_ISO6358
from pneumanip.actuators.orifice import REFERENCE_DENSITY, sonic_conductance_from_nominal_flow
from pneumanip.params import checks as v

THESIS_SETTING_FLOWS_LPM = (130.0, 80.0, 50.0, 35.0, 20.0, 15.0, 10.0, 5.0, 3.0, 2.0, 0.5)
"""Throttle flow (l/min) at settings 0, 1, ..., 10: ``lookup_q_l`` of models/params.m lines 140-147 in the
repository of A. Voronin's thesis (github.com/xvoron/thesis, 2021); its 130 at 0 is the Festo GRP-160-1/8
data sheet's 129 l/min at 6 -> 0 bar in the flow-control direction (part 542023)."""

CHOKED_UPSTREAM_PA = 6e5 + 101325.0
"""The absolute upstream pressure of a 6 -> 0 bar gauge rating, Pa."""


def conductance_from_choked_flow(q_lpm: float, *, reference: str = "DIN 1343") -> float:
    """Sonic conductance (m^3/(s Pa)) of a restriction passing ``q_lpm`` (``reference`` state) at 6 -> 0 bar gauge.

    At 7.013 bar absolute into the atmosphere the flow is choked for any ``b`` above 0.145, so
    ``rho_ref q = rho_0 C p1`` whatever the restriction's critical ratio.
    """
    return q_lpm / 60e3 * (REFERENCE_DENSITY[reference] / RHO_ISO6358) / CHOKED_UPSTREAM_PA


@dataclasses.dataclass(frozen=True)
class FlowControlValve:
    """A one-way flow control valve on one cylinder port (throttle and bypass check valve).

    Attributes:
      enabled: False for none (the default: the port's line goes straight to the cylinder).
      setting: the throttle's scale, 0 (open) to 10 (closed), between the table's points linear.
      direction: "meter-out" (the air leaving the chamber is throttled) or "meter-in".
      setting_flows_lpm: the throttle's flow at 6 -> 0 bar gauge at settings 0, 1, ..., 10, l/min;
        the thesis' table (:data:`THESIS_SETTING_FLOWS_LPM`), whose 0 is the Festo GRP-160's 129 l/min.
      free_flow_lpm: standard nominal flow (6 -> 5 bar) in the free direction, check valve and
        throttle together; 245 l/min, the Festo GRP-160-1/8 data sheet (part 542023, non-return
        direction).
      critical_ratio: ISO 6358 b of the free path, to read ``free_flow_lpm`` as a conductance; 0.25,
        what the GRP-160's two controlled-direction figures give (129 l/min at 6 -> 0 bar, 75.8 at
        6 -> 5 bar: ``(75.8/129)^2 = 1 - ((0.857 - b)/(1 - b))^2``).
      rating_reference: the reference state of the flows, "DIN 1343" (Festo's) or "ANR".
    """

    enabled: bool = False
    setting: float = 0.0
    direction: str = "meter-out"
    setting_flows_lpm: tuple[float, ...] = THESIS_SETTING_FLOWS_LPM
    free_flow_lpm: float = 245.0
    critical_ratio: float = 0.25
    rating_reference: str = "DIN 1343"

    def __post_init__(self):
        name = type(self).__name__
        if not isinstance(self.enabled, bool):
            raise v.ConfigError(f"{name}.enabled must be true or false, got {self.enabled!r}")
        flows = tuple(float(v.finite(name, "setting_flows_lpm", q)) for q in self.setting_flows_lpm)
        if len(flows) < 2 or any(q <= 0.0 for q in flows):
            raise v.ConfigError(f"{name}.setting_flows_lpm must be at least 2 flows > 0 l/min (settings 0, 1, ...), "
                                f"got {self.setting_flows_lpm!r}")
        object.__setattr__(self, "setting_flows_lpm", flows)
        v.in_range(name, "setting", self.setting, 0.0, len(flows) - 1.0)
        v.one_of(name, "direction", self.direction, ("meter-out", "meter-in"))
        v.in_range(name, "free_flow_lpm", self.free_flow_lpm, 0.0, 1e5, lo_open=True)
        v.in_range(name, "critical_ratio", self.critical_ratio, 0.0, 1.0, hi_open=True)
        v.one_of(name, "rating_reference", self.rating_reference, tuple(REFERENCE_DENSITY))

    @property
    def throttle_flow_lpm(self) -> float:
        """The throttle's flow at 6 -> 0 bar gauge at its setting, l/min (the table, linear between points)."""
        return float(np.interp(self.setting, np.arange(len(self.setting_flows_lpm)), self.setting_flows_lpm))

    @property
    def throttle_conductance(self) -> float:
        """Sonic conductance of the controlled direction, m^3/(s Pa)."""
        return conductance_from_choked_flow(self.throttle_flow_lpm, reference=self.rating_reference)

    @property
    def free_conductance(self) -> float:
        """Sonic conductance of the free direction, m^3/(s Pa)."""
        return sonic_conductance_from_nominal_flow(self.free_flow_lpm, self.critical_ratio,
                                                   reference=self.rating_reference)

    def inverse_squares(self) -> tuple[float, float]:
        """``(C_in^-2, C_out^-2)`` it adds to its port's supply and exhaust edges; ``(0, 0)`` when disabled."""
        if not self.enabled:
            return 0.0, 0.0
        thr, free = self.throttle_conductance**-2, self.free_conductance**-2
        return (free, thr) if self.direction == "meter-out" else (thr, free)


@dataclasses.dataclass(frozen=True)
class Cushion:
    """Pneumatic cushioning of one end of the cylinder (its last ``length_m``).

    Attributes:
      enabled: False for none (the default).
      length_m: cushioning length; 15 mm, the Festo DSNU-20-...-PPS-A data sheet (part 559278).
      flow_lpm: the cushioning restriction's flow at 6 -> 0 bar gauge, l/min (DIN 1343); published
        neither for the DSNU's self-adjusting PPS nor for a cushion screw's setting: assumed 5 l/min,
        a small fraction of a 1/8 port's flow (a stand states its own or fits it).
    """

    enabled: bool = False
    length_m: float = 0.015
    flow_lpm: float = 5.0

    def __post_init__(self):
        name = type(self).__name__
        if not isinstance(self.enabled, bool):
            raise v.ConfigError(f"{name}.enabled must be true or false, got {self.enabled!r}")
        v.in_range(name, "length_m", self.length_m, 0.0, 1.0, lo_open=True)
        v.in_range(name, "flow_lpm", self.flow_lpm, 0.0, 1e5, lo_open=True)

    @property
    def conductance(self) -> float:
        """Sonic conductance of the cushioning restriction, m^3/(s Pa)."""
        return conductance_from_choked_flow(self.flow_lpm)

    def packed(self) -> tuple[float, float]:
        """``(length_m, C^-2)`` as the kernel takes them; ``(0, 0)`` when disabled."""
        return (self.length_m, self.conductance**-2) if self.enabled else (0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class EndDamper:
    """An adjustable end damper (shock absorber) met at ``start_m`` and acting on towards its end.

    Attributes:
      enabled: False for none (the default).
      start_m: the piston position (m, the drive's x) at which the damper is met: the lower damper
        acts below it, the upper above it.
      damping_n_s_m: the damping ``c`` of ``F = -c v``; no data sheet gives it for a setting: each
        stand states its own (e.g. the thesis' fitted values).
      return_force_n: the return spring's force at first contact (its preload ``F_0``, N); assumed
        none: a stand states its absorber's (e.g. a data sheet's extended spring force).
      return_rate_n_m: the return spring's rate ``k`` while compressed (N/m), so that it pushes back
        with ``F_0 + k d`` at a depth ``d`` past ``start_m``; assumed none, as ``return_force_n``.
    """

    enabled: bool = False
    start_m: float = 0.0
    damping_n_s_m: float = 0.0
    return_force_n: float = 0.0
    return_rate_n_m: float = 0.0

    def __post_init__(self):
        name = type(self).__name__
        if not isinstance(self.enabled, bool):
            raise v.ConfigError(f"{name}.enabled must be true or false, got {self.enabled!r}")
        v.finite(name, "start_m", self.start_m)
        v.in_range(name, "damping_n_s_m", self.damping_n_s_m, 0.0, 1e6)
        v.in_range(name, "return_force_n", self.return_force_n, 0.0, 1e4)
        v.in_range(name, "return_rate_n_m", self.return_rate_n_m, 0.0, 1e7)


@dataclasses.dataclass(frozen=True)
class Reservoir:
    """An isothermal reservoir between the regulator and the valve, refilled through a line.

    Attributes:
      enabled: False for none (the default: the valve sees the supply pressure itself).
      volume_m3: its volume plus the supply line's, m^3; at least 0.1 l (its explicit update in each
        substep is stable there for any line the bounds allow).
      line_flow_lpm: standard nominal flow (6 -> 5 bar, DIN 1343) of the regulator and line that
        refill it, l/min.
      critical_ratio: ISO 6358 b of that line; assumed 0.3, as for a spool valve.
    """

    enabled: bool = False
    volume_m3: float = 1e-3
    line_flow_lpm: float = 300.0
    critical_ratio: float = 0.3

    def __post_init__(self):
        name = type(self).__name__
        if not isinstance(self.enabled, bool):
            raise v.ConfigError(f"{name}.enabled must be true or false, got {self.enabled!r}")
        v.in_range(name, "volume_m3", self.volume_m3, 1e-4, 10.0)
        v.in_range(name, "line_flow_lpm", self.line_flow_lpm, 0.0, 1e4, lo_open=True)
        v.in_range(name, "critical_ratio", self.critical_ratio, 0.0, 1.0, hi_open=True)

    @property
    def conductance(self) -> float:
        """Sonic conductance of the refilling line, m^3/(s Pa)."""
        return sonic_conductance_from_nominal_flow(self.line_flow_lpm, self.critical_ratio, reference="DIN 1343")


def origa_p210_cushion(**overrides) -> Cushion:
    """The Origa P210's adjustable end cushioning (its cushion screws), one end.

    Disabled: the screws fully open, as the seed's moves run (it states no cushioning setting, and its moves
    stay clear of the ends). ``length_m`` 17 mm, the cushion length Parker Origa's OSP-P catalogue gives
    its 25 mm bore (catalogue 0980, "Loads, Forces and Moments", p. 20: OSP-P25, 17 mm; the OSP-P is the P210's
    successor); the P210's own is not in the seed. ``flow_lpm`` the package's
    assumed figure; a closed screw is a smaller one.
    """
    return Cushion(**{"enabled": False, "length_m": 0.017, **overrides})
