"""The episode loop: a scene's simulations stepped under their controllers.

:func:`run` is four steps, each a function here: :func:`_resolve` fills in the scene's defaults and builds
one validated parameter tree per simulation (the scene's defaults, the overrides, then each simulation's
varied values, all through :func:`~pneumanip.params.config.set_paths`); :func:`start_episode` builds the
simulation and the controllers and places them at the start; :func:`_loop` steps them, calling the
controllers every control period (from C where nothing needs Python each period) and the recorder and
viewer where there are any; :func:`_result` turns the :class:`Samples` into each axis'
:mod:`~pneumanip.episode.metrics`, the warnings and the :class:`~pneumanip.episode.result.RunResult`.

It is over 400 lines because the four steps and the episode and samples they share sit together.
"""

import contextlib
import dataclasses
import time as _time
from collections.abc import Callable

import numpy as np

from pneumanip._interrupts import interrupts_kept
from pneumanip._native import jit as _jit
from pneumanip.actuators.air import mass_to_normal_litres
from pneumanip.controllers.base import period_calls
from pneumanip.episode.metrics import BlockMetrics, MoveMetrics
from pneumanip.episode.plausibility import PressureExtremes, run_warnings
from pneumanip.episode.recorder import LogsFromC, is_recorder
from pneumanip.episode.result import RunResult
from pneumanip.errors import ArgumentTypeError, ConfigError, OutputError, SimulationDiverged
from pneumanip.params.config import set_paths
from pneumanip.scenes.base import Scene, check_scene

MAX_DURATION_S = 3600.0


def _check_run_arguments(scene, duration_s, starts, targets, controller, seed, overrides, nsim, nthread, seeds,
                         config, vary, recorder, progress, watch, sleep=True) -> None:
    """The types (and simple ranges) of :func:`run`'s arguments, each error naming the argument."""
    from pneumanip.params import checks as v

    f = "run"
    check_scene(f, scene)
    v.arg_number(f, "duration_s", duration_s, none=True)
    nsim = v.arg_int(f, "nsim", nsim, 1)
    v.arg_int(f, "nthread", nthread, 0)
    v.arg_int(f, "seed", seed, 0, 2**63 - 1)
    v.arg_type(f, "controller", controller, str, "a controller name", none=True)
    for name, value in (("overrides", overrides), ("config", config)):
        v.arg_mapping(f, name, value)
    for name, value in (("starts", starts), ("targets", targets), ("vary", vary)):
        v.arg_mapping(f, name, value)
        for k, x in (value or {}).items():
            a = np.asarray(x) if not isinstance(x, str) else None
            if a is None or a.dtype.kind not in "iuf" or a.ndim > 1:
                raise ArgumentTypeError(f"run(): {name}[{k!r}] must be a number or a 1-d array of numbers, got "
                                        f"{type(x).__name__}")
            if a.ndim == 1 and a.shape[0] != nsim:
                raise ConfigError(f"run(): {name}[{k!r}] has {a.shape[0]} values for nsim = {nsim}")
    if seeds is not None:
        a = np.asarray(seeds)
        if a.dtype.kind not in "iu" or a.shape != (nsim,):
            raise ArgumentTypeError(f"run(): seeds must be {nsim} integers (one per simulation), got "
                                    f"{type(seeds).__name__} of shape {a.shape} and dtype {a.dtype}")
        if a.size and (a.min() < 0):
            raise ConfigError(f"run(): seeds must be >= 0, got {int(a.min())}")
    if recorder is not None and not is_recorder(recorder):
        raise ArgumentTypeError(f"run(): recorder must have start(), log() and close() methods (a "
                                f"pneumanip.episode.recorder.Recorder), got {type(recorder).__name__}")
    v.arg_callable(f, "progress", progress)
    v.arg_callable(f, "watch", watch)
    if not isinstance(sleep, bool) and not (isinstance(sleep, (list, tuple, set, frozenset))
                                            and all(isinstance(n, str) for n in sleep)):
        raise ArgumentTypeError(f"run(): sleep must be True, False or a list of drive names, got "
                                f"{type(sleep).__name__} {sleep!r}")


