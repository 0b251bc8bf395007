"""Scenes and controllers from outside the package, found through entry points; every scene with
every controller it lists; one route for a parameter, whether set for a run or varied in a sweep."""

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from pneumanip import registry, scenes
from pneumanip.cli import main
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene, scene_names
from pneumanip.sweep import runner as sw

sys.path.insert(0, str(Path(__file__).parent))  # the example plugin package beside this file


@pytest.fixture
def plugin(monkeypatch):
    """``example_plugin`` installed as far as pneumanip can tell: its two entry points are listed."""
    eps = {
        "pneumanip.scenes": [metadata.EntryPoint("lift", "example_plugin:Lift", "pneumanip.scenes")],
        "pneumanip.controllers": [metadata.EntryPoint("my-ctrl", "example_plugin:SPEC", "pneumanip.controllers")],
    }
    real = metadata.entry_points
    monkeypatch.setattr(metadata, "entry_points",
                        lambda **kw: eps.get(kw.get("group"), []) if "group" in kw else real(**kw))
    registry.reload_plugins()
    yield
    monkeypatch.undo()
    registry.reload_plugins()


def _json_run(argv, capsys) -> dict:
    assert main(argv + ["--json", "--no-progress"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_plugin_scene_and_controller_run_through_the_cli(plugin, capsys):
    """The CLI runs the plugin's scene with its controller exactly as the Python API does (second route)."""
    assert main(["scenes"]) == 0
    listing = capsys.readouterr().out
    assert "lift" in listing and "my-ctrl" in listing
    got = _json_run(["run", "lift", "--duration", "0.5", "--set", "my-ctrl.gain_ma_per_m=3000"], capsys)
    want = run(get_scene("lift"), duration_s=0.5, overrides={"my-ctrl.gain_ma_per_m": 3000.0}).summary()
    assert got["controller"] == "my-ctrl" and got["lift"]["gain_ma_per_m"] == 3000.0
    assert got["axes"] == json.loads(json.dumps(want["axes"]))
    # the parameter reaches the controller: another gain, another move
    other = _json_run(["run", "lift", "--duration", "0.5"], capsys)
    assert other["axes"]["lift"]["final"] != got["axes"]["lift"]["final"]


def test_a_plugin_controller_drives_a_builtin_scene_and_is_validated(plugin, capsys):
    got = _json_run(["run", "gantry", "--controller", "my-ctrl", "--duration", "0.3"], capsys)
    assert got["controller"] == "my-ctrl"
    assert "my-ctrl" in get_scene("gantry").controllers and "my-ctrl" not in get_scene("tsiclon").controllers
    assert main(["run", "gantry", "--controller", "my-ctrl", "--set", "my-ctrl.gain_ma_per_m=-1"]) == 2
    assert "MyParams.gain_ma_per_m must be in (0, inf], got -1" in capsys.readouterr().err


def test_a_plugin_controller_brings_its_tuning_space(plugin):
    from pneumanip.analysis.tuning import search_space

    assert search_space(get_scene("gantry"), "my-ctrl") == {"my-ctrl.gain_ma_per_m": (100.0, 10000.0, True)}


def test_a_plugin_may_not_take_a_builtin_name(monkeypatch, capsys):
    ep = metadata.EntryPoint("servo", "pneumanip.controllers.servo:SPEC", "pneumanip.controllers")
    monkeypatch.setattr(metadata, "entry_points", lambda **kw: [ep] if kw.get("group") == "pneumanip.controllers" else [])
    registry.reload_plugins()
    err = capsys.readouterr().err
    assert "entry point 'servo'" in err and "controller 'servo' is already registered" in err
    from pneumanip.controllers.servo import SPEC

    assert registry.controllers["servo"] is SPEC  # the built-in stays
    monkeypatch.undo()
    registry.reload_plugins()


BROKEN = [  # (entry point value, what the warning says); the module files are written by the test
    ("broken_plugin_raises:Scene", "RuntimeError: boom"),
    ("no_such_module_xyz:Scene", "ModuleNotFoundError"),
    ("broken_plugin_value:VALUE", "not a Scene class or factory"),
    ("broken_plugin_exits:Scene", "SystemExit: 3"),
]


@pytest.mark.parametrize("value, why", BROKEN, ids=["raises", "missing", "not-callable", "exits"])
def test_a_broken_plugin_is_named_in_one_warning_and_the_builtins_still_run(tmp_path, value, why):
    """A third-party package that fails to load does not stop a built-in command: a subprocess as a user runs."""
    (tmp_path / "broken_plugin_raises.py").write_text("raise RuntimeError('boom')\n")
    (tmp_path / "broken_plugin_value.py").write_text("VALUE = 5\n")
    (tmp_path / "broken_plugin_exits.py").write_text("import sys\nsys.exit(3)\n")
    code = ("import sys\nfrom importlib import metadata\n"
            f"ep = metadata.EntryPoint('bad', {value!r}, 'pneumanip.scenes')\n"
            "real = metadata.entry_points\n"
            "metadata.entry_points = lambda **kw: [ep] if kw.get('group') == 'pneumanip.scenes' else real(**kw)\n"
            "from pneumanip.cli import main\n"
            "sys.exit(main(['run', 'gantry', '--duration', '10ms', '--json']))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[1]), str(tmp_path)])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout)["scene"] == "gantry"
    warnings = [line for line in out.stderr.splitlines() if "entry point 'bad'" in line]
    assert len(warnings) == 1 and why in warnings[0] and warnings[0].startswith("pneumanip: warning: "), out.stderr


def test_the_listing_in_a_process_that_looked_scenes_up_is_what_they_give():
    """Once scenes are registered in the process the listing is looked up (the kept one: tests/cli/test_startup.py)."""
    registry.reload_plugins()
    assert not registry._from_plugins
    assert scenes.scene_listing() == [scenes.listing(get_scene(n)) for n in scene_names()]


def test_the_listing_has_a_plugin_scene_and_the_builtin_scenes_its_controller_fits(plugin):
    listed = {s["name"]: s for s in scenes.scene_listing()}
    assert sorted(listed) == ["gantry", "gantry-pick", "lift", "tsiclon"]
    assert listed["lift"]["axes"] == [{"name": "lift", "unit": "m"}] and "my-ctrl" in listed["lift"]["controllers"]
    assert "my-ctrl" in listed["gantry"]["controllers"] and "my-ctrl" not in listed["tsiclon"]["controllers"]


def test_the_listing_has_a_scene_registered_in_process_before_any_lookup():
    # a fresh process: nothing registered yet, the built-in scene modules not imported
    code = ("from example_plugin import Lift\n"
            "from pneumanip import registry, scenes\n"
            "registry.register_scene(Lift)\n"
            "print(' '.join(s['name'] for s in scenes.scene_listing()))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[1]), str(Path(__file__).parent)])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True, timeout=300)
    assert out.stdout.split() == ["gantry", "gantry-pick", "lift", "tsiclon"]


# --- every scene with every controller it lists (a smoke test: no oracle) ------------------------------------

CASES = [(s, c) for s in scene_names() for c in get_scene(s).controllers]


@pytest.mark.parametrize("scene, controller", CASES, ids=[f"{s}-{c}" for s, c in CASES])
def test_smoke_every_scene_runs_every_controller_it_lists(scene, controller, tmp_path):
    sc = get_scene(scene)
    overrides = {}
    if controller == "replay":  # its one input: a commands file (the main axis at rest)
        valve = sc.tree()["drives"][sc.axis(sc.main_axis).drive].valve
        rest = int(valve.code(valve.null_ma)) if hasattr(valve, "null_ma") else 0
        (tmp_path / "c.csv").write_text(f"t_s,{sc.main_axis}\n0,{rest}\n")
        overrides = {"replay.commands": str(tmp_path / "c.csv")}
    r = run(sc, controller=controller, duration_s=0.2, overrides=overrides)
    assert r.error is None and np.all(np.isfinite(r.position))


def test_gantry_pick_with_two_phase_is_retargeted_by_the_sequence():
    """The seed's controller takes the sequencer's first waypoint through ``retarget``.

    It carries X from 0.1 m towards the brick at 0.8 m, but never into the 0.3 mm band (as on the
    125 mm move, tests/scenes/test_gantry.py), so the sequencer times out on that waypoint and says so.
    """
    from pneumanip.scenes.pick import BRICK_X

    r = run(get_scene("gantry-pick"), controller="two-phase", duration_s=5.0)
    assert r.error is None
    assert abs(r.metrics["x"][0].final - BRICK_X) < 0.05
    rep = r.reports["sequence"][0]
    assert rep["failed"] and rep["waypoints"][0]["reached_s"] is None


# --- one route: a varied value acts as the same value set for one run --------------------------------------------

ROUTES = [
    ("gantry", "two-phase", "payload_kg", 31.0),
    ("gantry", "two-phase", "drives.x.supply_gauge_pa", 5.2e5),
    ("gantry", "servo", "drives.x.supply_gauge_pa", 6.7e5),
    ("gantry", "servo", "friction_scale", 1.3),
    ("gantry", "servo", "drives.x.friction.static_n", 40.0),
    ("gantry", "servo", "drives.x.friction.coulomb_n", 15.0),
    ("gantry", "servo", "drives.x.friction.viscous_n_s_m", 90.0),
    ("gantry", "servo", "drives.x.valve.nominal_flow_lpm", 250.0),
    ("gantry", "servo", "drives.x.valve.leakage_lpm", 8.0),
    ("gantry", "two-phase", "drives.x.cylinder.dead_volume_a_m3", 2e-5),
    ("tsiclon", "lqr", "drives.arm.supply_gauge_pa", 5.5e5),
    ("tsiclon", "lqr", "friction_scale", 0.7),
]


@pytest.mark.parametrize("scene, controller, path, value", ROUTES, ids=[f"{s}-{p}" for s, _, p, _ in ROUTES])
def test_a_one_run_sweep_equals_run_with_set_bit_for_bit(scene, controller, path, value):
    """The sweep's result line, replayed with ``run --set`` and its seed, gives the same numbers exactly."""
    sc = get_scene(scene)
    runs = sw.plan(sc, 1, {path: sw.Distribution.parse(f"choice:{value!r}")}, seed=11, controller=controller)
    rec = sw.sweep(sc, runs, controller=controller, duration_s=0.6, chunk=1)[0]
    again = run(sc, controller=controller, duration_s=0.6, seed=rec["seed"], overrides={path: rec["params"][path]})
    for name, m in rec["axes"].items():
        got = again.metrics[name][0]
        assert (m["final"], m["steady_state_error"], m["overshoot"]) == (got.final, got.steady_state_error,
                                                                          got.overshoot), name
    assert rec["air_consumption_nl"] == float(again.air_nl[0])


def test_runs_varied_in_one_batch_equal_the_same_runs_set_one_at_a_time():
    """Payload, supply and friction scale differ per simulation of one batch; each equals its own run."""
    sc = get_scene("gantry")
    vary = {"payload_kg": np.array([25.0, 46.0, 58.0]), "drives.x.supply_gauge_pa": np.array([5e5, 6e5, 7e5]),
            "friction_scale": np.array([0.6, 1.0, 1.4])}
    batch = run(sc, controller="servo", duration_s=0.6, nsim=3, seeds=np.array([4, 5, 6]), vary=vary)
    for i in range(3):
        one = run(sc, controller="servo", duration_s=0.6, seed=4 + i, overrides={p: v[i] for p, v in vary.items()})
        np.testing.assert_array_equal(batch.position[:, i], one.position[:, 0])


def test_the_cli_reproduces_a_sweep_line(tmp_path, capsys):
    out = tmp_path / "runs.jsonl"
    assert main(["sweep", "gantry", "--n", "1", "--duration", "0.5", "--vary", "drives.x.supply_gauge_pa=uniform:5bar:7bar",
                 "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    rec = [json.loads(line) for line in out.read_text().splitlines() if '"index"' in line][0]
    supply = rec["params"]["drives.x.supply_gauge_pa"]
    got = _json_run(["run", "gantry", "--duration", "0.5", "--seed", str(rec["seed"]),
                     "--set", f"drives.x.supply_gauge_pa={supply!r}"], capsys)
    assert got["axes"]["x"]["final"] == rec["axes"]["x"]["final"]
