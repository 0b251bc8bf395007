"""The arm controllers' compiled law (pneumanip.controllers.arm.law), piece by piece.

Oracles: the valve's own current map and DAC (``ProportionalValve.current_for_opening``, ``.code``), the
drive's chamber volumes (``FlowLaw.volumes``, ``PneumaticDrive.chamber_volumes``), and the integral action's
rule as ArmLQRParams documents it (closed-form cases). The whole law's runs: tests/scenes/test_tsiclon.py (metrics)
and tests/sim/test_periods.py (compiled periods against the Python loop).
"""

import math

import numpy as np
import pytest

from pneumanip.actuators.flow_inverse import FlowLaw
from pneumanip.controllers.arm import law as arm_law
from pneumanip.controllers.arm.params import ArmLQRParams
from pneumanip.controllers.base import valve_table
from pneumanip.scenes import get_scene

DRIVE = get_scene("tsiclon").default_config()["drives"]["arm"]
LEVER = 0.03


def test_dac_code_is_the_valves_current_map_and_dac():
    valve = DRIVE.valve
    vt = valve_table(valve)
    s = np.concatenate([np.linspace(-1.2, 1.2, 2001), [0.0, -0.0, 1.0, -1.0, 1e-9, -1e-9]])
    want = valve.code(valve.current_for_opening(s))
    got = np.array([arm_law.dac_code(x, vt) for x in s])
    np.testing.assert_array_equal(got, want)


def test_volumes_are_the_drives_chamber_volumes_clipped_to_the_stroke():
    law = FlowLaw(DRIVE, LEVER)
    geo = arm_law.geometry_row(DRIVE)
    stroke_angle = DRIVE.cylinder.stroke_m / LEVER
    for phi in np.linspace(-0.5, stroke_angle + 0.5, 101):
        va, vb = law.volumes(phi)
        assert arm_law._volumes(phi, LEVER, geo) == (float(va), float(vb))


P = ArmLQRParams()
G = arm_law.law_numbers(P, 1e-3, LEVER)
STEP = 1e-3 / P.integral_time_s  # dw / e


@pytest.mark.parametrize("e, v, w, s_prev, saturated, want", [
    (math.radians(1.0), 0.0, 0.0, 0.0, 0.0, math.radians(1.0) * STEP),  # in the window, still: integrates
    (math.radians(4.0), 0.0, 0.01, 0.0, 0.0, 0.01),  # outside the window: held
    (math.radians(1.0), 0.2, 0.01, 0.0, 0.0, 0.01),  # moving faster than integral_speed: held
    (math.radians(0.01), 0.0, 0.01, 0.0, 0.0, 0.0),  # inside the hold band: cleared
    (math.radians(1.0), 0.0, 0.01, -0.5, 1.0, 0.01),  # saturated and the push (-dw sign(s) > 0) drives it further
    (math.radians(1.0), 0.0, 0.01, 0.5, 1.0, 0.01 + math.radians(1.0) * STEP),  # saturated, pushing back: integrates
    (math.radians(1.0), 0.0, math.radians(5.0), 0.0, 0.0, math.radians(5.0)),  # at the clamp
    (-math.radians(1.0), 0.0, -math.radians(5.0) + 1e-6, 0.0, 0.0, -math.radians(5.0)),  # onto the clamp
])
def test_the_integral_follows_its_rule(e, v, w, s_prev, saturated, want):
    assert arm_law._integrate(e, v, w, s_prev, saturated, G) == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_no_integral_action_leaves_w_alone():
    g = arm_law.law_numbers(ArmLQRParams(integral_time_s=0.0), 1e-3, LEVER)
    assert arm_law._integrate(math.radians(0.01), 0.0, 0.02, 0.0, 0.0, g) == 0.02  # not even cleared: the seed's law


def test_sensor_numbers_are_floats_whatever_they_were_given_as():
    """The compiled reads are compiled for the number types of their first call: an int there would make
    every later float call fail, so the sensors keep floats."""
    from pneumanip.actuators.sensors import Encoder, PressureSensor

    enc, ps = Encoder(resolution_m=1e-5, noise_m=0), PressureSensor(resolution_pa=244, noise_pa=0)
    assert all(type(x) is float for x in (enc.resolution_m, enc.noise_m, ps.resolution_pa, ps.noise_pa))
    assert enc == Encoder(resolution_m=1e-5, noise_m=0.0) and ps == PressureSensor(resolution_pa=244.0, noise_pa=0.0)


def _law_rows(e_rad: float, still: bool):
    """One row of the encoder-only law at error ``e_rad``, its estimates mid-move (a pressure and a speed that
    ask for an opening), the arm held by the seals or not: ``(opening, code, w, rate)``."""
    law = FlowLaw(DRIVE, LEVER)
    vt = valve_table(DRIVE.valve)
    phi, target = np.array([0.5 + e_rad]), np.array([0.5])
    pa, pb = np.array([4.6e5]), np.array([4.4e5])
    w, s, sat, u = np.array([0.01]), np.zeros(1), np.zeros(1), np.zeros(1)
    K = np.array([[1e7, 5e7, 40.0]])
    cmd = np.zeros((1, 1))
    arm_law.lqr_law_rows(phi, target, pa - pb, pa, pb, np.array([0.02]), w, s, sat, u, K, G, law.P,
                         arm_law.geometry_row(DRIVE)[None], vt[None], cmd, 0, np.array([float(still)]))
    return s[0], cmd[0, 0], w[0], u[0], law, vt


def test_held_inside_the_hold_band_the_valve_closes():
    """The seals hold the arm inside the hold band: the opening is 0, the code the valve's null (its own
    current map and DAC), the integral cleared and the rate told to the observer the leak's (FlowLaw.rate)."""
    s, code, w, u, law, vt = _law_rows(0.5 * P.hold_band_rad, still=True)
    valve = DRIVE.valve
    assert s == 0.0 and code == valve.code(valve.current_for_opening(0.0)) and w == 0.0
    assert u == pytest.approx(float(law.rate(0.0, 4.6e5, 4.4e5, 0.5 + 0.5 * P.hold_band_rad)), rel=1e-12)


@pytest.mark.parametrize("e_factor, still", [(0.5, False), (2.0, True)])
def test_moving_or_outside_the_hold_band_the_law_runs(e_factor, still):
    """Still moving, or held outside the band: the LQR's opening, not the closed valve."""
    s = _law_rows(e_factor * P.hold_band_rad, still=still)[0]
    assert s != 0.0
