"""A run that cannot do what was asked says so: on stderr (``pneumanip: warning: ...``) and in the
``warnings`` list of --json; the exit status stays 0 (the run itself worked)."""

import json

import numpy as np
from conftest import cli

from pneumanip.cli import main
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene


def _warnings(capsys) -> tuple[list[str], dict]:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert all(line.startswith("pneumanip: warning: ") for line in lines), captured.err
    return [line.removeprefix("pneumanip: warning: ") for line in lines], json.loads(captured.out)


def test_a_supply_too_low_to_move_the_load_warns_that_the_axis_did_not_move():
    p = cli("run", "gantry", "--controller", "servo", "--set", "drives.x.supply_gauge_pa=0.1bar", "--json",
            "--no-progress")
    assert p.returncode == 0
    assert p.stderr.strip().splitlines() == [
        "pneumanip: warning: axis x did not move: asked to go from 100.000 mm to 225.000 mm, it stayed within 0.000 mm "
        "of its start (is the supply too low, the friction or the load too high?)"]
    assert json.loads(p.stdout)["warnings"] == [p.stderr.strip().removeprefix("pneumanip: warning: ")]


def test_an_axis_that_never_settles_warns(capsys):
    assert main(["run", "gantry", "--controller", "two-phase", "--duration", "0.5", "--json", "--no-progress"]) == 0
    said, out = _warnings(capsys)
    assert said == out["warnings"] and len(said) == 1
    assert said[0].startswith("axis x never settled: it ended ") and "outside its 0.300 mm band, after 0.5 s" in said[0]


def test_an_absurd_supply_temperature_warns_of_implausible_air(capsys):
    assert main(["run", "gantry", "--controller", "servo", "--set", "drives.x.supply_temperature_k=1e-300",
                 "--duration", "0.3", "--json"]) == 0
    said, out = _warnings(capsys)
    assert said == out["warnings"]
    air = [w for w in said if w.startswith("air drawn is implausible: ")]
    assert len(air) == 1 and "a parameter is outside its physical range" in air[0]
    assert out["air_consumption_nl"] > 1e100


def test_an_implausible_chamber_pressure_warns():
    class Vacuum:  # after 0.1 s, chamber A of X is pumped to 100 Pa at each control period
        def start(self, **kw):
            pass

        def log(self, sim, t, position, controllers):
            if t >= 0.1:
                sim.layer.state("p_a_pa")[0, 0] = 100.0

        def close(self):
            pass

    r = run(get_scene("gantry"), controller="servo", duration_s=0.3, recorder=Vacuum())
    assert any(w.startswith("drive x: a chamber pressure is implausible: it went from 0.001 to ") for w in r.warnings[0])


def test_a_run_that_does_what_was_asked_has_no_warning(capsys):
    assert main(["run", "gantry", "--controller", "servo", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and json.loads(captured.out)["warnings"] == []


def test_a_sweep_counts_its_runs_warnings(capsys):
    assert main(["sweep", "gantry", "--controller", "servo", "--n", "6", "--duration", "0.5", "--json",
                 "--vary", "drives.x.supply_gauge_pa=choice:0.1bar,6bar", "--no-progress"]) == 0
    said, out = _warnings(capsys)
    assert said == out["warnings"]
    moved = [w for w in said if w.startswith("axis x did not move in ")]
    assert len(moved) == 1 and moved[0].endswith(" of 6 runs")
    k = int(moved[0].split(" in ")[1].split()[0])
    assert 1 <= k < 6  # the 0.1 bar runs, of a choice between two supplies


def test_every_run_of_a_batch_has_its_own_warnings():
    r = run(get_scene("gantry"), controller="servo", duration_s=0.5, nsim=2,
            vary={"drives.x.supply_gauge_pa": np.array([0.1e5, 6e5])})
    assert [any("did not move" in w for w in ws) for ws in r.warnings] == [True, False]
