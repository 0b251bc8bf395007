"""Gains from the plant: the servo's pole placement and the trajectory controller's priors, read from the scene.

Oracles: the design rule's polynomial expanded by numpy against the closed loop's; the chamber stiffness and
force-rate gain against the finite-difference linearisation of the layer and MuJoCo; the moved mass and
weight against the bodies' masses; positioning measured on generated plants (``generated_plants.py``).
"""

import json
import math

import numpy as np
import pytest
from oracles.generated_plants import draw_many, write

from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.cli import main
from pneumanip.controllers.plant import drive_plant
from pneumanip.controllers.servo import ServoParams, design_gains
from pneumanip.controllers.trajectory import TrajectoryParams, plant_priors
from pneumanip.episode.loop import run
from pneumanip.errors import ConfigError
from pneumanip.params.config import set_paths
from pneumanip.scenes import get_scene
from pneumanip.sim.linearisation import linearise_drive

DRIVE = PneumaticDrive("x", "x", Cylinder(bore_m=0.032, stroke_m=0.5, rod_m=0.012),
                       friction=Friction(static_n=24.0, coulomb_n=17.0, viscous_n_s_m=25.0))


def test_servo_gains_place_the_design_poles_on_the_linear_plant():
    """``s^3 + K_q K_f s^2 + g (K_q K_v + k g) / M s + g K_q K_p / M`` has the roots the rule names."""
    plant = drive_plant(DRIVE, mass_kg=8.0, bias_n=0.0, gear=1.0)
    p = ServoParams()
    gn = design_gains(plant, p)
    M, k, kq = plant.mass_kg, plant.stiffness_n_per_m, plant.force_rate_n_s_per_ma
    closed = [1.0, kq * gn["kf_ma_per_n"], (kq * gn["kv_ma_s_per_m"] + k) / M, kq * gn["kp_ma_per_m"] / M]
    wn = math.sqrt(k / M)
    p1, wf, z = p.position_pole_ratio * wn, min(p.force_pole_ratio * wn, p.force_pole_max_rad_s), p.force_damping
    np.testing.assert_allclose(closed, np.poly([-p1, complex(-z * wf, wf * math.sqrt(max(0.0, 1 - z * z))),
                                                complex(-z * wf, -wf * math.sqrt(max(0.0, 1 - z * z)))]).real,
                               rtol=1e-12)
    assert gn["ki_ma_per_m_s"] == pytest.approx(p.ki_ratio_per_s * gn["kp_ma_per_m"], rel=1e-12)


def test_the_plants_stiffness_and_force_rate_are_the_linearised_layers():
    """``k`` and ``K_q`` against the finite differences of a MuJoCo step with the layer (mid-stroke, mid-pressure)."""
    from conftest import slide_model

    plant = drive_plant(DRIVE, mass_kg=8.0)
    lin = linearise_drive(slide_model(stroke=0.5, mass=8.0, x0=0.25), DRIVE, "x", position=0.25)
    aa, ab = plant.area_a_m2, plant.area_b_m2
    k_lin = -(aa * lin.A[2, 0] - ab * lin.A[3, 0])  # dF'/dq' of the chambers
    kq_lin = (aa * lin.B[2, 0] - ab * lin.B[3, 0]) / plant.span_ma  # dF'/du per mA of demand
    assert plant.stiffness_n_per_m == pytest.approx(k_lin, rel=0.02)
    assert plant.force_rate_n_s_per_ma == pytest.approx(kq_lin, rel=0.15)  # a secant to 0.1 opening, the lines


def test_a_gain_set_by_hand_wins_and_the_rest_are_designed():
    plant = drive_plant(DRIVE, mass_kg=8.0)
    gn = design_gains(plant, ServoParams(kp_ma_per_m=1234.0))
    assert gn["kp_ma_per_m"] == 1234.0 and gn["ki_ma_per_m_s"] == pytest.approx(1234.0 * ServoParams().ki_ratio_per_s)
    assert gn["kv_ma_s_per_m"] == design_gains(plant, ServoParams())["kv_ma_s_per_m"]
    tree = set_paths({"servo": ServoParams()}, {"servo.kf_ma_per_n": "2.5", "servo.kv_ma_s_per_m": 300})
    assert (tree["servo"].kf_ma_per_n, tree["servo"].kv_ma_s_per_m, tree["servo"].kp_ma_per_m) == (2.5, 300.0, None)
    with pytest.raises(ConfigError, match=r"servo.kp_ma_per_m must be a number, got True"):
        set_paths({"servo": ServoParams()}, {"servo.kp_ma_per_m": True})
    with pytest.raises(ConfigError, match=r"ServoParams.kp_ma_per_m must be in \[0, inf\], got -1"):
        ServoParams(kp_ma_per_m=-1.0)
    with pytest.raises(ConfigError, match=r"ServoParams.brake_accel_m_s2 must be in \(0, inf\], got 0"):
        ServoParams(brake_accel_m_s2=0.0)


