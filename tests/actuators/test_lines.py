"""The lines' Fanno model against a converged 1-D integration, its limits, and its numbers.

The oracle of the first tests is the steady 1-D adiabatic flow with wall friction written
from the three conservation laws, not from Fanno's closed form: with mass flux ``G = rho u``
fixed, ``(p, T, u)`` obey along the tube::

    dp/p - dT/T + du/u = 0                      (continuity, p = rho R T)
    dp + rho u du = -f rho u^2 / (2 d) dx       (momentum, Darcy f)
    cp dT + u du = 0                            (energy, adiabatic)

solved as a linear system at each point and integrated by scipy's LSODA from an isentropic
entry; the choked mass flow is found by shooting on ``G`` until Mach 1 falls exactly at
the tube's end (its length plus the fittings' equivalent length ``K d / f``).
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from pneumanip.actuators.air import CP_AIR, K_AIR, R_AIR, RHO_ISO6358, T_ISO6358
from pneumanip.actuators.orifice import B_SEED_CRITICAL, series_conductance, sonic_conductance_of_nozzle
from pneumanip.actuators.tubes import Tube, air_viscosity, smooth_tube_friction
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.errors import ConfigError

T0 = T_ISO6358
MACH_END = 1.0 - 1e-6  # where the integration stops: p differs from p* by ~1e-6 there


def _march(q, d, length, p0, friction):
    """Integrate from the entry at mass flow ``q``; ``(x, p)`` where the Mach number reaches MACH_END.

    ``friction(Re)`` is the Darcy factor at the local Reynolds number ``G d / mu(T)``.
    """
    k, cp = K_AIR, CP_AIR
    G = q / (math.pi * d * d / 4)
    rho0 = p0 / (R_AIR * T0)

    def flux(T):  # isentropic entry: G at static temperature T
        return rho0 * (T / T0) ** (1 / (k - 1)) * math.sqrt(2 * cp * (T0 - T))

    T1 = brentq(lambda T: flux(T) - G, 2 * T0 / (k + 1), T0 * (1 - 1e-15), xtol=1e-13, rtol=1e-15)
    p1 = p0 * (T1 / T0) ** (k / (k - 1))
    u1 = G / (rho0 * (T1 / T0) ** (1 / (k - 1)))

    def rhs(x, y):
        p, T, u = y
        rho = p / (R_AIR * T)
        f = friction(G * d / air_viscosity(T))
        a = np.array([[1 / p, -1 / T, 1 / u], [1.0, 0.0, rho * u], [0.0, cp, u]])
        return np.linalg.solve(a, [0.0, -f * rho * u * u / (2 * d), 0.0])

    def sonic(x, y):
        return y[2] / math.sqrt(k * R_AIR * y[1]) - MACH_END

    sonic.terminal = True
    sol = solve_ivp(rhs, (0.0, 100 * length), [p1, T1, u1], events=sonic, method="LSODA", rtol=1e-11,
                    atol=[1e-6, 1e-9, 1e-9])
    if sol.t_events[0].size == 0:  # not choked within 100 lengths: the flow is too small
        return 100 * length, math.nan
    return sol.t_events[0][0], sol.y_events[0][0][0]


def _ode_choked(d, length, p0, friction):
    """Choked mass flow (kg/s) and exit pressure ratio by shooting on the mass flow."""
    k = K_AIR
    area = math.pi * d * d / 4
    q_max = area * p0 * math.sqrt(k / (R_AIR * T0)) * (2 / (k + 1)) ** ((k + 1) / (2 * (k - 1)))
    q = brentq(lambda q: _march(q, d, length, p0, friction)[0] - length, 1e-4 * q_max, q_max * (1 - 1e-9),
               xtol=1e-18, rtol=1e-13)
    return q, _march(q, d, length, p0, friction)[1] / p0


LINES = {
    "4mm x 1m (default)": Tube(),
    "4mm x 1m, no fittings, 7 bar": Tube(minor_loss=0.0, upstream_pa=7e5),
    "4mm x 0.5m": Tube(length_m=0.5),
    "6mm x 3m, 3 bar": Tube(inner_diameter_m=0.006, length_m=3.0, upstream_pa=3e5),
    "2mm x 0.2m, fixed f, K 2": Tube(inner_diameter_m=0.002, length_m=0.2, friction_factor=0.03, minor_loss=2.0),
    "1mm x 10m, laminar": Tube(inner_diameter_m=0.001, length_m=10.0, minor_loss=0.0, upstream_pa=2e5),
}


@pytest.mark.parametrize("tube", LINES.values(), ids=LINES.keys())
def test_choked_flow_and_exit_pressure_match_the_integrated_friction_flow(tube):
    """Same friction factor, same fittings (as equivalent length): the closed form and the ODE agree to 1e-7."""
    fl = tube.flow
    d = tube.inner_diameter_m
    length = tube.length_m + tube.minor_loss * d / fl.friction_factor
    q, b = _ode_choked(d, length, tube.upstream_pa, lambda Re: fl.friction_factor)
    assert fl.mass_flow_kg_s == pytest.approx(q, rel=1e-7)
    assert fl.critical_ratio == pytest.approx(b, rel=1e-5)
    assert fl.exit_pressure_pa == pytest.approx(b * tube.upstream_pa, rel=1e-5)
    assert fl.conductance == pytest.approx(q / (RHO_ISO6358 * tube.upstream_pa), rel=1e-7)


def test_the_friction_factor_is_the_smooth_tubes_at_the_flows_own_reynolds_number():
    fl = Tube().flow
    assert fl.reynolds == pytest.approx(4 * fl.mass_flow_kg_s / (math.pi * 0.004 * air_viscosity(T0)), rel=1e-12)
    assert fl.friction_factor == pytest.approx(smooth_tube_friction(fl.reynolds), rel=1e-10)
    assert 1.8e5 < fl.reynolds < 2.1e5  # turbulent: Blasius, f ~ 0.015
    assert fl.friction_factor == pytest.approx(0.316 * fl.reynolds**-0.25, rel=1e-12)
    assert air_viscosity(293.15) == pytest.approx(1.81e-5, rel=2e-3)  # the 20 degC handbook value
    # laminar and the bridge: continuous at both ends
    assert smooth_tube_friction(1000.0) == 64 / 1000
    for re in (2300.0, 4000.0):
        assert smooth_tube_friction(re * (1 - 1e-9)) == pytest.approx(smooth_tube_friction(re * (1 + 1e-9)), rel=1e-6)


def test_viscosity_at_the_stagnation_temperature_is_within_half_a_percent_of_the_local_one():
    """Oracle: the ODE with f = f(Re) at the local static temperature, point by point (the model takes mu(T0))."""
    tube = Tube(minor_loss=0.0)
    q, b = _ode_choked(0.004, 1.0, tube.upstream_pa, smooth_tube_friction)
    assert tube.flow.mass_flow_kg_s == pytest.approx(q, rel=5e-3)  # measured 0.3 %
    assert tube.critical_ratio == pytest.approx(b, rel=5e-3)


def test_a_very_short_tube_is_the_ideal_nozzle():
    area = math.pi * 0.004**2 / 4
    gaps = []
    for length in (1e-3, 1e-5, 1e-7):
        fl = Tube(length_m=length, minor_loss=0.0).flow
        gaps.append((abs(fl.conductance / sonic_conductance_of_nozzle(area) - 1), abs(fl.critical_ratio - B_SEED_CRITICAL)))
    assert gaps[-1][0] < 1e-6 and gaps[-1][1] < 1e-3
    assert gaps[0][0] > gaps[1][0] > gaps[2][0] and gaps[0][1] > gaps[1][1] > gaps[2][1]


def _slope(make, l1, l2):
    return math.log(make(l2).conductance / make(l1).conductance) / math.log(l2 / l1)


def test_a_long_tube_falls_as_the_inverse_square_root_of_its_length_at_fixed_friction():
    """Fanno's long-tube limit M1 ~ (k f L/d)^-1/2: the exponent of C in L tends to -1/2 as f L/d grows."""
    def slope(f):
        return _slope(lambda length: Tube(length_m=length, friction_factor=f, minor_loss=0.0), 50.0, 100.0)

    exponents = [slope(f) for f in (0.002, 0.02, 0.5)]  # f L/d from 25-50 to 6250-12500
    assert exponents[-1] == pytest.approx(-0.5, abs=2e-3)
    assert exponents[0] > exponents[1] > exponents[2] > -0.5  # the log corrections fade


