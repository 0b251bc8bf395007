"""Control periods compiled: a run of one simulation makes each period's calls from C, many periods a call.

Oracle: the same run period by period from Python (``Episode.periods`` returning None), the loop that was the
only one before: every sample, metric, warning, chamber-pressure extreme and error must come out the same, bit
for bit. Failures are provoked from inside the compiled periods by a saboteur controller whose update is
compiled too.
"""

import numpy as np
import pytest

from pneumanip._native.jit import njit
from pneumanip.controllers.base import Controller, bind
from pneumanip.episode import loop, plausibility
from pneumanip.episode.loop import Episode, run
from pneumanip.scenes import get_scene
from pneumanip.scenes.gantry import Gantry
from pneumanip.sim.simulation import Simulation


def _results(r):
    return (r.t, r.position, r.air_nl, r.error, r.warnings, r.steps,
            {k: [m.as_dict("m") for m in v] for k, v in r.metrics.items()})


def _equal(a, b):
    for x, y in zip(_results(a), _results(b), strict=True):
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y


def _extremes(monkeypatch):
    """Every run's PressureExtremes from here on, in order (``lo`` and ``hi`` as the run left them)."""
    made = []

    class Kept(plausibility.PressureExtremes):
        def __init__(self, layer):
            super().__init__(layer)
            made.append(self)

    monkeypatch.setattr(loop, "PressureExtremes", Kept)
    return made


def _same_extremes(fast, slow):
    np.testing.assert_array_equal(fast.lo, slow.lo)
    np.testing.assert_array_equal(fast.hi, slow.hi)
    assert np.all(np.isfinite(fast.lo)) and np.all(np.isfinite(fast.hi))


def _warm(scene, **kw):
    """A short run first: the controllers' updates compiled in this process, so a run compiles its periods
    from its start."""
    run(scene, duration_s=0.01, **kw)
    return scene


def _spy(monkeypatch):
    calls = []
    real = Simulation.run_periods

    def spy(self, periods, every, n, row):
        calls.append(n)
        return real(self, periods, every, n, row)

    monkeypatch.setattr(Simulation, "run_periods", spy)
    return calls


@pytest.mark.parametrize("scene, controller", [("gantry", "two-phase"), ("gantry", "servo"), ("gantry", "trajectory"),
                                               ("tsiclon", "lqr"), ("tsiclon", "lqr-nonlinear")])
def test_compiled_periods_give_the_python_loops_bits(scene, controller, monkeypatch):
    fractions = []
    kw = {"controller": controller, "duration_s": 1.0, "trajectory": True}
    _warm(get_scene(scene), controller=controller)
    calls, extremes = _spy(monkeypatch), _extremes(monkeypatch)
    fast = run(get_scene(scene), progress=fractions.append, **kw)
    assert calls == [10] * 100  # up to each progress tick
    monkeypatch.setattr(Episode, "periods", lambda self, t_log, pos: None)
    slow_fractions = []
    slow = run(get_scene(scene), progress=slow_fractions.append, **kw)
    _equal(fast, slow)
    _same_extremes(*extremes)
    assert fractions == slow_fractions and len(fractions) == 100
    assert np.ptp(fast.position[:, 0, 0]) > (0.1 if scene == "gantry" else 0.4)  # it moved (m; the arm 30 deg, rad)


def test_the_encoder_only_arm_controller_steps_period_by_period(monkeypatch):
    """Its Kalman filter runs in Python, so it offers no compiled calls: the Python loop, as before."""
    calls = _spy(monkeypatch)
    r = run(get_scene("tsiclon"), controller="lqr-observer", duration_s=0.2, trajectory=False)
    assert r.error is None and calls == []


