"""A Gymnasium environment on any axis of any scene: the agent is that axis' controller.

``PneumaticAxisEnv(scene="gantry", axis="x")`` (or ``gymnasium.make("pneumanip.gym:pneumanip/Axis-v0",
scene=..., axis=...)``; the ``module:`` prefix imports this module, which registers the id) runs the
scene as ``pneumanip run`` does, with the controller of one axis replaced by the agent. Each
:meth:`~PneumaticAxisEnv.step` is one control period of the scene (1 ms for every built-in scene),
stepped by :meth:`pneumanip.episode.loop.Episode.control_period`, the call :func:`pneumanip.episode.loop.run`
makes: the scene's other controllers at the period's start (the gantry's point-to-point axes, a
sequencer), the agent's valve command after them (it replaces theirs for its axis), then MuJoCo's
steps with the pneumatic layer under those commands. Same seed, same parameters and the same
commands give the run's trajectory bit for bit (``tests/test_gym.py``).

Needs gymnasium (``pip install 'pneumanip[rl]'``); ``import pneumanip`` never imports it.
"""

import math

import numpy as np

from pneumanip.actuators.air import mass_to_normal_litres
from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.controllers.base import AxisIO, Controller
from pneumanip.episode.loop import check_duration, start_episode
from pneumanip.errors import ArgumentTypeError, ConfigError, SimulationDiverged
from pneumanip.scenes.base import Scene

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # the optional extra is not installed
    raise ModuleNotFoundError("pneumanip.gym needs gymnasium, the optional extra 'rl': pip install 'pneumanip[rl]' "
                              f"(or pip install 'gymnasium>=1.0'); {exc}", name="gymnasium") from None

ENV_ID = "pneumanip/Axis-v0"

PRESSURE_BOUND = 10.0
"""The pressure readings' bound, times the drive's absolute supply pressure: the layer's own limit (a chamber
beyond it is a diverged simulation, :mod:`pneumanip.actuators.layer`)."""
SETTLE_TIME_S = 0.1
"""Default time inside the band that ends an episode as settled; assumed: 100 control periods at 1 kHz, long
enough that passing through a 0.3 mm band (0.5 ms at 0.6 m/s) never counts, short beside a 2 s episode."""


class _Agent(Controller):
    """The agent's command for one axis, written every control period after the scene's controllers."""

    def __init__(self, io: AxisIO, rest: np.ndarray):
        self.io, self.axes = io, (io.axis,)
        self.command = np.array(rest, dtype=float)

    def reset(self, start, target):
        pass

    def update(self, t):
        self.io.write(self.command)


