"""The on/off-valve positioner (``on-off-servo``): its minimum-pulse move against a run, and generated plants.

Oracles: a mass on the trapped air's spring given a force step (the minimum pulse's excursion, a closed form);
the stated accuracy ``dx_min`` as the band each generated plant must settle into.
"""

from pathlib import Path

import pytest
from oracles.generated_plants import Plant, draw_many, write

from pneumanip.controllers.onoff import drive_onoff_plant, minimum_pulse_move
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


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured on draw_many(3, 12) with on/off 5/3 valves, the 9 plants whose dx_min is under their travel: 3 "
    "settle within dx_min with overshoot <= 1 %; the others end within it (0.4-13 mm off) but overshoot: "
    "36mm 17.0 %, 42mm vertical 45.9 %, 40mm-rod 1.24 %, 50mm vertical 6.3 %, 17mm-376mm 13.0 %, 35mm 11.4 % of "
    "the travel (a pulse's swing, up to dx_min, is most of these short travels)"))
def test_the_default_controller_settles_every_possible_generated_on_off_plant_within_its_stated_band(
        tmp_path: Path):
    missed = []
    for k in POSSIBLE:
        plant = GRID[k]
        error, overshoot, band = _move(plant, tmp_path / str(k))
        if not (error <= band and overshoot <= 0.01 * plant.travel_m):
            missed.append((plant.label(), error, overshoot / plant.travel_m, band))
    assert not missed, missed
