"""The proportional valve's numbers come from its data sheet: rating in its reference state, leakage as a flow."""

import pytest
from conftest import slide_model

from pneumanip.actuators.air import P_ATM, R_AIR, RHO_ISO6358
from pneumanip.actuators.cylinders import origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.sim.simulation import Simulation


def test_a_din_1343_rating_is_denser_air_than_anr():
    """Same litres, more air: C scales with the reference densities, 1.292 / 1.185."""
    din = ProportionalValve(rating_reference="DIN 1343").conductance
    anr = ProportionalValve(rating_reference="ANR").conductance
    assert din / anr == pytest.approx(P_ATM / (R_AIR * 273.15) / RHO_ISO6358, rel=1e-12)
    assert din / anr == pytest.approx(1.0905, abs=1e-4)


@pytest.mark.parametrize("leak_lpm", [5.0, 20.0])
def test_the_stated_leakage_is_what_a_blocked_valve_draws_at_6_bar(leak_lpm):
    """Ports blocked (no lines, a carriage that cannot move), valve at null: once the ports have settled,
    the supply's flow is the data sheet's leakage (DIN 1343 l/min). Oracle: the layer's own integration."""
    valve = ProportionalValve(leakage_lpm=leak_lpm, dither_amplitude_ma=0.0, hysteresis_ma=0.0)
    off = Tube(enabled=False)
    drive = PneumaticDrive("x", "x", origa_p210(stroke_m=0.002, dead_volume_a_m3=2e-6, dead_volume_b_m3=2e-6),
                           valve=valve, tube_a=off, tube_b=off, supply_gauge_pa=6e5)
    sim = Simulation(slide_model(mass=1e9, x0=0.001, stroke=0.002), [drive])
    sim.step(3000)  # settle: both tiny ports fill to p*
    m0, t0 = sim.layer.supply_mass()[0], sim.time
    sim.step(1000)
    rate_kg_s = (sim.layer.supply_mass()[0] - m0) / (sim.time - t0)
    lpm = rate_kg_s / (P_ATM / (R_AIR * 273.15)) * 60e3
    assert lpm == pytest.approx(leak_lpm, rel=1e-3)
