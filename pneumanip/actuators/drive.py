"""A pneumatic drive: valve, lines, cylinder, chambers and friction, bound to an actuator.

The drive binds by name to an MJCF ``motor`` (any transmission). Each step it
reads the piston position and velocity as that actuator's length and velocity
(``gear x qpos`` for a hinge or slide joint, else MuJoCo's
``actuator_length``/``actuator_velocity``) and writes the piston force into its
``ctrl``; the actuator's ``gear`` turns that into joint or tendon force (for
the Tsiclon arm, the gear is the lever l). So the layer never needs to know how
the cylinder is mounted::

    x = actuator length - length_at_zero_m      (piston position, 0..stroke)
    ctrl = F_pneumatic(p_A, p_B) - B x'
"""

import dataclasses

from pneumanip.actuators.air import P_ATM, T_ROOM
from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.plumbing import Cushion, EndDamper, FlowControlValve, Reservoir
from pneumanip.actuators.sensors import FlowSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class PneumaticDrive:
    """Everything one pneumatic axis is made of.

    Attributes:
      name: the drive's (and axis') name.
      actuator: name of the MJCF actuator it drives.
      cylinder: the cylinder(s).
      valve: a ProportionalValve or OnOffValve.
      tube_a, tube_b: the lines to ports A and B (``Tube(enabled=False)`` for none).
      friction: seal and guide friction, applied at the actuator's joint or tendon.
      thermo: chamber thermodynamics.
      supply_gauge_pa: supply pressure above atmosphere; 6 bar, the seed.
      supply_temperature_k: assumed room temperature.
      exhaust_pa: exhaust (absolute); the atmosphere. Air drawn back in from the exhaust
        (a chamber below atmosphere) comes in at ``thermo.wall_temperature_k`` (room).
      initial_gauge_pa: chamber gauge pressures (A, B) at the start; None for
        both at half the supply, a closed-centre valve at rest (assumed).
      length_at_zero_m: actuator length at which the piston is at x = 0.
      flow_control_a, flow_control_b: one-way flow control valves on ports A and B (none by default).
      cushion_a, cushion_b: pneumatic cushioning of the A end (x = 0) and the B end (x = stroke); none by
        default.
      damper_lower, damper_upper: end dampers met below and above their ``start_m``; none by default.
      reservoir: a reservoir between the supply's regulator and the valve; none by default.
      flow_sensor_a: a flow sensor in the line to port A (trace columns ``<drive>_flow_a_in_lpm``,
        ``<drive>_flow_a_out_lpm``); none by default.
    """

    name: str
    actuator: str
    cylinder: Cylinder
    valve: ProportionalValve | OnOffValve = dataclasses.field(default_factory=ProportionalValve)
    tube_a: Tube = dataclasses.field(default_factory=Tube)
    tube_b: Tube = dataclasses.field(default_factory=Tube)
    friction: Friction = dataclasses.field(default_factory=Friction)
    thermo: Thermodynamics = dataclasses.field(default_factory=Thermodynamics)
    supply_gauge_pa: float = 6e5
    supply_temperature_k: float = T_ROOM
    exhaust_pa: float = P_ATM
    initial_gauge_pa: tuple[float, float] | None = None
    length_at_zero_m: float = 0.0
    flow_control_a: FlowControlValve = dataclasses.field(default_factory=FlowControlValve)
    flow_control_b: FlowControlValve = dataclasses.field(default_factory=FlowControlValve)
    cushion_a: Cushion = dataclasses.field(default_factory=Cushion)
    cushion_b: Cushion = dataclasses.field(default_factory=Cushion)
    damper_lower: EndDamper = dataclasses.field(default_factory=EndDamper)
    damper_upper: EndDamper = dataclasses.field(default_factory=EndDamper)
    reservoir: Reservoir = dataclasses.field(default_factory=Reservoir)
    flow_sensor_a: FlowSensor = dataclasses.field(default_factory=FlowSensor)

    def __post_init__(self):
        name = f"PneumaticDrive({self.name!r})"
        if not isinstance(self.name, str) or not self.name:
            raise v.ConfigError(f"PneumaticDrive.name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.actuator, str) or not self.actuator:
            raise v.ConfigError(f"{name}.actuator must be an actuator name, got {self.actuator!r}")
        for field, kind in (
            ("cylinder", Cylinder),
            ("valve", (ProportionalValve, OnOffValve)),
            ("tube_a", Tube),
            ("tube_b", Tube),
            ("friction", Friction),
            ("thermo", Thermodynamics),
            ("flow_control_a", FlowControlValve),
            ("flow_control_b", FlowControlValve),
            ("cushion_a", Cushion),
            ("cushion_b", Cushion),
            ("damper_lower", EndDamper),
            ("damper_upper", EndDamper),
            ("reservoir", Reservoir),
            ("flow_sensor_a", FlowSensor),
        ):
            if not isinstance(getattr(self, field), kind):
                raise v.ConfigError(f"{name}.{field} has the wrong type: {type(getattr(self, field)).__name__}")
        v.in_range(name, "supply_gauge_pa", self.supply_gauge_pa, 0.0, 5e6, lo_open=True)
        v.positive(name, "supply_temperature_k", self.supply_temperature_k)
        v.in_range(name, "exhaust_pa", self.exhaust_pa, 0.0, self.supply_pa, lo_open=True, hi_open=True)
        if self.initial_gauge_pa is not None:
            if len(self.initial_gauge_pa) != 2:
                raise v.ConfigError(f"{name}.initial_gauge_pa takes two pressures (A, B), "
                                    f"got {self.initial_gauge_pa!r}")
            for i, p in enumerate(self.initial_gauge_pa):
                v.in_range(name, f"initial_gauge_pa[{i}]", p, self.exhaust_pa - P_ATM, self.supply_gauge_pa)
        v.finite(name, "length_at_zero_m", self.length_at_zero_m)

    @property
    def supply_pa(self) -> float:
        """Absolute supply pressure, Pa."""
        return self.supply_gauge_pa + P_ATM

    def initial_pressures(self) -> tuple[float, float]:
        """Absolute chamber pressures (A, B) at the start, Pa."""
        if self.initial_gauge_pa is None:
            mid = P_ATM + 0.5 * self.supply_gauge_pa
            return mid, mid
        return tuple(P_ATM + g for g in self.initial_gauge_pa)

    def dead_volumes(self) -> tuple[float, float]:
        """Volumes of sides A and B with the piston at their end, m^3: every cylinder's end volume
        and the line to the port."""
        c = self.cylinder
        return (c.dead_volume_a_m3 * c.count + self.tube_a.volume_m3,
                c.dead_volume_b_m3 * c.count + self.tube_b.volume_m3)

    def fixed_wall_areas(self) -> tuple[float, float]:
        """Wall areas of sides A and B that do not move with the piston, m^2: each cylinder's end cap and
        piston face (the rod's own surface neglected) and the line's inner wall."""
        c = self.cylinder
        return (c.count * 2 * c.area_a + self.tube_a.wall_area_m2,
                c.count * (c.area_a + c.area_b) + self.tube_b.wall_area_m2)

    def chamber_volumes(self, x):
        """Volumes ``(V_A, V_B)`` of sides A and B (cylinders, dead volumes, lines) at piston position ``x``, m^3.

        The one formula of the package (the kernel's compiled twin, ``_kernel.chamber_volumes``,
        is tested equal to it).
        """
        c = self.cylinder
        va0, vb0 = self.dead_volumes()
        return va0 + c.count * c.area_a * x, vb0 + c.count * c.area_b * (c.stroke_m - x)

    def replace(self, **changes) -> "PneumaticDrive":
        """A copy with ``changes``, validated again."""
        return dataclasses.replace(self, **changes)
