"""Step accuracy: the layer at MuJoCo's 1 ms step against the converged solution of the same axis.

Oracle: tests/oracles/reversing_move.py's solve_ivp integration of the gantry's X axis written out by hand
(chambers, valve with dither and play, lines' delays, Stribeck friction as a hybrid system), which
the simulator converges to as the step shrinks (checked here at 1e-5 s); and, for the chamber
scheme alone, solve_ivp on a fixed volume.
"""

import itertools

import numpy as np
import pytest
from oracles.reversing_move import errors, oracle, reversing_drive, simulate
from scipy.integrate import solve_ivp

from pneumanip.actuators import _kernel as kernel
from pneumanip.actuators import orifice
from pneumanip.actuators.air import K_AIR, P_ATM, R_AIR, T_ROOM

STICK_SLIP = ((0.3, 480.0), (0.5, None), (0.9, 620.0), (2.0, None))
"""A tenth open towards A, closed, a tenth towards B, closed: the carriage breaks away late, reverses
and sticks for good at about 1.44 s."""


@pytest.fixture(scope="module")
def reversing():
    drive = reversing_drive()
    return drive, oracle(drive, rtol=1e-9)  # 5e-6 mm from rtol 1e-10's


@pytest.mark.slow
def test_reversing_move_at_1_ms_is_within_50_um_and_1_kpa_of_the_converged_solution(reversing):
    """The reversing move, default valve, lines and friction: measured 0.0065 mm and 0.030 kPa at 1 ms,
    the position second order in the step (0.0015 mm
    at 0.5 ms); the pressure's last 30 Pa fall only 2.3x at half the step with the Fanno lines (4.9x
    with the lumped ones), a first-order remainder far below the 1 kPa target."""
    drive, ref = reversing
    assert np.ptp(ref[:, 1]) > 0.3  # a real move: 371 mm of travel, two reversals
    fine = simulate(1e-5, drive)
    assert errors(fine, ref)[0] < 1e-4  # the simulator converges to the oracle (measured 1.3e-6 mm)
    ex, ep = errors(simulate(1e-3, drive), ref)
    assert ex < 0.05, f"position error {ex:.4f} mm"
    assert ep < 1.0, f"pressure error {ep:.3f} kPa"
    ex2, ep2 = errors(simulate(5e-4, drive), ref)
    assert ex2 < ex / 3 and ep2 < ep / 2  # measured 0.0015 mm, 0.013 kPa at 0.5 ms
    before = errors(simulate(1e-3, drive, scheme=0), ref)
    assert before[0] > 0.3  # the oracle tells the schemes apart


@pytest.mark.slow
def test_a_stick_slip_move_at_1_ms_is_as_close_and_sticks_for_good():
    """Small openings: breakaway, a reversal, and a last stop in which the reversal correction must not
    unstick the carriage. Measured 0.007 mm and 0.011 kPa at 1 ms."""
    drive = reversing_drive()
    ref = oracle(drive, STICK_SLIP, rtol=1e-9)
    run = simulate(1e-3, drive, phases=STICK_SLIP)
    ex, ep = errors(run, ref)
    assert ex < 0.05 and ep < 1.0, f"{ex:.4f} mm, {ep:.3f} kPa"
    held = ref[:, 0] > 1.5
    assert np.ptp(ref[held, 1]) == 0.0  # the oracle is stuck there
    assert np.ptp(run[held, 1]) < 1e-7  # and so is the simulator, to MuJoCo's creep


def _fixed_volume(h, case, second=True, T_end=0.02):
    """Pressure after ``T_end`` in a 0.1 l chamber through :func:`kernel.flow_substep` at substep ``h``."""
    V, C = 1e-4, 2.75e-8
    p0, supply, exhaust, hA = case
    m = p0 * V / (R_AIR * T_ROOM)
    p = p0
    for _ in range(int(round(T_end / h))):
        p, ds, de = kernel.flow_substep(p, m, V, h, 0, 1.2, hA, T_ROOM, 7.01325e5, T_ROOM, C if supply else 0.0,
                                   P_ATM, T_ROOM, C if exhaust else 0.0, 0.23, 0.5, orifice.R_LAMINAR, second)
        m += ds + de
    return p


def _fixed_volume_ivp(case, T_end=0.02):
    V, C = 1e-4, 2.75e-8
    p0, supply, exhaust, hA = case

    def rhs(t, y):
        m, p = y
        T = p * V / (m * R_AIR)
        q1, _, Tu1 = orifice.iso_edge(7.01325e5, T_ROOM, p, T, C if supply else 0.0, 0.23, 0.5, orifice.R_LAMINAR)
        q2, _, Tu2 = orifice.iso_edge(P_ATM, T_ROOM, p, T, C if exhaust else 0.0, 0.23, 0.5, orifice.R_LAMINAR)
        dp = sum(K_AIR * R_AIR / V * q * Tu if q >= 0 else K_AIR * p * q / m for q, Tu in ((q1, Tu1), (q2, Tu2)))
        return [q1 + q2, dp + (K_AIR - 1) / V * hA * (T_ROOM - T)]

    sol = solve_ivp(rhs, (0, T_end), [p0 * V / (R_AIR * T_ROOM), p0], method="Radau", rtol=1e-11,
                    atol=[1e-16, 1e-7])
    return sol.y[1, -1]


