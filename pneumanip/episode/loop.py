"""The episode loop: a scene's simulations stepped under their controllers, and what a run produced.

:func:`run` builds one validated parameter tree per simulation (the scene's defaults, the
overrides, then each simulation's varied values, all through :func:`~pneumanip.params.config.set_paths`),
the simulation and the controllers from them, steps, calls the controllers every control
period, records the axes' trajectories and reports :mod:`~pneumanip.episode.metrics` per axis.

It is over 400 lines because :func:`run`'s set-up, loop and outputs and the episode they share sit together.
"""

import contextlib
import dataclasses
import time as _time
from collections.abc import Callable

import numpy as np

from pneumanip._native import jit as _jit
from pneumanip.actuators.air import mass_to_normal_litres
from pneumanip.controllers.base import period_calls
from pneumanip.episode.metrics import BlockMetrics, MoveMetrics
from pneumanip.episode.plausibility import PressureExtremes, run_warnings
from pneumanip.episode.recorder import is_recorder
from pneumanip.errors import ArgumentTypeError, ConfigError, OutputError, SimulationDiverged
from pneumanip.params.config import set_paths
from pneumanip.scenes.base import Scene, check_scene

MAX_DURATION_S = 3600.0


@dataclasses.dataclass
class RunResult:
    """What a run produced.

    Attributes:
      t: ``(nsample,)`` sample times, s (the control instants); None for a run with ``trajectory=False``.
      position: ``(nsample, nsim, naxis)`` true axis positions (m or rad); None likewise.
      target: ``(nsim, naxis)`` targets.
      metrics: ``metrics[axis][sim]`` the move's :class:`MoveMetrics`.
      air_nl: ``(nsim,)`` air drawn from the supply, normal litres (DIN 1343).
      error: the divergence message, or None; the arrays hold what ran before it.
    """

    scene: str
    controller: str
    seed: int
    duration_s: float
    steps: int
    wall_s: float
    t: np.ndarray | None
    position: np.ndarray | None
    target: np.ndarray
    axes: tuple
    metrics: dict
    air_nl: np.ndarray
    error: str | None = None
    failed_sim: int | None = None
    reports: dict = dataclasses.field(default_factory=dict)
    output_error: str | None = None
    """Why the recorder stopped writing (a full disk, say), or None: the run went on without it."""
    warnings: list = dataclasses.field(default_factory=list)
    """``warnings[sim]``: what the run could not do as asked (an axis that did not move or never settled,
    a physical quantity outside its plausible range), each a sentence starting with what it is about."""
    stopped_early: bool = False
    """The ``watch`` hook stopped the run before its duration (a live viewer's window was closed): the
    metrics are those of what ran, up to ``duration_s``."""

    @property
    def realtime_factor(self) -> float:
        return self.duration_s * self.target.shape[0] / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self, sim: int = 0) -> dict:
        """The run's metrics as the CLI's ``--json`` object (SI units)."""
        return {
            "scene": self.scene,
            "seed": self.seed,
            "controller": self.controller,
            "duration_s": self.duration_s,
            "steps": self.steps,
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor,
            "air_consumption_nl": float(self.air_nl[sim]),
            "axes": {a.name: self.metrics[a.name][sim].as_dict(a.unit) for a in self.axes},
            **{k: v[sim] for k, v in self.reports.items()},
            "warnings": list(self.warnings[sim]) if self.warnings else [],
            **({"error": self.error} if self.error else {}),
            **({"stopped_early": True} if self.stopped_early else {}),
        }


