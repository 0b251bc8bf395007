"""Values with units, as typed on the command line: ``125mm``, ``30deg``, ``5bar``, ``46kg``.

Every value is converted to SI at this edge; a bare number is taken as SI. A unit must measure
the quantity asked for: a parameter's from its name (``payload_kg`` a mass, :func:`field_dimension`),
an axis' from its unit (:func:`axis_dimension`); ``30deg`` for a length is refused. Only ASCII
digits are numbers.
"""

import math
import re
from decimal import Decimal

from pneumanip.errors import ConfigError

# unit -> (multiplier, divisor). Decimal factors are applied in decimal arithmetic, so "350mm"
# and "123.4mm" are exactly the floats 0.35 and 0.1234 (not 350 * 0.001 = 0.35000000000000003)
_UNITS = {
    "m": (1.0, 1.0), "mm": (1.0, 1e3), "cm": (1.0, 1e2), "um": (1.0, 1e6), "in": (0.0254, 1.0),
    "inch": (0.0254, 1.0),
    "rad": (1.0, 1.0), "deg": (math.pi, 180.0),
    "s": (1.0, 1.0), "ms": (1.0, 1e3),
    "pa": (1.0, 1.0), "kpa": (1e3, 1.0), "mpa": (1e6, 1.0), "bar": (1e5, 1.0),
    "psi": (6894.757293168361, 1.0),  # lbf/in^2: 4.4482216152605 N / (0.0254 m)^2
    "kg": (1.0, 1.0), "g": (1.0, 1e3),
    "n": (1.0, 1.0), "kgf": (9.80665, 1.0),
    "ma": (1.0, 1.0), "hz": (1.0, 1.0), "lpm": (1.0, 1.0),
}
DIMENSIONS = {
    "length": ("m", "mm", "cm", "um", "in", "inch"), "angle": ("rad", "deg"), "time": ("s", "ms"),
    "pressure": ("pa", "kpa", "mpa", "bar", "psi"), "mass": ("kg", "g"), "force": ("n", "kgf"),
    "current": ("ma",), "frequency": ("hz",), "flow": ("lpm",),
}
"""Each quantity and the units that measure it (lower case; parsing ignores case)."""
_DIMENSION_OF = {u: d for d, units in DIMENSIONS.items() for u in units}
_SI = {"length": "m", "angle": "rad", "time": "s", "pressure": "Pa", "mass": "kg", "force": "N",
       "current": "mA", "frequency": "Hz", "flow": "normal l/min"}
# a field name's last word -> its quantity (compound units such as _m_s or _ma_per_m take bare SI numbers)
_SUFFIX = {"m": "length", "rad": "angle", "s": "time", "pa": "pressure", "kg": "mass", "n": "force",
           "ma": "current", "hz": "frequency", "lpm": "flow"}
_UNIT_WORDS = {"m", "rad", "s", "pa", "kg", "n", "ma", "hz", "lpm", "k", "w", "m2", "m3", "s2", "per", "nl"}
BARE = "bare"
"""The quantity of a field whose unit has no short form here (dimensionless, or compound such as m/s):
it takes a bare number, in SI."""
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf|nan)\s*([a-zA-Z]*)\s*$", re.ASCII)


def field_dimension(path: str) -> str:
    """The quantity of the parameter at dotted ``path``, from its name's unit suffix.

    ``drives.x.cylinder.bore_m`` is a length, ``supply_gauge_pa`` a pressure, ``payload_kg`` a mass,
    ``spool_time_constant_s`` a time; ``stribeck_velocity_m_s`` (m/s), ``kp_ma_per_m`` (mA/m),
    ``friction_scale`` (dimensionless) and ``supply_temperature_k`` (no unit short form) are :data:`BARE`.
    """
    words = re.sub(r"\[\d+\]$", "", path.rsplit(".", 1)[-1]).lower().split("_")
    if len(words) < 2 or words[-1] not in _SUFFIX or words[-2] in _UNIT_WORDS or "per" in words:
        return BARE
    return _SUFFIX[words[-1]]


def axis_dimension(unit: str) -> str:
    """The quantity of an axis whose unit is ``unit`` ("m" or "rad")."""
    return {"m": "length", "rad": "angle"}.get(unit, BARE)


def _r(text) -> str:
    from pneumanip.errors import short_repr

    return short_repr(str(text), 60)


def parse_value(text: str, *, what: str = "value", dimension: str | None = None) -> float:
    """SI float of ``text`` (``"125mm"`` -> 0.125); raises ConfigError naming ``what``.

    Args:
      dimension: the quantity the value must be (a key of :data:`DIMENSIONS`, or :data:`BARE`: a
        bare number only); a unit of another quantity is refused. None: any known unit.
    """
    m = _NUMBER.match(str(text))
    if not m:
        raise ConfigError(f"{what}: cannot read {_r(text)} as a number with a unit (e.g. 125mm, 30deg, 5bar, 46kg)")
    number, unit = m.groups()
    value = float(number)
    if not math.isfinite(value):
        raise ConfigError(f"{what}: {_r(text)} is not a finite number")
    if unit:
        factor = _UNITS.get(unit.lower())
        if factor is None:
            raise ConfigError(f"{what}: unknown unit {unit!r} in {_r(text)}; known: {', '.join(sorted(_UNITS))}")
        got = _DIMENSION_OF[unit.lower()]
        if dimension == BARE:
            raise ConfigError(f"{what} takes a bare number (it is dimensionless, or its SI unit has no short form "
                              f"here), got {_r(text)}")
        if dimension is not None and got != dimension:
            raise ConfigError(f"{what} is {_article(dimension)}, but {unit!r} measures {_article(got)}; give it in "
                              f"{', '.join(DIMENSIONS[dimension])} (a bare number is {_SI[dimension]})")
        if unit.lower() == "deg":
            value = value * factor[0] / factor[1]
        else:  # decimal factors: exact from the digits typed, then rounded once
            value = float(Decimal(number) * Decimal(repr(factor[0])) / Decimal(repr(factor[1])))
        if not math.isfinite(value):
            raise ConfigError(f"{what}: {_r(text)} is not a finite number")
    return value


_ENGINEERING = {"length": "mm", "angle": "deg", "pressure": "bar", "mass": "kg", "force": "N", "current": "mA",
                "frequency": "Hz", "flow": "lpm"}


def format_value(value: float, dimension: str, digits: int = 6) -> str:
    """``value`` (SI) as typed on the command line, in the quantity's engineering unit: ``0.125`` length is
    ``"125mm"``, 6e5 pressure ``"6bar"``; a time under a second in ms; :data:`BARE` and unknown quantities as
    the bare number. :func:`parse_value` reads it back (to ``digits`` significant digits)."""
    unit = _ENGINEERING.get(dimension)
    if dimension == "time":
        unit = "ms" if 0 < abs(value) < 1.0 else "s"
    elif dimension == "length" and 0 < abs(value) < 1e-4:
        unit = "um"
    if unit is None or not math.isfinite(value):
        return f"{value:.{digits}g}"
    mult, div = _UNITS[unit.lower()]
    return f"{value * div / mult:.{digits}g}{unit}"


def _article(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def parse_assignment(text: str, *, what: str) -> tuple[str, str]:
    """``("x", "125mm")`` from ``"x=125mm"``."""
    if "=" not in text:
        raise ConfigError(f"{what} must look like NAME=VALUE, got {_r(text)}")
    name, value = text.split("=", 1)
    if not name.strip():
        raise ConfigError(f"{what} must look like NAME=VALUE, got {_r(text)}")
    return name.strip(), value.strip()
