"""Divergence, interruption, random valid inputs, and a Menagerie-style smoke test of every scene."""

import numpy as np
import pytest
from conftest import slide_model
from hypothesis import given, settings
from hypothesis import strategies as st

from pneumanip.actuators.air import K_AIR
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.cli import main
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene, scene_names
from pneumanip.sim.simulation import Simulation


class _Inject:
    """A recorder that breaks the state (or raises) at a given simulation time."""

    def __init__(self, at, action):
        self.at, self.action = at, action

    def start(self, **kw):
        pass

    def log(self, sim, t, position, controllers):
        if t >= self.at:
            self.action(sim)

    def close(self):
        pass


def _interrupt_after(n, real):
    """``real``, raising KeyboardInterrupt from its (n + 1)-th call on: a Ctrl-C at a chosen moment."""
    calls = []

    def wrapped(*a, **k):
        calls.append(1)
        if len(calls) > n:
            raise KeyboardInterrupt
        return real(*a, **k)

    return wrapped


def _nan(sim):
    sim.layer.state("p_a_pa")[0, 0] = np.nan


def test_divergence_stops_the_run_saying_where_and_when():
    r = run(get_scene("gantry"), duration_s=1.0, recorder=_Inject(0.25, _nan))
    assert r.error is not None
    assert "t = 0.25" in r.error and "drive 'x'" in r.error and "p_A = nan" in r.error
    # everything up to it is kept
    assert 0.24 < r.t[-1] <= 0.252 and np.all(np.isfinite(r.position))


