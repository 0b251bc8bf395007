"""The Festo DSNU-20 stand (examples/dsnu-stand): the catalogue-only scene and the one fitted on run 1 against
the figures measured on it.

Oracles: ``measured.json``, the figures ``measure.py`` derives from the stand's public records (the records
themselves are fetched, never shipped); ``validation.json``, the figures ``validate.py`` derived from them and
from the two scenes; with the records at hand (``PNEUMANIP_DSNU_DATA``), both scripts run on them again.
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


def _replay(path: Path, *extra: str) -> dict:
    """The records' valve commands replayed on stand.toml: each stroke as measure.py defines it."""
    assert main(["run", str(HERE / "stand.toml"), "--controller", "replay", "--commands", str(HERE / "commands.csv"),
                 "--trace", str(path), "--no-progress", *extra]) == 0
    return {s["stroke"]: s for s in _module("measure").strokes(_module("validate").read_trace(path))}


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The catalogue-only scene (a)."""
    return _replay(tmp_path_factory.mktemp("dsnu") / "a.csv")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """The scene fitted on run 1 (b): stand.toml with fit.json's plant (validate.fitted_plant)."""
    d = tmp_path_factory.mktemp("dsnu")
    (d / "plant.json").write_text(json.dumps(_module("validate").fitted_plant()))
    return _replay(d / "b.csv", "--params", str(d / "plant.json"))


VALIDATION = json.loads((HERE / "validation.json").read_text())
KEYS = ("t5_s", "t50_s", "t95_s", "peak_speed_m_s", "peak_flow_a_in_lpm", "peak_flow_a_out_lpm")


@pytest.mark.parametrize("key", ["a", "b"])
def test_the_scenes_give_the_figures_of_the_validation_table(key, simulated, fitted):
    """The table docs/validation.md shows is what the scenes give now."""
    got = simulated if key == "a" else fitted
    for stroke in ("extend", "retract"):
        for k in KEYS:
            assert got[stroke][k] == pytest.approx(VALIDATION["simulated"][key][stroke][k], rel=1e-3, abs=2e-3), \
                (stroke, k)


def test_the_commands_switch_the_valve_when_the_records_do():
    """commands.csv and the switch times measure.py found in all three records name the same instants."""
    rows = [r.split(",") for r in (HERE / "commands.csv").read_text().splitlines() if r and not r.startswith("#")]
    switches = {float(t): float(x) for t, x in rows[1:]}
    for run in MEASURED["runs"].values():
        assert switches[run["extend"]["switch_s"]] == 1.0
        assert switches[run["retract"]["switch_s"]] == -1.0


def test_the_fits_record_keeps_every_sample_of_the_strokes_and_every_10th_of_the_rest():
    """convert.py --rest-every 10 on the records' clock (1 kHz, 10 s, switches at 0.999 and 6.000 s): 800 + 800
    stroke samples and the 840 of every 10th outside them (1 000 in all, 80 in each stroke), counted by hand."""
    import numpy as np

    t = np.arange(10000) / 1000.0
    k = _module("convert").kept(t, [0.999, 6.0], 10)
    assert k.size == 2440
    assert set(range(999, 1799)) <= set(k.tolist()) and set(range(6000, 6800)) <= set(k.tolist())
    assert 998 not in k and 1800 not in k and 1809 in k and 5998 not in k and 6800 not in k and 9999 in k
    assert _module("convert").kept(t, [0.999, 6.0], 1).size == 10000


def test_a_strokes_start_is_read_where_a_known_motion_puts_it():
    """measure.starts on a made-up extend: at rest to 1.3 s, then x = a (t - 1.3)^2 / 2 with a = 1 m/s^2 (0.5 mm
    after 31.6 ms, 2 mm after 63.2 ms: the samples at 1.332 and 1.364 s), the flow into A up at 1.036 s; the
    switch at 1.000 s. A quadratic Savitzky-Golay filter differentiates a parabola exactly: the acceleration is a."""
    import numpy as np

    t = np.arange(3000) / 1000.0
    wp = (t >= 1.0).astype(float)
    r = {"t": t, "LeverPosition": np.where(t > 1.3, 0.5 * (t - 1.3) ** 2, 0.0), "outValveWP": wp,
         "outValveHP": 1.0 - wp, "FlowExtrusion": np.where(t >= 1.036, 10.0, 0.1), "FlowContraction": 0.0 * t}
    (s,) = _module("measure").starts(r)
    assert s["stroke"] == "extend"
    assert s["lift_0.5mm_s"] == pytest.approx(0.332, abs=1e-9) and s["lift_2mm_s"] == pytest.approx(0.364, abs=1e-9)
    assert s["flow_onset_s"] == pytest.approx(0.036, abs=1e-9)
    assert s["accel_m_s2"] == pytest.approx(1.0, rel=1e-6)


def test_the_scene_replays_both_strokes_between_the_stands_stops(simulated):
    """Extended to the top stop and back: the travel is the joint's range, 0-193.82 mm (the thesis' hard stop),
    what the records measured."""
    for stroke in ("extend", "retract"):
        assert simulated[stroke]["travel_m"] == pytest.approx(0.19382, abs=2e-4)
    for run in MEASURED["runs"].values():
        assert run["extend"]["travel_m"] == pytest.approx(0.1938, abs=1e-3)


@pytest.mark.xfail(strict=True, reason="catalogue only: measured t50 0.781 s extending and 0.283 s retracting, "
                   "simulated 1.856 s (+138 %) and 0.183 s (-35 %); unpublished: the throttles' direction moves "
                   "extend's to 0.414 s (meter-in), the free path's flow retract's to 0.263 s (20 l/min for the "
                   "GRP-160's 245) (docs/validation.md)")
