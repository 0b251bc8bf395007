"""Limiting cases of the layer against MuJoCo's built-in actuators, and bad parameters."""

import math

import mujoco
import numpy as np
import pytest

from pneumanip.actuators.air import P_ATM, R_AIR, RHO_ISO6358, T_ISO6358
from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import Cylinder, origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve
from pneumanip.errors import ConfigError
from pneumanip.sim.simulation import Simulation

SPRING = """
<mujoco>
  <option timestep="0.001"/>
  <worldbody>
    <body>
      <joint name="x" type="slide" axis="1 0 0" stiffness="1e5"/>
      <geom type="box" size="0.05 0.05 0.05" mass="10" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>{actuator}</actuator>
</mujoco>
"""
BORE, V_DEAD, B_LIN = 0.025, 0.01, 0.1


def first_order_drive() -> PneumaticDrive:
    """The documented configuration in which the layer is a first-order pressure lag.

    Isothermal chambers (polytropic n = 1) at the ISO reference temperature, a
    restriction that is laminar over the whole range (laminar_ratio = b), so
    ``q = G (p_s - p)`` with ``G = C rho0 / (1 - b)``, a chamber so large
    (10 l) that the piston's motion barely changes it, a valve held fully open
    (s = 1) and chamber B vented: then ``tau dp/dt = p_s - p`` with
    ``tau = V / (R T G)``, which is MuJoCo's ``cylinder`` actuator.
    """
    valve = ProportionalValve(
        nominal_flow_lpm=20000.0, critical_ratio=B_LIN, laminar_ratio=B_LIN,
        leakage_lpm=0.0, dither_amplitude_ma=0.0, hysteresis_ma=0.0,
    )
    return PneumaticDrive(
        "x", "x",
        Cylinder(bore_m=BORE, stroke_m=0.2, dead_volume_a_m3=V_DEAD, dead_volume_b_m3=V_DEAD),
        valve=valve, tube_a=Tube(enabled=False), tube_b=Tube(enabled=False),
        thermo=Thermodynamics(model="polytropic", polytropic_exponent=1.0),
        supply_temperature_k=T_ISO6358, initial_gauge_pa=(0.0, 0.0), length_at_zero_m=-0.1,
    )


@pytest.mark.parametrize("kind, rtol", [("filterexact", 2e-3), ("cylinder", 2e-2)])
def test_first_order_limit_equals_mujoco_cylinder(kind, rtol):
    drive = first_order_drive()
    area = math.pi * BORE**2 / 4
    G = drive.valve.conductance * RHO_ISO6358 / (1 - B_LIN)
    V0 = V_DEAD + area * 0.1
    tau = V0 / (R_AIR * T_ISO6358 * G)
    assert 0.05 < tau < 0.5
    if kind == "cylinder":
        act = f'<cylinder name="x" joint="x" timeconst="{tau!r}" area="{area!r}"/>'
    else:
        act = f'<general name="x" joint="x" dyntype="filterexact" dynprm="{tau!r}" gainprm="{area!r}"/>'
    ref_model = mujoco.MjModel.from_xml_string(SPRING.format(actuator=act))
    ref = mujoco.MjData(ref_model)
    ref.ctrl[0] = drive.supply_gauge_pa
    sim = Simulation(mujoco.MjModel.from_xml_string(SPRING.format(actuator='<motor name="x" joint="x"/>')),
                     [drive], keyframe=None)
    sim.layer.cmd[0, 0] = drive.valve.code(0.0)  # fully open towards A
    sim.layer.state("spool")[0, 0] = 1.0
    x_ours, x_ref = [], []
    for _ in range(1000):
        sim.step()
        mujoco.mj_step(ref_model, ref)
        x_ours.append(sim.qpos[0, 0])
        x_ref.append(ref.qpos[0])
    x_ours, x_ref = np.array(x_ours), np.array(x_ref)
    assert x_ref.max() > 1e-3  # the force did move the mass (a few mm)
    assert np.max(np.abs(x_ours - x_ref)) < rtol * np.max(np.abs(x_ref))


