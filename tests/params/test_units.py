"""Every value's unit must measure the quantity it is given for: a parameter's (from its name's suffix),
an axis' (m or rad), a duration's; psi and inch are accepted; only ASCII digits are numbers."""

import json
import re

import pytest
from conftest import cli, one_line

from pneumanip.cli import main
from pneumanip.params.units import BARE, field_dimension, parse_value

REFUSED = [
    (["run", "gantry", "--target", "x=30deg"], r"--target x is a length, but 'deg' measures an angle; give it in m, mm, cm, um, in, inch \(a bare number is m\)"),
    (["run", "gantry", "--start", "x=0.1rad"], r"--start x is a length, but 'rad' measures an angle"),
    (["run", "tsiclon", "--target", "arm=500mm"], r"--target arm is an angle, but 'mm' measures a length; give it in rad, deg \(a bare number is rad\)"),
    (["run", "gantry", "--set", "payload_kg=1000deg"], r"payload_kg is a mass, but 'deg' measures an angle; give it in kg, g"),
    (["run", "gantry", "--set", "drives.x.supply_gauge_pa=6kg"], r"drives.x.supply_gauge_pa is a pressure, but 'kg' measures a mass; give it in pa, kpa, mpa, bar, psi"),
    (["run", "gantry", "--set", "drives.x.friction.static_n=3mm"], r"drives.x.friction.static_n is a force, but 'mm' measures a length"),
    (["run", "gantry", "--set", "drives.x.valve.spool_time_constant_s=3hz"], r"spool_time_constant_s is a time, but 'hz' measures a frequency"),
    (["run", "gantry", "--set", "friction_scale=3kg"], r"friction_scale takes a bare number \(it is dimensionless, or its SI unit has no short form here\), got '3kg'"),
    (["run", "gantry", "--set", "drives.x.friction.stribeck_velocity_m_s=10mm"], r"stribeck_velocity_m_s takes a bare number"),
    (["run", "gantry", "--set", "servo.kp_ma_per_m=3mm"], r"servo.kp_ma_per_m takes a bare number"),
    (["run", "gantry", "--duration", "2kg"], r"--duration is a time, but 'kg' measures a mass; give it in s, ms \(a bare number is s\)"),
    (["sweep", "gantry", "--n", "2", "--duration", "5mm"], r"--duration is a time, but 'mm' measures a length"),
    (["sweep", "gantry", "--n", "2", "--vary", "payload_kg=uniform:20deg:30deg"], r"--vary payload_kg is a mass, but 'deg' measures an angle"),
    (["sweep", "gantry", "--n", "2", "--vary", "drives.x.supply_gauge_pa=choice:5bar,6kg"], r"--vary drives.x.supply_gauge_pa is a pressure, but 'kg' measures a mass"),
    (["tune", "gantry", "--controller", "servo", "--band", "5deg"], r"--band \(of axis x\) is a length, but 'deg' measures an angle"),
    (["tune", "tsiclon", "--controller", "lqr", "--band", "1mm"], r"--band \(of axis arm\) is an angle, but 'mm' measures a length"),
    (["tune", "gantry", "--controller", "servo", "--band", "2m"], r"--band 2 m is not below the x axis' range \(1.2 m\): every run would count as settled"),
]


@pytest.mark.parametrize("argv, message", REFUSED, ids=[" ".join(a) for a, _ in REFUSED])
def test_a_unit_of_another_quantity_is_refused(argv, message, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    line = one_line(captured.err)
    assert re.search(message, line), line
    assert captured.out == ""


def test_the_command_refuses_an_angle_for_a_length():
    p = cli("run", "gantry", "--target", "x=30deg")
    assert p.returncode == 2
    assert one_line(p.stderr) == ("pneumanip: error: --target x is a length, but 'deg' measures an angle; give it in m, "
                                  "mm, cm, um, in, inch (a bare number is m)")


def test_psi_and_inch_are_the_same_runs_as_si(capsys):
    args = ["run", "gantry", "--duration", "0.05", "--json", "--no-progress"]
    assert main([*args, "--target", "x=10inch", "--set", "drives.x.supply_gauge_pa=87psi"]) == 0
    imperial = json.loads(capsys.readouterr().out)
    assert main([*args, "--target", "x=0.254", "--set", f"drives.x.supply_gauge_pa={87 * 6894.757293168361!r}"]) == 0
    si = json.loads(capsys.readouterr().out)
    assert imperial["axes"] == si["axes"] and imperial["axes"]["x"]["target"] == 0.254


@pytest.mark.parametrize("text, dimension, si", [
    ("125mm", "length", 0.125), ("2in", "length", 0.0508), ("3 inch", "length", 0.0762), ("30deg", "angle", None),
    ("100psi", "pressure", 689475.7293168361), ("5bar", "pressure", 5e5), ("40000g", "mass", 40.0),
    ("1500ms", "time", 1.5), ("3", BARE, 3.0), ("2kgf", "force", 19.6133),
])
def test_units_of_the_quantity_convert_to_si(text, dimension, si):
    v = parse_value(text, dimension=dimension)
    assert v == pytest.approx(si if si is not None else 0.5235987755982988, rel=1e-15)


@pytest.mark.parametrize("path, dimension", [
    ("drives.x.cylinder.bore_m", "length"), ("drives.x.supply_gauge_pa", "pressure"), ("payload_kg", "mass"),
    ("drives.x.valve.spool_time_constant_s", "time"), ("servo.hold_band_rad", "angle"),
    ("drives.x.friction.static_n", "force"), ("drives.x.valve.dither_amplitude_ma", "current"),
    ("drives.x.valve.zones_ma[1]", "current"), ("drives.x.valve.nominal_flow_lpm", "flow"),
    ("drives.x.friction.stribeck_velocity_m_s", BARE), ("drives.x.friction.viscous_n_s_m", BARE),
    ("servo.kp_ma_per_m", BARE), ("friction_scale", BARE), ("drives.x.supply_temperature_k", BARE),
    ("drives.x.cylinder.dead_volume_a_m3", BARE), ("drives.x.valve.dac_bits", BARE),
])
def test_a_fields_quantity_comes_from_its_name(path, dimension):
    assert field_dimension(path) == dimension
