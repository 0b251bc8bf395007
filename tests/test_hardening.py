"""Divergence, interruption, random valid inputs, and a Menagerie-style smoke test of every scene."""

import numpy as np
import pytest
from conftest import slide_model
from hypothesis import given, settings
from hypothesis import strategies as st

from pneumanip.actuators import _kernel as K
from pneumanip.actuators.air import K_AIR
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.cli import main
from pneumanip.scenes import get_scene, run, scene_names
from pneumanip.sim import Simulation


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


def _nan(sim):
    sim.layer.S[0, 0, K.PA] = np.nan


def test_divergence_stops_the_run_saying_where_and_when():
    r = run(get_scene("gantry"), duration_s=1.0, recorder=_Inject(0.25, _nan))
    assert r.error is not None
    assert "t = 0.25" in r.error and "drive 'x'" in r.error and "p_A = nan" in r.error
    # everything up to it is kept
    assert 0.24 < r.t[-1] <= 0.252 and np.all(np.isfinite(r.position))


def test_cli_exits_1_on_divergence(monkeypatch, capsys):
    import pneumanip.scenes.base as base

    real_run = base.run
    monkeypatch.setattr("pneumanip.scenes.run", lambda *a, **k: real_run(*a, **{**k, "recorder": _Inject(0.1, _nan)}))
    code = main(["run", "gantry", "--duration", "0.5", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "simulation failed" in err and "t = 0.10" in err


def test_ctrl_c_exits_130_and_says_so(monkeypatch, capsys):
    def interrupt(sim):
        raise KeyboardInterrupt

    import pneumanip.scenes.base as base

    real_run = base.run
    monkeypatch.setattr("pneumanip.scenes.run", lambda *a, **k: real_run(*a, **{**k, "recorder": _Inject(0.05, interrupt)}))
    assert main(["run", "gantry", "--duration", "0.5", "--no-progress"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_a_mujoco_warning_invalidates_the_run():
    def blow_up(sim):
        sim.qvel[0, 0] = 1e12  # MuJoCo flags BADQACC/BADQVEL

    r = run(get_scene("gantry"), duration_s=0.5, recorder=_Inject(0.1, blow_up))
    assert r.error is not None and ("MuJoCo warning" in r.error or "diverged" in r.error)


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
        m0 = sim.layer.S[0, 0, [K.MA, K.MB]].copy()
        p = []
        for c in codes:
            sim.layer.cmd[0, 0] = c
            sim.step(10)
            p.append(sim.layer.S[0, 0, [K.PA, K.PB]].copy())
        p = np.array(p)
        s = sim.layer.S[0, 0]
        assert np.all(np.isfinite(p)) and np.isfinite(sim.qpos).all()
        np.testing.assert_allclose(s[[K.MA, K.MB]], m0 + s[[K.CUM_A, K.CUM_B]], rtol=1e-9)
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
    sim = scene.build(scene.default_config(), nsim=1, seeds=np.array([0]), nthread=1)
    rng = np.random.default_rng(0)
    for _ in range(100):
        for j, d in enumerate(sim.layer.drives):
            lvl = getattr(d.valve, "levels", None)
            sim.layer.cmd[0, j] = rng.integers(0, lvl + 1) if lvl else rng.integers(-1, 2)
        sim.step(10)
    sim.check_warnings()
    assert np.all(sim.warnings() == 0)
    assert np.isfinite(sim.layer.S).all() or np.isnan(sim.layer.S[:, :, K.XPREV]).sum() == 0
