"""A package of a user's own, as pneumanip sees it: one scene and one controller, registered through
entry points (``tests/test_registry.py`` hands them to pneumanip the way ``importlib.metadata``
would for an installed package with this in its ``pyproject.toml``)::

    [project.entry-points."pneumanip.scenes"]
    lift = "example_plugin:Lift"

    [project.entry-points."pneumanip.controllers"]
    my-ctrl = "example_plugin:SPEC"
"""

import dataclasses

import mujoco
import numpy as np

from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.controllers.base import AxisIO, Controller, ControllerSpec, opening_to_code
from pneumanip.params import checks as v
from pneumanip.scenes.base import Axis, Scene

LIFT_XML = """
<mujoco model="lift">
  <option timestep="0.001"/>
  <worldbody>
    <body name="slider">
      <joint name="lift" type="slide" axis="1 0 0" range="0 0.3" solimpfriction="0.99 0.999 0.001"/>
      <geom type="box" size="0.05 0.05 0.02" mass="10" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="lift" joint="lift"/></actuator>
  <keyframe><key name="home" qpos="0.05"/></keyframe>
</mujoco>
"""


@dataclasses.dataclass(frozen=True)
class MyParams:
    """The user's controller's parameters.

    Attributes:
      gain_ma_per_m: proportional gain, mA of valve opening per metre of error; assumed.
      limit_ma: the largest opening it commands, mA; assumed.
    """

    gain_ma_per_m: float = 2000.0
    limit_ma: float = 100.0

    def __post_init__(self):
        v.positive("MyParams", "gain_ma_per_m", self.gain_ma_per_m)
        v.positive("MyParams", "limit_ma", self.limit_ma)


class MyController(Controller):
    """A saturated P controller on the opening, with the valve's dead band jumped."""

    def __init__(self, params: MyParams, io: AxisIO):
        self.params, self.io, self.axes = params, io, (io.axis,)
        self.valve = io.shared("valve", lambda d: d.valve)

    def reset(self, start, target):
        self.target = np.array(target, dtype=float)

    def retarget(self, sims, target):
        self.target[sims] = target

    def update(self, t):
        e = self.target - self.io.position()
        u = np.clip(self.params.gain_ma_per_m * e, -self.params.limit_ma, self.params.limit_ma)
        self.io.write(opening_to_code(u, self.valve))

    def report(self, sim=0):
        return {"gain_ma_per_m": self.params.gain_ma_per_m}


SPEC = ControllerSpec("my-ctrl", "a user's saturated P controller",
                      lambda io, config, period_s: MyController(config["my-ctrl"], io),
                      params=MyParams, valve="proportional", unit="m", pressure=False,
                      tuning={"my-ctrl.gain_ma_per_m": (100.0, 10000.0, True)})


class Lift(Scene):
    """A 32 mm cylinder moving 10 kg on a horizontal slide."""

    name = "lift"
    description = "a user's scene: 10 kg on a 32 mm cylinder, 300 mm stroke"
    axes = (Axis("lift", "lift", "lift", "m", 0.0, 0.3, 0.5e-3),)
    main_axis = "lift"
    default_controller = "my-ctrl"
    duration_s = 1.0
    variations = {"drives.lift.supply_gauge_pa": "uniform:5bar:7bar"}

    def default_config(self):
        drive = PneumaticDrive("lift", "lift", Cylinder(bore_m=0.032, stroke_m=0.3))
        return {"drives": {"lift": drive}, "friction_scale": 1.0, "encoder": Encoder(),
                "pressure_sensor": PressureSensor()}

    def default_task(self):
        return {"lift": 0.05}, {"lift": 0.2}

    def model(self, config):
        return mujoco.MjModel.from_xml_string(LIFT_XML)

    def make_controllers(self, name, config, sim, seeds):
        from pneumanip.controllers import get_controller

        spec = get_controller(name)
        a = self.axes[0]
        io = AxisIO(sim, a.drive, a.joint, config["encoder"], config["pressure_sensor"] if spec.pressure else None,
                    seeds, channel=0, axis=a.name)
        return {a.name: spec.make(io, config, self.control_period_s)}