def test_trajectory_priors_are_the_plants_unless_given():
    plant = drive_plant(DRIVE, mass_kg=8.0, bias_n=78.5)
    pr = plant_priors(plant, TrajectoryParams())
    assert (pr["prior_mass_kg"], pr["mass_min_kg"], pr["mass_max_kg"]) == pytest.approx((8.0, 8.0 / 3, 32.0))
    assert (pr["coulomb_n"], pr["static_n"], pr["viscous_n_s_m"], pr["integral_limit_n"]) == (17.0, 24.0, 25.0, 48.0)
    assert pr["ki_n_per_m_s"] == pytest.approx(1e6 * 8.0 / 46.0)
    assert plant_priors(plant, TrajectoryParams(coulomb_n=5.0, prior_mass_kg=9.0))["coulomb_n"] == 5.0


@pytest.mark.parametrize("vertical", [False, True])
def test_the_moved_mass_and_weight_are_read_from_mujoco(tmp_path, vertical, capsys):
    """A 4 kg carriage carrying a 1 kg arm on a free hinge: ``M`` the 5 kg both make, ``f_bias`` their weight;
    ``run --json`` reports the gains designed for them."""
    axis = "0 0 1" if vertical else "1 0 0"
    (tmp_path / "m.xml").write_text(f"""<mujoco><option timestep="0.001" gravity="0 0 -9.81"/><worldbody>
      <body name="c"><joint name="s" type="slide" axis="{axis}" range="0 0.3"/>
        <geom type="box" size="0.03 0.03 0.02" mass="4" contype="0" conaffinity="0"/>
        <body name="arm" pos="0 0.1 0"><joint name="h" type="hinge" axis="0 1 0" damping="1"/>
          <geom type="box" size="0.01 0.01 0.05" pos="0 0 0.05" mass="1" contype="0" conaffinity="0"/></body>
      </body></worldbody><actuator><motor name="s" joint="s"/></actuator>
      <keyframe><key name="home" qpos="0.1 0"/></keyframe></mujoco>""")
    (tmp_path / "m.toml").write_text("""name = "m"\nmodel = "m.xml"\n[drives.s]\nactuator = "s"
cylinder = { bore_m = "25mm", stroke_m = "300mm" }\n[axes.s]\nrange = ["0mm", "300mm"]\n
[task]\nstart = { s = "100mm" }\ntarget = { s = "150mm" }\nduration_s = "0.05s"\n""")
    assert main(["run", str(tmp_path / "m.toml"), "--json", "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)["s"]
    plant = report["plant"]
    assert report["gains"] == pytest.approx(design_gains(drive_plant(DRIVE.replace(
        name="s", actuator="s", cylinder=Cylinder(bore_m=0.025, stroke_m=0.3), friction=Friction()), 5.0), ServoParams())
        | {"force_highpass_hz": math.sqrt(plant["stiffness_n_per_m"] / 5.0) / (2 * math.pi),
           "brake_accel_m_s2": ServoParams().brake_fraction * (min(plant["area_a_m2"], plant["area_b_m2"]) * (
               plant["supply_pa"] - 101325.0) - plant["coulomb_n"] - (5.0 * 9.81 if vertical else 0.0)) / 5.0}, rel=1e-6)
    assert plant["mass_kg"] == pytest.approx(5.0, rel=1e-9)
    assert plant["bias_n"] == pytest.approx(5.0 * 9.81 if vertical else 0.0, abs=1e-9)


# --- positioning on generated plants --------------------------------------------------------------

SEED = 1
"""The plants of the quick test: the first eight ``draw_many(1, n)`` gives."""
UNMET: dict[int, str] = {}
"""None: measured 0.003-0.271 mm off, overshoot at most 0.10 % of the travel."""


def _settles(plant, tmp_path, controller=None):
    sc = get_scene(str(write(plant, tmp_path)))
    r = run(sc, controller=controller)
    a = r.summary()["axes"]["axis"]
    assert r.error is None
    return a["steady_state_error"], a["overshoot"], a["settling_band"]


def _case(i, plant, unmet):
    marks = [pytest.mark.xfail(strict=True, reason=unmet[i])] if i in unmet else []
    return pytest.param(plant, marks=marks, id=f"{i}-{plant.label()}")


@pytest.mark.parametrize("plant", [_case(i, p, UNMET) for i, p in enumerate(draw_many(SEED, 8))])
def test_the_default_controller_with_no_gains_settles_a_generated_plant(plant, tmp_path):
    """Into the band, overshoot at most 1 % of the travel, within 1.5 s and 1 s per metre of travel."""
    err, overshoot, band = _settles(plant, tmp_path)
    assert err <= band and overshoot <= 0.01 * plant.travel_m, (err, overshoot)


SLOW_SEED = 2
SLOW_UNMET: dict[int, str] = {}
"""None: measured 0.002-0.204 mm off, overshoot at most 0.41 % of the travel."""


@pytest.mark.slow
@pytest.mark.parametrize("plant", [_case(i, p, SLOW_UNMET) for i, p in enumerate(draw_many(SLOW_SEED, 24))])
def test_the_default_controller_settles_a_larger_grid(plant, tmp_path):
    """As the quick test, on 24 more plants."""
    err, overshoot, band = _settles(plant, tmp_path)
    assert err <= band and overshoot <= 0.01 * plant.travel_m, (err, overshoot)


TRAJECTORY_UNMET: dict[int, str] = {}
"""None: measured 0.005-0.055 mm off, overshoot 0-0.58 % of the travel; the 15 mm move of the 14 mm bore (6) none,
0.009 mm in 0.23 s (without the least move time 0.91 mm, 6.1 % of the travel)."""


@pytest.mark.slow
@pytest.mark.parametrize("plant", [_case(i, p, TRAJECTORY_UNMET) for i, p in enumerate(draw_many(SEED, 8))])
def test_the_trajectory_controller_with_no_priors_settles_a_generated_plant(plant, tmp_path):
    """As the default controller's test, under ``trajectory``: rod cylinders and vertical axes included."""
    err, overshoot, band = _settles(plant, tmp_path, controller="trajectory")
    assert err <= band and overshoot <= 0.01 * plant.travel_m, (err, overshoot)


@pytest.mark.parametrize("k", [7, 8], ids=["28mm-rod-2172mm-54.9kg-level", "43mm-rod-1269mm-8.2kg-vertical"])
def test_the_trajectory_controller_settles_the_commissioning_tables_long_axes(k, tmp_path):
    """The long axes of docs/commissioning.md, whose valve cannot drive them as fast as the reference asks: the
    reference waits for the carriage (the trajectory module's governor). Measured 0.014 mm in 1.89 s with no
    overshoot (it ended 121.7 mm off after 10.7 % overshoot with the reference running on), and 0.071 mm in
    1.27 s (0.400 mm off, unsettled)."""
    plant = draw_many(3, 12)[k]
    err, overshoot, band = _settles(plant, tmp_path, controller="trajectory")
    assert err <= band and overshoot <= 0.01 * plant.travel_m, (err, overshoot)


SHORT_MOVES = {0: "12mm-rod-132mm-2.8kg-level", 3: "42mm-rod-57mm-27.1kg-vertical", 6: "50mm-154mm-16.7kg-vertical",
               11: "13mm-rod-358mm-0.8kg-level"}


@pytest.mark.parametrize("k", list(SHORT_MOVES), ids=list(SHORT_MOVES.values()))
def test_the_trajectory_controller_settles_the_commissioning_tables_short_moves(k, tmp_path):
    """The short, fast moves of docs/commissioning.md (33-92 mm), whose reference lasts the least move time
    (``TrajectoryParams.min_move_s``). Measured overshoot 0.42, 0.40, 0.46 and 0.43 % of the travel, into the band
    in 0.23-0.41 s; with the reference as short as the valve allows (0.12-0.20 s) 1.36, 1.41, 1.04 and 1.88 %."""
    plant = draw_many(3, 12)[k]
    err, overshoot, band = _settles(plant, tmp_path, controller="trajectory")
    assert err <= band and overshoot <= 0.01 * plant.travel_m, (err, overshoot)


TABLE_UNMET: dict[int, str] = {}


@pytest.mark.slow
@pytest.mark.parametrize("plant", [_case(i, p, TABLE_UNMET) for i, p in enumerate(draw_many(3, 12))])
def test_the_default_controller_settles_the_commissioning_tables_plants(plant, tmp_path):
    """The default controller's column of docs/commissioning.md: into the band, overshoot at most 1 % of the
    travel. Measured 0.011-0.300 mm off (the 1.27 m vertical axis of 43 mm bore 0.2999 mm, at its band's edge),
    overshoot at most 0.07 % of the travel; the 1.3 m move of 54.9 kg 0.030 mm (2.72 mm with a step set-point,
    docs/commissioning.md)."""
    err, overshoot, band = _settles(plant, tmp_path)
    assert err <= band and overshoot <= 0.01 * plant.travel_m, (err, overshoot)


def test_each_simulations_braking_curve_in_a_batch_is_its_own_single_runs():
    """The servo's braking deceleration and moved mass over the gear in a batch whose simulations differ in payload
    and start, two of them alike: each simulation's as a single run of its payload and start works them out
    (the same numbers: one plant, one deceleration)."""
    from pneumanip.controllers.servo import Servo
    from pneumanip.episode.loop import start_episode

    scene = get_scene("gantry")
    tree = scene.tree()
    payload, x0 = np.array([40.0, 60.0, 40.0, 40.0]), np.array([0.1, 0.1, 0.1, 0.3])
    starts, targets = scene.default_task()

    def braking(configs, x):
        ep = start_episode(scene, configs, configs[0], "servo", {**starts, "x": x}, targets, np.arange(len(configs)))
        servo = next(c for c in ep.controllers.values() if isinstance(c, Servo))
        return servo.st[:, 7:9].copy()

    batch = braking(scene.per_sim_configs(tree, {"payload_kg": payload}, payload.size), x0)
    for i in range(payload.size):
        alone = braking(scene.per_sim_configs(tree, {"payload_kg": payload[i:i + 1]}, 1), x0[i:i + 1])
        assert np.array_equal(batch[i], alone[0]), i
    assert batch[0, 1] < batch[1, 1] and np.array_equal(batch[0], batch[2])  # the heavier payload, more mass