def check_duration(duration_s: float) -> float:
    """``duration_s`` if it is a positive number of seconds up to an hour, else ConfigError."""
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ConfigError(f"duration must be a positive number of seconds, got {duration_s!r}")
    if duration_s > MAX_DURATION_S:
        raise ConfigError(f"duration must be at most {MAX_DURATION_S:g} s, got {duration_s:g}")
    return float(duration_s)


@dataclasses.dataclass
class Episode:
    """A scene's simulations built, placed at their starts and under their reset controllers, ready to step.

    Attributes:
      sim: the Simulation.
      controllers: by label, in the order they are called every control period (a later one's valve
        command replaces an earlier one's for the same drive).
      qidx: ``(naxis,)`` each scene axis' address in ``qpos``.
      start, target: ``(nsim, naxis)``, SI.
      every: MuJoCo steps per control period.
    """

    sim: object
    controllers: dict
    qidx: np.ndarray
    start: np.ndarray
    target: np.ndarray
    every: int

    def control_period(self) -> None:
        """One control period: every controller at the period's start time, then ``every`` MuJoCo steps
        (with the layer) under the commands they wrote. Raises SimulationDiverged as ``sim.step`` does."""
        t = self.sim.time
        for ctl in self.controllers.values():
            ctl.update(t)
        self.sim.step(self.every)

    def periods(self, t_log: np.ndarray, pos: np.ndarray, extra=(), xlog=None):
        """The control periods compiled (:meth:`Simulation.periods`), logging into ``t_log`` and ``pos`` (and
        ``extra`` into ``xlog``); None where a controller's update is more than compiled calls (its
        ``native_calls``)."""
        calls = period_calls(list(self.controllers.values()), self.sim.nsim)
        return None if calls is None else self.sim.periods(calls, self.qidx, t_log, pos, extra, xlog)


def start_episode(scene: Scene, configs: list[dict], config: dict, controller: str, starts: dict, targets: dict,
                  seeds: np.ndarray, *, nthread: int = 0, sleep: bool | list[str] = True) -> Episode:
    """The :class:`Episode` of validated trees ``configs`` (one per simulation) and controller ``controller``.

    Args:
      scene: the scene.
      configs: one validated tree per simulation (:meth:`Scene.per_sim_configs`).
      config: the batch's tree the controllers are built from.
      controller: a checked controller name (:meth:`Scene.check_controller`).
      starts, targets: every axis by name, SI; a value or an ``(nsim,)`` array each, checked.
      seeds: ``(nsim,)`` per-simulation seeds.
      nthread: batch threads (0: all cores).
      sleep: which drives may sleep: True (all), False or drive names
        (:attr:`~pneumanip.actuators.layer.PneumaticLayer.sleep`), and with them, where the model sleeps,
        their trees in MuJoCo (:class:`~pneumanip.sim.simulation.Simulation`'s ``sleep``).
    """
    nsim = len(configs)
    sim = scene.build(configs, seeds=seeds, nthread=nthread, sleep=sleep)
    scene.check_stroke(sim.model, configs, starts, targets)
    ctrls = scene.build_controllers(controller, config, sim, seeds)
    axes = scene.axes
    qidx = np.array([sim.qpos_index(a.joint) for a in axes])
    start = np.stack([np.broadcast_to(np.asarray(starts[a.name], float), (nsim,)) for a in axes], axis=1)
    target = np.stack([np.broadcast_to(np.asarray(targets[a.name], float), (nsim,)) for a in axes], axis=1)
    qpos = np.array(sim.qpos)
    qpos[:, qidx] = start
    sim.reset(qpos)
    names = [a.name for a in axes]
    for ctl in sorted(ctrls.values(), key=lambda c: not c.axes):  # sequencers (no axes of their own) last
        cols = [names.index(a) for a in ctl.axes]
        if not cols:  # a sequencer: it retargets the axis controllers
            ctl.reset(start, target)
        elif len(cols) == 1:
            ctl.reset(start[:, cols[0]], target[:, cols[0]])
        else:
            ctl.reset(start[:, cols], target[:, cols])
    every = max(1, int(round(scene.control_period_s / sim.dt)))
    return Episode(sim, ctrls, qidx, start, target, every)


