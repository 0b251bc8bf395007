"""Print the parameter tables of pneumanip/actuators/README.md from the dataclasses and their docstrings.

Run: .venv/bin/python docs/actuator_tables.py
"""

import dataclasses

from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.plumbing import Cushion, EndDamper, FlowControlValve, Reservoir
from pneumanip.actuators.sensors import Encoder, FlowSensor, PressureSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve
from pneumanip.params.config import field_docs

CLASSES = (PneumaticDrive, Cylinder, ProportionalValve, OnOffValve, Tube, Friction, Thermodynamics, Encoder,
           PressureSensor, FlowControlValve, Cushion, EndDamper, Reservoir, FlowSensor)
# the unit a field's name carries (longest suffixes first)
UNITS = (("_m3", "m^3"), ("_m_s", "m/s"), ("_n_s_m", "N s/m"), ("_n_m", "N/m"), ("_w_k", "W/K"),
         ("_lpm", "l/min (ANR)"), ("_pa", "Pa"), ("_ma", "mA"), ("_hz", "Hz"), ("_m", "m"), ("_k", "K"),
         ("_s", "s"), ("_n", "N"))


def unit(name: str) -> str:
    return next((u for suffix, u in UNITS if name.endswith(suffix)), "-")


def table(cls) -> str:
    text = field_docs(cls)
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
