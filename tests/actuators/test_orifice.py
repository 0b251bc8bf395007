"""Orifice flow against the closed forms of ISO 6358 and of the seed's eq. (20)."""

import math

import numpy as np
import pytest

from pneumanip.actuators import orifice
from pneumanip.actuators.air import K_AIR, R_AIR

C, B, M, RL = 2.75e-8, 0.3, 0.5, orifice.R_LAMINAR
RHO0, T0 = 1.185, 293.15


def iso_closed_form(p1, p2, T1):
    """ISO 6358:1989 written out by hand, no laminar region."""
    r = p2 / p1
    q_choked = C * p1 * RHO0 * math.sqrt(T0 / T1)
    if r <= B:
        return q_choked
    return q_choked * math.sqrt(1 - ((r - B) / (1 - B)) ** 2)


@pytest.mark.parametrize("p2", [1.0e5, 2.0e5, 2.1e5])
def test_choked_flow_equals_iso6358(p2):
    q = orifice.iso6358_mass_flow(7e5, p2, 300.0, C, B, M, RL)
    assert q == pytest.approx(iso_closed_form(7e5, p2, 300.0), rel=1e-14)


@pytest.mark.parametrize("p2", [2.5e5, 4e5, 6e5, 6.9e5])
def test_subsonic_flow_equals_iso6358(p2):
    q = orifice.iso6358_mass_flow(7e5, p2, 293.15, C, B, M, RL)
    assert q == pytest.approx(iso_closed_form(7e5, p2, 293.15), rel=1e-12)


def test_flow_is_continuous_at_b_and_towards_r_equal_one():
    p1 = 7e5
    eps = 1e-9
    below, above = orifice.iso6358_mass_flow(p1, np.array([B - eps, B + eps]) * p1, 293.15, C, B, M, RL)
    assert above == pytest.approx(below, rel=1e-6)
    at_lam = orifice.iso6358_mass_flow(p1, np.array([RL - eps, RL + eps]) * p1, 293.15, C, B, M, RL)
    assert at_lam[1] == pytest.approx(at_lam[0], rel=1e-5)
    # laminar region: linear to zero at r = 1
    r = np.array([0.9992, 0.9995, 0.9999, 1.0])
    q = orifice.iso6358_mass_flow(p1, r * p1, 293.15, C, B, M, RL)
    assert q[-1] == 0.0
    slope = np.diff(q) / np.diff(r)
    np.testing.assert_allclose(slope, slope[0], rtol=1e-9)


def test_signed_flow_reverses_continuously():
    eps = np.array([-1.0, -1e-3, 1e-3, 1.0])  # Pa around equal pressures
    q = orifice.signed_mass_flow(7e5, 293.15, 7e5 + eps, 293.15, C, B, M, RL)
    assert q[0] > q[1] > 0 > q[2] > q[3]
    # laminar: flow proportional to the pressure difference, through zero
    np.testing.assert_allclose(q / eps, q[0] / eps[0], rtol=1e-6)
    # antisymmetric when both sides share a temperature
    np.testing.assert_allclose(
        orifice.signed_mass_flow(3e5, 293.15, 5e5, 293.15, C, B, M, RL),
        -orifice.signed_mass_flow(5e5, 293.15, 3e5, 293.15, C, B, M, RL),
        rtol=1e-15,
    )


def test_seed_nozzle_form_matches_its_closed_form():
    area = 1e-6
    T = 293.15
    # choked: the textbook nozzle flow
    q = orifice.nozzle_mass_flow(7e5, 1e5, T, area, RL)
    expected = area * 7e5 * math.sqrt(K_AIR / (R_AIR * T)) * (2 / (K_AIR + 1)) ** ((K_AIR + 1) / (2 * (K_AIR - 1)))
    assert q == pytest.approx(expected, rel=1e-13)
    # subsonic: Saint-Venant
    r = 0.8
    q = orifice.nozzle_mass_flow(7e5, r * 7e5, T, area, RL)
    sv = area * 7e5 * math.sqrt(2 * K_AIR / (R_AIR * T * (K_AIR - 1)) * (r ** (2 / K_AIR) - r ** ((K_AIR + 1) / K_AIR)))
    assert q == pytest.approx(sv, rel=1e-13)
    # continuous at the critical ratio
    rc = orifice.B_SEED_CRITICAL
    lo, hi = orifice.nozzle_mass_flow(7e5, np.array([rc - 1e-9, rc + 1e-9]) * 7e5, T, area, RL)
    assert hi == pytest.approx(lo, rel=1e-6)


def test_nozzle_conductance_gives_equal_choked_flow():
    area = 2e-6
    c = orifice.sonic_conductance_of_nozzle(area)
    q_iso = orifice.iso6358_mass_flow(7e5, 1e5, 293.15, c, orifice.B_SEED_CRITICAL, 0.5, RL)
    q_seed = orifice.nozzle_mass_flow(7e5, 1e5, 293.15, area, RL)
    assert q_iso == pytest.approx(q_seed, rel=1e-12)


def test_nominal_flow_round_trip():
    c = orifice.sonic_conductance_from_nominal_flow(700.0, 0.3)
    p1, p2 = 6e5 + 101325, 5e5 + 101325
    q = orifice.iso6358_mass_flow(p1, p2, 293.15, c, 0.3, 0.5, RL)
    assert q / RHO0 * 60e3 == pytest.approx(700.0, rel=1e-12)