def _check_run_arguments(scene, duration_s, starts, targets, controller, seed, overrides, nsim, nthread, seeds,
                         config, vary, recorder, progress, watch) -> None:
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
                  seeds: np.ndarray, *, nthread: int = 0) -> Episode:
    """The :class:`Episode` of validated trees ``configs`` (one per simulation) and controller ``controller``.

    Args:
      scene: the scene.
      configs: one validated tree per simulation (:meth:`Scene.per_sim_configs`).
      config: the batch's tree the controllers are built from.
      controller: a checked controller name (:meth:`Scene.check_controller`).
      starts, targets: every axis by name, SI; a value or an ``(nsim,)`` array each, checked.
      seeds: ``(nsim,)`` per-simulation seeds.
      nthread: batch threads (0: all cores).
    """
    nsim = len(configs)
    sim = scene.build(configs, seeds=seeds, nthread=nthread)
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
      recorder: a :class:`~pneumanip.episode.recorder.Recorder` (``pneumanip.recording.RerunRecorder``); one with
        ``native_log(sim, rows)`` (``Periods``' ``extra, xlog``) too logs from C once the periods are compiled.
        An ``OSError`` from its ``log`` or ``close`` (a full disk) does not end the run: the recorder
        is closed and dropped and ``output_error`` says why; one from ``start`` is raised.
      progress: called with the fraction done, now and then.
      trajectory: keep every sample in ``t`` and ``position``. False: keep none (the metrics are
        computed as the run goes, in blocks of :data:`BLOCK` samples: memory does not grow with the
        duration). None: keep them if they take at most :data:`MAX_TRAJECTORY_BYTES`, else refuse.
      bands: settling bands by axis name for the metrics (default: each axis' own).
      watch: called as ``watch(sim, t)`` with the :class:`~pneumanip.sim.simulation.Simulation` at its initial state
        and after every control period (a live viewer, :mod:`pneumanip.episode.live`); it only reads. A false
        return stops the run there: the result holds what ran and ``stopped_early`` is set.

    Returns:
      The :class:`RunResult`; on divergence its ``error`` says where and when and
      the arrays hold everything up to it.
    """
    _check_run_arguments(scene, duration_s, starts, targets, controller, seed, overrides, nsim, nthread, seeds,
                         config, vary, recorder, progress, watch)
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
    seeds = np.asarray(seeds, dtype=np.int64)

    ep = start_episode(scene, configs, cfg, controller, starts, targets, seeds, nthread=nthread)
    sim, ctrls, axes, qidx, start, target, every = ep.sim, ep.controllers, scene.axes, ep.qidx, ep.start, ep.target, \
        ep.every
    ncontrol = int(round(duration_s / (sim.dt * every)))
    if ncontrol < 1:
        raise ConfigError(f"duration must be at least one control period ({sim.dt * every:g} s), got {duration_s:g} s")
    nbytes = (ncontrol + 1) * (nsim * len(axes) + 1) * 8
    if trajectory is None and nbytes > MAX_TRAJECTORY_BYTES:
        raise ConfigError(f"run(): keeping the trajectory ({ncontrol + 1:,} samples x {nsim} simulations x {len(axes)} "
                          f"axes) would take {nbytes / 2**30:.1f} GiB; pass trajectory=False (the metrics are computed "
                          "as the run goes), or fewer simulations or a shorter duration")
    keep = trajectory is not False
    rows = ncontrol + 1 if keep else min(ncontrol, BLOCK) + 1
    t_log = np.zeros(rows)
    pos = np.zeros((rows, nsim, len(axes)))
    pos[0] = sim.qpos[:, qidx]
    band = np.array([(bands or {}).get(a.name, a.band) for a in axes], dtype=float)
    acc = BlockMetrics(pos[0], target, start, band, t_log[0])
    row = 0
    if recorder is not None:
        recorder.start(scene=scene, sim=sim, config=cfg, controller=controller, seed=seed,
                       axes=axes, target=target, controllers=ctrls)
    error, failed, n_done, output_error, stopped = None, None, 0, None, False
    extremes = PressureExtremes(sim.layer)
    wall0, load0 = _time.perf_counter(), _jit.loading_s
    tick = max(1, ncontrol // 100)
    from pneumanip.sim.simulation import stage_timers_off

    timers = contextlib.nullcontext() if watch is not None else stage_timers_off()
    try:
        stopped = watch is not None and not watch(sim, sim.time)  # (timers off unless a viewer may show them)
        wall0, load0 = _time.perf_counter(), _jit.loading_s  # a viewer's window opening is not the run's time
        # no viewer, no recorder but one logging from C: after the first period, C runs many (pneumanip.sim.periods)
        native_log = getattr(recorder, "native_log", None) if keep else None
        compile_periods, periods = watch is None and (recorder is None or native_log is not None), None
        with timers:
            while not stopped and n_done < ncontrol:
                room = rows - 1 - row  # periods the block can log before it is folded
                if periods is not None and room:
                    n = min(ncontrol - n_done, room, tick - n_done % tick)
                    k, exc = sim.run_periods(periods, every, n, row)
                    n_done, row = n_done + k, row + k
                    if exc is not None:
                        raise exc
                    if n_done % tick == 0:
                        extremes.sample(sim.layer)
                        if progress is not None:
                            progress(n_done / ncontrol)
                    continue
                ep.control_period()
                n_done += 1
                if row == rows - 1:  # the block is full: fold it into the metrics, its last sample the first
                    acc.fold(t_log, pos)
                    t_log[0], pos[0], row = t_log[row], pos[row], 0
                row += 1
                t_log[row] = sim.time
                pos[row] = sim.qpos[:, qidx]
                if compile_periods and periods is None:
                    logs = () if native_log is None else native_log(sim, rows)  # (extra, xlog): Periods'
                    periods, compile_periods = ep.periods(t_log, pos, *logs), False
                if recorder is not None:
                    try:
                        recorder.log(sim=sim, t=sim.time, position=pos[row], controllers=ctrls)
                    except OSError as exc:  # the output failed, not the run: go on without it
                        output_error = _output_error(exc)
                        with contextlib.suppress(Exception):
                            recorder.close()
                        recorder = None
                if n_done % tick == 0:
                    extremes.sample(sim.layer)
                    if progress is not None:
                        progress(n_done / ncontrol)
                if watch is not None and not watch(sim, sim.time):
                    stopped = True
                    break
        sim.check_warnings()
    except SimulationDiverged as exc:
        error, failed = str(exc), exc.sim
    finally:
        wall = _time.perf_counter() - wall0 - (_jit.loading_s - load0)  # the run's, not its kernels' loading
        if recorder is not None:
            try:
                recorder.close()
            except OSError as exc:
                output_error = output_error or _output_error(exc)
    t_log, pos = t_log[: row + 1], pos[: row + 1]
    acc.fold(t_log, pos)
    metrics = {a.name: [acc.metrics(i, k) for i in range(nsim)] for k, a in enumerate(axes)}
    air = mass_to_normal_litres(sim.layer.supply_mass())
    extremes.sample(sim.layer)
    warnings = run_warnings(axes, float(t_log[-1]) - acc.t0, acc.moved, start, target, metrics, air, extremes,
                         configs[0], sim.layer.names,
                         resolutions=[scene.sensors(configs[0], a.name)[0].resolution_m for a in axes])
    reports = {}
    for label, c in ctrls.items():
        rep = [c.report(i) for i in range(nsim)]
        if any(rep):
            reports[label] = rep
    return RunResult(
        reports=reports,
        scene=scene.name, controller=controller, seed=seed, duration_s=float(t_log[-1]),
        steps=n_done * every, wall_s=wall, t=t_log if keep else None, position=pos if keep else None,
        target=target, axes=axes, stopped_early=stopped,
        metrics=metrics, air_nl=air, error=error, failed_sim=failed, output_error=output_error, warnings=warnings)


BLOCK = 1024
"""Samples held at a time by a run that keeps no trajectory (``trajectory=False``)."""
MAX_TRAJECTORY_BYTES = 1 << 30
"""The largest trajectory :func:`run` keeps unless told (``trajectory=True``)."""


def _output_error(exc: OSError) -> str:
    if isinstance(exc, OutputError):
        return str(exc)
    where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
    return f"cannot write{where} ({exc.strerror or exc})"


__all__ = ["Episode", "MoveMetrics", "RunResult", "check_duration", "run", "start_episode"]
