"""Scenes: a model, its drives, its controllers and a task, and the loop that runs them.

A scene owns a parameter tree (``config``: frozen dataclasses and dicts, each
leaf validated, overridable by dotted path) and knows how to build a
:class:`~pneumanip.sim.Simulation` and the axis controllers from it. :func:`run`
steps the simulation, calls the controllers every control period, records
the axes' trajectories and reports :mod:`~pneumanip.metrics` per axis.
"""

import abc
import dataclasses
import time as _time
from collections.abc import Callable

import numpy as np

from pneumanip._validate import did_you_mean
from pneumanip.actuators.air import mass_to_normal_litres
from pneumanip.config import set_paths
from pneumanip.errors import ConfigError, SimulationDiverged
from pneumanip.metrics import MoveMetrics, move_metrics


@dataclasses.dataclass(frozen=True)
class Axis:
    """One controlled axis of a scene.

    Attributes:
      name: the axis' name on the command line (``x``, ``arm``, ...).
      joint: the MJCF joint whose position is the axis' position.
      drive: the pneumatic drive that moves it.
      unit: "m" or "rad".
      lo, hi: the range a target or start may take (inside the end stops).
      band: the settling band, in the axis' unit.
    """

    name: str
    joint: str
    drive: str
    unit: str
    lo: float
    hi: float
    band: float