BAD = [
    (lambda: Cylinder(bore_m=-0.025, stroke_m=1.0), r"Cylinder.bore_m must be in \(0, 1\], got -0.025"),
    (lambda: Cylinder(bore_m=0.025, stroke_m=0.0), r"Cylinder.stroke_m must be in \(0, 20\], got 0"),
    (lambda: Cylinder(bore_m=0.025, stroke_m=math.nan), r"Cylinder.stroke_m must be finite, got nan"),
    (lambda: Cylinder(bore_m=0.025, stroke_m=1.0, dead_volume_a_m3=math.inf),
     r"Cylinder.dead_volume_a_m3 must be finite, got inf"),
    (lambda: ProportionalValve(critical_ratio=1.0), r"ProportionalValve.critical_ratio must be in \(0, 1\), got 1"),
    (lambda: ProportionalValve(critical_ratio=0.0), r"ProportionalValve.critical_ratio must be in \(0, 1\), got 0"),
    (lambda: OnOffValve(critical_ratio=-0.2), r"OnOffValve.critical_ratio must be in \(0, 1\), got -0.2"),
    (lambda: ProportionalValve(zones_ma=(300, 200, 600, 800)), r"zones_ma must be 4 increasing currents"),
    (lambda: ProportionalValve(dac_bits=0), r"dac_bits must be an integer in \[1, 24\], got 0"),
    (lambda: OnOffValve(positions=4), r"OnOffValve.positions must be one of 2, 3, got 4"),
    (lambda: Tube(inner_diameter_m=0.0), r"Tube.inner_diameter_m must be in \(0, 0.1\], got 0"),
    (lambda: Friction(static_n=10.0, coulomb_n=20.0), r"Friction.coulomb_n must be in \[0, 10\], got 20"),
    (lambda: Friction(static_n=math.nan), r"Friction.static_n must be finite, got nan"),
    (lambda: Thermodynamics(model="isobaric"), r"Thermodynamics.model must be one of 'heat-exchange', 'adiabatic', 'isothermal', 'polytropic'"),
    (lambda: PneumaticDrive("x", "x", origa_p210(), supply_gauge_pa=-2e5),
     r"PneumaticDrive\('x'\).supply_gauge_pa must be in \(0, 5e\+06\], got -200000"),
    (lambda: PneumaticDrive("x", "x", origa_p210(), exhaust_pa=0.0),
     r"PneumaticDrive\('x'\).exhaust_pa must be in \(0, 701325\), got 0"),
]


@pytest.mark.parametrize("make, message", BAD)
def test_bad_parameters_raise_naming_field_and_range(make, message):
    with pytest.raises(ConfigError, match=message):
        make()


def test_supply_below_atmosphere_is_refused():
    # a gauge supply below zero is a supply below atmosphere
    with pytest.raises(ValueError, match=r"supply_gauge_pa must be in \(0,"):
        PneumaticDrive("x", "x", origa_p210(), supply_gauge_pa=-0.5 * P_ATM)


def test_drive_bound_to_a_missing_actuator_names_the_closest():
    model = mujoco.MjModel.from_xml_string(SPRING.format(actuator='<motor name="x_axis" joint="x"/>'))
    with pytest.raises(ConfigError, match=r"actuator 'x_axs' not in the model .*did you mean 'x_axis'\?"):
        Simulation(model, [PneumaticDrive("x", "x_axs", origa_p210())], keyframe=None)


def test_drive_refuses_an_actuator_that_is_not_a_plain_motor():
    model = mujoco.MjModel.from_xml_string(SPRING.format(actuator='<position name="x" joint="x" kp="10"/>'))
    with pytest.raises(ConfigError, match=r"must be a motor"):
        Simulation(model, [PneumaticDrive("x", "x", origa_p210())], keyframe=None)


TENDON = """
<mujoco>
  <option timestep="0.001"/>
  <worldbody>
    <body name="carriage">
      <joint name="x" type="slide" axis="1 0 0" range="0 1.2" solreflimit="0.004 1"
             solimpfriction="0.99 0.999 0.001"/>
      <geom type="box" size="0.05 0.05 0.02" mass="46" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <tendon><fixed name="belt" solimpfriction="0.99 0.999 0.001"><joint joint="x" coef="1"/></fixed></tendon>
  <actuator><motor name="x" {transmission}/></actuator>
  <keyframe><key name="home" qpos="0.3"/></keyframe>
</mujoco>
"""


