"""The rerun recorder: a valid .rrd written as the run goes, holding what the run computed.

Oracles: the run's own trace (``RunResult``), the layer's state seen at each
``log`` call, the model's own geom and body names and the config's leaf
paths, slide-joint kinematics for body poses, MuJoCo's Euler step for
velocities, and ``rerun rrd verify`` for the file's validity.
"""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pneumanip.episode.loop import run
from pneumanip.errors import ConfigError, SimulationDiverged
from pneumanip.params.config import get_path, leaf_paths
from pneumanip.recording import (
    RerunRecorder,
    read_entity_paths,
    read_parameters,
    read_poses,
    read_properties,
    read_scalars,
    read_static,
)
from pneumanip.scenes.gantry import Gantry

DURATION_S = 0.3
SCALAR_HZ = 250.0
SPIED_STATES = ("p_a_pa", "p_b_pa", "current_ma")


def rerun_cli() -> list[str]:
    """The rerun CLI of this interpreter's environment (the binary is fast; ``-m rerun`` is the fallback)."""
    for name in ("rerun", "rerun.exe"):
        exe = Path(sys.executable).with_name(name)
        if exe.exists():
            return [str(exe)]
    return [sys.executable, "-m", "rerun"]


def verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*rerun_cli(), "rrd", "verify", str(path)], stdin=subprocess.DEVNULL,
                          timeout=60, capture_output=True, text=True)


def assert_valid(path: Path) -> None:
    out = verify(path)
    assert out.returncode == 0, out.stdout + out.stderr


class Spy:
    """Wraps a recorder; keeps what ``run()`` handed it and the layer's state at each ``log``.

    ``state[name]`` holds a copy of ``sim.layer.state(name)``, ``(nsim, ndrive)``, per call, for
    the names in :data:`SPIED_STATES`.
    """

    def __init__(self, inner, *, raise_at: int | None = None, exc: BaseException | None = None):
        self.inner, self.raise_at, self.exc = inner, raise_at, exc
        self.calls, self.t, self.pos, self.cmd = 0, [], [], []
        self.state = {name: [] for name in SPIED_STATES}

    def start(self, **kw):
        self.config, self.controllers, self.model = kw["config"], kw["controllers"], kw["sim"].model
        self.inner.start(**kw)

    def log(self, *, sim, t, position, controllers):
        self.calls += 1
        if self.calls == self.raise_at:
            raise self.exc
        self.t.append(t)
        self.pos.append(np.array(position))
        for name, seen in self.state.items():
            seen.append(np.array(sim.layer.state(name)))
        self.cmd.append(np.array(sim.layer.cmd))
        self.names = list(sim.layer.names)
        self.inner.log(sim=sim, t=t, position=position, controllers=controllers)

    def close(self):
        self.inner.close()


