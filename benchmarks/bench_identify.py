"""Identification speed: a 20 s excitation of the gantry's X axis, fitted from the defaults (not a test).

The data: ``pneumanip excite`` stretched to 20 s, replayed on a hidden plant (friction x1.4, valve
capacity x0.8, 60 kg, heat coefficient x2), through the sensors. Prints the wall time, the
simulations it took and each parameter against the truth.

    .venv/bin/python benchmarks/bench_identify.py
"""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).parents[1] / "tests" / "identification"))

from test_identification import HIDDEN, SCENE, record  # noqa: E402

from pneumanip.identification.excitation import excitation  # noqa: E402
from pneumanip.identification.fit import identify
from pneumanip.identification.record import read_data  # noqa: E402

if __name__ == "__main__":
    tmp = Path(tempfile.mkdtemp())
    base = excitation(SCENE, "x")
    exc = excitation(SCENE, "x", scale_s=20.0 / base.duration_s * 0.97)
    exc.write(str(tmp / "c.csv"))
    path = record(tmp, "data", controller="replay", starts={"x": exc.start}, duration_s=exc.duration_s,
                  overrides={"replay.commands": str(tmp / "c.csv")})
    t0 = time.perf_counter()
    fit = identify(SCENE, read_data(path, SCENE, "x"))
    wall = time.perf_counter() - t0
    print(f"{exc.duration_s:.1f} s excitation, {fit.n_samples} samples: identified in {wall:.1f} s "
          f"({fit.evaluations} simulations of {exc.duration_s:.1f} s)")
    for p, v, s, i in zip(fit.paths, fit.value, fit.std, fit.initial, strict=True):
        truth = HIDDEN.get(p, i)
        print(f"  {p:42s} {v:11.5g} +- {s:8.2g}  truth {truth:11.5g}  ({100 * (v / truth - 1):+.2f} %)")
    print(f"  residual RMS: position {fit.rms_position_m * 1e6:.1f} um, pressures {fit.rms_pressure_pa:.0f} Pa")