def test_a_drive_on_a_tendon_moves_like_the_same_drive_on_the_joint():
    """Any transmission: a fixed tendon of coefficient 1 is the joint itself, so the two runs agree.

    The joint drive reads qpos and writes the joint's frictionloss; the tendon drive reads
    MuJoCo's actuator_length (stepping the position and velocity stages) and writes the
    tendon's frictionloss. Oracle: the joint-driven run.
    """
    from pneumanip.actuators.friction import origa_p210_friction

    drive = PneumaticDrive("x", "x", origa_p210(), friction=origa_p210_friction(run_scale_sigma=0, map_amplitude=0))
    runs = []
    for transmission in ('joint="x"', 'tendon="belt"'):
        sim = Simulation(mujoco.MjModel.from_xml_string(TENDON.format(transmission=transmission)), [drive])
        assert sim.layer.joint_mode == (transmission == 'joint="x"')
        x = []
        for k in range(800):
            sim.layer.cmd[0, 0] = drive.valve.code(420.0 if k < 400 else 680.0)
            sim.step()
            x.append(sim.qpos[0, 0])
        runs.append(np.array(x))
    assert np.ptp(runs[0]) > 0.02  # it moved
    np.testing.assert_allclose(runs[1], runs[0], atol=1e-9)


def _lugre_drive(**kw):
    from pneumanip.actuators.friction import origa_p210_friction

    return PneumaticDrive("x", "x", origa_p210(), valve=ProportionalValve(leakage_lpm=0.0),
                          friction=origa_p210_friction(run_scale_sigma=0.0, map_amplitude=0.0, model="lugre"),
                          thermo=Thermodynamics(model="adiabatic"), **kw)


@pytest.mark.parametrize("v", [-0.3, -0.02, 0.005, 0.05, 0.4])
def test_lugre_steady_sliding_force_is_the_stribeck_curve(v):
    """At constant velocity LuGre's force tends to g(v) sign(v): the closed-form Stribeck envelope."""
    from conftest import slide_model

    drive = _lugre_drive()
    sim = Simulation(slide_model(x0=0.6), [drive])
    L = sim.layer
    for _ in range(int(min(3000, 0.5 / abs(v) / sim.dt))):  # the piston moved kinematically at v
        sim.qvel[0, 0] = v
        sim.qpos[0, 0] += v * sim.dt
        L.step(0.0, sim.qpos, sim.qvel, sim.ctrl, sim.fdof, sim.ften)
    friction = L.state("force_n")[0, 0] - drive.friction.viscous_n_s_m * v - sim.ctrl[0, 0]
    assert friction == pytest.approx(np.sign(v) * drive.friction.envelope(v), rel=1e-6)


def test_lugre_holds_below_breakaway_with_pre_sliding_deflection():
    """A small net force F, well below breakaway: the bristles deflect F / sigma0 and hold, no creep."""
    from conftest import slide_model

    dp = 10e3  # 5 N over the 25 mm piston, a seventh of the 34 N breakaway
    drive = _lugre_drive(initial_gauge_pa=(3e5 + dp, 3e5))
    sim = Simulation(slide_model(x0=0.6), [drive])
    x = []
    for _ in range(1500):
        sim.step()
        x.append(sim.qpos[0, 0])
    x = np.array(x) - 0.6
    sigma0 = drive.friction.lugre_stiffness_n_m
    # at rest the bristles carry the net pneumatic force (equilibrium), and the carriage stays
    assert sigma0 * sim.layer.state("lugre_z_m")[0, 0] == pytest.approx(sim.layer.state("force_n")[0, 0], rel=1e-3)
    assert abs(x[-1] - x[-500]) < 1e-8
    # its pre-sliding displacement is of the order F / sigma0 (LuGre drifts a little while it rings down)
    assert 1.0 <= x[-1] / (drive.cylinder.area_a * dp / sigma0) <= 2.0


@pytest.mark.parametrize("delay_s", [0.0, 0.001, 0.003, 0.010])
def test_on_off_valve_switches_after_exactly_its_delay(delay_s):
    """Oracle: the data-sheet switching delay; the spool starts to move delay_s after the command."""
    from conftest import slide_model

    drive = PneumaticDrive("x", "x", origa_p210(), valve=OnOffValve(switching_delay_s=delay_s),
                           tube_a=Tube(enabled=False), tube_b=Tube(enabled=False))
    sim = Simulation(slide_model(x0=0.3), [drive])
    sim.step(5)
    sim.layer.cmd[0, 0] = 1.0
    t0 = sim.time
    while sim.layer.state("spool")[0, 0] == 0.0:
        sim.step()
    # the spool first moves during the step that starts at t0 + delay
    assert sim.time - sim.dt - t0 == pytest.approx(delay_s, abs=1e-9)