def run(
    scene: Scene,
    *,
    duration_s: float | None = None,
    starts: dict | None = None,
    targets: dict | None = None,
    controller: str | None = None,
    seed: int = 0,
    overrides: dict | None = None,
    nsim: int = 1,
    nthread: int = 0,
    seeds: np.ndarray | None = None,
    config: dict | None = None,
    vary: dict[str, np.ndarray] | None = None,
    recorder=None,
    progress: Callable[[float], None] | None = None,
    trajectory: bool | None = None,
    bands: dict[str, float] | None = None,
    watch: Callable[[object, float], bool] | None = None,
    sleep: bool | list[str] = True,
) -> RunResult:
    """Run ``scene``: every axis from its start towards its target, metrics per axis.

    Args:
      scene: the scene.
      duration_s: simulated time, s (default: the scene's).
      starts, targets: by axis name, SI; a value or an ``(nsim,)`` array each.
        Axes not named keep the scene's default task.
      controller: one of ``scene.controllers`` (default: the scene's).
      seed: seeds the run; simulation i of a batch uses ``seeds[i]`` (default ``seed + i``).
      overrides: dotted path -> value, applied to the scene's config.
      nsim: number of simulations stepped together.
      nthread: batch threads (0: all cores).
      seeds: ``(nsim,)`` per-simulation seeds.
      config: a ready config (overrides then apply on top of it).
      vary: per-simulation values, path -> ``(nsim,)``: simulation i runs with the tree
        ``--set path=vary[path][i]`` would give (:meth:`Scene.per_sim_configs`).
      recorder: a :class:`~pneumanip.episode.recorder.Recorder` (``pneumanip.recording.RerunRecorder``); a
        :class:`~pneumanip.episode.recorder.LogsFromC` logs from C once the periods are compiled.
        An ``OSError`` from its ``log`` or ``close`` (a full disk) does not end the run: the recorder
        is closed and dropped and ``output_error`` says why; one from ``start`` is raised.
      progress: called with the fraction done, now and then.
      trajectory: keep every sample in ``t`` and ``position``. False: keep none (the metrics are
        computed as the run goes, in blocks of :data:`BLOCK` samples or :data:`BLOCK_BYTES`: memory does not
        grow with the duration). None: keep them if they take at most :data:`MAX_TRAJECTORY_BYTES`, else refuse.
      bands: settling bands by axis name for the metrics (default: each axis' own).
      watch: called as ``watch(sim, t)`` with the :class:`~pneumanip.sim.simulation.Simulation` at its initial state
        and after every control period (a live viewer, :mod:`pneumanip.episode.live`); it only reads. A false
        return stops the run there: the result holds what ran and ``stopped_early`` is set.
      sleep: idle drives sleep: a drive whose valve cannot move under its command, with its piston still,
        integrates its chambers over many steps at once
        (:attr:`~pneumanip.actuators.layer.PneumaticLayer.sleep`), and where the scene's model has MuJoCo's
        island sleeping on, a kinematic tree whose drives all sleep sleeps in MuJoCo too
        (:meth:`~pneumanip.actuators.layer.PneumaticLayer.let_trees_sleep`). Its axis stays within one encoder
        count of the run with ``sleep=False``, which steps every drive and every tree at every step; a list of
        drive names lets only those sleep.

    Returns:
      The :class:`RunResult`; on divergence its ``error`` says where and when and
      the arrays hold everything up to it.
    """
    _check_run_arguments(scene, duration_s, starts, targets, controller, seed, overrides, nsim, nthread, seeds,
                         config, vary, recorder, progress, watch, sleep)
    ask = _resolve(scene, duration_s, starts, targets, controller, seed, overrides, nsim, seeds, config, vary,
                   trajectory, bands)
    with interrupts_kept():  # Ctrl-C stops the run wherever it lands (a finaliser, a compile's callback)
        ep = start_episode(scene, ask.configs, ask.config, ask.controller, ask.starts, ask.targets, ask.seeds,
                           nthread=nthread, sleep=sleep)
        samples = Samples(scene, ep, ask)
        if recorder is not None:
            recorder.start(scene=scene, sim=ep.sim, config=ask.config, controller=ask.controller, seed=seed,
                           axes=scene.axes, target=ep.target, controllers=ep.controllers)
        outcome = _loop(ep, samples, recorder, progress, watch)
    return _result(scene, ask, ep, samples, outcome)