@pytest.mark.parametrize("scene, controller", [("gantry", "servo"), ("tsiclon", "lqr")])
def test_a_run_without_progress_enters_python_only_at_its_start(scene, controller, monkeypatch):
    """No progress callback, no recorder: the whole run is one C call, the chamber pressures' extremes sampled
    in C every hundredth of the run as the Python loop samples them."""
    _warm(get_scene(scene), controller=controller)
    calls, extremes = _spy(monkeypatch), _extremes(monkeypatch)
    kw = {"controller": controller, "duration_s": 2.0, "trajectory": False}
    fast = run(get_scene(scene), **kw)
    assert calls == [2000]
    monkeypatch.setattr(Episode, "periods", lambda self, t_log, pos: None)
    slow = run(get_scene(scene), **kw)
    _equal(fast, slow)
    _same_extremes(*extremes)


def test_the_command_line_without_its_progress_bar_runs_its_periods_in_one_call(monkeypatch, capsys):
    """``pneumanip run`` with ``--no-progress`` (or not on a terminal) passes no progress callback: one C call of
    the whole run, as ``run()`` makes it."""
    from pneumanip.cli import main

    _warm(get_scene("gantry"))
    calls = _spy(monkeypatch)
    assert main(["run", "gantry", "--no-progress", "--json"]) == 0
    capsys.readouterr()
    assert calls == [2000]


@pytest.mark.parametrize("controller", ["servo", "trajectory", "two-phase"])
def test_a_period_stepped_from_python_packs_no_argument_anew(controller):
    """A compiled call made from Python packs an argument again where it is another array than its last call's
    (``NativeCall``): the period by period loop (a recorder, a viewer, the gym env) hands every update the same
    arrays each period, so after the first period each call holds the arrays it held."""
    from importlib import import_module

    from pneumanip._native.objects import NativeCall
    from pneumanip.controllers import base
    from pneumanip.episode.loop import start_episode

    scene = get_scene("gantry")
    tree = scene.tree()
    starts, targets = scene.default_task()
    ep = start_episode(scene, [tree] * 2, tree, controller, starts, targets, np.arange(2))
    ep.control_period()
    modules = {"servo": "servo", "trajectory": "trajectory", "two-phase": "twophase"}
    lazies = [import_module(f"pneumanip.controllers.{modules[controller]}")._update,
              import_module("pneumanip.controllers.pointtopoint")._update, base._sample]
    natives = [n for n in (f if isinstance(f, NativeCall) else getattr(f, "_real", None) for f in lazies)
               if isinstance(n, NativeCall)]  # a lazy function, once real, is rebound to its native call
    if not natives:
        pytest.skip("the updates are not compiled ahead in this process")
    held = [list(n._held) for n in natives]
    for _ in range(3):
        ep.control_period()
    assert all(x is y for n, h in zip(natives, held, strict=True) for x, y in zip(n._held, h, strict=True))


def test_extremes_that_c_cannot_write_in_place_are_refused_in_one_line():
    scene = Gantry()
    ask = loop._resolve(scene, 0.1, None, None, "servo", 0, None, 1, None, None, None, True, {})
    ep = loop.start_episode(scene, ask.configs, ask.config, ask.controller, ask.starts, ask.targets, ask.seeds)
    ep.control_period()  # its updates compiled
    periods = ep.periods(np.zeros(101), np.zeros((101, 1, 5)))
    lo, hi, columns = np.zeros((1, 5)), np.zeros((1, 5)), plausibility.PressureExtremes.columns(ep.sim.layer)
    with pytest.raises(ValueError, match=r"^sample_extremes: hi must be a float64 array of shape \(1, 5\) "
                                         r"\(simulations, drives\), got float32\(1, 5\)$"):
        periods.sample_extremes(lo, hi.astype(np.float32), columns, every=1, count=0)
    with pytest.raises(ValueError, match=r"^sample_extremes: columns\[1\] must be .* got float64\(5,\)$"):
        periods.sample_extremes(lo, hi, (columns[0], columns[1][0]), every=1, count=0)
    with pytest.raises(ValueError, match=r"^sample_extremes: lo and hi must be writeable C-contiguous arrays"):
        periods.sample_extremes(np.zeros((1, 10))[:, ::2], hi, columns, every=1, count=0)
    with pytest.raises(ValueError, match=r"^sample_extremes: every must be an int >= 1, got 0$"):
        periods.sample_extremes(lo, hi, columns, every=0, count=0)


