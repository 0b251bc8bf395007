"""Dotted-path parameter overrides: validated like defaults, unknown paths refused."""

import pytest

from pneumanip.actuators.cylinders import origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.errors import ConfigError
from pneumanip.params.config import get_path, leaf_paths, set_path

TREE = {"drives": {"x": PneumaticDrive("x", "x", origa_p210())}, "duration": 2.0}


def test_set_path_replaces_one_leaf_and_leaves_the_original():
    new = set_path(TREE, "drives.x.friction.static_n", 30.0)
    assert get_path(new, "drives.x.friction.static_n") == 30.0
    assert get_path(TREE, "drives.x.friction.static_n") == 0.0
    assert get_path(new, "drives.x.cylinder.bore_m") == 0.025


def test_set_path_validates_through_post_init():
    with pytest.raises(ConfigError, match=r"Cylinder.bore_m must be in \(0, 1\], got -1"):
        set_path(TREE, "drives.x.cylinder.bore_m", -1.0)
    with pytest.raises(ConfigError, match=r"drives.x.supply_gauge_pa must be finite, got nan"):
        set_path(TREE, "drives.x.supply_gauge_pa", float("nan"))


def test_unknown_path_names_the_closest():
    with pytest.raises(ConfigError, match=r"unknown parameter 'drives.x.fricton.static_n'; closest: "
                                          r"drives.x.friction.static_n"):
        set_path(TREE, "drives.x.fricton.static_n", 1.0)
    assert "drives.x.valve.dither_hz" in leaf_paths(TREE)


def test_units_convert_decimal_prefixes_exactly():
    """Oracle: the decimal value typed; 350 mm is 0.35 m to the last bit, as the API's 0.35."""
    import math

    from pneumanip.params.units import parse_value

    assert parse_value("350mm") == 0.35
    assert parse_value("123.4mm") == 0.1234
    assert parse_value("5.1bar") == 510000.0
    assert parse_value("3.5kgf") == 34.323275
    assert parse_value("125mm") == 0.125
    assert parse_value("20um") == 20e-6
    assert parse_value("1500ms") == 1.5
    assert parse_value("5bar") == 5e5
    assert abs(parse_value("30deg") - math.pi / 6) <= 1e-16


def test_a_list_from_the_command_line_sets_an_optional_pair_with_units():
    """``--set drives.x.initial_gauge_pa=[3bar, 100kPa]``: a field whose default is None (the pressures the
    drive computes) takes a list as text, each item with its unit, checked as the field checks a pair."""
    new = set_path(TREE, "drives.x.initial_gauge_pa", "[3bar, 100kPa]")
    assert get_path(new, "drives.x.initial_gauge_pa") == (3e5, 1e5)
    with pytest.raises(ConfigError, match=r"initial_gauge_pa takes two pressures \(A, B\), got \(300000.0,\)"):
        set_path(TREE, "drives.x.initial_gauge_pa", "[3bar]")
    with pytest.raises(ConfigError, match=r"initial_gauge_pa\[1\] is a pressure, but 'kg' measures a mass"):
        set_path(TREE, "drives.x.initial_gauge_pa", "[3bar, 2kg]")


def test_a_list_without_its_closing_bracket_says_how_a_list_is_written():
    with pytest.raises(ConfigError, match=r"initial_gauge_pa: a list is written \[A, B\], each with its unit; "
                                          r"got '\[3bar,1bar'"):
        set_path(TREE, "drives.x.initial_gauge_pa", "[3bar,1bar")