@dataclasses.dataclass(frozen=True)
class _Asked:
    """What :func:`run` was asked, resolved: the scene's defaults filled in, every tree validated."""

    duration_s: float
    controller: str
    seed: int
    config: dict
    """The batch's tree, which the controllers are built from."""
    configs: list
    """One validated tree per simulation."""
    starts: dict
    targets: dict
    seeds: np.ndarray
    trajectory: bool | None
    bands: dict


def _resolve(scene, duration_s, starts, targets, controller, seed, overrides, nsim, seeds, config, vary, trajectory,
             bands) -> _Asked:
    """:func:`run`'s arguments with the scene's defaults, checked against the scene before anything is built."""
    if trajectory is not None and not isinstance(trajectory, bool):
        raise ArgumentTypeError(f"run(): trajectory must be True, False or None, got {type(trajectory).__name__}")
    for name, b in (bands or {}).items():
        scene.axis(name)
        if not (isinstance(b, (int, float, np.floating)) and np.isfinite(b) and b > 0):
            raise ConfigError(f"run(): bands[{name!r}] must be a positive number, got {b!r}")
    duration_s = check_duration(scene.duration_s if duration_s is None else float(duration_s))
    controller = scene.check_controller(controller)
    reach = {"replay.until_s": duration_s} if controller == "replay" else {}  # its file read no further than the run
    cfg = set_paths(config if config is not None else scene.tree(), {**reach, **(overrides or {})})
    configs = scene.per_sim_configs(cfg, vary, nsim)
    s0, r0 = scene.default_task()
    starts = {**s0, **(starts or {})}
    targets = {**r0, **(targets or {})}
    scene.check_positions(starts, "start")
    scene.check_positions(targets, "target")
    if seeds is None:
        seeds = seed + np.arange(nsim)
    return _Asked(duration_s, controller, seed, cfg, configs, starts, targets, np.asarray(seeds, dtype=np.int64),
                  trajectory, dict(bands or {}))


