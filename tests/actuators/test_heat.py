"""Heat exchange with the walls: a blocked chamber relaxes to the wall temperature as the closed form says."""

import math

import numpy as np
import pytest
from conftest import quiet_valve, slide_model

from pneumanip.actuators.air import K_AIR, R_AIR, T_ROOM
from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.sim.simulation import Simulation


@pytest.mark.parametrize("x0", [0.2, 0.9])
def test_a_blocked_chamber_relaxes_to_the_wall_by_the_closed_form_exponential(x0):
    """Valve closed, no leak, piston held: ``T - T_w = (T0 - T_w) exp(-t/tau)``, ``tau = m c_v / (h A(x))``."""
    h = 30.0
    drive = PneumaticDrive("x", "x", origa_p210(), valve=quiet_valve(), thermo=Thermodynamics(heat_transfer_w_m2_k=h))
    sim = Simulation(slide_model(mass=1e9, x0=x0), [drive])  # a carriage that cannot move
    sim.step()
    L = sim.layer
    va, vb = drive.chamber_volumes(x0)
    T0 = 340.0  # hot, as after a fast compression: the same pressure, less air
    L.state("m_a_kg")[0, 0] = L.state("p_a_pa")[0, 0] * va / (R_AIR * T0)
    m = L.state("m_a_kg")[0, 0]
    c = drive.cylinder
    area = 2 * c.area_a + drive.tube_a.wall_area_m2 + math.pi * c.bore_m * x0
    tau = m * R_AIR / (K_AIR - 1.0) / (h * area)
    assert 0.3 < tau < 3.0  # s: the order of the moves themselves (tau at mid-stroke about 1 s)
    t, T = [], []
    for _ in range(3000):
        sim.step()
        t.append(sim.time)
        T.append(L.state("p_a_pa")[0, 0] * va / (L.state("m_a_kg")[0, 0] * R_AIR))
    want = T_ROOM + (T0 - T_ROOM) * np.exp(-(np.array(t) - t[0] + sim.dt) / tau)
    np.testing.assert_allclose(T, want, rtol=1e-6)
    assert L.state("m_a_kg")[0, 0] == m  # no air moved


def test_adiabatic_and_isothermal_remain_options():
    """Blocked-port compression: adiabatic p V^k, isothermal p V constant (the limits of heat exchange)."""
    out = {}
    for model in ("adiabatic", "isothermal"):
        drive = PneumaticDrive("x", "x", origa_p210(), valve=quiet_valve(), thermo=Thermodynamics(model=model))
        sim = Simulation(slide_model(x0=0.3), [drive])
        sim.qvel[0, 0] = 0.05
        sim.step()
        p0, v0 = sim.layer.state("p_a_pa")[0, 0], drive.chamber_volumes(sim.layer.state("x_m")[0, 0])[0]
        sim.step(200)
        p1, v1 = sim.layer.state("p_a_pa")[0, 0], drive.chamber_volumes(sim.layer.state("x_m")[0, 0])[0]
        out[model] = (p0, v0, p1, v1)
    p0, v0, p1, v1 = out["adiabatic"]
    assert p1 * v1**K_AIR == pytest.approx(p0 * v0**K_AIR, rel=1e-6)
    p0, v0, p1, v1 = out["isothermal"]
    assert p1 * v1 == pytest.approx(p0 * v0, rel=1e-6)
