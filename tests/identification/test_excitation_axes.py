"""``pneumanip excite`` on the shipped scene files: a rod cylinder (transfer) and a vertical axis (lift).

Oracles: the excitation's own check (the nominal plant and every default fit parameter at x0.5 and
x1.5 stay inside the stroke's margins), an independent replay of the written file, MuJoCo's simulation
of the balancing command (computed from the flow law alone) holding the load, and an identification
from data made by the simulator with hidden parameters.
"""

from pathlib import Path

import numpy as np
import pytest

from pneumanip.cli import main
from pneumanip.controllers.replay import read_header
from pneumanip.episode.loop import run
from pneumanip.episode.trace import TraceWriter
from pneumanip.identification.excitation import MARGIN, balance, excitation, load_force
from pneumanip.identification.fit import identify
from pneumanip.identification.record import read_data
from pneumanip.scenes import get_scene

EXAMPLES = Path(__file__).parents[2] / "examples"
SCENES = {"transfer": str(EXAMPLES / "transfer" / "transfer.toml"), "lift": str(EXAMPLES / "lift" / "lift.toml")}
DETERMINISTIC = {"friction.run_scale_sigma": 0.0, "friction.map_amplitude": 0.0}


def _header(path):
    h = read_header(str(path))
    (start,), (p0,) = h.starts.values(), h.initial_gauge_pa.values()
    return start, h.duration_s, p0


@pytest.mark.parametrize("name", list(SCENES))
def test_excite_stays_inside_the_stroke_on_a_rod_cylinder_and_a_vertical_axis(name, tmp_path):
    scene = get_scene(SCENES[name])
    axis = scene.main_axis
    a = scene.axis(axis)
    out = tmp_path / "c.csv"
    assert main(["excite", SCENES[name], "--out", str(out)]) == 0  # the check on 17 plants passed
    start, dur, p0 = _header(out)
    r = run(scene, controller="replay", starts={axis: start}, duration_s=dur,
            overrides={"replay.commands": str(out), f"drives.{a.drive}.initial_gauge_pa": p0})
    x = r.position[:, 0, 0]
    span = a.hi - a.lo
    assert a.lo + MARGIN * span <= x.min() and x.max() <= a.hi - MARGIN * span, (x.min(), x.max())
    assert x.max() - x.min() > 0.2 * span  # it does move: the pulses are not shrunk to nothing


@pytest.mark.parametrize("name", list(SCENES))
def test_the_balancing_command_holds_the_load(name, tmp_path):
    """The flow law's balancing command, held 3 s on the nominal plant from its pressures, keeps the carriage
    within 1 mm, where the closed centre lets it run away (the rod's area, gravity)."""
    scene = get_scene(SCENES[name])
    axis = scene.main_axis
    a = scene.axis(axis)
    cfg = scene.configure()
    drive = cfg["drives"][a.drive]
    start = 0.5 * (a.lo + a.hi)
    i, p0 = balance(drive, load_force(scene, axis, start, cfg))
    xs = {}
    for label, code, p in (("balanced", int(drive.valve.code(i)), p0), ("null", int(drive.valve.code(drive.valve.null_ma)), p0)):
        path = tmp_path / f"hold-{label}.csv"
        path.write_text(f"t_s,{axis}\n0,{code}\n")
        r = run(scene, controller="replay", starts={axis: start}, duration_s=3.0,
                overrides={"replay.commands": str(path), f"drives.{a.drive}.initial_gauge_pa": p})
        xs[label] = r.position[:, 0, 0]
    assert np.abs(xs["balanced"] - start).max() < 1e-3, np.abs(xs["balanced"] - start).max()
    assert np.abs(xs["null"] - start).max() > 10e-3, np.abs(xs["null"] - start).max()


@pytest.mark.slow
def test_identification_on_the_transfer_axis_recovers_hidden_friction_and_valve_capacity(tmp_path):
    """Data from the excitation replayed on a hidden plant (breakaway and Coulomb x1.2, valve capacity
    x0.8), recorded exactly; the three fitted back from the defaults within 2 %."""
    scene = get_scene(SCENES["transfer"])
    axis, drive = scene.main_axis, scene.axis(scene.main_axis).drive
    cfg = scene.configure()
    d = cfg["drives"][drive]
    hidden = {f"drives.{drive}.friction.static_n": 1.2 * d.friction.static_n,
              f"drives.{drive}.friction.coulomb_n": 1.2 * d.friction.coulomb_n,
              f"drives.{drive}.valve.nominal_flow_lpm": 0.8 * d.valve.nominal_flow_lpm}
    det = {f"drives.{drive}.{k}": v for k, v in DETERMINISTIC.items()}
    exc = excitation(scene, axis)
    cmd = tmp_path / "c.csv"
    exc.write(str(cmd))
    data = tmp_path / "rig.csv"
    run(scene, controller="replay", starts={axis: exc.start}, duration_s=exc.duration_s,
        overrides={**hidden, **det, "replay.commands": str(cmd), f"drives.{drive}.initial_gauge_pa": exc.initial_gauge_pa},
        recorder=TraceWriter(str(data)))
    fit = identify(scene, read_data(str(data), scene, axis), list(hidden), overrides=det)
    for p, v in zip(fit.paths, fit.value, strict=True):
        assert v == pytest.approx(hidden[p], rel=0.02), (p, v, hidden[p])
