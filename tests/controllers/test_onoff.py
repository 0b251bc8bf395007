"""The on/off-valve positioner (``on-off-servo``): its minimum-pulse move against a run, its closed forms, and
generated plants.

Oracles: a mass on the trapped air's spring given a force step (the minimum pulse's excursion, a closed form);
the stopping distance and the trapped air's swing each beside a numerical integration of what it states
(``solve_ivp``); the target as the bound a one-sided approach never passes; the stated accuracy ``dx_min`` as the
band each generated plant must settle into.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from oracles.generated_plants import Plant, draw_many, write
from scipy.integrate import solve_ivp

from pneumanip.controllers.onoff import drive_onoff_plant, minimum_pulse_move, swing
from pneumanip.episode.loop import run
from pneumanip.errors import ConfigError
from pneumanip.scenes import get_scene

DETERMINISTIC = {"drives.axis.friction.run_scale_sigma": 0.0, "drives.axis.friction.map_amplitude": 0.0}
"""The drive's friction without its run-to-run scatter, so the closed form and the run see one friction."""


@pytest.mark.parametrize("bore_m, mass_kg", [(0.025, 8.0), (0.040, 20.0), (0.063, 50.0)])
def test_one_minimum_pulse_moves_the_axis_as_the_trapped_air_spring_says(tmp_path: Path, bore_m, mass_kg):
    plant = Plant(bore_m=bore_m, rod_m=0.0, stroke_m=0.3, supply_gauge_pa=6e5, mass_kg=mass_kg, vertical=False,
                  start_m=0.15, target_m=0.16)
    scene = get_scene(str(write(plant, tmp_path, valve="on-off")))
    design = drive_onoff_plant(scene.default_config()["drives"]["axis"], mass_kg)
    commands = tmp_path / "pulse.csv"
    commands.write_text(f"t_s,axis\n0,0\n0.2,1\n{0.2 + design.pulse_s:.6f},0\n")
    r = run(scene, controller="replay", overrides={**DETERMINISTIC, "replay.commands": str(commands)}, duration_s=1.5)
    x = r.position[:, 0, 0]
    excursion = float(x.max() - x[0])
    # both chambers start at one pressure (no force stored): the pulse's force step dF less Coulomb friction,
    # released onto the spring k, swings the carriage to twice its static shift
    df = design.force_rate_n_per_s * design.pulse_s
    assert df > design.static_n  # one pulse breaks the carriage away
    swing = 2.0 * (df - design.coulomb_n) / (design.stiffness_n_per_m * design.gear)
    assert excursion == pytest.approx(swing, rel=0.2), (excursion, swing)
    assert excursion <= minimum_pulse_move(design), (excursion, minimum_pulse_move(design))


@pytest.mark.parametrize("bore_m, mass_kg", [(0.025, 8.0), (0.040, 20.0), (0.063, 50.0)])
def test_a_move_just_outside_the_band_takes_one_pulse_and_rests_short_of_the_target_where_the_spring_says(
        tmp_path: Path, bore_m, mass_kg):
    plant = Plant(bore_m=bore_m, rod_m=0.0, stroke_m=0.3, supply_gauge_pa=6e5, mass_kg=mass_kg, vertical=False,
                  start_m=0.15, target_m=0.16)
    drive = get_scene(str(write(plant, tmp_path, valve="on-off"))).default_config()["drives"]["axis"]
    design = drive_onoff_plant(drive, mass_kg)
    dx = minimum_pulse_move(design)
    plant = dataclasses.replace(plant, target_m=plant.start_m + 1.05 * dx)  # past the band, inside 2 dx_min
    r = run(get_scene(str(write(plant, tmp_path, valve="on-off"))), overrides=DETERMINISTIC)
    x = r.position[:, 0, 0]
    # from equal chamber pressures one shortest pulse shifts the trapped air's rest point by dF / k: released from
    # rest, the carriage swings about it, each half swing 2 F_c / k shorter, until the seals hold it
    k = design.stiffness_n_per_m * design.gear
    shift, cf, cs = design.force_rate_n_per_s * design.pulse_s / k, design.coulomb_n / k, design.static_n / k
    amplitude, side = shift, -1.0
    while amplitude > cs:
        amplitude, side = amplitude - 2.0 * cf, -side
    assert r.reports["axis"][0]["pulses"] == 1
    assert x.max() < plant.target_m, (x.max(), plant.target_m)
    assert x[-1] - x[0] == pytest.approx(shift + side * amplitude, rel=0.2), (x[-1] - x[0], shift + side * amplitude)
    assert 0.0 < plant.target_m - x[-1] <= dx, (plant.target_m - x[-1], dx)


