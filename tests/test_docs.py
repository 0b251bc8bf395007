"""The actuators README's parameter tables say what the code's defaults are."""

import dataclasses
from pathlib import Path

import pytest

from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve

README = (Path(__file__).parents[1] / "pneumanip" / "actuators" / "README.md").read_text()


@pytest.mark.parametrize("cls", [PneumaticDrive, Cylinder, ProportionalValve, OnOffValve, Tube, Friction,
                                 Thermodynamics, Encoder, PressureSensor], ids=lambda c: c.__name__)
def test_every_default_in_the_readme_is_the_codes(cls):
    section = README.split(f"### `{cls.__name__}`")[1].split("### ")[0]
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            assert f"| `{f.name}` | {f.default!r} |" in section, f.name
        else:
            assert f"| `{f.name}` |" in section, f.name
