"""Scenes: a model, its drives, its controllers and a task.

A scene owns a parameter tree (``default_config``: frozen dataclasses and dicts, each leaf
validated, overridable by dotted path) and builds, from one validated tree per simulation,
the :class:`~pneumanip.sim.simulation.Simulation` and its controllers. The drives' values reach the
layer through :meth:`Scene.drives` only; fields that live in the MJCF (a body mass) through
:meth:`Scene.apply_model` only, in the spirit of ``mujoco.sysid``'s parameter and modifier.
The episode loop that runs a scene is :mod:`pneumanip.episode.loop`.
"""

from __future__ import annotations

import abc
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.errors import ConfigError
from pneumanip.params.checks import did_you_mean
from pneumanip.params.config import get_path, leaf_paths, set_paths

if TYPE_CHECKING:  # mujoco and the kernel load when a model is built, not when scenes are listed or configured
    import mujoco

    from pneumanip.sim.simulation import Simulation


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


class Scene(abc.ABC):
    """A runnable scene; subclasses give the model, drives, controllers and task.

    Class attributes:
      name, description: for the command line.
      axes: the scene's axes; ``main_axis`` names the one a registered controller drives.
      default_controller: used when none is named.
      duration_s: default simulated time.
      variations: default per-simulation variations of a sweep (path -> distribution text).
      tuning: default search spaces of ``tune``, by controller (path -> (low, high, log)).
      per_sim_paths: scene-level parameters that may differ between the simulations of one
        batch besides every ``drives.*`` field (which the layer accepts unless it shapes it).
    """

    name: str
    description: str
    axes: tuple[Axis, ...]
    main_axis: str
    default_controller: str
    duration_s: float
    control_period_s: float = 1e-3
    variations: dict[str, str] = {}
    tuning: dict[str, dict[str, tuple[float, float, bool]]] = {}
    per_sim_paths: tuple[str, ...] = ("friction_scale",)
    keyframe: str | None = "home"
    """The MJCF keyframe runs start from (None: the model's defaults)."""
    rigid_stops: bool = True
    """Whether the drives' joints' ranges are the layer's rigid end stops (False: the MJCF's soft limits)."""
    batch_fixed: dict[str, str] = {}
    """Paths that must be alike in a batch, with the reason (e.g. a controller designed on the model)."""
    parameter_docs: dict[str, str] = {
        "friction_scale": "every drive's friction forces times this (1: as the drives give them); a sweep varies it",
        "timestep_s": "MuJoCo's step, s (default: the MJCF's); a whole fraction of the 1 ms control period",
        "encoder": "the main axis' encoder",
        "pressure_sensor": "the chamber pressure sensors a controller that reads pressures gets",
    }
    """What the scene's own (non-dataclass) parameters mean, by path or path prefix (``pneumanip scenes
    --describe``); dataclass fields are documented by their class docstrings."""
    model_parameters: tuple[str, ...] = ()
    """Paths of the tree whose value the scene writes into the compiled model (:meth:`model`,
    :meth:`apply_model`): a scene file has them in its MJCF instead (``scenes --export``)."""
    export_refusal: str = ""
    unused: tuple[str, ...] = ()
    """Bodies (with all they carry) or world geoms of the model file the scene leaves out: it does not use them."""
    """Why the scene cannot be written as a scene file (``scenes --export``); empty if it can."""

    @abc.abstractmethod
    def default_config(self) -> dict:
        """The parameter tree with every default (controllers' parameters under their names)."""

    @abc.abstractmethod
    def default_task(self) -> tuple[dict[str, float], dict[str, float]]:
        """``(starts, targets)`` by axis name, SI units."""

    def model_path(self) -> Path | None:
        """The MJCF file :meth:`model` compiles (None: the model is built in code), for ``scenes --export``."""
        return None

    @abc.abstractmethod
    def model(self, config: dict) -> mujoco.MjModel:
        """The compiled model for ``config`` (the batch's first tree; per-simulation fields go
        through :meth:`apply_model`)."""

    @abc.abstractmethod
    def make_controllers(self, name: str, config: dict, sim: Simulation, seeds: np.ndarray) -> dict:
        """Controllers by label (:class:`~pneumanip.controllers.base.Controller`), for controller ``name``."""

    # ------------------------------------------------------------------
    @property
    def controllers(self) -> tuple[str, ...]:
        """Names of the registered controllers that fit this scene's main axis."""
        from pneumanip.controllers import controllers_for

        return controllers_for(self)

    def drives(self, config: dict) -> list[PneumaticDrive]:
        """The drives of ``config``, as the layer gets them: ``friction_scale`` folded into each friction."""
        scale = float(config.get("friction_scale", 1.0))
        if not np.isfinite(scale) or scale < 0:
            raise ConfigError(f"friction_scale must be >= 0, got {scale:g}")
        out = []
        for d in config["drives"].values():
            if scale != 1.0:
                d = d.replace(friction=dataclasses.replace(d.friction, scale=d.friction.scale * scale))
            out.append(d)
        return out

    def sensors(self, config: dict, axis: str) -> tuple[Encoder, PressureSensor]:
        """The encoder and chamber pressure sensors axis ``axis``'s controller reads in ``config``: the tree's
        ``encoder`` and ``pressure_sensor`` (the defaults where it has none)."""
        self.axis(axis)
        return config.get("encoder", Encoder()), config.get("pressure_sensor", PressureSensor())

    def apply_model(self, sim: Simulation, configs: list[dict]) -> None:
        """Write each simulation's model fields from its tree (``sim.expand``); none by default."""
        return None

    def _mjcf_timestep(self, config: dict) -> float:
        if not hasattr(self, "_timestep"):
            self._timestep = float(self.model(config).opt.timestep)
        return self._timestep

    def timestep(self, config: dict, where: str = "") -> float:
        """MuJoCo's timestep for ``config`` (``timestep_s``, default the MJCF's), checked against the
        control period, which stays its own: it must be a whole number of steps (``where``: the error's prefix)."""
        dt = float(config.get("timestep_s", self._mjcf_timestep(config)))
        n = self.control_period_s / dt if dt > 0 else 0.0
        if not (np.isfinite(dt) and 1e-6 <= dt <= self.control_period_s and abs(n - round(n)) < 1e-9 * n):
            what = "timestep_s" if "timestep_s" in config else "the model's timestep (MJCF <option timestep>; " \
                                                              "timestep_s replaces it)"
            raise ConfigError(f"{where}{what} must divide the control period ({self.control_period_s:g} s) into whole "
                              f"steps, between 1e-06 s and {self.control_period_s:g} s (e.g. 0.0005, 0.0002, 0.0001), "
                              f"got {dt:g}")
        return dt

    def build(self, configs: list[dict], *, seeds: np.ndarray, nthread: int = 0,
              rigid_stops: bool = True, sleep: bool | list[str] = False) -> Simulation:
        """The Simulation of one validated tree per simulation (see :func:`per_sim_configs`); ``rigid_stops`` and
        ``sleep`` as for :class:`~pneumanip.sim.simulation.Simulation`."""
        from pneumanip.sim.simulation import Simulation

        model = self.model(configs[0])
        model.opt.timestep = self.timestep(configs[0])
        sim = Simulation(model, [self.drives(c) for c in configs], nsim=len(configs),
                         nthread=nthread, seeds=seeds, keyframe=self.keyframe,
                         rigid_stops=rigid_stops and self.rigid_stops, sleep=sleep)
        self.apply_model(sim, configs)
        return sim

    def tree(self) -> dict:
        """The scene's parameter tree: :meth:`default_config` and, under its name, the parameter
        defaults of every registered controller that fits the scene and brings its own."""
        from pneumanip.controllers import controller_specs_for

        cfg = self.default_config()
        cfg.setdefault("timestep_s", self._mjcf_timestep(cfg))
        for spec in controller_specs_for(self):
            if spec.params is not None and spec.name not in cfg:
                cfg[spec.name] = spec.params()
        return cfg

    def build_controllers(self, name: str, config: dict, sim: Simulation, seeds: np.ndarray) -> dict:
        """The controllers of a run with controller ``name``: the scene's own (:meth:`make_controllers`),
        or, for a controller that drives the whole scene (``replay``), that one on every axis."""
        from pneumanip.controllers import get_controller
        from pneumanip.controllers.base import AxisIO

        spec = get_controller(name)
        if not spec.whole_scene:
            return self.make_controllers(name, config, sim, seeds)
        ios = [AxisIO(sim, a.drive, a.joint, self.sensors(config, a.name)[0], None, seeds, channel=4 * k, axis=a.name)
               for k, a in enumerate(self.axes)]
        return {name: spec.make(ios, config, self.control_period_s)}

    def configure(self, overrides: dict[str, object] | None = None) -> dict:
        """The scene's tree with ``overrides`` (dotted path -> value) applied and validated."""
        return set_paths(self.tree(), overrides or {})

    def check_path_varies(self, config: dict, path: str) -> None:
        """Raise unless ``path`` is a leaf that may differ between the simulations of a batch."""
        get_path(config, path)  # unknown paths are refused with the closest names
        if path in self.batch_fixed:
            raise ConfigError(f"{path} cannot vary per simulation in scene {self.name!r}: {self.batch_fixed[path]}")
        if path.startswith("drives.") or path in self.per_sim_paths:
            return
        allowed = ["drives.<drive>.<field>", *self.per_sim_paths]
        raise ConfigError(f"parameter {path!r} cannot vary per simulation in scene {self.name!r} (controllers and "
                          f"sensors are built once per batch; use --set); vary one of: {', '.join(allowed)}")

    def per_sim_configs(self, config: dict, vary: dict[str, np.ndarray] | None, nsim: int) -> list[dict]:
        """One validated tree per simulation: ``config`` with simulation i's value of each varied path.

        Every tree is built by :func:`~pneumanip.params.config.set_paths`, the route ``--set`` takes,
        so a varied value acts exactly as the same value set for one run.
        """
        if not vary:
            return [config] * nsim
        cols = {}
        for path, values in vary.items():
            self.check_path_varies(config, path)
            values = np.broadcast_to(np.asarray(values, dtype=float), (nsim,))
            if not np.all(np.isfinite(values)):
                raise ConfigError(f"{path}: every varied value must be finite, got {values[~np.isfinite(values)][0]}")
            cols[path] = values
        memo: dict[tuple, dict] = {}
        out = []
        for i in range(nsim):
            key = tuple(float(v[i]) for v in cols.values())
            if key not in memo:
                try:
                    memo[key] = set_paths(config, dict(zip(cols, key, strict=True)))
                except ConfigError as exc:
                    what = ", ".join(f"{p}={v:g}" for p, v in zip(cols, key, strict=True))
                    raise ConfigError(f"simulation {i} ({what}): {exc}") from None
            out.append(memo[key])
        return out

    def parameter_paths(self) -> list[str]:
        """Every settable path of the scene's tree."""
        return leaf_paths(self.tree())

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
        names = self.controllers
        if name not in names:
            from pneumanip import registry
            from pneumanip.controllers import why_not

            if name in registry.controllers:
                raise ConfigError(f"controller {name!r} does not fit scene {self.name!r}: "
                                  f"{why_not(registry.controllers[name], self)} (controllers that fit: "
                                  f"{', '.join(names)})")
            raise ConfigError(f"unknown controller {name!r} for scene {self.name!r} "
                              f"(controllers: {', '.join(names)}){did_you_mean(name, names)}")
        return name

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


    def check_stroke(self, model: mujoco.MjModel, configs: list[dict], starts: dict, targets: dict) -> None:
        """Raise unless every start and target puts its drive's piston inside the cylinder's stroke, in every
        tree of ``configs`` (a stroke set by ``--set``, a scene file or a sweep alike).

        The piston is at ``gear * q - length_at_zero_m`` for a drive whose actuator acts on the axis' joint;
        an axis driven through another transmission (a tendon, a site) is not checked here."""
        import mujoco

        actuators: dict[str, int] = {}
        for a in self.axes:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, a.joint)
            groups: dict[int, list[int]] = {}  # the trees by drive: one check of every start of trees sharing it
            for k, cfg in enumerate(configs):
                groups.setdefault(id(cfg["drives"][a.drive]), []).append(k)
            for what, values in (("start", starts), ("target", targets)):
                if a.name not in values:
                    continue
                q = np.asarray(values[a.name], dtype=float)
                qs = np.broadcast_to(q, (len(configs),)) if q.ndim == 0 else q
                first = None  # (tree, q, piston, drive) of the first tree whose piston is outside its stroke
                for ks in groups.values():
                    d = configs[ks[0]]["drives"][a.drive]
                    aid = actuators.get(d.actuator)
                    if aid is None:
                        aid = actuators[d.actuator] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, d.actuator)
                    if aid < 0 or jid < 0 or model.actuator_trntype[aid] != mujoco.mjtTrn.mjTRN_JOINT \
                            or model.actuator_trnid[aid, 0] != jid:
                        continue
                    x = float(model.actuator_gear[aid, 0]) * qs[ks] - d.length_at_zero_m
                    tol = 1e-9 * max(d.cylinder.stroke_m, 1e-3)
                    out = np.flatnonzero(~((-tol <= x) & (x <= d.cylinder.stroke_m + tol)))
                    if out.size and (first is None or ks[out[0]] < first[0]):
                        first = (ks[out[0]], float(qs[ks[out[0]]]), float(x[out[0]]), d)
                if first is not None:
                    k, qk, x, d = first
                    stroke = d.cylinder.stroke_m
                    sim = f" (simulation {k})" if len(configs) > 1 and q.ndim else ""
                    raise ConfigError(
                        f"{what} {a.name}={qk:g} {a.unit}{sim} puts drive {d.name!r}'s piston at {x:g} m, "
                        f"outside drives.{a.drive}.cylinder.stroke_m = {stroke:g} m (allowed: a {what} whose "
                        f"piston position is within 0..{stroke:g} m; set a longer stroke, the drive's "
                        "length_at_zero_m or another " + what + ")")


def check_scene(func: str, value) -> Scene:
    """``value`` if it is a Scene, else ArgumentTypeError naming ``func`` (a name gets a hint)."""
    from pneumanip.errors import ArgumentTypeError
    from pneumanip.params.checks import _got

    if isinstance(value, Scene):
        return value
    hint = f" (get_scene({value!r}) looks it up by name)" if isinstance(value, str) else ""
    raise ArgumentTypeError(f"{func}(): scene must be a Scene{hint}, got {_got(value)}")


__all__ = ["Axis", "Scene", "check_scene"]
