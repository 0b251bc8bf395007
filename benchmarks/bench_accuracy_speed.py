"""One X-axis move: the MuJoCo-coupled layer against a hand-written solve_ivp, at equal accuracy.

The reference is the tests' oracle (tests/actuators/test_layer.py: the same equations written out by hand)
integrated by Radau at rtol 1e-10. Each method then runs at the coarsest setting that stays
within one encoder count (0.02 mm) of it over the 2 s move: the layer at a 0.1 ms step, solve_ivp
at the loosest tolerance that passes. Prints both wall times and their ratio.

Run: .venv/bin/python benchmarks/bench_accuracy_speed.py
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "actuators"))

import test_layer as T  # noqa: E402
from conftest import quiet_valve, slide_model  # noqa: E402

from pneumanip.actuators.cylinders import origa_p210  # noqa: E402
from pneumanip.actuators.drive import PneumaticDrive  # noqa: E402
from pneumanip.actuators.friction import origa_p210_friction  # noqa: E402
from pneumanip.sim.simulation import Simulation  # noqa: E402


def main():
    friction = origa_p210_friction(run_scale_sigma=0.0, map_amplitude=0.0)
    drive = PneumaticDrive("x", "x", origa_p210(), valve=quiet_valve(), friction=friction)
    code = drive.valve.code(490.0)
    s_ref = float(drive.valve.opening(drive.valve.current_of_code(code)))
    ref, _ = T._oracle_move(drive, 0.2, s_ref, 2.0)
    dt = 1e-4
    sim = Simulation(slide_model(dt=dt, x0=0.2), [drive])
    sim.step(5)
    best_layer = np.inf
    for _ in range(3):
        sim.reset()
        sim.layer.cmd[0, 0] = code
        ts, xs = [], []
        t0 = time.perf_counter()
        for _ in range(20000):
            sim.step()
            ts.append(sim.time - dt)
            xs.append(sim.layer.state("x_m")[0, 0])
        best_layer = min(best_layer, time.perf_counter() - t0)
    err_layer = np.max(np.abs(np.array(xs) - ref(np.array(ts))[:, 0]))
    # solve_ivp at loosening tolerances, keep the loosest within 0.02 mm
    import scipy.integrate as si

    real = si.solve_ivp
    chosen = None
    for rtol in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        def loose(fun, span, y0, _tol=rtol, **kw):
            kw.update(rtol=_tol, atol=_tol * 1e-2)
            return real(fun, span, y0, **kw)

        T.solve_ivp = loose
        t0 = time.perf_counter()
        sol, _ = T._oracle_move(drive, 0.2, s_ref, 2.0)
        wall = time.perf_counter() - t0
        grid = np.linspace(0.0, 2.0, 2001)
        err = np.max(np.abs(sol(grid)[:, 0] - ref(grid)[:, 0]))
        if err <= 2e-5:
            chosen = (rtol, wall, err)
            break
    T.solve_ivp = real
    print(f"layer + MuJoCo at 0.1 ms: {best_layer:.3f} s, max error {err_layer * 1e3:.4f} mm")
    if chosen:
        print(f"solve_ivp (Radau, rtol {chosen[0]:g}): {chosen[1]:.3f} s, max error {chosen[2] * 1e3:.4f} mm")
        print(f"speed ratio solve_ivp / layer: {chosen[1] / best_layer:.2f} (above 1: the layer is faster)")


if __name__ == "__main__":
    main()