def test_catalogue_only_t50_is_within_30_percent_of_the_measured_on_each_stroke(simulated):
    for stroke in ("extend", "retract"):
        measured = [run[stroke]["t50_s"] for run in MEASURED["runs"].values()]
        mean = sum(measured) / len(measured)
        assert simulated[stroke]["t50_s"] == pytest.approx(mean, rel=0.3), stroke


HELD_OUT = ("2", "3")


def _within(sim: float, meas: float, rel: float, abs_s: float = 0.0) -> bool:
    return abs(sim - meas) <= max(rel * meas, abs_s)


def _fitted_misses(fitted) -> list[str]:
    """What (b) misses of the targets on the held-out runs: t5, t50 within 5 % or 20 ms, t95 within 8 %."""
    misses = []
    for run in HELD_OUT:
        for stroke in ("extend", "retract"):
            m, s = MEASURED["runs"][run][stroke], fitted[stroke]
            for key, rel, abs_s in (("t5_s", 0.05, 0.02), ("t50_s", 0.05, 0.02), ("t95_s", 0.08, 0.0)):
                if not _within(s[key], m[key], rel, abs_s):
                    misses.append(f"run {run} {stroke} {key[:-2]}: {s[key]:.3f} s for {m[key]:.3f}")
    return misses


def test_the_fit_on_run_1_replays_runs_2_and_3_at_t50_within_5_percent(fitted):
    """The half-stroke times, the figure the stroke's speed sets, on each held-out run and stroke."""
    for run in HELD_OUT:
        for stroke in ("extend", "retract"):
            assert _within(fitted[stroke]["t50_s"], MEASURED["runs"][run][stroke]["t50_s"], 0.05, 0.02), (run, stroke)


def test_the_fit_on_run_1_replays_runs_2_and_3_within_the_targets(fitted):
    """t5 and t50 within 5 % or 20 ms, t95 within 8 %, on each held-out run and stroke."""
    misses = _fitted_misses(fitted)
    assert not misses, misses


def _records() -> Path:
    folder = os.environ.get("PNEUMANIP_DSNU_DATA")
    if not folder or not all((Path(folder) / f"data11_1_{k}.mat").is_file() for k in (1, 2, 3)):
        pytest.skip("the DSNU stand's records are not here: set PNEUMANIP_DSNU_DATA to a folder holding "
                    "data11_1_{1,2,3}.mat (examples/dsnu-stand/README.md says how to fetch them)")
    pytest.importorskip("matio", reason="reading the records needs mat-io (pip install mat-io)")
    return Path(folder)


@pytest.mark.slow
def test_the_whole_comparison_on_the_fetched_records_gives_the_validation_table(tmp_path, capsys):
    """validate.py on the records: the committed table, and (b)'s position RMS against the held-out runs."""
    folder = _records()
    out = tmp_path / "validation.json"
    assert _module("validate").main([str(folder), "--json", str(out)]) == 0
    capsys.readouterr()
    got = json.loads(out.read_text())
    for key in ("a", "b"):
        for run in ("1", "2", "3"):
            for stroke in ("extend", "retract"):
                assert got["position_rms_m"][key][run][stroke] == pytest.approx(
                    VALIDATION["position_rms_m"][key][run][stroke], rel=1e-3, abs=1e-5)
    rms = {(run, stroke): got["position_rms_m"]["b"][run][stroke] for run in HELD_OUT for stroke in ("extend", "retract")}
    assert max(rms.values()) <= 4e-3, rms  # the target: at most 4 mm of the 194 mm travel


@pytest.mark.slow
def test_the_measured_figures_are_what_measure_py_gives_on_the_fetched_records():
    folder = _records()
    rows = _module("measure").measure(folder)
    for row in rows:
        want = MEASURED["runs"][str(row["run"])][row["stroke"]]
        for key, value in want.items():
            assert row[key] == pytest.approx(value, rel=1e-4, abs=1e-3), (row["run"], row["stroke"], key)


@pytest.mark.slow
def test_an_identification_on_run_2_agrees_with_run_1s(tmp_path, capsys):
    """fit.json's command on run 2 instead of run 1: every parameter within 10 % or three standard errors (the two
    fits' errors combined) of run 1's."""
    import shlex

    folder = _records()
    run2 = tmp_path / "run2.csv"
    assert _module("convert").main([str(folder / "data11_1_2.mat"), str(run2)]) == 0
    fit1 = json.loads((HERE / "fit.json").read_text())
    argv = shlex.split(fit1["made_by"][0].removeprefix("made by: pneumanip "))
    argv[argv.index("--data") + 1] = str(run2)
    argv[argv.index("--out") + 1] = str(tmp_path / "fit2.json")
    argv[argv.index("--commands") + 1] = str(HERE / "commands.csv")
    argv[1] = str(HERE / "stand.toml")
    assert main(argv) == 0
    capsys.readouterr()
    one, two = fit1["report"]["params"], json.loads((tmp_path / "fit2.json").read_text())["report"]["params"]
    assert set(one) == set(two)
    for p in one:
        a, b = one[p], two[p]
        se = (a["std"] ** 2 + b["std"] ** 2) ** 0.5 if a["std"] is not None and b["std"] is not None else float("inf")
        assert abs(a["value"] - b["value"]) <= max(0.1 * abs(a["value"]), 3 * se), (p, a, b)