def test_a_5_2_valve_starts_on_one_side_not_closed():
    from conftest import slide_model

    drive = PneumaticDrive("g", "x", origa_p210(), valve=OnOffValve(positions=2), initial_gauge_pa=(6e5, 0.0))
    sim = Simulation(slide_model(x0=0.3), [drive])
    assert sim.layer.state("spool")[0, 0] == 1.0
    sim.step(200)
    assert sim.layer.state("p_a_pa")[0, 0] > sim.layer.state("p_b_pa")[0, 0]  # supplied, not sealed


def test_each_port_sees_the_valve_after_its_own_line_delay():
    """Oracle: the transport delay L / c of each line (c = sqrt(k R T)), a fractional number of steps.

    Each chamber first moves in the step that contains the arrival, and what it sees after is the
    converged one: 16 ms after the command the pressures at 1 ms are those at 10 us within 50 Pa
    (measured 24 and 7 Pa; rounded to whole steps, the delays gave 294 and 166 Pa).
    """
    from conftest import slide_model

    from pneumanip.actuators.air import K_AIR, R_AIR, T_ROOM

    drive = PneumaticDrive("x", "x", origa_p210(), valve=ProportionalValve(leakage_lpm=0.0, dither_amplitude_ma=0.0),
                           tube_a=Tube(length_m=1.0), tube_b=Tube(length_m=4.0))

    def run(dt, record):
        sim = Simulation(slide_model(x0=0.3, mass=1e6, dt=dt), [drive])  # a heavy carriage: pressures, not motion
        sim.step(int(round(3e-3 / dt)))
        p0 = sim.layer.pressures("x")[0].copy()
        sim.layer.cmd[0, 0] = drive.valve.code(300.0)  # fully open towards A
        first = [None, None]
        for k in range(int(round(16e-3 / dt)) + 1):
            sim.step()
            moved = np.abs(sim.layer.pressures("x")[0] - p0) > 1.0
            for side in (0, 1):
                if record and first[side] is None and moved[side]:
                    first[side] = k
        return first, sim.layer.pressures("x")[0]

    c = math.sqrt(K_AIR * R_AIR * T_ROOM)
    delays = np.array([1.0 / c, 4.0 / c]) / 1e-3  # in 1 ms steps: 2.92 and 11.66
    first, p = run(1e-3, True)
    # step k integrates from k - 1 to k steps after the command: the arrival's step
    assert first == list(np.ceil(delays).astype(int)) == [3, 12]
    _, p_fine = run(1e-5, False)
    np.testing.assert_allclose(p, p_fine, atol=50.0)


def test_incompatible_or_missing_models_are_refused_clearly():
    from pneumanip import mjcf

    with pytest.raises(ConfigError, match=r"no MJCF file 'scene.xml' for robot 'gantri' \(robots: bench, gantry, tsiclon\)"):
        mjcf.load("gantri")
    ball = mujoco.MjModel.from_xml_string("""<mujoco><worldbody><body><joint name="b" type="ball"/>
        <geom size="0.1" mass="1"/></body></worldbody><actuator><motor name="m" joint="b" gear="1 0 0"/></actuator>
        </mujoco>""")
    with pytest.raises(ConfigError, match=r"drives a ball or free joint; a cylinder needs a hinge or slide joint"):
        Simulation(ball, [PneumaticDrive("x", "m", origa_p210())], keyframe=None)
    in_parent = mujoco.MjModel.from_xml_string("""<mujoco><worldbody><body><joint name="b" type="ball"/>
        <geom size="0.1" mass="1"/></body></worldbody><actuator><motor name="m" jointinparent="b" gear="1 0 0"/>
        </actuator></mujoco>""")
    with pytest.raises(ConfigError, match=r"drives a ball or free joint"):
        Simulation(in_parent, [PneumaticDrive("x", "m", origa_p210())], keyframe=None)
    limited = mujoco.MjModel.from_xml_string(SPRING.format(actuator='<motor name="x" joint="x" ctrlrange="-1 1"/>'))
    with pytest.raises(ConfigError, match=r"must not be ctrllimited"):
        Simulation(limited, [PneumaticDrive("x", "x", origa_p210())], keyframe=None)
    with pytest.raises(ConfigError, match=r"keyframe 'home' not in the model"):
        Simulation(mujoco.MjModel.from_xml_string(SPRING.format(actuator='<motor name="x" joint="x"/>')),
                   [PneumaticDrive("x", "x", origa_p210())])
