"""The seed's five-DOF gantry (section 3): X on the proportional valve, four point-to-point axes.

X is the Origa P210 rodless cylinder on the Martonair-style proportional
valve, closed-loop from the 20 um encoder at 1 kHz. Y, Z, rotation and the
gripper only ever need their end positions in a pick-and-place or inspection
cycle, so they are built as industry builds them: cylinders on 5/3 (gripper
5/2) solenoid valves driven against their end stops. Every number's source
is in ``pneumanip/mjcf/gantry/README.md`` and the dataclasses' docstrings.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from pneumanip import mjcf
from pneumanip.actuators.cylinders import Cylinder, origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction, origa_p210_friction
from pneumanip.actuators.plumbing import origa_p210_cushion
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve
from pneumanip.controllers import get_controller
from pneumanip.controllers.base import AxisIO
from pneumanip.controllers.pointtopoint import PointToPoint
from pneumanip.controllers.servo import ServoParams
from pneumanip.controllers.trajectory import TrajectoryParams
from pneumanip.controllers.twophase import TwoPhaseParams
from pneumanip.errors import ConfigError
from pneumanip.registry import register_scene
from pneumanip.scenes.base import Axis, Scene

if TYPE_CHECKING:  # mujoco loads when a model is built, not when scenes are listed or configured
    import mujoco

SEED_MOVING_MASS_KG = 46.0
"""The seed's payload moved by the X cylinder (section 3.1)."""


def _small_friction(bore_m: float) -> Friction:
    """Friction of a small ISO cylinder: assumed breakaway 5 % of its 6 bar force, Coulomb 70 % of that."""
    f6 = 6e5 * math.pi * bore_m**2 / 4
    return Friction(static_n=0.05 * f6, coulomb_n=0.035 * f6, stribeck_velocity_m_s=0.01,
                    viscous_n_s_m=20.0 * bore_m / 0.025)


def gantry_drives() -> dict[str, PneumaticDrive]:
    """The five drives with their documented defaults."""
    x = PneumaticDrive("x", "x", origa_p210(), valve=ProportionalValve(), friction=origa_p210_friction(),
                       cushion_a=origa_p210_cushion(), cushion_b=origa_p210_cushion())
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


GANTRY_SERVO = dict(kp_ma_per_m=67800.0, kv_ma_s_per_m=13000.0, kf_ma_per_n=5.0, ki_ma_per_m_s=12000.0,
                    force_highpass_hz=1.0)
"""The servo's hand-tuned gains on X. Start values from pole placement on the linearised axis (46 kg,
pneumatic stiffness about 1.3 kN/m, force-rate gain about 30 N/s per mA: a triple pole near -20 rad/s gives
K_p = 12000, K_v = 1700, K_f = 2), then tuned on the nonlinear plant by ``pneumanip tune gantry --controller
servo --budget 250 --robust 4 --duration 2.5 --band 0.05mm`` (seed 0; the 125 mm move with payload, supply
and friction varied), and the velocity and integral gains raised to 13000 and 12000 by a scan on the eight
moves of the gantry README (``docs/gantry_moves.py``): no overshoot, every move within 0.044 mm, settled in
1.1-2.3 s on a step set-point (under the braking curve 0.006-0.028 mm in 0.72-1.83 s); the force high-pass at
1 Hz, near X's 0.7 Hz pneumatic mode. The servo's design rule (:class:`ServoParams`) takes its real pole and its
pair's frequency from these gains on X's plant."""


GANTRY_TRAJECTORY = dict(prior_mass_kg=SEED_MOVING_MASS_KG, mass_min_kg=15.0, mass_max_kg=200.0,
                         coulomb_n=0.7 * 3.5 * 9.80665, static_n=3.5 * 9.80665, viscous_n_s_m=60.0,
                         integral_limit_n=60.0, ki_n_per_m_s=1e6, stuck_rate_n_s=300.0)
"""The trajectory controller's priors on X, as it was tuned with them: the seed's 46 kg; a mass clamp of
15-200 kg, the scene's payload range (the carried assembly to its largest payload) with a margin below;
X's nominal friction (:func:`~pneumanip.actuators.friction.origa_p210_friction`: 34.3 N breakaway, 24 N
Coulomb, 60 N s/m) fixed rather than read from a run's friction scale; an integral clamp of 60 N, about
twice the breakaway; its integral gain 1e6 N/(m s) (tuned) and least rate while stuck 300 N/s (one breakaway in
about 0.1 s)."""


def _carriage(model: mujoco.MjModel) -> tuple[int, float, float]:
    """The X carriage's body id, its own mass and the mass it carries (subtree), kg, as compiled."""
    import mujoco

    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "x_carriage")
    return bid, float(model.body_mass[bid]), float(model.body_subtreemass[bid])


