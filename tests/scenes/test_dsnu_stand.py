"""The Festo DSNU-20 stand (examples/dsnu-stand): the catalogue-only scene against the figures measured on it.

Oracles: ``measured.json``, the figures ``measure.py`` derives from the stand's public records (the records
themselves are fetched, never shipped); with the records at hand (``PNEUMANIP_DSNU_DATA``), ``measure.py``
run on them again.
"""

import importlib.util
import json
import os
from pathlib import Path

import pytest

from pneumanip.cli import main

HERE = Path(__file__).parents[2] / "examples" / "dsnu-stand"
MEASURED = json.loads((HERE / "measured.json").read_text())


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    import sys

    sys.path.insert(0, str(HERE))
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(HERE))
    return mod


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The records' valve commands replayed on the catalogue-only scene: each stroke as measure.py defines it."""
    import numpy as np

    trace = tmp_path_factory.mktemp("dsnu") / "sim.csv"
    assert main(["run", str(HERE / "stand.toml"), "--controller", "replay", "--commands", str(HERE / "commands.csv"),
                 "--trace", str(trace), "--no-progress"]) == 0
    rows = [r for r in trace.read_text().splitlines() if r and not r.startswith("#")]
    head = rows[0].split(",")
    a = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    c = a[:, head.index("x_cmd")]
    record = {"t": a[:, head.index("t_s")], "LeverPosition": a[:, head.index("x")],
              "outValveWP": (c > 0).astype(float), "outValveHP": (c < 0).astype(float),
              "FlowExtrusion": np.zeros(len(a)), "FlowContraction": np.zeros(len(a)),
              "AirPressure": np.full(len(a), np.nan)}
    return {s["stroke"]: s for s in _module("measure").strokes(record)}


def test_the_commands_switch_the_valve_when_the_records_do():
    """commands.csv and the switch times measure.py found in all three records name the same instants."""
    rows = [r.split(",") for r in (HERE / "commands.csv").read_text().splitlines() if r and not r.startswith("#")]
    switches = {float(t): float(x) for t, x in rows[1:]}
    for run in MEASURED["runs"].values():
        assert switches[run["extend"]["switch_s"]] == 1.0
        assert switches[run["retract"]["switch_s"]] == -1.0


def test_the_scene_replays_both_strokes_over_the_cylinders_stroke(simulated):
    """Extended to the top end and back: the travel is the joint's range, 0-200 mm (the stand's dampers stop it
    6 mm short, 193.8 mm measured: they are not part of the scene)."""
    for stroke in ("extend", "retract"):
        assert simulated[stroke]["travel_m"] == pytest.approx(0.200, abs=2e-3)
    for run in MEASURED["runs"].values():
        assert run["extend"]["travel_m"] == pytest.approx(0.1938, abs=1e-3)


@pytest.mark.xfail(strict=True, reason="catalogue only, the stand moves 2-3x slower than simulated: measured t50 "
                   "0.78 s extending and 0.28 s retracting, simulated 0.31 s and 0.14 s; the two one-way flow "
                   "controls (39 and 51 l/min measured), the cushioning and the dampers are not in the scene")
def test_catalogue_only_t50_is_within_30_percent_of_the_measured_on_each_stroke(simulated):
    for stroke in ("extend", "retract"):
        measured = [run[stroke]["t50_s"] for run in MEASURED["runs"].values()]
        mean = sum(measured) / len(measured)
        assert simulated[stroke]["t50_s"] == pytest.approx(mean, rel=0.3), stroke


@pytest.mark.slow
def test_the_measured_figures_are_what_measure_py_gives_on_the_fetched_records():
    folder = os.environ.get("PNEUMANIP_DSNU_DATA")
    if not folder or not all((Path(folder) / f"data11_1_{k}.mat").is_file() for k in (1, 2, 3)):
        pytest.skip("the DSNU stand's records are not here: set PNEUMANIP_DSNU_DATA to a folder holding "
                    "data11_1_{1,2,3}.mat (examples/dsnu-stand/README.md says how to fetch them)")
    pytest.importorskip("matio", reason="reading the records needs mat-io (pip install mat-io)")
    rows = _module("measure").measure(Path(folder))
    for row in rows:
        want = MEASURED["runs"][str(row["run"])][row["stroke"]]
        for key, value in want.items():
            assert row[key] == pytest.approx(value, rel=1e-4, abs=1e-3), (row["run"], row["stroke"], key)