def _stopped(f, y0, direction: float) -> tuple[float, float]:
    """Where ``y' = f(t, y)`` from ``y0`` (position, speed) first stops moving along ``direction``: ``(t, x)``."""
    def stop(t, y):
        return y[1]

    stop.terminal, stop.direction = True, -direction
    sol = solve_ivp(f, (0.0, 60.0), y0, events=stop, rtol=1e-11, atol=1e-13, max_step=1e-3)
    return float(sol.t_events[0][0]), float(sol.y_events[0][0][0])


@pytest.mark.parametrize("speed, acceleration", [(1.2, 4.0), (0.3, 12.0), (2.5, 0.0), (0.8, -3.0), (0.02, 1.0)])
def test_the_stopping_distance_is_the_run_out_of_the_deceleration_it_states(tmp_path: Path, speed, acceleration):
    plant = drive_onoff_plant(get_scene(str(write(GRID[7], tmp_path, valve="on-off"))).default_config()["drives"][
        "axis"], GRID[7].mass_kg)
    td = plant.switching_delay_s + plant.spool_time_constant_s
    ab = plant.braking_deceleration(1.0)
    j = plant.gear * (plant.force_rate_n_per_s + plant.stiffness_n_per_m * plant.gear * (speed + acceleration * td)
                      ) / plant.mass_kg

    def f(t, y):  # acc for the valve's delay, then down at j to -a_b, then -a_b
        return [y[1], acceleration if t < td else max(acceleration - j * (t - td), -ab)]

    _, y = _stopped(f, [0.0, speed], 1.0)
    assert plant.stopping_distance(speed, acceleration, 1.0) == pytest.approx(y, rel=1e-6, abs=1e-9)


def _swing(q: float, u: float, cf: float, w: float) -> float:
    """The farthest forward a mass on a spring of frequency ``w`` and rest point ``q`` ahead, with Coulomb friction
    ``cf`` (a length: the force over the stiffness; breakaway as large), runs from speed ``u w``: integrated."""
    x, v, far = 0.0, u * w, 0.0
    for _ in range(50):
        if v == 0.0 and abs(q - x) <= cf:
            return far  # held by friction
        s = math.copysign(1.0, v if v != 0.0 else q - x)

        def f(t, y, s=s):
            return [y[1], w * w * (q - y[0] - s * cf)]

        _, x = _stopped(f, [x, v], s)
        v = 0.0
        far = max(far, x)
    raise AssertionError("the mass did not come to rest")


@pytest.mark.parametrize("q, u", [(0.02, 0.0), (0.01, 0.03), (-0.01, 0.04), (0.015, -0.02), (-0.005, -0.03),
                                  (0.002, -0.001), (0.05, -0.01)])
def test_the_swing_is_how_far_a_carriage_on_the_trapped_air_runs_forward(q, u):
    assert swing(q, u, 0.003) == pytest.approx(_swing(q, u, 0.003, 10.0), abs=1e-7)


