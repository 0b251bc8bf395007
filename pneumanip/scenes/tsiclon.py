"""The seed's Tsiclon-style angle manipulator (section 2): an arm on two 32 mm cylinders, LQR.

The arm turns about a vertical hinge, driven by two double-acting 32 mm cylinders through a
rack and pinion (lever l = 0.03 m) on a proportional 5/3 valve at 6 bar. The default task is
the seed's kind of move: a 30 degree set-point step from ``home``. Controllers:

- ``lqr``: the seed's LQR on its third-order model (with integral action), full state from
  the encoder (angle, filtered difference for the velocity) and two pressure sensors;
- ``lqr-observer``: the same gains, the angle encoder alone, velocity and pressure difference
  from a Kalman filter on the seed's model;
- ``lqr-nonlinear``: an LQR on the finite-difference linearisation of the full plant.

The model and every number's source: ``pneumanip/mjcf/tsiclon/README.md`` and the
dataclasses' docstrings.
"""

from __future__ import annotations

import copy
import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from pneumanip import mjcf
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.controllers import get_controller
from pneumanip.controllers.arm.params import ArmLQRParams, ArmObserverParams
from pneumanip.controllers.base import AxisIO
from pneumanip.errors import ConfigError
from pneumanip.registry import register_scene
from pneumanip.scenes.base import Axis, Scene

if TYPE_CHECKING:  # mujoco loads when a model is built, not when scenes are listed or configured
    import mujoco

LEVER_M = 0.03
"""Pinion pitch radius l, the actuator's gear (tsiclon/README.md)."""
BORE_M = 0.032
"""Cylinder bore (tsiclon/README.md: a standard ISO bore)."""
STROKE_M = LEVER_M * math.pi
"""The stroke l pi, phi in [-pi/2, pi/2]."""
NOMINAL_PAYLOAD_KG = 2.0
"""The payload block of tsiclon.xml."""
MOVE_RAD = math.radians(30.0)
"""The default set-point move."""
ENCODER_RESOLUTION_RAD = 2 * math.pi / 2**14
"""A 14-bit single-turn absolute encoder on the hinge (16384 counts per turn, 0.022 degree);
assumed, the common class of magnetic or optical absolute encoders of robot joints."""


def tsiclon_friction() -> Friction:
    """Seal friction of the two 32 mm cylinders and the rack, as a force at the rack (N).

    static_n: breakaway 5 % of one cylinder's 6 bar force (6e5 Pa x 8.04e-4 m^2 = 483 N) per
      cylinder, 24 N each, 48 N for the two: assumed, the order Festo's data give for ISO
      cylinders with standard seals (3-5 % of the force at 6 bar). At the hinge: 1.45 N m,
      the torque of a 0.30 bar pressure difference.
    coulomb_n: assumed 0.7 of the breakaway, the usual sliding-to-breakaway ratio of lip seals.
    stribeck_velocity_m_s: assumed 0.01 m/s (0.33 rad/s at the hinge), as for the gantry.
    viscous_n_s_m: assumed 2 x 25.6 N s/m, the gantry's small-cylinder value scaled by bore.
    run_scale_sigma: assumed 0.1 (10 % between runs), map_amplitude 0.1 along the stroke: the
      seed's "stochastic character" of friction, a little below the long rodless X axis's.
    """
    f6 = 6e5 * math.pi * BORE_M**2 / 4
    static = 2 * 0.05 * f6
    return Friction(static_n=static, coulomb_n=0.7 * static, stribeck_velocity_m_s=0.01,
                    viscous_n_s_m=2 * 20.0 * BORE_M / 0.025, run_scale_sigma=0.1, map_amplitude=0.1)