class PneumaticAxisEnv(gymnasium.Env):
    """One pneumatic axis of a pneumanip scene under an agent's valve commands.

    Observation, a ``(4,)`` float64 array, what a controller reads through
    :class:`~pneumanip.controllers.base.AxisIO` at the end of the period (the start of the next)::

        [position, p_a, p_b, target]

    - ``position``: the encoder reading, whole counts times the resolution, in the axis' unit
      (m for a slide, rad for a hinge; ``position / encoder_resolution`` is the count);
      the scene's encoder for that axis (the gantry's X: 20 um).
    - ``p_a, p_b``: the chamber pressure readings, Pa absolute, with the sensors' noise and ADC
      steps (the scene's ``pressure_sensor``: 244 Pa steps, 500 Pa noise); the gantry's are
      about 1e5 (atmosphere) to 7.0e5 (6 bar gauge supply). Nothing is scaled: wrap the env in
      ``gymnasium.wrappers.NormalizeObservation`` or divide by ``stroke`` and the supply
      yourself.
    - ``target``: the episode's set-point, the axis' unit.

    Bounds: ``position`` in the axis' range widened by its width on either side (a soft end stop
    lets it out by millimetres; a servo axis' episode fails, below, at a stop or once out by its band), the
    pressures in ``[0, 10 p_supply]`` (beyond it the layer stops the run as diverged), the target in
    the range; a reading is clipped to them (only a pressure reading's noise near vacuum could be).

    Action, the valve command in the valve's own unit:

    - proportional valve: ``Box([0], [full_scale_ma])``, the current in mA (the gantry's:
      0-1000 mA; 500-600 mA closed, below 500 towards chamber A, above 600 towards B), turned into
      the DAC code nearest to it, clipped to the DAC's range as the driver does (12 bits: 0.24 mA a
      code);
    - 5/3 on/off valve: ``Discrete(3, start=-1)``, the command itself: -1 towards B, 0 closed
      centre, 1 towards A; 5/2 valve: ``Discrete(2)``, 0 for -1 and 1 for +1.

    Reward per step: ``-|x - target|`` in the axis' unit (``x`` the true position after the
    period, not the encoder's), minus ``air_weight`` times the air drawn from the supply in that
    period, normal litres (DIN 1343). An episode ended by failure (below) adds the penalty of
    spending every remaining step at the range's full error, ``-(hi - lo)`` per step, so that
    ending it early never pays.

    Terminated: settled, ``|x - target| <= band`` for ``settle_time_s`` on end (``info["settled"]``);
    or failed: the axis leaves its range by more than its band (``[lo - band, hi + band]``) or is at
    a rigid end stop (struck, or pushed against it; ``info["out_of_range"]``), if ``range_fails``,
    or the simulation diverges (MuJoCo's or the layer's check, ``info["error"]`` says what and when;
    the observation is then the last good one).
    Truncated: ``duration_s`` of simulated time reached.

    Args:
      scene: a scene name (``pneumanip scenes``), the path of a ``.toml`` scene file, or a Scene.
      axis: the axis the agent drives (default: the scene's main axis).
      controller: the scene's controller for its other axes (default: the scene's); the agent's
        command replaces its command for ``axis``, and a controller of ``axis`` alone is not run.
      set: ``--set`` overrides, path -> value (``{"payload_kg": "60kg"}``: text with units, or SI
        numbers), applied and validated as ``pneumanip run --set`` does (:meth:`Scene.configure`).
      duration_s: the episode's simulated time, s (default the scene's: 2 s for the gantry).
      target, start: the axis' default set-point and start, SI or text with units (default the
        scene's task); ``reset(options={"target": ..., "start": ...})`` overrides them per episode.
      target_range: ``(lo, hi)``: draw every episode's target uniformly from it with the env's
        ``np_random`` (``reset(seed=...)``), unless ``options`` names one.
      band: the settling band, the axis' unit (default the axis' own: 0.3 mm for the gantry's X).
      settle_time_s: time inside the band that ends the episode; None: never end on settling.
      range_fails: whether leaving the range ends the episode as failed. Default: yes on a
        proportional valve's axis, a servo axis that must not strike its stops (the gantry's X);
        no on an on/off valve's, which is driven against them (the gantry's Y strikes its stop
        2.2 mm deep at full speed, MuJoCo's soft limit).
      air_weight: reward lost per normal litre of air drawn, the axis' unit per litre (default 0: the
        position alone, as the scenes' own metrics judge a move).

    Seeds: ``reset(seed=s)`` seeds the simulation as ``pneumanip run --seed s`` does (the sensor
    noise, the layer's per-run variation) and ``np_random``; a reset without a seed draws the
    simulation's seed from ``np_random``, so a seeded sequence of episodes repeats.
    """

    metadata = {"render_modes": []}

    def __init__(self, scene: str | Scene = "gantry", axis: str | None = None, *, controller: str | None = None,
                 set: dict | None = None, duration_s: float | None = None, target=None, start=None,
                 target_range: tuple | None = None, band: float | None = None,
                 settle_time_s: float | None = SETTLE_TIME_S, range_fails: bool | None = None, air_weight: float = 0.0,
                 render_mode: str | None = None):
        from pneumanip.params import checks as v
        from pneumanip.scenes import get_scene

        f = "PneumaticAxisEnv"
        if isinstance(scene, str):
            scene = get_scene(scene)
        elif not isinstance(scene, Scene):
            raise ArgumentTypeError(f"{f}(): scene must be a scene name, a .toml path or a Scene, got "
                                    f"{type(scene).__name__}")
        self.scene = scene
        self.axis = scene.axis(scene.main_axis if axis is None else axis)
        self.controller = scene.check_controller(controller)
        v.arg_mapping(f, "set", set)
        self.config = scene.configure(dict(set or {}))
        self.period_s = scene.control_period_s
        self.duration_s = check_duration(scene.duration_s if duration_s is None
                                         else v.arg_number(f, "duration_s", duration_s))
        self.nstep = int(round(self.duration_s / self.period_s))
        if self.nstep < 1:
            raise ConfigError(f"{f}(): duration_s must be at least one control period ({self.period_s:g} s), "
                              f"got {self.duration_s:g}")
        a = self.axis
        self.band = float(a.band if band is None else self._value("band", band))
        if not self.band > 0:
            raise ConfigError(f"{f}(): band must be positive, got {band!r}")
        if settle_time_s is not None:
            v.arg_number(f, "settle_time_s", settle_time_s, positive=True)
        self.settle_time_s = settle_time_s
        self._settle_n = math.inf if settle_time_s is None else max(1, round(settle_time_s / self.period_s))
        self.air_weight = float(v.arg_number(f, "air_weight", air_weight))
        if not (math.isfinite(self.air_weight) and self.air_weight >= 0):
            raise ConfigError(f"{f}(): air_weight must be a finite number >= 0, got {air_weight!r}")
        if render_mode is not None:
            raise ConfigError(f"{f}(): render_mode must be None (no rendering; record a run with pneumanip run "
                              f"--rrd), got {render_mode!r}")
        self.render_mode = None
        starts, targets = scene.default_task()
        self.default_start = self._position("start", starts[a.name] if start is None else start)
        self.default_target = self._position("target", targets[a.name] if target is None else target)
        self.target = self.default_target
        """The running episode's set-point, the axis' unit."""
        self.target_range = None
        if target_range is not None:
            if not isinstance(target_range, (tuple, list)) or len(target_range) != 2:
                raise ArgumentTypeError(f"{f}(): target_range must be (low, high), got {target_range!r}")
            lo, hi = (self._position("target_range", x) for x in target_range)
            if not lo < hi:
                raise ConfigError(f"{f}(): target_range must have low < high, got ({lo:g}, {hi:g}) {a.unit}")
            self.target_range = (lo, hi)
        drive = self.config["drives"][a.drive]
        self.valve = drive.valve
        self.encoder, self.pressure_sensor = scene.sensors(self.config, a.name)
        self.encoder_resolution = self.encoder.resolution_m
        if self.valve.kind == PROPORTIONAL:
            self.action_space = spaces.Box(0.0, self.valve.full_scale_ma, shape=(1,), dtype=np.float64)
            self.commands = None
        elif self.valve.positions == 3:
            self.action_space = spaces.Discrete(3, start=-1)
            self.commands = (-1.0, 0.0, 1.0)
        else:
            self.action_space = spaces.Discrete(2)
            self.commands = (-1.0, 1.0)
        if range_fails is not None and not isinstance(range_fails, bool):
            raise ArgumentTypeError(f"{f}(): range_fails must be True, False or None, got {range_fails!r}")
        self.range_fails = self.valve.kind == PROPORTIONAL if range_fails is None else range_fails
        w, p_max = a.hi - a.lo, PRESSURE_BOUND * drive.supply_pa
        self.observation_space = spaces.Box(np.array([a.lo - w, 0.0, 0.0, a.lo]),
                                            np.array([a.hi + w, p_max, p_max, a.hi]), dtype=np.float64)
        self._obs_lo, self._obs_hi = self.observation_space.low.tolist(), self.observation_space.high.tolist()
        self._levels = float(self.valve.levels) if self.valve.kind == PROPORTIONAL else None
        scene.build([self.config], seeds=np.zeros(1, np.int64))  # what only a build checks (a payload's range): now
        self._episode = None

    # ------------------------------------------------------------------
    def _value(self, what: str, value) -> float:
        """``value`` (SI, or text with units) as a number in the axis' unit."""
        from pneumanip.params.units import axis_dimension, parse_value

        if isinstance(value, str):
            return parse_value(value, what=what, dimension=axis_dimension(self.axis.unit))
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ArgumentTypeError(f"PneumaticAxisEnv: {what} must be a number or text with a unit, got "
                                    f"{type(value).__name__}")
        return float(value)

    def _position(self, what: str, value) -> float:
        x = self._value(what, value)
        self.scene.check_positions({self.axis.name: x}, what)
        return x

    def _observe(self) -> np.ndarray:
        io = self._io
        io.sample()
        p = io.pressures()[0]
        lo, hi = self._obs_lo, self._obs_hi
        return np.array([min(max(float(x), lo[k]), hi[k]) for k, x in enumerate((io.position()[0], p[0], p[1]))]
                        + [self.target])

    def _info(self, **more) -> dict:
        ep = self._episode
        return {"time_s": ep.sim.time, "position": float(ep.sim.qpos[0, self._qi]),
                "error": float(ep.sim.qpos[0, self._qi] - self.target),
                "air_nl": float(mass_to_normal_litres(self._air_kg - self._air0_kg)),
                "seed": self._seed, **more}

    # ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode: the scene built afresh with the start and target (``options``: ``"target"``,
        ``"start"``, SI or text with units), seeded by ``seed`` (see the class docstring)."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"target", "start"})
        if unknown:
            raise ConfigError(f"reset(): unknown option {unknown[0]!r} (options: target, start)")
        a = self.axis
        if "target" in options:
            target = self._position("target", options["target"])
        elif self.target_range is not None:
            target = float(self.np_random.uniform(*self.target_range))
        else:
            target = self.default_target
        start = self._position("start", options["start"]) if "start" in options else self.default_start
        if seed is not None:
            self._seed = int(seed)
            if not 0 <= self._seed < 2**63:
                raise ConfigError(f"reset(): seed must be in [0, 2^63), got {seed}")
        else:
            self._seed = int(self.np_random.integers(0, 2**63 - 1))
        starts, targets = self.scene.default_task()
        starts, targets = {**starts, a.name: start}, {**targets, a.name: target}
        seeds = np.array([self._seed], dtype=np.int64)
        ep = start_episode(self.scene, [self.config], self.config, self.controller, starts, targets, seeds)
        sim = ep.sim
        io = AxisIO(sim, a.drive, a.joint, self.encoder, self.pressure_sensor, seeds,
                    channel=4 * self.scene.axes.index(a), axis=a.name)
        agent = _Agent(io, sim.layer.cmd[:, io.j])
        ep.controllers = {label: c for label, c in ep.controllers.items() if tuple(c.axes) != (a.name,)}
        ep.controllers["agent"] = agent  # last: its command replaces the others' for the axis
        self._episode, self._io, self._agent, self.target = ep, io, agent, target
        self._qi = io.qi
        self._k, self._inside, self._done = 0, 0, False
        self._air0_kg = self._air_kg = float(sim.air_drawn_kg()[0])
        self._obs = self._observe()
        return self._obs.copy(), self._info()

    def step(self, action):
        """One control period under ``action`` (see the class docstring)."""
        if self._episode is None:
            raise gymnasium.error.ResetNeeded("step() before reset(): call reset() first")
        if self._done:
            raise gymnasium.error.ResetNeeded("step() after the episode ended: call reset() first")
        self._agent.command[:] = self._command(action)
        ep, a = self._episode, self.axis
        error = None
        self._k += 1
        try:
            ep.control_period()
            if self._k >= self.nstep:
                ep.sim.check_warnings()
        except SimulationDiverged as exc:
            error = str(exc)
        if error is None:
            air_kg = float(ep.sim.air_drawn_kg()[0])
            air = float(mass_to_normal_litres(air_kg - self._air_kg)) if self.air_weight else 0.0
            self._air_kg = air_kg
        x = float(ep.sim.qpos[0, self._qi])
        e = abs(x - self.target)
        if error is None and math.isfinite(x):
            self._obs = self._observe()
            reward = -e - self.air_weight * air
        else:
            error = error or f"the axis position is {x} at t = {ep.sim.time:.4f} s"
            reward = 0.0
        stop = ep.sim.layer.end_stop(a.drive) or (-math.inf, math.inf)
        out = error is None and self.range_fails and not (a.lo - self.band <= x <= a.hi + self.band
                                                          and stop[0] < x < stop[1])
        self._inside = self._inside + 1 if e <= self.band else 0
        settled = error is None and self._inside >= self._settle_n
        failed = error is not None or out
        if failed:
            reward -= (a.hi - a.lo) * (self.nstep - self._k + (error is not None))
        terminated = failed or settled
        truncated = not terminated and self._k >= self.nstep
        self._done = terminated or truncated
        more = {"settled": settled, "out_of_range": out}
        if error is not None:
            more["error"] = error
        return self._obs.copy(), float(reward), terminated, truncated, self._info(**more)

    def _command(self, action) -> float:
        """The valve command of ``action``: a DAC code (proportional), -1/0/1 (on/off)."""
        if self.commands is None:
            current_ma = np.asarray(action, dtype=float).reshape(-1)
            if current_ma.shape != (1,) or not math.isfinite(current_ma[0]):
                raise ConfigError(f"step(): action must be one finite current in mA ([0, {self.valve.full_scale_ma:g}]"
                                  f"), got {action!r}")
            # ProportionalValve.code for one current, without numpy's per-call cost (tests/test_gym.py compares)
            levels = self._levels
            return min(max(float(round(float(current_ma[0]) / self.valve.full_scale_ma * levels)), 0.0), levels)
        k = np.asarray(action).reshape(-1)
        if k.shape != (1,) or not self.action_space.contains(np.int64(k[0])) or k[0] != int(k[0]):
            raise ConfigError(f"step(): action must be one of {self.action_space}, got {action!r}")
        return self.commands[int(k[0]) - int(self.action_space.start)]


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="pneumanip.gym:PneumaticAxisEnv")


__all__ = ["ENV_ID", "SETTLE_TIME_S", "PneumaticAxisEnv"]