@pytest.mark.parametrize("nsim", [1, 3])
def test_periods_log_alike_into_a_log_of_any_layout_and_refuse_one_whose_rows_are_not_adjacent(nsim):
    """The same periods from the same start logged into a log of rows (``(rows, nsim, naxis)`` C-contiguous) and
    into one of simulations (``(nsim, rows, naxis)`` memory, as a run lays it out): the same samples, bit for bit;
    a log whose row's columns are not adjacent is refused before C writes into it."""
    scene = Gantry()

    def logged(layout):
        ask = loop._resolve(scene, 0.1, None, None, "servo", 0, None, nsim, None, None, None, True, {})
        ep = loop.start_episode(scene, ask.configs, ask.config, ask.controller, ask.starts, ask.targets, ask.seeds)
        ep.control_period()  # its updates compiled
        t = np.zeros(201)
        pos = np.zeros((201, nsim, 5)) if layout == "rows" else np.zeros((nsim, 201, 5)).transpose(1, 0, 2)
        assert ep.sim.run_periods(ep.periods(t, pos), ep.every, 200, 0) == (200, None)
        return t, np.array(pos), ep

    (t1, rows, ep), (t2, sims, _) = logged("rows"), logged("sims")
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(rows, sims)
    assert np.ptp(rows[1:, :, 0], axis=0).min() > 1e-3  # every simulation moved in X
    with pytest.raises(ValueError, match=r"^control_periods logs into writeable float64 arrays \(rows, "
                                         r"simulations, columns\) of the times' rows, each row's columns adjacent$"):
        ep.periods(np.zeros(201), np.zeros((201, nsim, 10))[:, :, ::2])


def test_a_run_whose_updates_are_not_compiled_yet_compiles_its_periods_after_the_first(monkeypatch):
    """The periods cannot be compiled before the controllers' first update (their functions are compiled by
    it): the first period from Python, the rest from C, the same bits as the Python loop's."""
    _warm(Gantry())
    real, asked = Episode.periods, []

    def not_yet(self, t_log, pos, *logs):
        asked.append(len(asked))
        return None if len(asked) == 1 else real(self, t_log, pos, *logs)

    monkeypatch.setattr(Episode, "periods", not_yet)
    calls, extremes = _spy(monkeypatch), _extremes(monkeypatch)
    fast = run(Gantry(), duration_s=1.0, trajectory=True)
    assert asked == [0, 1] and calls == [999]
    monkeypatch.setattr(Episode, "periods", lambda self, t_log, pos: None)
    slow = run(Gantry(), duration_s=1.0, trajectory=True)
    _equal(fast, slow)
    _same_extremes(*extremes)


def test_a_run_longer_than_a_block_folds_its_metrics_alike(monkeypatch):
    """2 s without the trajectory, in blocks of 1024 samples: 2000 samples, folded into the metrics as the run
    goes, one C call a block."""
    monkeypatch.setattr(loop, "BLOCK_BYTES", 0)
    _warm(Gantry())
    calls, extremes = _spy(monkeypatch), _extremes(monkeypatch)
    fast = run(Gantry(), duration_s=2.0, trajectory=False)
    assert calls == [1024, 976]  # the block folded between the calls, from Python
    monkeypatch.setattr(Episode, "periods", lambda self, t_log, pos: None)
    slow = run(Gantry(), duration_s=2.0, trajectory=False)
    _equal(fast, slow)
    _same_extremes(*extremes)


@njit(cache=True, any_layout=True)
def _sabotage(count, at, p_a, qvel, what):
    """From the ``at``-th call on, break the state: ``what`` 1 puts NaN into drive x's chamber A, 2 spins joint 0."""
    count[0] += 1
    if count[0] >= at:
        if what == 1:
            p_a[0, 0] = np.nan
        else:
            qvel[0, 0] = 1e12