@dataclasses.dataclass
class RunResult:
    """What a run produced.

    Attributes:
      t: ``(nsample,)`` sample times, s (the control instants).
      position: ``(nsample, nsim, naxis)`` true axis positions (m or rad).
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
    t: np.ndarray
    position: np.ndarray
    target: np.ndarray
    axes: tuple
    metrics: dict
    air_nl: np.ndarray
    error: str | None = None
    failed_sim: int | None = None
    reports: dict = dataclasses.field(default_factory=dict)

    @property
    def realtime_factor(self) -> float:
        return self.duration_s * self.position.shape[1] / self.wall_s if self.wall_s > 0 else float("inf")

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
            **({"error": self.error} if self.error else {}),
        }


class Scene(abc.ABC):
    """A runnable scene; subclasses fill in the model, drives, controllers and task."""

    name: str
    description: str
    axes: tuple[Axis, ...]
    controllers: tuple[str, ...]
    default_controller: str
    duration_s: float
    control_period_s: float = 1e-3

    @abc.abstractmethod
    def default_config(self) -> dict:
        """The parameter tree with every default."""

    @abc.abstractmethod
    def default_task(self) -> tuple[dict[str, float], dict[str, float]]:
        """``(starts, targets)`` by axis name, SI units."""

    @abc.abstractmethod
    def build(self, config: dict, *, nsim: int, seeds: np.ndarray, nthread: int):
        """The Simulation for ``config``."""

    @abc.abstractmethod
    def make_controllers(self, name: str, config: dict, sim, seeds: np.ndarray) -> dict:
        """Controllers by label, each with ``axes`` (the axis names it drives),
        ``reset(start, target)`` (``(nsim,)`` for one axis, ``(nsim, k)`` for k) and ``update(t)``."""

    # ------------------------------------------------------------------
    def axis(self, name: str) -> Axis:
        for a in self.axes:
            if a.name == name:
                return a
        names = [a.name for a in self.axes]
        raise ConfigError(f"unknown axis {name!r} for scene {self.name!r} (axes: {', '.join(names)})"
                          f"{did_you_mean(name, names)}")

    def check_controller(self, name: str | None) -> str:
        """``name`` (or the default) if it is one of the scene's controllers, else ConfigError."""
        name = name or self.default_controller
        if name not in self.controllers:
            raise ConfigError(f"unknown controller {name!r} for scene {self.name!r} "
                              f"(controllers: {', '.join(self.controllers)}){did_you_mean(name, self.controllers)}")
        return name

    def configure(self, overrides: dict[str, object] | None = None) -> dict:
        """The default config with ``overrides`` (dotted path -> value) applied and validated."""
        return set_paths(self.default_config(), overrides or {})

    VARIABLE = ("friction_scale", "drives.<drive>.supply_gauge_pa", "drives.<drive>.valve.nominal_flow_lpm",
                "drives.<drive>.friction.static_n", "drives.<drive>.friction.coulomb_n",
                "drives.<drive>.friction.viscous_n_s_m")
    _DRIVE_PATHS = ("supply_gauge_pa", "valve.nominal_flow_lpm", "friction.static_n", "friction.coulomb_n",
                    "friction.viscous_n_s_m")

    def check_vary(self, config: dict, path: str, values) -> None:
        """Raise unless ``path`` may vary per simulation and every value is one its dataclass accepts.

        Called before anything runs or is written (a sweep's plan), and again by :meth:`vary`.
        """
        from pneumanip.config import get_path, set_path

        values = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(values)):
            raise ConfigError(f"{path}: every varied value must be finite, got {values[~np.isfinite(values)][0]}")
        lo, hi = float(values.min()), float(values.max())
        if path == "friction_scale":
            if lo < 0:
                raise ConfigError(f"friction_scale must be >= 0, got {lo:g}")
            return
        parts = path.split(".")
        if parts[0] == "drives":
            get_path(config, path)  # unknown paths are refused with the closest names
        if len(parts) >= 3 and parts[0] == "drives" and ".".join(parts[2:]) in self._DRIVE_PATHS:
            for v in (lo, hi):  # the dataclass's own rules, at both ends of the range
                set_path(config, path, v)
            if parts[-1] in ("static_n", "coulomb_n") and config["drives"][parts[1]].friction.model == "stribeck":
                f = config["drives"][parts[1]].friction
                if f.static_n == 0 and f.coulomb_n == 0:
                    raise ConfigError(f"{path}: drive {parts[1]!r} has no dry friction to vary; give it a "
                                      "static_n first (--set)")
            return
        raise ConfigError(f"parameter {path!r} cannot vary per simulation; vary one of: "
                          f"{', '.join(('payload_kg',) + self.VARIABLE)}")

    def vary(self, sim, config: dict, path: str, values: np.ndarray) -> None:
        """Give parameter ``path`` per-simulation ``values`` ``(nsim,)`` in a built simulation.

        Supported: :attr:`VARIABLE` (and scenes' own, such as ``payload_kg``); every value is
        validated first (:meth:`check_vary`).
        """
        from pneumanip.actuators import _kernel as K
        from pneumanip.actuators.air import P_ATM
        from pneumanip.config import get_path

        values = np.broadcast_to(np.asarray(values, dtype=float), (sim.nsim,))
        self.check_vary(config, path, values)
        P = sim.layer.P
        if path == "friction_scale":
            P[:, :, K.F_SCALE] = sim.layer.run_scale * values[:, None]
            return
        parts = path.split(".")
        j = sim.layer.index(parts[1])
        rest = ".".join(parts[2:])
        if rest == "supply_gauge_pa":
            P[:, j, K.P_SUP] = values + P_ATM
        elif rest == "valve.nominal_flow_lpm":
            base = get_path(config, path)
            P[:, j, K.C_MAX] *= values / base
            P[:, j, K.C_LEAK] *= values / base
        else:
            index = {"friction.static_n": K.F_STATIC, "friction.coulomb_n": K.F_COULOMB,
                     "friction.viscous_n_s_m": K.B_VISC}[rest]
            P[:, j, index] = values
            if not np.all(P[:, j, K.F_COULOMB] <= P[:, j, K.F_STATIC]):
                raise ConfigError(f"{path}: varied values give coulomb_n above static_n for drive {parts[1]!r}")

    def check_positions(self, values: dict[str, float], what: str) -> None:
        """Raise unless every value names an axis and lies inside its range."""
        for name, val in values.items():
            a = self.axis(name)
            if not np.all(np.isfinite(val)):
                raise ConfigError(f"{what} {name}={val} must be finite")
            if np.any(np.asarray(val) < a.lo) or np.any(np.asarray(val) > a.hi):
                raise ConfigError(
                    f"{what} {name}={float(np.min(val)) if np.ndim(val) else val:g} {a.unit} is outside "
                    f"the axis range [{a.lo:g}, {a.hi:g}] {a.unit}"
                )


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
      config: a ready config (overrides then apply on top of it).
      vary: per-simulation values, path -> ``(nsim,)`` (see :meth:`Scene.vary`).
      recorder: an object with ``start(...)``, ``log(...)`` and ``close()`` (see ``pneumanip.recording``).
      progress: called with the fraction done, now and then.

    Returns:
      The :class:`RunResult`; on divergence its ``error`` says where and when and
      the arrays hold everything up to it.
    """
    duration_s = scene.duration_s if duration_s is None else float(duration_s)
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ConfigError(f"duration must be a positive number of seconds, got {duration_s!r}")
    if duration_s > 3600:
        raise ConfigError(f"duration must be at most 3600 s, got {duration_s:g}")
    controller = scene.check_controller(controller)
    cfg = set_paths(config if config is not None else scene.default_config(), overrides or {})
    s0, r0 = scene.default_task()
    starts = {**s0, **(starts or {})}
    targets = {**r0, **(targets or {})}
    scene.check_positions(starts, "start")
    scene.check_positions(targets, "target")
    if seeds is None:
        seeds = seed + np.arange(nsim)
    seeds = np.asarray(seeds, dtype=np.int64)

    sim = scene.build(cfg, nsim=nsim, seeds=seeds, nthread=nthread)
    for path, values in (vary or {}).items():
        scene.vary(sim, cfg, path, values)
    ctrls = scene.make_controllers(controller, cfg, sim, seeds)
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
    ncontrol = int(round(duration_s / (sim.dt * every)))
    if ncontrol < 1:
        raise ConfigError(f"duration must be at least one control period ({sim.dt * every:g} s), got {duration_s:g} s")
    t_log = np.zeros(ncontrol + 1)
    pos = np.zeros((ncontrol + 1, nsim, len(axes)))
    pos[0] = sim.qpos[:, qidx]
    if recorder is not None:
        recorder.start(scene=scene, sim=sim, config=cfg, controller=controller, seed=seed,
                       axes=axes, target=target, controllers=ctrls)
    error, failed, n_done = None, None, 0
    wall0 = _time.perf_counter()
    tick = max(1, ncontrol // 100)
    try:
        for c in range(ncontrol):
            t = sim.time
            for ctl in ctrls.values():
                ctl.update(t)
            sim.step(every)
            n_done = c + 1
            t_log[n_done] = sim.time
            pos[n_done] = sim.qpos[:, qidx]
            if recorder is not None:
                recorder.log(sim=sim, t=sim.time, position=pos[n_done], controllers=ctrls)
            if progress is not None and n_done % tick == 0:
                progress(n_done / ncontrol)
        sim.check_warnings()
    except SimulationDiverged as exc:
        error, failed = str(exc), exc.sim
    finally:
        wall = _time.perf_counter() - wall0
        if recorder is not None:
            recorder.close()
    t_log, pos = t_log[: n_done + 1], pos[: n_done + 1]
    metrics = {
        a.name: [move_metrics(t_log, pos[:, i, k], target[i, k], a.band) for i in range(nsim)]
        for k, a in enumerate(axes)
    }
    reports = {label: [c.report(i) for i in range(nsim)] for label, c in ctrls.items() if hasattr(c, "report")}
    return RunResult(
        reports=reports,
        scene=scene.name, controller=controller, seed=seed, duration_s=float(t_log[-1]),
        steps=n_done * every, wall_s=wall, t=t_log, position=pos, target=target, axes=axes,
        metrics=metrics, air_nl=mass_to_normal_litres(sim.layer.supply_mass()), error=error, failed_sim=failed,
    )


_REGISTRY: dict[str, Callable[[], Scene]] = {}


def register(factory: Callable[[], Scene]) -> Callable[[], Scene]:
    """Register a scene factory under its scene's name."""
    _REGISTRY[factory().name] = factory
    return factory


def scene_names() -> list[str]:
    return sorted(_REGISTRY)


def get_scene(name: str) -> Scene:
    """The scene called ``name``; unknown names list the scenes and the closest."""
    if name not in _REGISTRY:
        raise ConfigError(f"unknown scene {name!r} (scenes: {', '.join(scene_names())}){did_you_mean(name, _REGISTRY)}")
    return _REGISTRY[name]()


__all__ = ["Axis", "MoveMetrics", "RunResult", "Scene", "get_scene", "register", "run", "scene_names"]