def tsiclon_drive() -> PneumaticDrive:
    """The arm's drive with its documented defaults.

    Cylinders: ``Cylinder(bore 32 mm, stroke l pi, count=2)``, rodless (the pistons are on the
    rack: equal areas), the default 5 cm^3 dead volume per end. Valve: the package's
    :class:`ProportionalValve` defaults (Festo MPYE-5-1/8-LF class, 350 l/min, which Festo's
    sizing pairs with 25-32 mm bores; the seed's zones and 12-bit DAC). Lines: 4 mm nylon
    (the seed's), assumed 0.5 m each (the valve on the column, next to the drive head).
    Chambers: the default heat exchange with the walls. Supply 6 bar (the seed).
    ``length_at_zero_m = -l pi / 2`` (piston at
    x = 0 at phi = -pi/2).
    """
    line = Tube(length_m=0.5)
    return PneumaticDrive(
        "arm", "arm", Cylinder(bore_m=BORE_M, stroke_m=STROKE_M, count=2),
        valve=ProportionalValve(), tube_a=line, tube_b=line, friction=tsiclon_friction(),
        supply_gauge_pa=6e5,
        length_at_zero_m=-LEVER_M * math.pi / 2,
    )


class Tsiclon(Scene):
    """The seed's angle manipulator: a 30 degree move from home under LQR."""

    name = "tsiclon"
    description = "Tsiclon-style pneumatic angle manipulator, the seed's LQR, a 30 degree move"
    # +-80 degrees: 10 degrees short of the bumpers at +-90
    axes = (Axis("arm", "arm", "arm", "rad", -math.radians(80.0), math.radians(80.0), 0.02 * MOVE_RAD),)
    main_axis = "arm"
    default_controller = "lqr"
    duration_s = 2.0
    model_file = "scene.xml"
    # the arm's LQR is designed on the compiled inertia, so its payload varies between sweeps, not within one
    variations = {"drives.arm.supply_gauge_pa": "uniform:5bar:7bar", "friction_scale": "uniform:0.5:1.5"}
    tuning = {"lqr": {"lqr.r3": (1e-15, 1e-11, True), "lqr.rho": (1e-18, 1e-14, True),
                      "lqr.integral_time_s": (0.03, 1.0, True)}}
    batch_fixed = {"payload_kg": "the controllers' designs take the hinge inertia from the compiled model; run "
                                 "one batch per payload (--set payload_kg=...)"}

    def default_config(self) -> dict:
        return {
            "drives": {"arm": tsiclon_drive()},
            "payload_kg": NOMINAL_PAYLOAD_KG,
            "friction_scale": 1.0,
            "encoder": Encoder(resolution_m=ENCODER_RESOLUTION_RAD),
            "pressure_sensor": PressureSensor(),
            "lqr": ArmLQRParams(),
            "observer": ArmObserverParams(),
        }

    def default_task(self):
        return {"arm": 0.0}, {"arm": MOVE_RAD}

    model_parameters = ("payload_kg",)
    parameter_docs = {**Scene.parameter_docs,
                      "payload_kg": "the block the gripper holds, kg (2.0, tsiclon.xml): its geom's mass",
                      "observer": "the lqr-observer's Kalman filter on the seed's model"}

    def model_path(self):
        return mjcf.path("tsiclon", self.model_file)

    def model(self, config) -> mujoco.MjModel:
        """The scene's model with the payload of ``config`` (the block's geom mass, via MjSpec).

        The payload keeps its size: a denser or lighter block, so its mass and its own
        inertia scale together; the hinge inertia changes by ``(delta m) (L^2 + own)``.
        """
        payload = float(config["payload_kg"])
        if not np.isfinite(payload) or not 0.0 < payload <= 10.0:
            raise ConfigError(f"payload_kg must be in (0, 10] kg, got {payload:g}")
        return copy.copy(_with_payload(str(mjcf.path("tsiclon", self.model_file)), payload))

    def make_controllers(self, name, config, sim, seeds):
        a = self.axes[0]
        spec = get_controller(name)
        io = AxisIO(sim, a.drive, a.joint, config["encoder"], config["pressure_sensor"] if spec.pressure else None,
                    seeds, channel=0, axis=a.name)
        return {a.name: spec.make(io, config, self.control_period_s)}


@functools.lru_cache(maxsize=8)
def _with_payload(path: str, payload_kg: float) -> mujoco.MjModel:
    """The MJCF at ``path`` with the payload's geom mass, compiled once per process (a run asks twice: its
    timestep, its simulation); callers take a copy."""
    import mujoco

    spec = mujoco.MjSpec.from_file(path)
    spec.geom("payload").mass = payload_kg
    return spec.compile()


register_scene(Tsiclon)