class _Saboteur(Controller):
    def __init__(self, sim, at, what):
        self.sim, self.args = sim, (np.zeros(1, np.int64), at, sim.layer.state("p_a_pa"), sim.qvel, what)

    def reset(self, start, target):
        pass

    def update(self, t):
        _sabotage(*self.args)

    def native_calls(self):
        return bind(_sabotage, *self.args)


class _Sabotaged(Gantry):
    def __init__(self, at, what):
        super().__init__()
        self.at, self.what = at, what

    def build_controllers(self, name, config, sim, seeds):
        return {**super().build_controllers(name, config, sim, seeds), "saboteur": _Saboteur(sim, self.at, self.what)}


@pytest.mark.parametrize("nsim", [1, 2])
@pytest.mark.parametrize("what, says", [(1, "p_A = nan"), (2, "MuJoCo warning mjWARN_BADQ")])
def test_a_failure_inside_the_compiled_periods_stops_the_run_where_the_python_loop_does(what, says, nsim,
                                                                                         monkeypatch):
    """A chamber broken in period 251 (the layer stops at once), a joint spun (MuJoCo warns and resets; seen
    at the next warnings check, read in C): the same error, at the same time, with the same samples kept; in
    one simulation and in the first of a batch."""
    calls, extremes = _spy(monkeypatch), _extremes(monkeypatch)
    fast = run(_Sabotaged(251, what), duration_s=0.5, trajectory=True, nsim=nsim)
    assert calls  # the compiled periods ran
    monkeypatch.setattr(Episode, "periods", lambda self, t_log, pos: None)
    slow = run(_Sabotaged(251, what), duration_s=0.5, trajectory=True, nsim=nsim)
    assert fast.error is not None and says in fast.error and "t = 0.25" in fast.error
    _equal(fast, slow)
    for a in ("lo", "hi"):  # (NaN where drive x's chamber broke, on both sides)
        np.testing.assert_array_equal(getattr(extremes[0], a), getattr(extremes[1], a))
    assert np.all(np.isfinite(fast.position)) and fast.t[-1] <= 0.252


@njit(cache=True, any_layout=True)
def _boom(count, at):
    count[0] += 1
    if count[0] >= at:
        raise ValueError("boom")


class _Boom(_Saboteur):
    def __init__(self, sim, at, what):
        self.sim, self.args = sim, (np.zeros(1, np.int64), at)

    def update(self, t):
        _boom(*self.args)

    def native_calls(self):
        return bind(_boom, *self.args)


class _Exploding(_Sabotaged):
    def build_controllers(self, name, config, sim, seeds):
        return {**Gantry.build_controllers(self, name, config, sim, seeds), "boom": _Boom(sim, self.at, 0)}


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # numba prints the exception
def test_an_exception_in_a_compiled_update_is_raised_as_the_python_loop_raises_it(monkeypatch):
    calls = _spy(monkeypatch)
    with pytest.raises(RuntimeError) as fast:
        run(_Exploding(40, 0), duration_s=0.1)
    assert calls
    monkeypatch.setattr(Episode, "periods", lambda self, t_log, pos: None)
    with pytest.raises(RuntimeError) as slow:
        run(_Exploding(40, 0), duration_s=0.1)
    assert str(fast.value) == str(slow.value) and "_boom raised an exception" in str(fast.value)


def test_a_controllers_own_pressure_sensors_are_as_noisy_as_ones_given_to_it():
    """The servo fits the default PressureSensor (500 Pa of noise) where the scene gives none: the run equals
    the one with that sensor given (the oracle), so the noise is drawn."""
    from pneumanip.actuators.sensors import PressureSensor

    class Given(Gantry):
        def sensors(self, config, axis):
            return super().sensors(config, axis)[0], PressureSensor()

    class NoneGiven(Gantry):
        def sensors(self, config, axis):
            return super().sensors(config, axis)[0], None

    given, none = (run(s(), controller="servo", duration_s=0.3, trajectory=True) for s in (Given, NoneGiven))
    np.testing.assert_array_equal(given.position, none.position)
    assert PressureSensor().noise_pa > 0


