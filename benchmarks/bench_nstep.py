"""One simulation: the layer and ``mj_step`` in one compiled loop against a Python loop of them.

Python's loop costs about 1.4 us of numba argument dispatch per layer call plus the ``mj_step``
binding's own overhead. :meth:`pneumanip.sim.simulation.Simulation.step` runs one compiled loop
(``PneumaticLayer.steps_with_mujoco``: the layer's step and MuJoCo's C ``mj_step``, declared to
numba by name, a C function called through ctypes, the same one a batch runs in its threads) per
call, so Python runs once per control period. Side by side in one process
on the single-axis bench model, us per step:

* bare MuJoCo, a Python loop of ``mujoco.mj_step``;
* bare MuJoCo, a compiled loop of ``mj_step`` (ctypes): the floor of any coupling;
* the layer in a Python loop (``layer.step`` then ``mujoco.mj_step``, each step a Python call);
* the layer as ``Simulation.step`` runs it (the compiled loop);

and checks the two layer paths' trajectories are bit for bit equal.

Run: ``.venv/bin/python benchmarks/bench_nstep.py``; prints a table and JSON.
"""

import ctypes
import json
import time
from pathlib import Path

import mujoco
import numba
import numpy as np

from pneumanip import mjcf
from pneumanip.scenes.gantry import gantry_drives
from pneumanip.sim.simulation import Simulation

_LIB = ctypes.CDLL(str(next(Path(mujoco.__file__).parent.glob("libmujoco.so*"))))
_mj_step = _LIB.mj_step
_mj_step.argtypes = [ctypes.c_size_t, ctypes.c_size_t]  # (const mjModel*, mjData*), passed as addresses
_mj_step.restype = None


@numba.njit
def bare_loop(nstep, m, d):
    for _ in range(nstep):
        _mj_step(m, d)


def python_step(sim: Simulation, nstep: int) -> None:
    """A Python loop of the layer's step and the mj_step binding."""
    m, d, L = sim.model, sim.data, sim.layer
    for _ in range(nstep):
        L.step(d.time, sim.qpos, sim.qvel, sim.ctrl, sim.fdof, sim.ften)
        mujoco.mj_step(m, d)


def main():
    nstep = 20000
    model = mjcf.load("bench", "bench.xml")
    data = mujoco.MjData(model)

    def py_bare():
        t = time.perf_counter()
        for _ in range(nstep):
            mujoco.mj_step(model, data)
        return time.perf_counter() - t

    def c_bare():
        t = time.perf_counter()
        bare_loop(nstep, model._address, data._address)
        return time.perf_counter() - t

    sims = [Simulation(model, [gantry_drives()["x"]]) for _ in range(2)]

    def layered(sim, fn):
        def go():
            sim.reset()
            sim.layer.cmd[:] = 2200
            t = time.perf_counter()
            fn(sim, nstep)
            return time.perf_counter() - t
        return go

    python_layer = layered(sims[0], python_step)
    compiled_layer = layered(sims[1], lambda s, n: s.step(n))
    for f in (py_bare, c_bare, python_layer, compiled_layer):  # compile and warm up
        f()
    np.testing.assert_array_equal(sims[0].qpos, sims[1].qpos)  # bit for bit the same trajectory
    np.testing.assert_array_equal(sims[0].layer.pressures("x"), sims[1].layer.pressures("x"))
    rows = {k: [] for k in ("python_bare_us", "compiled_bare_us", "python_layer_us", "compiled_layer_us")}
    for _ in range(7):
        for k, f in zip(rows, (py_bare, c_bare, python_layer, compiled_layer), strict=True):
            rows[k].append(f() / nstep * 1e6)
    med = {k: float(np.median(v)) for k, v in rows.items()}
    out = {**med, "ratio_python_layer": med["python_layer_us"] / med["python_bare_us"],
           "ratio_compiled_layer": med["compiled_layer_us"] / med["python_bare_us"],
           "ratio_compiled_layer_to_compiled_bare": med["compiled_layer_us"] / med["compiled_bare_us"],
           "ranges_us": {k: [min(v), max(v)] for k, v in rows.items()}}
    print("single axis (bench.xml), one simulation, 1 ms; us per step, median of 7 (range)")
    for k, v in rows.items():
        print(f"  {k:20s} {med[k]:7.2f}  ({min(v):.2f}-{max(v):.2f})")
    print(f"  layer/bare: Python loop {out['ratio_python_layer']:.2f}, compiled loop {out['ratio_compiled_layer']:.2f} "
          f"(against compiled bare {out['ratio_compiled_layer_to_compiled_bare']:.2f})")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
