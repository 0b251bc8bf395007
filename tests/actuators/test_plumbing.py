"""Flow control valves, cushions, end dampers, the reservoir and the flow sensor (pneumanip.actuators.plumbing).

Oracles: a chamber held at one volume filled or emptied through valve and flow control valve, integrated by
solve_ivp at rtol 1e-10 with the ISO 6358 flow through the series conductance (``series_conductance``, the
rule the kernel's edges follow); the damper's closed form ``x = x0 + m v0 / c (1 - exp(-c t / m))``; the
reservoir's isothermal mass balance ``p_r V_r + p_A V_A = const``; the GRP-160 data sheet's two flows.
"""

import math

import numpy as np
import pytest
from conftest import slide_model
from scipy.integrate import solve_ivp

from pneumanip.actuators.air import P_ATM, R_AIR, RHO_ISO6358, T_ROOM
from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.orifice import R_LAMINAR, iso6358_mass_flow, series_conductance
from pneumanip.actuators.plumbing import Cushion, EndDamper, FlowControlValve, Reservoir
from pneumanip.actuators.sensors import FlowSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve
from pneumanip.errors import ConfigError
from pneumanip.sim.simulation import Simulation

DSNU20 = Cylinder(bore_m=0.020, stroke_m=0.2, rod_m=0.008)
TAU = 1e-4  # the spool's lag, s
ISOTHERMAL = Thermodynamics(model="polytropic", polytropic_exponent=1.0)


def held_drive(**parts) -> PneumaticDrive:
    """A DSNU-20 on a 5/2 valve without lines, isothermal chambers; A exhausted, B at 6 bar (the valve at -1)."""
    valve = OnOffValve(positions=2, switching_delay_s=0.0, spool_time_constant_s=TAU, leakage_fraction=0.0)
    return PneumaticDrive("x", "x", DSNU20, valve=valve, tube_a=Tube(enabled=False), tube_b=Tube(enabled=False),
                          thermo=ISOTHERMAL, initial_gauge_pa=(0.0, 6e5), **parts)


def fill_a(drive: PneumaticDrive, x0: float, n: int = 300):
    """p_A (Pa) at 0, 1, ..., n-1 ms after the valve is switched to A, the piston held at ``x0`` (a 1e7 kg
    carriage: it moves under 5 um)."""
    sim = Simulation(slide_model(stroke=0.2, mass=1e7, x0=x0), [drive])
    sim.layer.cmd[0, 0] = 1.0
    p = np.empty(n)
    for k in range(n):
        sim.step()
        p[k] = sim.layer.state("p_a_pa", "x")[0]
    assert abs(sim.qpos[0, 0] - x0) < 5e-6
    return p


def oracle_fill(drive: PneumaticDrive, x0: float, c_series: float, n: int = 300):
    """solve_ivp of the isothermal fill ``dp/dt = R T / V q`` through ``series_conductance(C_valve s(t), c)``,
    the spool ``s(t) = 1 - 2 exp(-t / tau)``."""
    va = drive.chamber_volumes(x0)[0]
    v = drive.valve
    p_sup = drive.supply_pa

    def rate(t, y):
        s = 1.0 - 2.0 * math.exp(-t / TAU)
        if s <= 0.0:
            return [0.0]
        c = series_conductance(v.conductance * s, c_series)
        return [R_AIR * T_ROOM / va * iso6358_mass_flow(p_sup, y[0], T_ROOM, c, v.critical_ratio, 0.5, R_LAMINAR)]

    t = np.arange(n) * 1e-3
    sol = solve_ivp(rate, (0.0, t[-1]), [P_ATM], t_eval=t, method="Radau", rtol=1e-10, atol=1e-3, max_step=1e-4)
    return sol.y[0]


def test_the_gr_p160_data_sheet_flows_give_its_critical_ratio():
    """129 l/min at 6 -> 0 bar and 75.8 at 6 -> 5 bar (ISO 6358: the second is the first times psi(0.857)) give
    b = 0.25, the default; and the table's 0 is the sheet's 129 l/min."""
    b = FlowControlValve().critical_ratio
    r = (5e5 + P_ATM) / (6e5 + P_ATM)
    assert 129.0 * math.sqrt(1.0 - ((r - b) / (1.0 - b)) ** 2) == pytest.approx(75.8, rel=0.01)
    assert FlowControlValve(setting=0).throttle_flow_lpm == pytest.approx(129.0, rel=0.01)


def test_a_setting_between_the_tables_points_is_linear_in_flow():
    assert FlowControlValve(setting=2.5).throttle_flow_lpm == pytest.approx(0.5 * (50.0 + 35.0))