def index_at(t_run: np.ndarray, t_logged: np.ndarray) -> np.ndarray:
    """Indices into the run's sample times of the logged times (the logged ones are rounded to the ns)."""
    idx = np.searchsorted(t_run, t_logged - 1e-9)
    assert np.all(np.abs(t_run[idx] - t_logged) < 1e-9)
    return idx


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 0.3 s gantry run recorded to ``run.rrd``: ``(path, RunResult, Spy)``."""
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    spy = Spy(RerunRecorder(path, scalar_hz=SCALAR_HZ))
    result = run(Gantry(), duration_s=DURATION_S, recorder=spy)
    assert result.error is None
    return path, result, spy


def test_file_verifies_and_holds_a_blueprint(recorded):
    from rerun.chunk import RrdReader

    path, _, _ = recorded
    assert_valid(path)
    reader = RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == ["pneumanip"]
    assert [b.application_id for b in reader.blueprints()] == ["pneumanip"]


def test_entity_paths(recorded):
    path, _, spy = recorded
    entities = set(read_entity_paths(path))
    for axis in ("x", "y", "z", "rot", "grip"):
        for s in ("position", "target", "error", "velocity"):
            assert f"axes/{axis}/{s}" in entities
        assert {f"drives/{axis}/pressure_a", f"drives/{axis}/pressure_b"} <= entities
    # only X has a proportional valve
    assert {"drives/x/current_ma", "drives/x/dac_code"} <= entities
    assert not {e for e in entities if e.endswith(("/current_ma", "/dac_code")) and not e.startswith("drives/x/")}
    assert {"controllers/x/demand_ma", "controllers/x/mass_kg", "air/consumption_nl"} <= entities  # the default trajectory
    # every signal of every controller: one axis's under the axis, a group's under the controller's key
    for key, ctl in spy.controllers.items():
        where = ctl.axes[0] if len(ctl.axes) == 1 else key
        assert {f"controllers/{where}/{s}" for s in ctl.signals()} <= entities


def test_geometry_is_every_geom_of_the_model_under_its_body(recorded):
    import mujoco


    path, _, _ = recorded
    model = Gantry().model(Gantry().tree())  # the scene's model: the X move leaves the brick and table out
    expected = {f"world/{model.body(model.geom_bodyid[g]).name}/{model.geom(g).name}" for g in range(model.ngeom)}
    entities = set(read_entity_paths(path))
    assert expected <= entities
    moving = {f"world/{model.body(b).name}" for b in range(1, model.nbody)}
    assert moving <= entities
    assert mujoco.mjtGeom.mjGEOM_PLANE in set(model.geom_type)  # the floor is drawn too


def test_position_series_is_the_runs_own_trace(recorded):
    path, result, _ = recorded
    t, x = read_scalars(path, "axes/x/position")
    # the first control instant of every 1/scalar_hz interval, from t = 0 to the end
    np.testing.assert_allclose(t, np.arange(len(t)) / SCALAR_HZ, atol=1e-9)
    assert len(t) == round(DURATION_S * SCALAR_HZ) + 1
    idx = index_at(result.t, t)
    np.testing.assert_allclose(x, result.position[idx, 0, 0], rtol=0, atol=1e-12)
    for k, axis in enumerate(("y", "z", "rot", "grip"), start=1):
        _, q = read_scalars(path, f"axes/{axis}/position")
        np.testing.assert_allclose(q, result.position[idx, 0, k], rtol=0, atol=1e-12)


def test_target_and_error_are_the_runs_target_minus_position(recorded):
    path, result, _ = recorded
    t, x = read_scalars(path, "axes/x/position")
    _, r = read_scalars(path, "axes/x/target")
    _, e = read_scalars(path, "axes/x/error")
    assert np.all(r == result.target[0, 0])
    np.testing.assert_array_equal(e, result.target[0, 0] - x)


def test_velocity_is_the_euler_step_of_the_position(recorded):
    # MuJoCo's Euler step: q[k] = q[k-1] + dt v[k], one step per control period here
    import mujoco

    path, result, spy = recorded
    assert spy.model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    dt = result.t[1] - result.t[0]
    assert dt == pytest.approx(spy.model.opt.timestep)
    t, v = read_scalars(path, "axes/x/velocity")
    idx = index_at(result.t, t)[1:]
    fd = (result.position[idx, 0, 0] - result.position[idx - 1, 0, 0]) / dt
    np.testing.assert_allclose(v[1:], fd, rtol=1e-9, atol=1e-9)
    assert np.abs(v).max() > 0.05  # the carriage really moved


def test_pressures_currents_and_codes_are_the_layers_state(recorded):
    path, _, spy = recorded
    t_spy = np.array(spy.t)
    # each (ncall, nsim, ndrive)
    pa_seen, pb_seen, i_seen = (np.array(spy.state[name]) for name in ("p_a_pa", "p_b_pa", "current_ma"))
    cmd = np.array(spy.cmd)
    for j, d in enumerate(spy.names):
        t, pa = read_scalars(path, f"drives/{d}/pressure_a")
        _, pb = read_scalars(path, f"drives/{d}/pressure_b")
        idx = index_at(t_spy, t[1:])  # t = 0 is the initial state, before the first call
        np.testing.assert_array_equal(pa[1:], pa_seen[idx, 0, j])
        np.testing.assert_array_equal(pb[1:], pb_seen[idx, 0, j])
    j = spy.names.index("x")
    t, i_ma = read_scalars(path, "drives/x/current_ma")
    _, code = read_scalars(path, "drives/x/dac_code")
    idx = index_at(t_spy, t[1:])
    np.testing.assert_array_equal(i_ma[1:], i_seen[idx, 0, j])
    np.testing.assert_array_equal(code[1:], cmd[idx, 0, j])
    assert 0 < np.abs(i_ma).max() <= 1100 and np.all(code == np.round(code))


def test_the_panels_show_the_data_in_engineering_units(recorded):
    # display/ holds what the panels draw: the SI data times 1e3 (mm), 180/pi (deg) or 1e-5 (bar), and the band
    path, result, _ = recorded
    for axis, factor in (("x", 1e3), ("grip", 1e3), ("rot", 180 / np.pi)):
        band = next(a.band for a in Gantry.axes if a.name == axis)
        t, x = read_scalars(path, f"axes/{axis}/position")
        _, r = read_scalars(path, f"axes/{axis}/target")
        _, e = read_scalars(path, f"axes/{axis}/error")
        ts, shown = read_scalars(path, f"display/axes/{axis}/position")
        np.testing.assert_array_equal(ts, t)
        assert shown.shape == (len(t), 2)
        np.testing.assert_allclose(shown, np.column_stack([x, r]) * factor, rtol=1e-15, atol=0)
        _, shown = read_scalars(path, f"display/axes/{axis}/error")
        assert shown.shape == (len(t), 3)
        np.testing.assert_allclose(shown[:, 0], e * factor, rtol=1e-15, atol=0)
        np.testing.assert_allclose(shown[:, 1:], np.broadcast_to([band * factor, -band * factor], (len(t), 2)),
                                   rtol=1e-15)
    assert abs(read_scalars(path, "display/axes/x/error")[1][0, 0] - 125.0) < 1e-9  # the 125 mm move, in mm
    for d in ("x", "y", "grip"):
        _, pa = read_scalars(path, f"drives/{d}/pressure_a")
        _, pb = read_scalars(path, f"drives/{d}/pressure_b")
        _, shown = read_scalars(path, f"display/drives/{d}/pressure")
        np.testing.assert_allclose(shown, np.column_stack([pa, pb]) * 1e-5, rtol=1e-15, atol=0)
        assert 1.0 < shown.min() and shown.max() < 7.2  # bar absolute, between the atmosphere and the supply


def test_each_target_is_drawn_thin_on_its_wider_position(recorded):
    # a panel draws an entity's series in order, the target on top: where an axis holds at its target,
    # a pixel of the position shows either side of the target's line only if it is 2 px wider
    path, _, _ = recorded
    for axis in Gantry.axes:
        (widths,) = read_static(path, f"display/axes/{axis.name}/position", ["SeriesLines:widths"])
        position, target = widths
        assert position >= target + 2.0, (axis.name, position, target)


def test_on_off_valve_commands_are_the_layers(recorded):
    path, _, spy = recorded
    cmd = np.array(spy.cmd)
    for d in ("y", "z", "rot", "grip"):
        t, c = read_scalars(path, f"drives/{d}/command")
        idx = index_at(np.array(spy.t), t[1:])
        np.testing.assert_array_equal(c[1:], cmd[idx, 0, spy.names.index(d)])
        assert set(np.unique(c)) <= {-1.0, 0.0, 1.0}
    assert "drives/x/command" not in read_entity_paths(path)  # X's proportional valve has its DAC code


def test_air_consumption_ends_at_the_runs_total(recorded):
    path, result, _ = recorded
    t, air = read_scalars(path, "air/consumption_nl")
    assert t[-1] == pytest.approx(result.t[-1], abs=1e-9)
    assert air[-1] == pytest.approx(result.air_nl[0], rel=1e-12)
    assert np.all(np.diff(air) >= 0) and air[-1] > 0


def test_body_pose_follows_the_slide(recorded):
    # x_carriage sits at (0, 0, 1.3) and slides along world x: its pose is (x, 0, 1.3), unrotated
    path, result, _ = recorded
    t, p, q = read_poses(path, "x_carriage")
    assert len(t) == int(DURATION_S * 60) + 1
    idx = index_at(result.t, t)
    np.testing.assert_allclose(p[:, 0], result.position[idx, 0, 0], atol=1e-7)  # rerun stores float32
    np.testing.assert_allclose(p[:, 1:], np.broadcast_to([0.0, 1.3], (len(t), 2)), atol=1e-7)
    np.testing.assert_allclose(q, np.broadcast_to([0, 0, 0, 1], q.shape), atol=1e-7)


def test_properties_hold_every_parameter(recorded):
    path, _, spy = recorded
    params = read_parameters(path)
    assert set(params) == set(leaf_paths(spy.config))
    for p, value in params.items():
        want = get_path(spy.config, p)
        if isinstance(want, (bool, int, float, str)):
            assert value == want, p
        elif isinstance(want, tuple):
            assert value == list(want), p
        else:
            assert value == repr(want), p
    info = read_properties(path, "run")
    assert (info["scene"], info["controller"], info["seed"]) == ("gantry", "trajectory", 0)
    assert info["bands"] == [a.band for a in Gantry.axes]
    # two columns, not one per leaf: each property field is a column of the file's chunk index
    assert set(read_properties(path, "parameters")) == {"path", "value"}


def test_samples_are_sent_a_period_at_a_time(tmp_path):
    # bounded memory: the recorder holds at most one SEND_PERIOD_S of samples (and a frame) before sending them
    import math

    from rerun.chunk import RrdReader

    from pneumanip.recording import SEND_PERIOD_S

    path = tmp_path / "long.rrd"
    duration = 2.5 * SEND_PERIOD_S
    run(Gantry(), duration_s=duration, controller="servo", recorder=RerunRecorder(path))
    rows = [c.num_rows for c in RrdReader(path).stream() if c.entity_path == "/axes/x/position" and not c.is_static]
    assert sum(rows) == round(duration * 250) + 1  # every sample, once
    assert len(rows) >= math.ceil(duration / SEND_PERIOD_S)
    assert max(rows) <= math.ceil((SEND_PERIOD_S + 2 / 60) * 250)
    poses = [c.num_rows for c in RrdReader(path).stream() if c.entity_path == "/world/x_carriage" and not c.is_static]
    assert sum(poses) == round(duration * 60) + 1 and max(poses) <= math.ceil(SEND_PERIOD_S * 60) + 2


def test_batch_records_the_chosen_simulation(tmp_path):
    path = tmp_path / "batch.rrd"
    result = run(Gantry(), duration_s=0.1, nsim=2, seeds=np.array([3, 4]), targets={"x": np.array([0.2, 0.3])},
                 recorder=RerunRecorder(path, sim_index=1))
    assert_valid(path)
    t, x = read_scalars(path, "axes/x/position")
    idx = index_at(result.t, t)
    np.testing.assert_allclose(x, result.position[idx, 1, 0], rtol=0, atol=1e-12)
    assert not np.allclose(x[1:], result.position[idx, 0, 0][1:], rtol=0, atol=1e-9)
    _, r = read_scalars(path, "axes/x/target")
    assert np.all(r == 0.3)
    _, p, _ = read_poses(path, "x_carriage")
    np.testing.assert_allclose(p[-1, 0], result.position[-1, 1, 0], atol=1e-7)


def test_interrupted_run_leaves_a_valid_file_with_what_came_before(tmp_path):
    path = tmp_path / "interrupted.rrd"
    spy = Spy(RerunRecorder(path), raise_at=151, exc=KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        run(Gantry(), duration_s=1.0, recorder=spy)
    assert_valid(path)
    t, x = read_scalars(path, "axes/x/position")
    t_seen = np.array(spy.t)  # the 150 control instants logged before the interrupt
    assert len(t_seen) == 150
    np.testing.assert_allclose(t, np.arange(0, t_seen[-1] + 1e-9, 1 / SCALAR_HZ), atol=1e-9)
    idx = index_at(t_seen, t[1:])
    np.testing.assert_array_equal(x[1:], np.array(spy.pos)[idx, 0, 0])


def test_diverged_run_leaves_a_valid_file(tmp_path):
    path = tmp_path / "diverged.rrd"
    spy = Spy(RerunRecorder(path), raise_at=101, exc=SimulationDiverged("test divergence", time=0.101))
    result = run(Gantry(), duration_s=1.0, recorder=spy)
    assert result.error == "test divergence"
    assert_valid(path)
    t, x = read_scalars(path, "axes/x/position")
    assert t[-1] == pytest.approx(0.1, abs=1e-9)
    np.testing.assert_allclose(x, result.position[index_at(result.t, t), 0, 0], rtol=0, atol=1e-12)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_ctrl_c_in_a_real_process_leaves_a_valid_file(tmp_path):
    path = tmp_path / "ctrl_c.rrd"
    script = (
        "import sys\n"
        "from pneumanip.recording import RerunRecorder\n"
        "from pneumanip.episode.loop import run\n"
        "from pneumanip.scenes.gantry import Gantry\n"
        "said = []\n"
        "def progress(f):\n"
        "    if not said:\n"
        "        said.append(1)\n"
        "        print('running', flush=True)\n"
        "run(Gantry(), duration_s=60.0, recorder=RerunRecorder(sys.argv[1]), progress=progress)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script, str(path)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if proc.stdout.readline().strip() != "running":
            proc.kill()
            pytest.fail(f"the child did not start running: {proc.communicate(timeout=60)[1]}")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
    assert_valid(path)
    t, _ = read_scalars(path, "axes/x/position")
    assert 0.5 <= t[-1] < 60.0  # progress first reports at 1 % = 0.6 s


def test_close_is_idempotent_and_logging_after_it_is_a_no_op(tmp_path):
    path = tmp_path / "twice.rrd"
    rec = RerunRecorder(path)
    rec.close()  # before start: nothing to do
    spy = Spy(rec)
    run(Gantry(), duration_s=0.05, recorder=spy)
    rec.close()
    rec.log(sim=None, t=1.0, position=None, controllers={})
    assert_valid(path)


def test_no_display_means_no_viewer_and_the_file_is_still_written(tmp_path, monkeypatch, capfd):
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    path = tmp_path / "headless.rrd"
    run(Gantry(), duration_s=0.05, recorder=RerunRecorder(path, spawn=True))
    assert "not starting a rerun viewer; recording to" in capfd.readouterr().err
    assert_valid(path)


def test_a_viewer_that_fails_to_start_is_reported_and_the_run_goes_on(tmp_path, monkeypatch, capfd):
    import pneumanip.recording.recorder as recorder

    def no_viewer(**kw):
        raise RuntimeError("Failed to find Rerun Viewer executable in PATH.\nmore text")

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(recorder.rr, "spawn", no_viewer)
    path = tmp_path / "noviewer.rrd"
    result = run(Gantry(), duration_s=0.05, recorder=RerunRecorder(path, spawn=True))
    err = capfd.readouterr().err
    assert "could not start a rerun viewer (Failed to find Rerun Viewer executable in PATH.)" in err
    assert f"recording to {path} only" in err
    assert result.error is None
    assert_valid(path)


def test_arguments_are_checked():
    with pytest.raises(ConfigError, match="RerunRecorder needs a path, spawn=True or both"):
        RerunRecorder()
    with pytest.raises(ConfigError, match=r"display_hz must be a positive number of Hz, got 0"):
        RerunRecorder("a.rrd", display_hz=0)
    with pytest.raises(ConfigError, match=r"scalar_hz must be a positive number of Hz, got nan"):
        RerunRecorder("a.rrd", scalar_hz=float("nan"))
    with pytest.raises(ConfigError, match=r"sim_index must be an integer >= 0, got -1"):
        RerunRecorder("a.rrd", sim_index=-1)


def test_sim_index_beyond_the_batch_is_refused_before_the_run(tmp_path):
    path = tmp_path / "never.rrd"
    with pytest.raises(ConfigError, match=r"sim_index must be < nsim = 1, got 3"):
        run(Gantry(), duration_s=0.05, recorder=RerunRecorder(path, sim_index=3))
    assert not path.exists()


def test_reading_an_unknown_series_lists_the_known_ones(recorded):
    path, _, _ = recorded
    with pytest.raises(ValueError, match=r"entity 'axes/q/position' holds no scalars in .*; entities that do: "
                                         r"air/consumption_nl, axes/grip/error"):
        read_scalars(path, "axes/q/position")
    with pytest.raises(FileNotFoundError, match="no recording at"):
        read_scalars(path.with_name("missing.rrd"), "axes/x/position")


def test_the_package_does_not_import_rerun_unless_recording():
    code = (
        "import sys\n"
        "import pneumanip, pneumanip.scenes.gantry\n"
        "from pneumanip.episode.loop import run\n"
        "run(pneumanip.scenes.gantry.Gantry(), duration_s=0.01)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'rerun_bindings')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], stdin=subprocess.DEVNULL, capture_output=True, text=True,
                         timeout=120, env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
