"""The seed's five-DOF gantry (section 3): X on the proportional valve, four point-to-point axes.

X is the Origa P210 rodless cylinder on the Martonair-style proportional
valve, closed-loop from the 20 um encoder at 1 kHz. Y, Z, rotation and the
gripper only ever need their end positions in a pick-and-place or inspection
cycle, so they are built as industry builds them: cylinders on 5/3 (gripper
5/2) solenoid valves driven against their end stops. Every number's source
is in ``pneumanip/mjcf/gantry/README.md`` and the dataclasses' docstrings.
"""

import math

import mujoco
import numpy as np

from pneumanip import mjcf
from pneumanip.actuators import _kernel as K
from pneumanip.actuators.cylinders import Cylinder, origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction, origa_p210_friction
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve
from pneumanip.controllers.base import AxisIO
from pneumanip.controllers.pointtopoint import PointToPoint
from pneumanip.controllers.servo import Servo, ServoParams
from pneumanip.controllers.twophase import TwoPhase, TwoPhaseParams
from pneumanip.errors import ConfigError
from pneumanip.scenes.base import Axis, Scene, register
from pneumanip.sim import Simulation

SEED_MOVING_MASS_KG = 46.0
"""The seed's payload moved by the X cylinder (section 3.1)."""


def _small_friction(bore_m: float) -> Friction:
    """Friction of a small ISO cylinder: assumed breakaway 5 % of its 6 bar force, Coulomb 70 % of that."""
    f6 = 6e5 * math.pi * bore_m**2 / 4
    return Friction(static_n=0.05 * f6, coulomb_n=0.035 * f6, stribeck_velocity_m_s=0.01,
                    viscous_n_s_m=20.0 * bore_m / 0.025)


def gantry_drives() -> dict[str, PneumaticDrive]:
    """The five drives with their documented defaults."""
    x = PneumaticDrive("x", "x", origa_p210(), valve=ProportionalValve(), friction=origa_p210_friction())
    short = Tube(length_m=0.5)  # assumed: valves on the carriage, short lines
    y = PneumaticDrive("y", "y", Cylinder(bore_m=0.020, stroke_m=0.3, rod_m=0.008),
                       valve=OnOffValve(), tube_a=short, tube_b=short, friction=_small_friction(0.020))
    z = PneumaticDrive("z", "z", Cylinder(bore_m=0.025, stroke_m=0.2, rod_m=0.010),
                       valve=OnOffValve(), tube_a=short, tube_b=short, friction=_small_friction(0.025),
                       initial_gauge_pa=(0.0, 6e5))
    rot = PneumaticDrive("rot", "rot", Cylinder(bore_m=0.016, stroke_m=0.01 * math.pi, count=2),
                         valve=OnOffValve(), tube_a=short, tube_b=short, friction=_small_friction(0.016),
                         length_at_zero_m=-0.005 * math.pi)
    grip = PneumaticDrive("grip", "grip", Cylinder(bore_m=0.010, stroke_m=0.01, rod_m=0.004),
                          valve=OnOffValve(positions=2), tube_a=short, tube_b=short,
                          friction=_small_friction(0.010), initial_gauge_pa=(6e5, 0.0))
    return {d.name: d for d in (x, y, z, rot, grip)}


def _assembly_mass() -> float:
    """Mass the X carriage carries besides itself (the Y-Z-gripper assembly), kg, from the MJCF."""
    model = mjcf.load("gantry", "gantry.xml")
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "x_carriage")
    return float(model.body_subtreemass[bid] - model.body_mass[bid])