@pytest.mark.parametrize("encoder_m, pressure_pa, drawn", [(0.0, 500.0, [1, 2]), (1e-6, 500.0, [0, 1, 2]),
                                                             (1e-6, None, [0]), (0.0, 0.0, [])])
def test_a_period_draws_the_noise_of_its_noisy_sensors_alone(encoder_m, pressure_pa, drawn):
    """The oracle ``gaussian`` of all three channels: a noisy sensor's channel holds its draw, bit for bit, from
    Python and from the compiled call the periods make; a noiseless one's is not drawn (its reading adds 0 x the
    channel)."""
    import ctypes
    import dataclasses

    from pneumanip.actuators.sensors import PressureSensor, gaussian

    scene = get_scene("gantry")
    ask = loop._resolve(scene, 0.1, None, None, "servo", 0, None, 2, None, None, None, True, {})
    io = loop.start_episode(scene, ask.configs, ask.config, ask.controller, ask.starts, ask.targets,
                            ask.seeds).controllers["x"].io
    io.encoder = dataclasses.replace(io.encoder, noise_m=encoder_m)
    io.pressure = None if pressure_pa is None else PressureSensor(noise_pa=pressure_pa)
    full, quiet = np.zeros((2, 3)), [c for c in range(3) if c not in drawn]
    for k in (1, 2):
        io.sample()
        gaussian(io.seeds, k, io.channel, full)
        np.testing.assert_array_equal(io.noise[:, drawn], full[:, drawn])
        assert not io.noise[:, quiet].any()
    calls = io.native_calls()
    if calls is None:
        pytest.skip("_sample is not compiled ahead in this process")
    address, row, *_ = calls[0]
    ctypes.CFUNCTYPE(None, ctypes.c_void_p)(address)(row.ctypes.data)
    gaussian(io.seeds, 3, io.channel, full)
    assert io.counter == 3
    np.testing.assert_array_equal(io.noise[:, drawn], full[:, drawn])
    assert not io.noise[:, quiet].any()


@pytest.mark.parametrize("controller, split", [("servo", True), ("trajectory", True), ("two-phase", True),
                                               ("replay", True), ("servo", False)])
def test_a_batch_steps_its_periods_compiled_to_the_python_loops_bits(controller, split, monkeypatch, tmp_path):
    """Three simulations of different payloads, each simulation's periods on its own in the batch's threads (every
    controller's update split by simulation: ``Controller.native_calls_of``), or, where a controller cannot split
    (``split`` False: the servo made to say so), all simulations' periods together, MuJoCo's batch once a period,
    from C; the oracle the same batch period by period from Python."""
    commands = tmp_path / "c.csv"
    commands.write_text("t_s,x\n0,2600\n0.1,1500\n0.25,2300\n")
    kw = {"controller": controller, "duration_s": 0.4, "nsim": 3, "trajectory": True,
          "vary": {"payload_kg": np.array([10.0, 25.0, 40.0])}, "overrides": {"replay.commands": str(commands)}}
    _warm(Gantry(), **{k: kw[k] for k in ("controller", "nsim", "vary", "overrides")})
    if not split:
        from pneumanip.controllers.servo import Servo

        monkeypatch.setattr(Servo, "native_calls_each", lambda self, nsim: None)
    per_sim = []
    real = loop.Episode.periods

    def seen(self, *args):
        periods = real(self, *args)
        per_sim.append(periods.per_sim)
        return periods

    monkeypatch.setattr(Episode, "periods", seen)
    calls, extremes = _spy(monkeypatch), _extremes(monkeypatch)
    fast = run(Gantry(), **kw)
    assert calls == [400]  # the warnings and the pressures' extremes are read in C
    assert per_sim == [split]
    monkeypatch.setattr(Episode, "periods", lambda self, t_log, pos: None)
    slow = run(Gantry(), **kw)
    _equal(fast, slow)
    _same_extremes(*extremes)
    assert np.ptp(fast.position[:, :, 0], axis=0).min() > 0.01  # every simulation moved