def test_with_blasius_the_exponent_tends_to_minus_four_sevenths():
    """f ~ Re^-1/4 ~ q^-1/4 on top of Fanno's q ~ (f L/d)^s: d ln C / d ln L = s / (1 + s/4).

    s, Fanno's exponent at these f L/d (~ 600), is -0.49 and tends to -1/2 (the test above), so the
    length exponent tends to -4/7; at 50-100 m it is -0.56.
    """
    flows = [Tube(length_m=length, minor_loss=0.0).flow for length in (50.0, 100.0)]
    assert min(fl.reynolds for fl in flows) > 1e4
    slope = math.log(flows[1].conductance / flows[0].conductance) / math.log(2.0)
    fld_ratio = 2.0 * flows[1].friction_factor / flows[0].friction_factor
    s = math.log(flows[1].conductance / flows[0].conductance) / math.log(fld_ratio)
    assert slope == pytest.approx(s / (1 + s / 4), abs=1e-6)
    assert -0.5 < s < -0.48 and -4 / 7 < slope < -0.55


def test_a_long_laminar_tube_is_hagen_poiseuille():
    """Oracle: compressible Hagen-Poiseuille to vacuum, q = pi d^4 p0^2 / (256 mu R T L); exponent -1."""
    d, length, p0 = 0.0005, 50.0, 2e5
    fl = Tube(inner_diameter_m=d, length_m=length, minor_loss=0.0, upstream_pa=p0).flow
    assert fl.reynolds < 2300
    poiseuille = math.pi * d**4 * p0**2 / (256 * air_viscosity(T0) * R_AIR * T0 * length)
    assert fl.mass_flow_kg_s == pytest.approx(poiseuille, rel=0.02)
    assert fl.critical_ratio < 0.02
    make = lambda length: Tube(inner_diameter_m=d, length_m=length, minor_loss=0.0, upstream_pa=p0)  # noqa: E731
    assert _slope(make, 50.0, 100.0) == pytest.approx(-1.0, abs=0.02)