class Gantry(Scene):
    """The seed's experiment: a 125 mm X move, the other axes holding."""

    name = "gantry"
    description = "five-DOF pneumatic gantry, the seed's 125 mm X move on the Origa P210"
    axes = (
        Axis("x", "x", "x", "m", 0.0, 1.2, 0.3e-3),
        Axis("y", "y", "y", "m", 0.0, 0.3, 1e-3),
        Axis("z", "z", "z", "m", 0.0, 0.2, 1e-3),
        Axis("rot", "rot", "rot", "rad", -math.pi / 2, math.pi / 2, math.radians(1.0)),
        Axis("grip", "grip", "grip", "m", 0.0, 0.01, 0.5e-3),
    )
    controllers = ("two-phase", "servo")
    default_controller = "two-phase"
    duration_s = 2.0
    model_file = "scene.xml"

    def default_config(self) -> dict:
        return {
            "drives": gantry_drives(),
            "payload_kg": SEED_MOVING_MASS_KG,
            "friction_scale": 1.0,
            "encoder": Encoder(),
            "pressure_sensor": PressureSensor(),
            "two-phase": TwoPhaseParams(),
            "servo": ServoParams(),
        }

    def default_task(self):
        starts = {"x": 0.1, "y": 0.0, "z": 0.0, "rot": 0.0, "grip": 0.01}
        targets = {**starts, "x": 0.225}
        return starts, targets

    def build(self, config, *, nsim, seeds, nthread):
        model = mjcf.load("gantry", self.model_file)
        payload = float(config["payload_kg"])
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "x_carriage")
        carried = float(model.body_subtreemass[bid])
        other = carried - float(model.body_mass[bid])
        if not np.isfinite(payload) or payload <= other or payload > 200:
            raise ConfigError(
                f"payload_kg must be in ({other:g}, 200] kg (the moved mass includes the Y-Z-gripper "
                f"assembly, {other:g} kg), got {payload:g}"
            )
        scale = float(config["friction_scale"])
        if not np.isfinite(scale) or scale < 0:
            raise ConfigError(f"friction_scale must be >= 0, got {scale:g}")
        # X only translates x_carriage, so its mass alone carries the payload exactly
        model.body_mass[bid] += payload - carried
        drives = list(config["drives"].values())
        sim = Simulation(model, drives, nsim=nsim, nthread=nthread, seeds=seeds)
        sim.payload = (bid, float(model.body_mass[bid]) - payload, other)  # body, its own mass, the rest
        sim.layer.P[:, :, K.F_SCALE] *= scale
        return sim

    def check_vary(self, config, path, values):
        if path != "payload_kg":
            return super().check_vary(config, path, values)
        values = np.asarray(values, dtype=float)
        other = _assembly_mass()
        if not np.all(np.isfinite(values)) or values.min() <= other or values.max() > 200:
            raise ConfigError(f"payload_kg must be in ({other:g}, 200] kg (the moved mass includes the Y-Z-gripper "
                              f"assembly, {other:g} kg), got {values.min():g}..{values.max():g}")

    def vary(self, sim, config, path, values):
        if path != "payload_kg":
            return super().vary(sim, config, path, values)
        values = np.broadcast_to(np.asarray(values, dtype=float), (sim.nsim,))
        self.check_vary(config, path, values)
        bid, own, _ = sim.payload
        sim.expand("body_mass")[:, bid] = own + values

    def make_controllers(self, name, config, sim, seeds):
        period = self.control_period_s
        enc, ps = config["encoder"], config["pressure_sensor"]
        ios = {a.name: AxisIO(sim, a.drive, a.joint, enc if a.unit == "m" else Encoder(resolution_m=1e-3),
                              ps, seeds, channel=4 * k) for k, a in enumerate(self.axes)}
        if name == "two-phase":
            x = TwoPhase(config["two-phase"], ios["x"], period)
        else:
            x = Servo(config["servo"], ios["x"], period)
        x.axes = ("x",)
        rest = self.axes[1:]
        p2p = PointToPoint([ios[a.name] for a in rest], [a.lo for a in rest], [a.hi for a in rest],
                           [a.band for a in rest], period_s=period)
        p2p.axes = tuple(a.name for a in rest)
        return {"x": x, "point-to-point": p2p}


register(Gantry)