@pytest.mark.parametrize("controller", ["servo", "trajectory", "two-phase", "replay"])
def test_calls_bound_for_every_simulation_at_once_are_each_simulations_own(controller, tmp_path):
    """``native_calls_each`` (rows written in one go from the first simulation's) against ``native_calls_of`` of
    each simulation (each row checked and packed on its own): the same functions, rows and done words, for a
    batch of four whose payloads differ."""
    commands = tmp_path / "c.csv"
    commands.write_text("t_s,x\n0,2600\n0.1,1500\n")
    scene = Gantry()
    kw = {"controller": controller, "nsim": 4, "vary": {"payload_kg": np.array([10.0, 25.0, 40.0, 25.0])},
          "overrides": {"replay.commands": str(commands)}}
    _warm(scene, **kw)
    from pneumanip.params.config import set_paths

    cfg = set_paths(scene.tree(), kw["overrides"])
    ep = loop.start_episode(scene, scene.per_sim_configs(cfg, kw["vary"], 4), cfg, scene.check_controller(controller),
                            *scene.default_task(), np.arange(4))
    checked = 0
    for c in ep.controllers.values():
        each = c.native_calls_each(4)
        assert each is not None, type(c).__name__
        assert each[0][0][1].base is each[3][0][1].base is not None  # one table of rows, written in one go
        for i in range(4):
            own = c.native_calls_of(i)
            assert [(a, w, f) for a, _, w, _, f in each[i]] == [(a, w, f) for a, _, w, _, f in own]
            for (_, row, *_), (_, row_own, *_) in zip(each[i], own, strict=True):
                np.testing.assert_array_equal(row, row_own)
                checked += 1
    assert checked >= 4  # every simulation has its calls


def test_a_recorded_run_steps_period_by_period(monkeypatch):
    """A recorder called each period runs from Python, as before."""
    calls = _spy(monkeypatch)

    class Recorder:
        def start(self, **kw):
            pass

        def log(self, **kw):
            pass

        def close(self):
            pass

    run(Gantry(), duration_s=0.05, recorder=Recorder())
    assert calls == []


def test_bind_packs_the_row_a_call_packs():
    """A bound call's row is the one calling from Python writes (the oracle), in a row of its own."""
    from pneumanip._native.jit import compiled
    from pneumanip._native.objects import NativeCall
    from pneumanip.actuators import sensors

    out = np.zeros((2, 3))
    seeds = np.arange(2, dtype=np.uint64)
    sensors.gaussian(seeds, 7, 1, out)
    call = compiled(sensors.gaussian)
    if not isinstance(call, NativeCall):
        pytest.skip("gaussian is not compiled ahead in this process")
    address, row, word, args, function = call.bind(seeds, 7, 1, out)
    call(seeds, 7, 1, out)
    assert address == call.address and row is not call._row and word == len(row) - 1 and function is call
    np.testing.assert_array_equal(row[:-2], call._row[:-2])
    with pytest.raises(TypeError, match="argument 3 is float32"):
        call.bind(seeds, 7, 1, out.astype(np.float32))