def test_the_4mm_1m_line_against_a_nozzle():
    """A Fanno estimate at a fixed f = 0.025 gives 0.43-0.47 of a nozzle; at the line's own Re it passes more.

    At the line's own Reynolds number (1.9e5) Blasius gives f = 0.0151, and the line passes 0.527 of an
    ideal nozzle of its bore with the default fittings (K 0.5), 0.549 without: above the fixed-f band.
    The reference point computed by hand (4 mm x 1 m, 7 bar abs, 293 K, no fittings): C 1.37 dm^3/(s bar),
    b 0.29.
    """
    nozzle = sonic_conductance_of_nozzle(math.pi * 0.004**2 / 4)
    for K in (0.0, 0.5):
        assert 0.43 < Tube(friction_factor=0.025, minor_loss=K).conductance / nozzle < 0.47
    ref = Tube(minor_loss=0.0, upstream_pa=7e5)
    assert ref.conductance == pytest.approx(1.37e-8, rel=0.01)
    assert ref.critical_ratio == pytest.approx(0.29, abs=0.005)
    line = Tube()
    assert line.conductance / nozzle == pytest.approx(0.527, abs=0.002)
    assert line.critical_ratio == pytest.approx(0.278, abs=0.002)
    # with the valve: the gantry's X axis, edge and line in series (the kernel's C^-2 rule)
    valve = ProportionalValve().conductance
    assert series_conductance(valve, line.conductance) == pytest.approx(1.01e-8, rel=0.01)


def test_a_disabled_line_is_no_restriction():
    assert Tube(enabled=False).conductance == math.inf


@pytest.mark.parametrize("kwargs, message", [
    ({"inner_diameter_m": 0.0}, r"Tube.inner_diameter_m must be in \(0, 0.1\], got 0"),
    ({"inner_diameter_m": float("nan")}, r"Tube.inner_diameter_m must be finite, got nan"),
    ({"length_m": 200.0}, r"Tube.length_m must be in \(0, 100\], got 200"),
    ({"length_m": "long"}, r"Tube.length_m must be a number, got 'long'"),
    ({"friction_factor": -0.01}, r"Tube.friction_factor must be in \[0, 1\], got -0.01"),
    ({"friction_factor": 2.0}, r"Tube.friction_factor must be in \[0, 1\], got 2"),
    ({"minor_loss": -0.5}, r"Tube.minor_loss must be in \[0, 100\], got -0.5"),
    ({"minor_loss": float("inf")}, r"Tube.minor_loss must be finite, got inf"),
    ({"upstream_pa": 0.0}, r"Tube.upstream_pa must be in \[10000, 1e\+07\], got 0"),
    ({"upstream_pa": 5e7}, r"Tube.upstream_pa must be in \[10000, 1e\+07\], got 5e\+07"),
])
def test_bad_values_name_the_field_the_value_and_the_range(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        Tube(**kwargs)


def test_the_friction_factor_can_be_fixed_from_the_command_line():
    """0 means the smooth tube's at the flow's own Re; a sweep or --set can fix it like any number."""
    from pneumanip.params.config import set_path

    fixed = set_path(Tube(), "friction_factor", "0.025")
    assert fixed.friction_factor == 0.025
    assert fixed.flow.friction_factor == 0.025 and Tube().flow.friction_factor != 0.025
