"""A run whose trajectory controller met a plant far from its priors says which, by how much, and what to set.

Oracle: the generated plant itself (its drive's Coulomb friction, its moved mass from MuJoCo): the measured
values the warning gives must be the plant's, within the spread the momentum balance and the mass estimate show
on the grid (docs/commissioning.md), and a run on the plant's own priors says nothing.
"""

import re

import pytest
from oracles.generated_plants import draw_many, write

from pneumanip.cli import main
from pneumanip.controllers.plant import scene_plant
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene

PLANTS = draw_many(1, 8)
LEVEL = 3
"""A level 17 mm rod cylinder moving 11.1 kg 58 mm (``draw_many(1, 8)[3]``)."""


def _priors(scene, mass: float, friction: float) -> dict:
    pl = scene_plant(scene, scene.configure())
    return {"trajectory.prior_mass_kg": mass * pl.mass_kg, "trajectory.static_n": friction * pl.static_n,
            "trajectory.coulomb_n": friction * pl.coulomb_n}


def _said(r) -> list[str]:
    return [w for w in r.warnings[0] if w.startswith("trajectory:")]


@pytest.mark.parametrize("k", [LEVEL, 4], ids=["level", "vertical"])
def test_twice_the_friction_is_named_with_the_friction_met(k, tmp_path):
    scene = get_scene(str(write(PLANTS[k], tmp_path)))
    pl = scene_plant(scene, scene.configure())
    r = run(scene, controller="trajectory", overrides=_priors(scene, 2.0, 2.0))
    said = _said(r)
    assert len(said) == 1 and "trajectory.coulomb_n" in said[0], said
    met = float(re.search(r"met ([0-9.]+) N of Coulomb friction", said[0])[1])
    assert met == pytest.approx(pl.coulomb_n, rel=0.25), (met, pl.coulomb_n)
    assert f"--set trajectory.coulomb_n={met:.3g}" in said[0]


def test_twice_the_mass_alone_is_named_with_the_mass_estimated(tmp_path):
    scene = get_scene(str(write(PLANTS[LEVEL], tmp_path)))
    pl = scene_plant(scene, scene.configure())
    said = _said(run(scene, controller="trajectory", overrides=_priors(scene, 2.0, 1.0)))
    assert len(said) == 1 and "trajectory.prior_mass_kg" in said[0], said
    moved = float(re.search(r"moved ([0-9.]+) kg", said[0])[1])
    assert moved == pytest.approx(pl.mass_kg, rel=0.25), (moved, pl.mass_kg)


@pytest.mark.parametrize("k", range(8))
def test_the_plants_own_priors_say_nothing(k, tmp_path):
    assert _said(run(get_scene(str(write(PLANTS[k], tmp_path))), controller="trajectory")) == []


def test_the_command_line_prints_it_as_one_warning_line(tmp_path, capsys):
    path = str(write(PLANTS[LEVEL], tmp_path))
    pl = scene_plant(get_scene(path), get_scene(path).configure())
    assert main(["run", path, "--controller", "trajectory", "--no-progress", "--set",
                 f"trajectory.coulomb_n={2 * pl.coulomb_n!r}"]) == 0
    lines = [x for x in capsys.readouterr().err.splitlines() if "trajectory:" in x]
    assert len(lines) == 1 and lines[0].startswith("pneumanip: warning: trajectory: axis axis met "), lines
