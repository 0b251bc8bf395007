"""Generated slide axes written as scene files: a bore, a stroke, a supply, a moved mass, horizontal or vertical.

Each plant is drawn from a seeded generator over bores 10-63 mm, strokes 50 mm to 3 m, supplies 4-8 bar and
moved masses 0.5-200 kg, the mass sized to its bore as axes are: the supply force accelerates it at
5-100 m/s^2 (up to about 10 g), and a vertical axis' weight is at most half that force. Friction follows the gantry's small
cylinders (breakaway 5 % of the 6 bar force, Coulomb 70 % of it, viscous 20 N s/m per 25 mm of bore); the
rest is the drive's defaults. No gains are written: the scene's controller designs its own.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np

G = 9.81
BAND_M = 0.3e-3
"""The scene files' default band, which every generated axis keeps."""


@dataclasses.dataclass(frozen=True)
class Plant:
    """One generated axis (SI)."""

    bore_m: float
    rod_m: float
    stroke_m: float
    supply_gauge_pa: float
    mass_kg: float
    vertical: bool
    start_m: float
    target_m: float

    @property
    def travel_m(self) -> float:
        return abs(self.target_m - self.start_m)

    @property
    def duration_s(self) -> float:
        """Time given to the move: 1.5 s and 1 s per metre of travel (assumed, a slow axis' speed)."""
        return 1.5 + self.travel_m

    def label(self) -> str:
        return (f"{self.bore_m * 1e3:.0f}mm{'-rod' if self.rod_m else ''}-{self.stroke_m * 1e3:.0f}mm-"
                f"{self.supply_gauge_pa / 1e5:.1f}bar-{self.mass_kg:.1f}kg-{'vertical' if self.vertical else 'level'}")


def draw(rng: np.random.Generator) -> Plant:
    """One plant (module docstring)."""
    bore = float(np.exp(rng.uniform(math.log(0.010), math.log(0.063))))
    stroke = float(np.exp(rng.uniform(math.log(0.05), math.log(3.0))))
    supply = float(rng.uniform(4e5, 8e5))
    vertical = bool(rng.random() < 0.4)
    rod = round(0.4 * bore, 4) if rng.random() < 0.5 else 0.0
    force = supply * math.pi * bore**2 / 4
    lo, hi = max(0.5, force / 100.0), min(200.0, force / 5.0)
    if vertical:
        hi = min(hi, force / (2 * G))
    mass = float(np.exp(rng.uniform(math.log(lo), math.log(hi))))
    a, b = sorted(rng.uniform(0.1, 0.9, 2))
    if b - a < 0.2:
        a, b = 0.2, 0.8
    start, target = (a * stroke, b * stroke) if rng.random() < 0.5 else (b * stroke, a * stroke)
    return Plant(bore, rod, stroke, supply, mass, vertical, start, target)


def draw_many(seed: int, n: int) -> list[Plant]:
    """``n`` plants from ``seed``."""
    rng = np.random.default_rng(seed)
    return [draw(rng) for _ in range(n)]


def write(plant: Plant, folder: Path, name: str = "axis", *, valve: str = "proportional") -> Path:
    """The plant's MJCF and scene file in ``folder``; the scene file's path. ``valve``: the drive's valve kind as a
    scene file names it ("proportional", "on-off" for a 5/3 on/off valve, "on-off-2" for a 5/2), with its
    defaults."""
    folder.mkdir(parents=True, exist_ok=True)
    axis = "0 0 1" if plant.vertical else "1 0 0"
    (folder / f"{name}.xml").write_text(f"""<mujoco model="{name}">
  <option timestep="0.001" gravity="0 0 -{G}"/>
  <worldbody>
    <body name="carriage">
      <joint name="axis" type="slide" axis="{axis}" range="0 {plant.stroke_m:.6f}" solreflimit="0.004 1"/>
      <geom type="box" size="0.03 0.03 0.02" mass="{plant.mass_kg:.6f}" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="axis" joint="axis"/></actuator>
  <keyframe><key name="home" qpos="{plant.start_m:.6f}"/></keyframe>
</mujoco>
""")
    f6 = 6e5 * math.pi * plant.bore_m**2 / 4
    path = folder / f"{name}.toml"
    path.write_text(f"""name = "{name}"
model = "{name}.xml"

[drives.axis]
actuator = "axis"
cylinder = {{ bore_m = {plant.bore_m:.6f}, stroke_m = {plant.stroke_m:.6f}, rod_m = {plant.rod_m:.6f} }}
{"" if valve == "proportional" else f'valve = {{ kind = "{valve}" }}{chr(10)}'}supply_gauge_pa = {plant.supply_gauge_pa:.1f}
friction = {{ static_n = {0.05 * f6:.4f}, coulomb_n = {0.035 * f6:.4f}, viscous_n_s_m = {20 * plant.bore_m / 0.025:.4f} }}

[axes.axis]
range = [0, {plant.stroke_m:.6f}]
band = {BAND_M}

[task]
start = {{ axis = {plant.start_m:.6f} }}
target = {{ axis = {plant.target_m:.6f} }}
duration_s = {plant.duration_s:.3f}
""")
    return path