def payload_range(model: mujoco.MjModel) -> tuple[float, float]:
    """The moved masses X can take, kg: above the Y-Z-gripper assembly it carries, at most 200."""
    _, own, carried = _carriage(model)
    return carried - own, 200.0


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
    main_axis = "x"
    default_controller = "trajectory"
    duration_s = 2.0
    model_file = "scene.xml"
    unused = ("brick", "table")
    """What the X move does not touch, left out of its model: the resting brick's elliptic-cone contacts
    cost bare MuJoCo more than the whole gantry (measured: 6.3 against 3.6 us a step)."""
    sleep = True
    """MuJoCo's island sleeping (``mjENBL_SLEEP``): bodies at rest are not stepped until touched, and in a run the
    tree whose drives all sleep neither (:meth:`~pneumanip.actuators.layer.PneumaticLayer.let_trees_sleep`). On:
    once X has settled, the tree that holds all five drives' joints leaves MuJoCo's step, within one encoder count
    of the run stepped awake (tests/actuators/test_sleep.py). A batch of a sleeping model keeps one ``MjData`` per
    simulation, which costs a batch in which no tree sleeps about 8 % (docs/performance.md)."""
    variations = {"payload_kg": "uniform:23:60", "drives.x.supply_gauge_pa": "uniform:5bar:7bar",
                  "friction_scale": "uniform:0.5:1.5"}
    per_sim_paths = ("friction_scale", "payload_kg")
    parameter_docs = {**Scene.parameter_docs,
                      "payload_kg": "the whole mass X moves, kg (the seed's 46, section 3.1), the Y-Z-gripper "
                                    "assembly included: written into the X carriage's body mass",
                      "encoder": "the encoder of the slides (X, Y, Z, gripper); the rotary axis has its own"}
    tuning = {  # parameter -> (low, high, log-scaled) search ranges
        "two-phase": {
            "two-phase.switch_fraction": (0.5, 0.95, False),
            "two-phase.kp1_ma_per_m": (100.0, 50000.0, True),
            "two-phase.phase1_limit_ma": (5.0, 200.0, True),
            "two-phase.kp2_ma_per_m": (10.0, 20000.0, True),
            "two-phase.ki2_ma_per_m_s": (10.0, 100000.0, True),
        },
        "servo": {
            "servo.kp_ma_per_m": (3000.0, 100000.0, True),
            "servo.kv_ma_s_per_m": (300.0, 20000.0, True),
            "servo.kf_ma_per_n": (0.1, 10.0, True),
            "servo.ki_ma_per_m_s": (1000.0, 300000.0, True),
            "servo.integral_window_m": (0.2e-3, 5e-3, True),
        },
        "trajectory": {
            "trajectory.jerk_fraction": (0.2, 1.0, False),
            "trajectory.accel_fraction": (0.2, 1.0, False),
            "trajectory.bandwidth_hz": (1.0, 12.0, True),
            "trajectory.force_time_constant_s": (0.002, 0.05, True),
            "trajectory.ki_n_per_m_s": (1e4, 3e6, True),
            "trajectory.breakaway_cut": (0.0, 1.0, False),
        },
    }

    def default_config(self) -> dict:
        return {
            "drives": gantry_drives(),
            "payload_kg": SEED_MOVING_MASS_KG,
            "friction_scale": 1.0,
            "encoder": Encoder(),
            "pressure_sensor": PressureSensor(),
            "two-phase": TwoPhaseParams(),
            "servo": ServoParams(**GANTRY_SERVO),
            "trajectory": TrajectoryParams(**GANTRY_TRAJECTORY),
        }

    def default_task(self):
        starts = {"x": 0.1, "y": 0.0, "z": 0.0, "rot": 0.0, "grip": 0.01}
        targets = {**starts, "x": 0.225}
        return starts, targets

    model_parameters = ("payload_kg",)

    def model_path(self):
        return mjcf.path("gantry", self.model_file)

    def model(self, config):
        model = mjcf.load("gantry", self.model_file, without=self.unused)
        if self.sleep:
            import mujoco

            model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
        return model

    def apply_model(self, sim, configs):
        """``payload_kg``, the whole moved mass, as the X carriage's body mass (X only translates it,
        so its mass alone carries the payload exactly)."""
        bid, own, carried = _carriage(sim.model)
        lo, hi = payload_range(sim.model)
        payload = np.array([float(c["payload_kg"]) for c in configs])
        bad = ~(np.isfinite(payload) & (payload > lo) & (payload <= hi))
        if bad.any():
            raise ConfigError(f"payload_kg must be in ({lo:g}, {hi:g}] kg (the moved mass includes the Y-Z-gripper "
                              f"assembly, {lo:g} kg), got {payload[bad][0]:g}")
        sim.expand("body_mass")[:, bid] = own + (payload - carried)

    def sensors(self, config, axis):
        """The tree's encoder on the linear axes, a 1 mrad one on the rotary; the tree's pressure sensors."""
        enc, ps = super().sensors(config, axis)
        return (enc if self.axis(axis).unit == "m" else Encoder(resolution_m=1e-3)), ps

    def make_controllers(self, name, config, sim, seeds):
        period = self.control_period_s
        spec = get_controller(name)
        sensors = {a.name: self.sensors(config, a.name) for a in self.axes}
        ios = {a.name: AxisIO(sim, a.drive, a.joint, sensors[a.name][0],
                              sensors[a.name][1] if (a.name != "x" or spec.pressure) else None, seeds, channel=4 * k,
                              axis=a.name)
               for k, a in enumerate(self.axes)}
        x = spec.make(ios["x"], config, period)
        rest = self.axes[1:]
        p2p = PointToPoint([ios[a.name] for a in rest], [a.lo for a in rest], [a.hi for a in rest],
                           [a.band for a in rest], period_s=period)
        return {"x": x, "point-to-point": p2p}


register_scene(Gantry)