def test_bind_packs_floats_ints_and_strided_views_as_a_call_packs_them():
    """Every word kind in a bound row (a float, an int, a strided view, a 2-d array) is the word calling from Python
    writes (the oracle), and the done word and result start at 0."""
    from pneumanip._native.jit import compiled
    from pneumanip._native.objects import NativeCall
    from pneumanip.controllers.servo import Servo

    scene = get_scene("gantry")
    cfg = scene.tree()
    ep = loop.start_episode(scene, scene.per_sim_configs(cfg, None, 1), cfg, "servo", *scene.default_task(),
                            np.arange(1))
    servo = next(c for c in ep.controllers.values() if isinstance(c, Servo))
    args = servo._args()
    assert {type(a) for a in args} >= {float, int, np.ndarray}
    servo.update(0.0)
    from pneumanip.controllers import servo as servo_module

    call = compiled(servo_module._update)
    if not isinstance(call, NativeCall):
        pytest.skip("the servo's update is not compiled ahead in this process")
    row = call.bind(*args)[1]
    call(*args)
    np.testing.assert_array_equal(row[:-2], call._row[:-2])
    assert row[-2:].tolist() == [0, 0]
    from pneumanip.actuators import sensors

    seeds, out = np.arange(2, dtype=np.uint64), np.zeros((2, 7))[:, 1::2]  # a strided view at an offset
    sensors.gaussian(seeds, 7, 1, out)
    gaussian = compiled(sensors.gaussian)
    row = gaussian.bind(seeds, 7, 1, out)[1]
    gaussian(seeds, 7, 1, out)
    np.testing.assert_array_equal(row[:-2], gaussian._row[:-2])


def test_data_address_is_ctypes_data_for_any_strides():
    """An array's address read in its object is numpy's own (``ctypes.data``, the oracle), views at offsets too;
    anything but an array is refused in one line."""
    from pneumanip._native.objects import data_address

    base = np.arange(60.0).reshape(5, 12)
    for a in (base, base[2:, 3], base[1:, ::3], base.T, base[4], np.zeros(0), np.zeros((2, 3), np.uint64)[:, 1]):
        assert data_address(a) == a.ctypes.data
    with pytest.raises(TypeError, match="data_address: a must be a numpy array, got list"):
        data_address([1.0])


@pytest.mark.parametrize("n", [0, 1, 15, 16, 2000, 7919])
def test_the_clock_after_compiled_periods_is_the_clock_step_sums(n):
    """:func:`clock_after` adds the period ``n`` times in order: the bits of a Python loop of ``+=`` (the oracle,
    as ``Simulation.step`` sums its clock), for periods whose sum rounds at every step."""
    from pneumanip.sim.simulation import clock_after

    for clock, inc in ((0.0, 0.02), (0.3, 0.001), (12.345, 1e-3 / 3), (1e3, 0.0005)):
        expected = clock
        for _ in range(n):
            expected += inc
        assert clock_after(clock, n, inc).hex() == expected.hex()


def test_a_recorder_logging_from_c_logs_what_its_log_would(monkeypatch, tmp_path):
    """identify's recorder of one drive's pressures (``native_log``): logged from C in a compiled batch, the
    same rows as its ``log`` called period by period from Python (the oracle)."""
    from pneumanip.identification.fit import _Pressures

    commands = tmp_path / "c.csv"
    commands.write_text("t_s,x\n0,2600\n0.1,1500\n")
    kw = {"controller": "replay", "duration_s": 0.2, "nsim": 2, "trajectory": True,
          "overrides": {"replay.commands": str(commands)}, "vary": {"payload_kg": np.array([10.0, 30.0])}}
    calls = _spy(monkeypatch)
    fast = _Pressures("x", np.array([[5e5, 3e5], [4e5, 4e5]]))
    run(Gantry(), recorder=fast, **kw)
    assert calls
    monkeypatch.setattr(Episode, "periods", lambda self, *logs: None)
    slow = _Pressures("x", np.array([[5e5, 3e5], [4e5, 4e5]]))
    run(Gantry(), recorder=slow, **kw)
    assert fast.p.shape == slow.p.shape == (201, 2, 2)
    np.testing.assert_array_equal(fast.p, slow.p)
    assert np.ptp(fast.p[:, 1, 0]) > 1e4  # the pressures moved
