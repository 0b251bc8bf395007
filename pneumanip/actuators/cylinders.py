"""Pneumatic cylinders: geometry, chamber volumes and piston force.

A double-acting cylinder of ``count`` identical units acting in parallel,
piston position ``x`` in ``[0, stroke]`` measured from the A end::

    V_A = V_dead_A + count A_A x
    V_B = V_dead_B + count A_B (stroke - x)
    F   = count (p_A A_A - p_B A_B - p_atm (A_A - A_B))

``A_A = pi bore^2 / 4``; ``A_B = A_A - pi rod^2 / 4`` (equal for a rodless
cylinder). The end stops themselves are the MuJoCo joint's range.
"""

import dataclasses
import math

from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class Cylinder:
    """A double-acting cylinder (or ``count`` of them in parallel).

    Attributes:
      bore_m: piston diameter, m.
      stroke_m: stroke, m.
      rod_m: rod diameter, m; 0 for a rodless cylinder.
      dead_volume_a_m3: volume of chamber A at x = 0 (end cap, cushioning, port), m^3;
        assumed 5 cm^3 by default, the order of a 25-32 mm cylinder's end cap and port.
      dead_volume_b_m3: volume of chamber B at x = stroke, m^3; assumed as for A.
      count: identical cylinders acting together (the Tsiclon arm has 2).
    """

    bore_m: float
    stroke_m: float
    rod_m: float = 0.0
    dead_volume_a_m3: float = 5e-6
    dead_volume_b_m3: float = 5e-6
    count: int = 1

    def __post_init__(self):
        name = type(self).__name__
        v.in_range(name, "bore_m", self.bore_m, 0.0, 1.0, lo_open=True)
        v.in_range(name, "stroke_m", self.stroke_m, 0.0, 20.0, lo_open=True)
        v.in_range(name, "rod_m", self.rod_m, 0.0, self.bore_m, hi_open=True)
        v.positive(name, "dead_volume_a_m3", self.dead_volume_a_m3)
        v.positive(name, "dead_volume_b_m3", self.dead_volume_b_m3)
        if not isinstance(self.count, int) or self.count < 1:
            raise v.ConfigError(f"{name}.count must be an integer >= 1, got {self.count!r}")

    @property
    def area_a(self) -> float:
        """Piston area on the A (cap) side, m^2."""
        return math.pi * self.bore_m**2 / 4.0

    @property
    def area_b(self) -> float:
        """Annular area on the B (rod) side, m^2."""
        return self.area_a - math.pi * self.rod_m**2 / 4.0


def origa_p210(**overrides) -> Cylinder:
    """The seed's X axis: Origa P210 rodless cylinder, 25 mm bore, 1200 mm stroke.

    Bore and stroke: the seed, section 3.1. Dead volumes: assumed 5 cm^3 per
    end, the order of the end-cap and cushioning volume of a 25 mm rodless
    cylinder (Parker Origa OSP-P25 drawings give caps of about this size).
    """
    return Cylinder(**{"bore_m": 0.025, "stroke_m": 1.2, "rod_m": 0.0, **overrides})
