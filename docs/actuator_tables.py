"""Print the parameter tables of pneumanip/actuators/README.md from the dataclasses and their docstrings.

Run: .venv/bin/python docs/actuator_tables.py
"""

import dataclasses
import inspect
import re

from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve

CLASSES = (PneumaticDrive, Cylinder, ProportionalValve, OnOffValve, Tube, Friction, Thermodynamics, Encoder,
           PressureSensor)
# the unit a field's name carries (longest suffixes first)
UNITS = (("_m3", "m^3"), ("_m_s", "m/s"), ("_n_s_m", "N s/m"), ("_n_m", "N/m"), ("_w_k", "W/K"),
         ("_lpm", "l/min (ANR)"), ("_pa", "Pa"), ("_ma", "mA"), ("_hz", "Hz"), ("_m", "m"), ("_k", "K"),
         ("_s", "s"), ("_n", "N"))


def attributes(cls) -> dict[str, str]:
    """Field name -> its text under ``Attributes:`` in the class docstring."""
    doc = inspect.getdoc(cls) or ""
    out: dict[str, str] = {}
    current: list[str] = []
    for line in doc.partition("Attributes:")[2].splitlines():
        m = re.match(r"\s{2}(\w+(?:, \w+)*): (.*)", line)
        if m:
            current = [n.strip() for n in m.group(1).split(",")]
            for name in current:
                out[name] = m.group(2)
        elif current and line.strip():
            for name in current:
                out[name] += " " + line.strip()
    return out


def unit(name: str) -> str:
    return next((u for suffix, u in UNITS if name.endswith(suffix)), "-")


def table(cls) -> str:
    text = attributes(cls)
    rows = [f"### `{cls.__name__}`\n", "| attribute | default | unit | meaning and source |",
            "| --- | --- | --- | --- |"]
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = f"`{f.default_factory.__name__}()`"
        else:
            default = "required"
        rows.append(f"| `{f.name}` | {default} | {unit(f.name)} | {text.get(f.name, '').replace('|', '/')} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    print("\n".join(table(c) for c in CLASSES))