@pytest.mark.parametrize("direction", ["meter-in", "meter-out"])
def test_a_chamber_fills_through_the_valve_and_the_flow_control_in_series(direction):
    """Filling A: meter-in throttles it (the setting's conductance), meter-out lets it pass the check valve."""
    fcv = FlowControlValve(enabled=True, setting=6, direction=direction)
    drive = held_drive(flow_control_a=fcv)
    c = fcv.throttle_conductance if direction == "meter-in" else fcv.free_conductance
    got, want = fill_a(drive, 0.1), oracle_fill(drive, 0.1, c)
    assert np.max(np.abs(got - want)) < 2e-3 * 6e5
    assert got[-1] - P_ATM > 0.3e5  # it filled: the comparison is not of two constants


def test_meter_in_at_six_is_slower_than_the_valve_alone():
    """The throttle at 6 (10 l/min) against the 500 l/min valve alone: 10 ms in, it has filled less than half
    as far."""
    alone = fill_a(held_drive(), 0.1, n=50)
    throttled = fill_a(held_drive(flow_control_a=FlowControlValve(enabled=True, setting=6, direction="meter-in")),
                       0.1, n=50)
    assert throttled[10] < P_ATM + 0.5 * (alone[10] - P_ATM)


def test_the_cushion_restricts_the_air_leaving_its_end_within_its_length_only():
    """B exhausts (A filled) with the piston held 5 mm from the B end: inside B's 15 mm cushion its exhaust
    passes the cushion too, and while it is choked (isothermal, at 20 degC) it decays as
    ``p(t) = p(t0) exp(-R T rho_0 C (t - t0) / V_B)``, ``C`` the series of valve and cushion; 20 mm from the
    end the cushion changes nothing."""
    cushion = Cushion(enabled=True, flow_lpm=5.0)

    def p_b(x0, steps, **parts):
        sim = Simulation(slide_model(stroke=0.2, mass=1e7, x0=x0), [held_drive(**parts)])
        sim.layer.cmd[0, 0] = 1.0
        out = []
        for n in steps:
            sim.step(n)
            out.append(sim.layer.state("p_b_pa", "x")[0])
        return out

    assert p_b(0.180, [40], cushion_b=cushion) == pytest.approx(p_b(0.180, [40]), rel=1e-12)
    p1, p2 = p_b(0.195, [4, 10], cushion_b=cushion)
    vb = held_drive().chamber_volumes(0.195)[1]
    c = series_conductance(OnOffValve().conductance, cushion.conductance)
    assert p2 > 3.5e5  # still choked (b = 0.3)
    assert p2 / p1 == pytest.approx(math.exp(-R_AIR * T_ROOM * RHO_ISO6358 * c * 10e-3 / vb), rel=2e-4)
    assert p_b(0.195, [40])[0] < P_ATM + 0.05e5 < p2  # without the cushion B is empty within 40 ms


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_an_end_damper_stops_a_free_carriage_as_its_closed_form_says(side):
    """A 2 kg carriage in the damper moving on at 0.3 m/s, no air force to speak of (1 m^3 dead volumes, valve
    closed): ``x(t) = x0 + v0 m / c (1 - exp(-c t / m))``."""
    m, c, v0 = 2.0, 40.0, 0.3
    cyl = Cylinder(bore_m=0.020, stroke_m=0.2, rod_m=0.008, dead_volume_a_m3=1.0, dead_volume_b_m3=1.0)
    valve = OnOffValve(positions=3, leakage_fraction=0.0)
    x0, sign = (0.1, 1.0) if side == "upper" else (0.1, -1.0)
    damper = EndDamper(enabled=True, start_m=x0 - sign * 0.01, damping_n_s_m=c)  # in it from the start
    drive = PneumaticDrive("x", "x", cyl, valve=valve, thermo=ISOTHERMAL, initial_gauge_pa=(0.0, 0.0),
                           **{f"damper_{side}": damper})
    sim = Simulation(slide_model(stroke=0.2, mass=m, x0=x0), [drive])
    sim.qvel[0, 0] = sign * v0
    n = 200
    x = np.empty(n)
    for k in range(n):
        sim.step()
        x[k] = sim.qpos[0, 0]
    t = (np.arange(n) + 1) * 1e-3
    want = x0 + sign * v0 * m / c * (1.0 - np.exp(-c * t / m))
    assert np.max(np.abs(x - want)) < 5e-5  # 0.3 % of the 15 mm the damper takes, at 1 ms
    assert abs(x[-1] - x0) > 0.9 * v0 * m / c  # it travelled most of the way