class Samples:
    """A run's samples at the control instants: all of them, or (``trajectory=False``) a block at a time,
    folded into the metrics as it fills (:class:`~pneumanip.episode.metrics.BlockMetrics`).

    Attributes:
      t: ``(rows,)`` sample times, s; ``pos``: ``(rows, nsim, naxis)`` axis positions; ``row``: the last
        sample written. Row 0 holds the start (or, after a fold, the block's first sample).
      keep: every sample is kept.
      ncontrol: control periods the run has.
    """

    def __init__(self, scene: Scene, ep: Episode, ask: _Asked):
        sim, axes, nsim = ep.sim, scene.axes, ep.sim.nsim
        self.ncontrol = ncontrol = int(round(ask.duration_s / (sim.dt * ep.every)))
        if ncontrol < 1:
            raise ConfigError(f"duration must be at least one control period ({sim.dt * ep.every:g} s), got "
                              f"{ask.duration_s:g} s")
        nbytes = (ncontrol + 1) * (nsim * len(axes) + 1) * 8
        if ask.trajectory is None and nbytes > MAX_TRAJECTORY_BYTES:
            raise ConfigError(f"run(): keeping the trajectory ({ncontrol + 1:,} samples x {nsim} simulations x "
                              f"{len(axes)} axes) would take {nbytes / 2**30:.1f} GiB; pass trajectory=False (the "
                              "metrics are computed as the run goes), or fewer simulations or a shorter duration")
        self.keep = ask.trajectory is not False
        block = max(BLOCK, BLOCK_BYTES // ((nsim * len(axes) + 1) * 8))
        self.rows = ncontrol + 1 if self.keep else min(ncontrol, block) + 1
        self.t = np.zeros(self.rows)
        # (rows, nsim, naxis) over memory of (nsim, rows, naxis): each simulation's samples together, as a batch
        # writes them (a simulation after another)
        self.pos = np.zeros((nsim, self.rows, len(axes))).transpose(1, 0, 2)
        self.pos[0] = sim.qpos[:, ep.qidx]
        band = np.array([ask.bands.get(a.name, a.band) for a in axes], dtype=float)
        self.metrics = BlockMetrics(self.pos[0], ep.target, ep.start, band, self.t[0])
        self.row = 0

    @property
    def room(self) -> int:
        """Samples the block takes before it is folded."""
        return self.rows - 1 - self.row

    def make_room(self) -> None:
        """A full block folded into the metrics, its last sample kept as the next block's first."""
        if self.row == self.rows - 1:
            self.metrics.fold(self.t, self.pos)
            self.t[0], self.pos[0], self.row = self.t[self.row], self.pos[self.row], 0

    def take(self, sim, qidx) -> None:
        """The state after a control period run from Python (a full block is folded first)."""
        self.make_room()
        self.row += 1
        self.t[self.row] = sim.time
        self.pos[self.row] = sim.qpos[:, qidx]

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """The samples written, folded into the metrics: ``(t, pos)``."""
        t, pos = self.t[: self.row + 1], self.pos[: self.row + 1]
        self.metrics.fold(t, pos)
        return t, pos


@dataclasses.dataclass
class _Outcome:
    """How the loop ended."""

    periods: int
    wall_s: float
    extremes: PressureExtremes
    stopped: bool = False
    error: str | None = None
    failed_sim: int | None = None
    output_error: str | None = None


def _loop(ep: Episode, samples: Samples, recorder, progress, watch) -> _Outcome:
    """Step ``ep`` for ``samples.ncontrol`` control periods: from C where nothing needs Python each period (no
    viewer, no recorder or one that logs from C), else period by period, logging, recording and watching."""
    sim, ncontrol = ep.sim, samples.ncontrol
    out = _Outcome(0, 0.0, PressureExtremes(sim.layer))
    tick = max(1, ncontrol // 100)
    from pneumanip.sim.simulation import stage_timers_off

    def ticked():
        if out.periods % tick == 0:
            out.extremes.sample(sim.layer)
            if progress is not None:
                progress(out.periods / ncontrol)

    # MuJoCo's stage timers cost a sixth of its step; a live viewer (watch) may show them
    timers = contextlib.nullcontext() if watch is not None else stage_timers_off()
    wall0, load0 = _time.perf_counter(), _jit.loading_s
    try:
        out.stopped = watch is not None and not watch(sim, sim.time)
        wall0, load0 = _time.perf_counter(), _jit.loading_s  # a viewer's window opening is not the run's time
        # no viewer, no recorder but one logging from C: C runs many periods a call (pneumanip.sim.periods), from
        # the start where the controllers' updates are compiled ahead and there is no recorder, else after the
        # first period (where a recorder logging from C is asked for its cells)
        native_log = recorder.native_log if samples.keep and isinstance(recorder, LogsFromC) else None
        compile_periods = watch is None and (recorder is None or native_log is not None)
        periods = _compiled_periods(ep, samples, out, tick, ()) if compile_periods and recorder is None else None
        with timers:
            while not out.stopped and out.periods < ncontrol:
                if periods is not None:  # the extremes sampled in C; Python for progress and full blocks only
                    samples.make_room()
                    n = min(ncontrol - out.periods, samples.room)
                    if progress is not None:
                        n = min(n, tick - out.periods % tick)
                    k, exc = sim.run_periods(periods, ep.every, n, samples.row)
                    out.periods, samples.row = out.periods + k, samples.row + k
                    if exc is not None:
                        raise exc
                    if k < n:  # stopped at a reset: its period is sampled here, as period by period
                        ticked()
                    elif progress is not None and out.periods % tick == 0:
                        progress(out.periods / ncontrol)
                    continue
                ep.control_period()
                out.periods += 1
                samples.take(sim, ep.qidx)
                if compile_periods and periods is None:
                    logs = () if native_log is None else native_log(sim, samples.rows)  # (extra, xlog): Periods'
                    periods, compile_periods = _compiled_periods(ep, samples, out, tick, logs), False
                if recorder is not None:
                    try:
                        recorder.log(sim=sim, t=sim.time, position=samples.pos[samples.row],
                                     controllers=ep.controllers)
                    except OSError as exc:  # the output failed, not the run: go on without it
                        out.output_error = _output_error(exc)
                        with contextlib.suppress(Exception):
                            recorder.close()
                        recorder = None
                ticked()
                if watch is not None and not watch(sim, sim.time):
                    out.stopped = True
                    break
        sim.check_warnings()
    except SimulationDiverged as exc:
        out.error, out.failed_sim = str(exc), exc.sim
    finally:
        out.wall_s = _time.perf_counter() - wall0 - (_jit.loading_s - load0)  # the run's, not its kernels' loading
        if recorder is not None:
            try:
                recorder.close()
            except OSError as exc:
                out.output_error = out.output_error or _output_error(exc)
    return out


def _compiled_periods(ep: Episode, samples: Samples, out: _Outcome, tick: int, logs: tuple):
    """``ep``'s control periods compiled from here on (:meth:`Episode.periods`), logging into ``samples`` (and
    ``logs``, a recorder's ``native_log``) and sampling the pressures' extremes every ``tick`` periods of the run
    as the Python loop does; None where they cannot be (yet)."""
    periods = ep.periods(samples.t, samples.pos, *logs)
    if periods is not None:
        ex = out.extremes
        periods.sample_extremes(ex.lo, ex.hi, ex.columns(ep.sim.layer), every=tick, count=out.periods)
    return periods


def _result(scene: Scene, ask: _Asked, ep: Episode, samples: Samples, out: _Outcome) -> RunResult:
    """The :class:`RunResult`: each axis' metrics, the air drawn, the warnings and the controllers' reports."""
    sim, axes, nsim = ep.sim, scene.axes, ep.sim.nsim
    t, pos = samples.finish()
    acc = samples.metrics
    metrics = {a.name: per_sim for a, per_sim in zip(axes, acc.every_metric(), strict=True)}
    air = mass_to_normal_litres(sim.air_drawn_kg())  # a sleeping drive's to the last step too
    out.extremes.sample(sim.layer)
    warnings = run_warnings(axes, float(t[-1]) - acc.t0, acc.moved, ep.start, ep.target, metrics, air, out.extremes,
                            ask.configs[0], sim.layer.names,
                            resolutions=[scene.sensors(ask.configs[0], a.name)[0].resolution_m for a in axes])
    reports = {}
    for label, c in ep.controllers.items():
        rep = [c.report(i) for i in range(nsim)]
        if any(rep):
            reports[label] = rep
        for i, r in enumerate(rep):  # what a controller found the plant to be, where its design assumed otherwise
            warnings[i] += r.get("warnings", [])
    return RunResult(
        reports=reports,
        scene=scene.name, controller=ask.controller, seed=ask.seed, duration_s=float(t[-1]),
        steps=out.periods * ep.every, wall_s=out.wall_s, t=t if samples.keep else None,
        position=pos if samples.keep else None, target=ep.target, axes=axes, stopped_early=out.stopped,
        metrics=metrics, air_nl=air, error=out.error, failed_sim=out.failed_sim, output_error=out.output_error,
        warnings=warnings)


BLOCK = 1024
"""The fewest samples held at a time by a run that keeps no trajectory (``trajectory=False``)."""
BLOCK_BYTES = 1 << 17
"""More samples of such a run are held where they fit in this many bytes (times and positions); 128 KiB,
assumed: a 2 s run of one gantry (2001 samples of five axes, 96 kB) folds its metrics once, from one C call."""
MAX_TRAJECTORY_BYTES = 1 << 30
"""The largest trajectory :func:`run` keeps unless told (``trajectory=True``)."""


def _output_error(exc: OSError) -> str:
    if isinstance(exc, OutputError):
        return str(exc)
    where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
    return f"cannot write{where} ({exc.strerror or exc})"


__all__ = ["Episode", "MoveMetrics", "RunResult", "Samples", "check_duration", "run", "start_episode"]
