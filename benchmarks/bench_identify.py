"""Identification speed: a 20 s excitation of the gantry's X axis, fitted from the defaults (not a test).

The data: ``pneumanip excite`` stretched to 20 s (:func:`make_record`), replayed on a hidden plant (friction x1.4, valve
capacity x0.8, 60 kg, heat coefficient x2), through the sensors. Prints the wall time (the native code compiled
first, on a short fit, not counted), the simulations it took and the seconds of record they covered, bare
``mj_step`` for as many steps on one thread, and each parameter against the truth.

    .venv/bin/python benchmarks/bench_identify.py
"""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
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


def warm_up(tmp: Path) -> None:
    """A fit of the moved mass to a 0.3 s record: compiles the native code a fit runs."""
    v = SCENE.tree()["drives"]["x"].valve
    (tmp / "w.csv").write_text(f"t_s,x\n0,{int(v.code(200.0))}\n0.1,{int(v.code(v.null_ma))}\n")
    path = record(tmp, "w", controller="replay", starts={"x": 0.5}, duration_s=0.3,
                  overrides={"replay.commands": str(tmp / "w.csv")})
    identify(SCENE, read_data(path, SCENE, "x"), ["payload_kg"])


def bare_seconds(steps: int) -> float:
    """Bare ``mj_step`` of the gantry's model for ``steps`` steps on one thread (bench_layer.py's reference)."""
    import mujoco
    from bench_layer import as_pneumanip_steps, stage_timers_off

    model = as_pneumanip_steps(SCENE.model(SCENE.tree()))
    d = mujoco.MjData(model)
    with stage_timers_off():
        t = time.perf_counter()
        mujoco.mj_step(model, d, nstep=steps)
        return time.perf_counter() - t


if __name__ == "__main__":
    data = read_data(make_record(Path(tempfile.mkdtemp()), 20.0), SCENE, "x")
    warm_up(Path(tempfile.mkdtemp()))
    t0 = time.perf_counter()
    fit = identify(SCENE, data)
    wall = time.perf_counter() - t0
    duration = float(data.t[-1])
    whole = fit.simulated_s / duration
    bare = bare_seconds(data.t.size) * whole
    print(f"{duration:.1f} s excitation, {fit.n_samples} samples: identified in {wall:.1f} s "
          f"({fit.evaluations} simulations, {fit.simulated_s:.0f} s of record: {whole:.1f} of the whole); bare mj_step "
          f"for as many steps on one thread {bare:.1f} s ({wall / bare:.2f}x)")
    for p, v, s, i in zip(fit.paths, fit.value, fit.std, fit.initial, strict=True):
        truth = HIDDEN.get(p, i)
        print(f"  {p:42s} {v:11.5g} +- {s:8.2g}  truth {truth:11.5g}  ({100 * (v / truth - 1):+.2f} %)")
    print(f"  residual RMS: position {fit.rms_position_m * 1e6:.1f} um, pressures {fit.rms_pressure_pa:.0f} Pa")
