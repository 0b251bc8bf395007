"""Identification speed: a 20 s excitation of the gantry's X axis, fitted from the defaults (not a test).

The data: ``pneumanip excite`` stretched to 20 s (:func:`make_record`), replayed on a hidden plant (friction x1.4, valve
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
from pneumanip.identification.fit import identify  # noqa: E402
from pneumanip.identification.record import read_data  # noqa: E402


def make_record(tmp: Path, duration_s: float) -> str:
    """The excitation stretched to about ``duration_s``, replayed on the hidden plant and written as a rig logs it."""
    base, longer = excitation(SCENE, "x"), excitation(SCENE, "x", scale_s=1.5)
    slope = (longer.duration_s - base.duration_s) / 0.5  # its duration grows linearly with the stretch
    exc = excitation(SCENE, "x", scale_s=1.0 + (duration_s - base.duration_s) / slope)
    exc.write(str(tmp / "c.csv"))
    return record(tmp, "data", controller="replay", starts={"x": exc.start}, duration_s=exc.duration_s,
                  overrides={"replay.commands": str(tmp / "c.csv")})


if __name__ == "__main__":
    data = read_data(make_record(Path(tempfile.mkdtemp()), 20.0), SCENE, "x")
    t0 = time.perf_counter()
    fit = identify(SCENE, data)
    wall = time.perf_counter() - t0
    duration = float(data.t[-1])
    print(f"{duration:.1f} s excitation, {fit.n_samples} samples: identified in {wall:.1f} s "
          f"({fit.evaluations} simulations of {duration:.1f} s)")
    for p, v, s, i in zip(fit.paths, fit.value, fit.std, fit.initial, strict=True):
        truth = HIDDEN.get(p, i)
        print(f"  {p:42s} {v:11.5g} +- {s:8.2g}  truth {truth:11.5g}  ({100 * (v / truth - 1):+.2f} %)")
    print(f"  residual RMS: position {fit.rms_position_m * 1e6:.1f} um, pressures {fit.rms_pressure_pa:.0f} Pa")