@pytest.mark.parametrize("case", [(P_ATM, True, False, 0.0), (6e5, False, True, 0.0), (3e5, True, True, 0.0),
                                  (6e5, False, True, 0.05)],
                         ids=["charging", "blowing down", "both ports", "blowing down, heat"])
def test_the_flow_substep_is_second_order(case):
    """Halving the substep quarters the error against solve_ivp (it halved it for outflow before)."""
    ref = _fixed_volume_ivp(case)
    err = [abs(_fixed_volume(h, case) - ref) for h in (1e-3, 5e-4, 2.5e-4)]
    assert err[0] / err[1] > 3.5 and err[1] / err[2] > 3.5, err
    if case[2]:  # outflow: the first-order scheme of before is what it was
        old = [abs(_fixed_volume(h, case, second=False) - ref) for h in (1e-3, 5e-4)]
        assert old[0] / old[1] < 2.5 and old[1] > 10 * err[1]


def test_the_flow_substep_stays_physical_on_stiff_small_chambers():
    """10 cm^3 and up (a 25 mm cylinder's end with its line), substeps up to 1 ms, every mix of full and
    leaking edges, heat exchange, and hot or cold air: pressure and mass stay positive and bounded (the
    first-order scheme of before held on the same grid)."""
    C = 2.75e-8
    grid = itertools.product((1e-5, 1e-4), ((C * 1e-3, C), (C, C * 1e-3), (C, C), (C * 0.1, C), (C, 0.0), (0.0, C)),
                             (0.0, 0.05, 5.0), (0, 1), (1.01 * P_ATM, 3e5, 7e5), (200.0, 400.0), (5e-4, 1e-3))
    for V, (cs, ce), hA, thermo, p0, T0, h in grid:
        p, m = p0, p0 * V / (R_AIR * T0)
        for _ in range(100):
            p, ds, de = kernel.flow_substep(p, m, V, h, thermo, 1.2, hA, T_ROOM, 7.01325e5, T_ROOM, cs, P_ATM, T_ROOM, ce,
                                       0.23, 0.5, orifice.R_LAMINAR)
            m += ds + de
            assert 0.2 * P_ATM < p < 1.4e6 and m > 0.0, (V, cs, ce, hA, thermo, p0, T0, h, p, m)



def _blocked_port(dt: float, scheme: int = kernel.SCHEME_ALL, t_end: float = 0.3) -> np.ndarray:
    """The gantry's X drive with its valve closed from 3.5 bar (A) and 4.5 bar (B) absolute, the carriage at rest:
    its position on the 1 ms grid at step ``dt``."""
    from conftest import slide_model

    from pneumanip.scenes.gantry import gantry_drives
    from pneumanip.sim.simulation import Simulation

    drive = gantry_drives()["x"].replace(initial_gauge_pa=(3.5e5 - P_ATM, 4.5e5 - P_ATM))
    sim = Simulation(slide_model(dt=dt, x0=0.6, mass=46.0), [drive])
    sim.layer.scheme = scheme
    per = int(round(1e-3 / dt))
    x = [sim.qpos[0, 0]]
    for _ in range(int(round(t_end / 1e-3))):
        sim.step(per)
        x.append(sim.qpos[0, 0])
    return np.array(x)


@pytest.mark.slow
def test_a_run_starting_under_a_net_force_is_second_order_in_the_step():
    """A blocked-port oscillation starts with 100 kPa across the piston (49 N on the 46 kg): against the same run
    at 0.02 ms (the oracle: the converged solution), the error falls about 4x per halving of the step and is
    far below 0.01 mm at 1 ms (measured 0.00018 mm, 0.00005 at 0.5 ms, 0.00001 at 0.25 ms). Without the first
    step's half kick the start is first order: 0.052 mm at 1 ms, halving with the step."""
    ref = _blocked_port(2e-5)
    assert np.ptp(ref) > 0.01  # a real oscillation: 18 mm of travel
    err = {dt: np.max(np.abs(_blocked_port(dt) - ref)) for dt in (1e-3, 5e-4, 2.5e-4)}
    assert err[1e-3] < 1e-5
    assert err[1e-3] / err[5e-4] > 3.0 and err[5e-4] / err[2.5e-4] > 3.0
    without = np.max(np.abs(_blocked_port(1e-3, kernel.SCHEME_ALL & ~kernel.HALF_KICK) - ref))
    assert without > 20 * err[1e-3]  # what the half kick removes