def test_cli_exits_1_on_divergence(monkeypatch, capsys):
    import pneumanip.episode.loop as episode

    real_run = episode.run
    monkeypatch.setattr("pneumanip.episode.loop.run", lambda *a, **k: real_run(*a, **{**k, "recorder": _Inject(0.1, _nan)}))
    code = main(["run", "gantry", "--duration", "0.5", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "simulation failed" in err and "t = 0.10" in err


def test_ctrl_c_exits_130_and_says_so(monkeypatch, capsys):
    def interrupt(sim):
        raise KeyboardInterrupt

    import pneumanip.episode.loop as episode

    real_run = episode.run
    monkeypatch.setattr("pneumanip.episode.loop.run", lambda *a, **k: real_run(*a, **{**k, "recorder": _Inject(0.05, interrupt)}))
    assert main(["run", "gantry", "--duration", "0.5", "--no-progress"]) == 130
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("nsim", [1, 2])
def test_a_mujoco_warning_invalidates_the_run(nsim):
    def blow_up(sim):
        sim.qvel[0, 0] = 1e12  # MuJoCo flags BADQACC/BADQVEL

    r = run(get_scene("gantry"), duration_s=0.5, nsim=nsim, recorder=_Inject(0.1, blow_up))
    assert r.error is not None and "MuJoCo warning mjWARN_BADQ" in r.error
    assert "t = 0.10" in r.error  # when it happened, not where MuJoCo's reset clock says
    assert np.all(np.diff(r.t) > 0) and r.t[-1] <= 0.102  # nothing after the reset is kept


# --- property tests over random valid parameters and commands ----------------------------------------------

@settings(max_examples=25, deadline=None)
@given(
    bore=st.floats(0.01, 0.08), stroke=st.floats(0.05, 1.5), dead=st.floats(1e-6, 5e-5),
    supply=st.floats(2e5, 1e6), flow=st.floats(50.0, 2000.0), mass=st.floats(1.0, 100.0),
    fs=st.floats(0.0, 50.0), seed=st.integers(0, 2**20),
)
def test_random_valid_axes_stay_physical(bore, stroke, dead, supply, flow, mass, fs, seed):
    drive = PneumaticDrive("x", "x", Cylinder(bore_m=bore, stroke_m=stroke, dead_volume_a_m3=dead,
                                               dead_volume_b_m3=dead),
                           valve=ProportionalValve(nominal_flow_lpm=flow), supply_gauge_pa=supply,
                           friction=Friction(static_n=fs, coulomb_n=0.7 * fs, viscous_n_s_m=10.0))
    model = slide_model(stroke=stroke, mass=mass, x0=stroke / 2)
    rng = np.random.default_rng(seed)
    codes = rng.integers(0, 4096, size=40)
    traces = []
    for _ in range(2):  # twice: deterministic for a given seed
        sim = Simulation(model, [drive], seeds=[seed])
        sim.step()
        L = sim.layer
        m0 = np.array([L.state("m_a_kg")[0, 0], L.state("m_b_kg")[0, 0]])
        p = []
        for c in codes:
            sim.layer.cmd[0, 0] = c
            sim.step(10)
            p.append(L.pressures("x")[0].copy())
        p = np.array(p)
        assert np.all(np.isfinite(p)) and np.isfinite(sim.qpos).all()
        # bookkeeping: nothing but the ports changes a chamber's air (the physics of the balance
        # itself is checked against closed forms in test_layer)
        np.testing.assert_allclose([L.state("m_a_kg")[0, 0], L.state("m_b_kg")[0, 0]],
                                   m0 + [L.state("inflow_a_kg")[0, 0], L.state("inflow_b_kg")[0, 0]], rtol=1e-9)
        # bounds from supply, exhaust and isentropic compression between the volume extremes
        c = drive.cylinder
        ratio = (dead + drive.tube_a.volume_m3 + c.area_a * stroke) / (dead + drive.tube_a.volume_m3)
        hi = max(drive.supply_pa, drive.initial_pressures()[0]) * ratio**K_AIR
        lo = min(drive.exhaust_pa, drive.initial_pressures()[0]) / ratio**K_AIR
        assert p.max() <= hi and p.min() >= lo
        traces.append(p)
    np.testing.assert_array_equal(traces[0], traces[1])


# --- Menagerie-style smoke test -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", scene_names())
def test_smoke_every_scene_steps_1s_under_random_valve_commands(name):
    """Random in-range commands for 1 s, every valve, no MuJoCo warning (a smoke test: no oracle)."""
    scene = get_scene(name)
    sim = scene.build([scene.tree()], seeds=np.array([0]), nthread=1)
    rng = np.random.default_rng(0)
    for _ in range(100):
        for j, d in enumerate(sim.layer.drives):
            lvl = getattr(d.valve, "levels", None)
            sim.layer.cmd[0, j] = rng.integers(0, lvl + 1) if lvl else rng.integers(-1, 2)
        sim.step(10)
    sim.check_warnings()  # raises on any warning
    assert all(np.isfinite(sim.layer.state(q)).all() for q in ("p_a_pa", "p_b_pa", "m_a_kg", "m_b_kg"))


def test_a_diverged_simulation_in_a_sweep_is_a_failed_result_and_the_sweep_goes_on(monkeypatch):
    """One planned run breaks (its state is poisoned at t = 0.1 s); the others finish as usual."""
    import pneumanip.episode.loop as episode
    from pneumanip.sweep import runner as sw

    scene = get_scene("gantry")
    vary = {p: sw.Distribution.parse(d) for p, d in get_scene("gantry").variations.items()}
    runs = sw.plan(scene, 4, vary, seed=1)
    poisoned = runs[2]["seed"]
    real_run = episode.run

    def run_with_fault(*a, **k):
        seeds = k["seeds"]

        class Fault:
            def start(self, **kw):
                pass

            def log(self, sim, t, position, controllers):
                if t >= 0.1:
                    for i in np.nonzero(np.asarray(seeds) == poisoned)[0]:
                        sim.layer.state("p_a_pa")[i, 0] = np.nan

            def close(self):
                pass

        return real_run(*a, **{**k, "recorder": Fault()})

    monkeypatch.setattr(sw, "run", run_with_fault)
    results = sw.sweep(scene, runs, duration_s=0.3, chunk=4)
    assert [r["index"] for r in results] == [0, 1, 2, 3]
    assert [r["failed"] for r in results] == [False, False, True, False]
    assert "diverged at t = 0.1" in results[2]["error"]
    clean = sw.sweep(scene, [runs[0]], duration_s=0.3, chunk=1)[0]
    assert results[0]["axes"] == clean["axes"]  # the others are untouched by the failure
    assert sw.percentiles(results)["failed"] == 1


def test_ctrl_c_in_a_sweep_keeps_the_finished_runs_and_exits_130(tmp_path, monkeypatch, capsys):

    from pneumanip.sweep import runner as sw

    monkeypatch.setattr(sw, "run_chunk", _interrupt_after(1, sw.run_chunk))
    out = tmp_path / "runs.jsonl"
    code = main(["sweep", "gantry", "--n", "4", "--chunk", "2", "--duration", "0.1", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 130 and f"finished runs kept in {out}" in err and "--resume" in err
    assert sorted(r["index"] for r in sw.read_results(str(out))[1]) == [0, 1]


def test_ctrl_c_in_tune_writes_the_best_so_far_and_exits_130(tmp_path, monkeypatch, capsys):
    import json

    import pneumanip.analysis.tuning as tuning

    monkeypatch.setattr(tuning, "run", _interrupt_after(3, tuning.run))
    out = tmp_path / "best.json"
    code = main(["tune", "gantry", "--controller", "servo", "--budget", "20", "--robust", "1", "--duration", "0.1",
                 "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 130 and "interrupted after 3 evaluations" in err and str(out) in err
    saved = json.loads(out.read_text())
    assert saved["interrupted"] and set(saved["parameters"]) >= {"servo.kp_ma_per_m"}


def test_ctrl_c_after_the_search_keeps_its_result(tmp_path, monkeypatch, capsys):
    import json

    import pneumanip.analysis.tuning as tuning

    # the 10 evaluations of --budget 10 finish; the report's runs are interrupted
    monkeypatch.setattr(tuning, "run", _interrupt_after(10, tuning.run))
    out = tmp_path / "best.json"
    code = main(["tune", "gantry", "--controller", "servo", "--budget", "10", "--robust", "1", "--duration", "0.05",
                 "--out", str(out), "--no-progress"])
    assert code == 130 and "interrupted after 10 evaluations" in capsys.readouterr().err
    assert json.loads(out.read_text())["evaluations"] == 10


def test_reseed_keeps_the_scenes_friction_scale():
    scene = get_scene("gantry")
    cfg = scene.configure({"friction_scale": 2.0})
    sim = scene.build([cfg, cfg], seeds=np.array([0, 1]), nthread=1)
    before = sim.layer.param("friction_scale")
    sim.layer.reseed(np.array([0, 1]))
    np.testing.assert_array_equal(sim.layer.param("friction_scale"), before)
    np.testing.assert_allclose(before, 2.0 * sim.layer.run_scale)


def test_ctrl_c_that_lands_in_a_finaliser_still_stops_a_run_in_a_plain_python_process():
    """A signal's handler runs between two lines of Python, inside a finaliser too, where its KeyboardInterrupt can
    only be printed. Oracles: the child's own words (it says "finished" if it went on to its end), and the same
    finaliser before the run, where Python prints its exception and goes on. The finaliser raises as the handler
    would have, at the run's first progress report."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = (
        "import sys\n"
        "from pneumanip.episode.loop import run\n"
        "from pneumanip.scenes.gantry import Gantry\n"
        "class Finaliser:\n"
        "    def __del__(self):\n"
        "        raise KeyboardInterrupt\n"
        "said = []\n"
        "def progress(f):\n"
        "    if not said:\n"
        "        said.append(1)\n"
        "        Finaliser()  # collected at once: its KeyboardInterrupt is unraisable\n"
        "if sys.argv[1] == 'before':\n"
        "    Finaliser()\n"
        "    print('went on', flush=True)\n"
        "run(Gantry(), duration_s=20.0 if sys.argv[1] == 'inside' else 0.01, progress=progress)\n"
        "print('finished', flush=True)\n"
    )
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}

    def child(where):
        return subprocess.run([sys.executable, "-c", script, where], capture_output=True, text=True, timeout=300,
                              env=env)

    before = child("before")
    assert "went on" in before.stdout and "Exception ignored in" in before.stderr, before.stderr[-2000:]
    inside = child("inside")
    assert "finished" not in inside.stdout, inside.stderr[-2000:]
    assert inside.returncode != 0 and inside.stderr.rstrip().endswith("KeyboardInterrupt")