def test_a_5_2_valve_is_refused_naming_its_positions(tmp_path: Path):
    plant = draw_many(3, 1)[0]
    scene = get_scene(str(write(plant, tmp_path, valve="on-off-2")))
    with pytest.raises(ConfigError, match=r"needs a 5/3 closed-centre valve \(valve.positions = 3\), got 2"):
        drive_onoff_plant(scene.default_config()["drives"]["axis"], 1.0)


def test_a_scene_file_on_an_on_off_valve_defaults_to_the_on_off_servo(tmp_path: Path):
    scene = get_scene(str(write(draw_many(3, 1)[0], tmp_path, valve="on-off")))
    assert scene.default_controller == "on-off-servo"
    assert "servo" not in scene.controllers


def _move(plant, folder: Path) -> tuple[float, float, float]:
    """(error, overshoot, stated band dx_min), m, of the default controller on ``plant`` with an on/off valve."""
    r = run(get_scene(str(write(plant, folder, valve="on-off"))))
    a = r.summary()["axes"]["axis"]
    return a["steady_state_error"], a["overshoot"], r.reports["axis"][0]["gains"]["minimum_pulse_move_m"]


GRID = draw_many(3, 12)
"""The commissioning table's plants (docs/commissioning.md), each with the drive's on/off 5/3 valve."""
POSSIBLE = (2, 3, 4, 5, 6, 7, 8, 9, 10)
"""Those whose stated band ``dx_min`` is less than their travel (one shortest pulse moves less than the move);
on the 12 and 13 mm bores (0, 1, 11) it is 2.2-10.9 times the travel: the valve cannot position them."""


def test_the_grid_splits_where_one_minimum_pulse_exceeds_the_travel(tmp_path: Path):
    for k, plant in enumerate(GRID):
        scene = get_scene(str(write(plant, tmp_path / str(k), valve="on-off")))
        drive = scene.default_config()["drives"]["axis"]
        dx = minimum_pulse_move(drive_onoff_plant(drive, plant.mass_kg, 0.0))
        assert (dx < plant.travel_m) == (k in POSSIBLE), (k, plant.label(), dx, plant.travel_m)


@pytest.mark.parametrize("k", [4, 7, 8], ids=lambda k: GRID[k].label())
def test_the_long_axes_settle_within_their_stated_band(tmp_path: Path, k):
    plant = GRID[k]  # the 625 mm lift on 17 mm, the 1.3 m level move on 28 mm, the 655 mm lift on 43 mm
    error, overshoot, band = _move(plant, tmp_path)
    assert error <= band and overshoot <= 0.01 * plant.travel_m, (error, overshoot, band)


OTHER = draw_many(7, 12)
"""Generated plants of another seed, each with the drive's on/off 5/3 valve."""


@pytest.mark.slow
def test_the_approach_never_passes_the_target_and_rests_within_the_band_short_of_it(tmp_path: Path):
    ran = 0
    for k, plant in enumerate(OTHER):
        scene = get_scene(str(write(plant, tmp_path / str(k), valve="on-off")))
        dx = minimum_pulse_move(drive_onoff_plant(scene.default_config()["drives"]["axis"], plant.mass_kg))
        if dx >= plant.travel_m:
            continue  # the valve cannot position it
        r = run(scene)
        x, d = r.position[:, 0, 0], math.copysign(1.0, plant.target_m - plant.start_m)
        past, short = np.max(d * (x - plant.target_m)), d * (plant.target_m - x[-1])
        assert past <= 0.0 and 0.0 <= short <= dx, (plant.label(), past, short, dx)
        ran += 1
    assert ran == 8


@pytest.mark.slow
def test_the_default_controller_settles_every_possible_generated_on_off_plant_within_its_stated_band(
        tmp_path: Path):
    missed = []
    for k in POSSIBLE:
        plant = GRID[k]
        error, overshoot, band = _move(plant, tmp_path / str(k))
        if not (error <= band and overshoot <= 0.01 * plant.travel_m):
            missed.append((plant.label(), error, overshoot / plant.travel_m, band))
    assert not missed, missed