def test_an_end_damper_lets_the_carriage_leave_its_end_freely():
    """The upper damper, the carriage in it moving down at 0.3 m/s: no force, ``x = x0 - v0 t``."""
    cyl = Cylinder(bore_m=0.020, stroke_m=0.2, rod_m=0.008, dead_volume_a_m3=1.0, dead_volume_b_m3=1.0)
    drive = PneumaticDrive("x", "x", cyl, valve=OnOffValve(positions=3, leakage_fraction=0.0), thermo=ISOTHERMAL,
                           initial_gauge_pa=(0.0, 0.0), damper_upper=EndDamper(enabled=True, start_m=0.05,
                                                                               damping_n_s_m=40.0))
    sim = Simulation(slide_model(stroke=0.2, mass=2.0, x0=0.1), [drive])
    sim.qvel[0, 0] = -0.3
    sim.step(100)
    assert sim.qpos[0, 0] == pytest.approx(0.1 - 0.03, abs=1e-5)


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_an_end_dampers_return_spring_pushes_the_carriage_back_as_a_harmonic_oscillator(side):
    """The return spring alone (no damping), no air force to speak of (1 m^3 dead volumes, valve closed): a 2 kg
    carriage 10 mm past ``start_m`` moving on into the damper at 0.1 m/s. While it is past ``start_m`` it obeys
    ``m x'' = -sign (F_0 + k (sign (x - s)))``, a harmonic oscillator about ``x_e = s - sign F_0 / k``:
    ``x = x_e + (x0 - x_e) cos(w t) + v0 / w sin(w t)``, ``w = sqrt(k / m)``, until it leaves at ``s``, with the
    speed the energy gives, ``m v^2 / 2 = m v0^2 / 2 + F_0 d0 + k d0^2 / 2`` (the Weforma 1,0's 15 N and
    640 N/m, 0.1 ms steps)."""
    m, f0, k, v0 = 2.0, 15.0, 640.0, 0.1
    cyl = Cylinder(bore_m=0.020, stroke_m=0.2, rod_m=0.008, dead_volume_a_m3=1.0, dead_volume_b_m3=1.0)
    sign = 1.0 if side == "upper" else -1.0
    s, x0 = 0.1, 0.1 + sign * 0.01
    damper = EndDamper(enabled=True, start_m=s, return_force_n=f0, return_rate_n_m=k)
    drive = PneumaticDrive("x", "x", cyl, valve=OnOffValve(positions=3, leakage_fraction=0.0), thermo=ISOTHERMAL,
                           initial_gauge_pa=(0.0, 0.0), **{f"damper_{side}": damper})
    dt = 1e-4
    sim = Simulation(slide_model(dt=dt, stroke=0.2, mass=m, x0=x0), [drive])
    sim.qvel[0, 0] = sign * v0
    w = math.sqrt(k / m)
    xe = s - sign * f0 / k
    x, t = [], []
    while sign * (sim.qpos[0, 0] - s) > 0.0:
        sim.step()
        x.append(sim.qpos[0, 0])
        t.append(len(x) * dt)
    t = np.array(t[:-1])
    want = xe + (x0 - xe) * np.cos(w * t) + sign * v0 / w * np.sin(w * t)
    assert len(t) > 500  # it went deeper first, then came back over some 50 ms
    assert np.max(np.abs(np.array(x[:-1]) - want)) < 5e-5  # 0.5 % of the 10 mm depth, first order in dt
    d0 = 0.01
    v_exit = math.sqrt(v0**2 + 2.0 * (f0 * d0 + 0.5 * k * d0**2) / m)
    assert -sign * sim.qvel[0, 0] == pytest.approx(v_exit, rel=2e-3)


def test_an_end_dampers_return_spring_holds_a_pushed_carriage_at_its_closed_form_depth():
    """The lower damper's spring (15 N preload, 640 N/m, damped at 200 N s/m) against chamber B held at 1 bar
    gauge (A exhausted, 1 m^3 dead volumes: the pressures stay put): the carriage comes to rest where the spring
    meets B's force, ``d = (F - F_0) / k`` past ``start_m``."""
    cyl = Cylinder(bore_m=0.020, stroke_m=0.2, rod_m=0.008, dead_volume_a_m3=1.0, dead_volume_b_m3=1.0)
    damper = EndDamper(enabled=True, start_m=0.1, damping_n_s_m=200.0, return_force_n=15.0, return_rate_n_m=640.0)
    drive = PneumaticDrive("x", "x", cyl, valve=OnOffValve(positions=3, leakage_fraction=0.0), thermo=ISOTHERMAL,
                           initial_gauge_pa=(0.0, 1e5), damper_lower=damper)
    sim = Simulation(slide_model(stroke=0.2, mass=2.0, x0=0.1), [drive])
    sim.step(3000)
    force = 1e5 * cyl.area_b  # B's gauge pressure on the annulus, towards the lower end
    assert force > 20.0  # past the preload
    assert sim.qpos[0, 0] == pytest.approx(0.1 - (force - 15.0) / 640.0, abs=2e-5)
    assert abs(sim.qvel[0, 0]) < 1e-4  # at rest: the damper damps the strokes into it only


def test_a_reservoir_without_refill_shares_its_air_with_the_chamber_it_feeds():
    """Isothermal throughout, a line too small to matter: ``p_r V_r + p_A V_A`` is kept, so both settle on
    ``(p_r0 V_r + p_A0 V_A) / (V_r + V_A)``."""
    res = Reservoir(enabled=True, volume_m3=1e-4, line_flow_lpm=1e-9)
    drive = held_drive(reservoir=res)
    va = drive.chamber_volumes(0.1)[0]
    p = fill_a(drive, 0.1, n=600)
    want = ((6e5 + P_ATM) * 1e-4 + P_ATM * va) / (1e-4 + va)
    assert p[-1] == pytest.approx(want, rel=1e-4)
    assert want < 6e5 + P_ATM - 1e5  # a sag the test can see


def test_a_flow_sensor_reads_the_mass_through_its_port_in_its_reference_state():
    """60000 mdot / rho: 1 g/s is 50.6 l/min ANR (1.185 kg/m^3) and 46.4 l/min DIN 1343 (1.292)."""
    assert FlowSensor().lpm(1e-3) == pytest.approx(60.0 / 1.185, rel=1e-3)
    assert FlowSensor(reference="DIN 1343").lpm(1e-3) == pytest.approx(60.0 / 1.292, rel=1e-3)


@pytest.mark.parametrize(("cls", "field", "value", "match"), [
    (FlowControlValve, "setting", 11.0, r"FlowControlValve.setting must be .*10"),
    (FlowControlValve, "direction", "sideways", r"FlowControlValve.direction"),
    (Cushion, "length_m", 0.0, r"Cushion.length_m"),
    (EndDamper, "damping_n_s_m", -1.0, r"EndDamper.damping_n_s_m"),
    (EndDamper, "return_force_n", -1.0, r"EndDamper.return_force_n must be in \[0, 10000\], got -1"),
    (EndDamper, "return_rate_n_m", float("nan"), r"EndDamper.return_rate_n_m"),
    (Reservoir, "volume_m3", 1e-6, r"Reservoir.volume_m3"),
    (FlowSensor, "reference", "STP", r"FlowSensor.reference"),
])
def test_a_bad_value_is_refused_naming_the_field(cls, field, value, match):
    with pytest.raises(ConfigError, match=match):
        cls(**{field: value})


def test_the_traces_flow_columns_add_up_to_the_air_that_entered_chamber_a(tmp_path):
    """The DSNU stand's extend stroke, isothermal chambers (``p V = m R T`` holds exactly): the flow columns
    integrated over the rows, in kg, are the change of chamber A's air that the trace's pressure and position
    give, ``(p_A V_A(x))_end - (p_A V_A(x))_start) / (R T)``."""
    from pathlib import Path

    from pneumanip.actuators.orifice import REFERENCE_DENSITY
    from pneumanip.cli import main
    from pneumanip.scenes import get_scene

    stand = Path(__file__).parents[2] / "examples" / "dsnu-stand"
    trace = tmp_path / "t.csv"
    iso = ["--set", "drives.x.thermo.model=polytropic", "--set", "drives.x.thermo.polytropic_exponent=1"]
    assert main(["run", str(stand / "stand.toml"), "--controller", "replay", "--commands", str(stand / "commands.csv"),
                 "--duration", "3", "--trace", str(trace), "--no-progress", *iso]) == 0
    rows = [r for r in trace.read_text().splitlines() if r and not r.startswith("#")]
    head = rows[0].split(",")
    a = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    col = {h: a[:, k] for k, h in enumerate(head)}
    q = col["x_flow_a_in_lpm"] - col["x_flow_a_out_lpm"]
    mass = np.sum(q[1:] * np.diff(col["t_s"])) * REFERENCE_DENSITY["ANR"] / 60e3
    drive = get_scene(str(stand / "stand.toml")).configure({})["drives"]["x"]
    pv = col["x_p_a_pa"] * drive.chamber_volumes(col["x"])[0]
    assert mass == pytest.approx((pv[-1] - pv[0]) / (R_AIR * drive.supply_temperature_k), rel=1e-6)
    assert col["x"][-1] > 0.01 and mass > 1e-5  # it filled A and moved: not a comparison of zeros
