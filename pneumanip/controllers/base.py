"""What every axis controller shares: sensing, the valve's current map, the DAC.

An axis controller runs every control period on ``nsim`` simulations at once.
It sees what a microcontroller sees: encoder counts (and, where fitted,
pressure readings) in, valve commands out (DAC codes for a proportional
valve, -1/0/1 for an on/off valve), written into ``sim.layer.cmd``. The
per-period work is compiled (numba) so a controller costs about a
microsecond, not the tens a chain of small numpy calls would.
"""

import abc
import dataclasses
import math
from collections.abc import Callable

import numpy as np

from pneumanip._native.jit import Lazy, compiled, njit
from pneumanip._native.objects import NativeCall
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.sensors import Encoder, PressureSensor, gaussian, quantise
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.errors import ConfigError


class AxisIO:
    """One axis' sensors and valve, bound to a simulation.

    Args:
      sim: the Simulation.
      drive: name of the drive.
      joint: name of the joint the encoder reads.
      encoder: the encoder (its resolution in the joint's unit: m or rad).
      pressure: the pressure sensors on both chambers, or None.
      seeds: ``(nsim,)`` noise seeds.
      channel: first noise channel of this axis (distinct per axis).
      axis: the scene axis' name (default: the drive's).
    """

    def __init__(self, sim, drive: str, joint: str, encoder: Encoder, pressure: PressureSensor | None,
                 seeds: np.ndarray, channel: int, axis: str | None = None):
        self.sim = sim
        self.name = drive
        self.axis = drive if axis is None else axis
        self.joint = joint
        self.j = sim.layer.index(drive)
        self.drives = tuple(sim.layer.drive(drive, i) for i in range(sim.nsim))
        """``(nsim,)`` the drive as each simulation has it (values may differ per simulation)."""
        import mujoco

        jid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if jid < 0:
            raise ConfigError(f"joint {joint!r} not in the model")
        self.qi = int(sim.model.jnt_qposadr[jid])
        self.encoder, self.pressure = encoder, pressure
        self.p_a = sim.layer.state("p_a_pa", drive)
        self.p_b = sim.layer.state("p_b_pa", drive)
        self.seeds = np.asarray(seeds, dtype=np.uint64)
        self.channel = channel
        self.noise = np.zeros((sim.nsim, 3))
        self._x, self._p = np.zeros(sim.nsim), np.zeros((sim.nsim, 2))  # the readings' buffers
        self._count = np.zeros(sim.nsim, np.int64)  # the periods sampled: the noise's counter, a cell for each
        # simulation, so compiled code counts too, for all at once (native_calls) or each on its own (native_calls_of)

    @property
    def counter(self) -> int:
        """The periods sampled so far: the noise draw's counter (:func:`~pneumanip.actuators.sensors.gaussian`)."""
        return int(self._count[0])

    @counter.setter
    def counter(self, value: int) -> None:
        self._count[:] = value

    def _channels(self) -> tuple[int, int]:
        """``(first, last)``: the noise channels drawn, ``first <= c < last``, as the sensors are now (a controller may
        fit its own pressure sensors): 0 the encoder's, 1 and 2 the pressure sensors', each where its sensor is
        noisy. A noiseless sensor's reading adds ``0 x`` its channel, so what the channel holds does not matter."""
        first = 0 if self.encoder.noise_m else 1
        last = 3 if self.pressure is not None and self.pressure.noise_pa else 1
        return first, max(first, last)

    @property
    def drive(self) -> PneumaticDrive:
        """The drive, shared by every simulation; ConfigError if its values differ between them."""
        d0 = self.drives[0]
        if any(d is not d0 and d != d0 for d in self.drives[1:]):  # simulations mostly share the drive itself
            raise ConfigError(f"drive {self.name!r} differs between simulations, and this controller is designed "
                              "for one drive per batch: vary only what it does not read, or run one batch per value")
        return d0

    def shared(self, what: str, value):
        """``value(drive)``, which every simulation's drive must give alike (a controller's design input).

        Raises:
          ConfigError: naming ``what`` when the simulations' drives give different values.
        """
        v0 = value(self.drives[0])
        for d in self.drives[1:]:
            if d is not self.drives[0] and not np.array_equal(np.asarray(value(d)), np.asarray(v0)):
                raise ConfigError(f"drive {self.name!r}: {what} differs between simulations; the controller is "
                                  f"designed for one value, so it cannot vary per simulation (run one batch per value)")
        return v0

    def sample(self) -> None:
        """Draw this period's sensor noise, if any sensor is noisy."""
        _sample(self.seeds, self._count, self.channel, self.noise, *self._channels())

    def native_calls(self) -> list | None:
        """:meth:`sample` as the compiled call it makes (:meth:`Controller.native_calls`), or None; valid while the
        sensors stay as they are."""
        return bind(_sample, self.seeds, self._count, self.channel, self.noise, *self._channels())

    def native_calls_of(self, sim: int) -> list | None:
        """As :meth:`native_calls`, for simulation ``sim`` alone (its seed, counter and noise row)."""
        i = slice(sim, sim + 1)
        return bind(_sample, self.seeds[i], self._count[i], self.channel, self.noise[i], *self._channels())

    def native_calls_each(self, nsim: int) -> list | None:
        """:meth:`native_calls_of` of every simulation, made at once (:func:`bind_each`)."""
        return bind_each(_sample, nsim, EachSim(self.seeds), EachSim(self._count), self.channel, EachSim(self.noise),
                         *self._channels())

    def position(self) -> np.ndarray:
        """``(nsim,)`` encoder reading: whole counts times the resolution."""
        _read_encoder(self.sim.qpos, self.qi, self.encoder.resolution_m, self.encoder.noise_m, self.noise, self._x)
        return self._x.copy()  # the same array to the compiled call each time (its words kept), a copy out

    def pressures(self) -> np.ndarray:
        """``(nsim, 2)`` chamber pressure readings (A, B), Pa absolute."""
        _read_pressures(self.p_a, self.p_b, self.pressure.resolution_pa, self.pressure.noise_pa, self.noise, self._p)
        return self._p.copy()

    def write(self, cmd: np.ndarray) -> None:
        """Set this axis' valve command for every simulation."""
        self.sim.layer.cmd[:, self.j] = cmd


@njit(cache=True, any_layout=True)  # called from Python and from the compiled control periods: compiled ahead
def _sample(seeds, count, channel, noise, first, last):
    """The next period's draw of channels ``first <= c < last`` of ``noise``, each as ``gaussian`` of all of them;
    ``count`` the simulations' counters, one value."""
    for i in range(count.shape[0]):
        count[i] += 1
    if last > first:
        gaussian(seeds, count[0], channel + first, noise[:, first:last])


@njit(cache=True, any_layout=True)  # compiled ahead: a controller that reads its sensors from Python imports no numba
def _read_encoder(qpos, qi, res, sigma, noise, out):
    for i in range(qpos.shape[0]):
        out[i] = quantise(qpos[i, qi] + sigma * noise[i, 0], res)


@njit(cache=True, any_layout=True)
def _read_pressures(p_a, p_b, res, sigma, noise, out):
    for i in range(p_a.shape[0]):
        out[i, 0] = quantise(p_a[i] + sigma * noise[i, 1], res)
        out[i, 1] = quantise(p_b[i] + sigma * noise[i, 2], res)


def bind(function, *args) -> list | None:
    """``[function.bind(*args)]`` where ``function`` is compiled ahead (a
    :class:`~pneumanip._native.objects.NativeCall`, which it is once called from Python), else None: a
    controller's :meth:`Controller.native_calls`."""
    if isinstance(function, Lazy) and function._real is None:  # not yet called from Python: compiled for no
        return None  # arguments yet (and asking would import numba)
    function = compiled(function)  # a lazy function: what it became
    return [function.bind(*args)] if isinstance(function, NativeCall) else None


class EachSim:
    """An argument of a call bound for every simulation at once (:func:`bind_each`): an array of a row per
    simulation, of which simulation ``i`` gets rows ``i:i + 1``."""

    __slots__ = ("array",)

    def __init__(self, array: np.ndarray):
        self.array = array


EACH = EachSim
"""What :meth:`Controller.rows_of` takes to mark every per-simulation argument for :func:`bind_each`."""


def bind_each(function, nsim: int, *args) -> list | None:
    """``[bind(function, *args of simulation i) for i in range(nsim)]``, an :class:`EachSim` argument being its
    array's rows ``i:i + 1`` for simulation ``i``: the same rows, written in one go
    (:meth:`~pneumanip._native.objects.NativeCall.bind_each`); None where ``function`` is not compiled ahead."""
    if isinstance(function, Lazy) and function._real is None:
        return None
    function = compiled(function)
    if not isinstance(function, NativeCall):
        return None
    each = tuple(isinstance(a, EachSim) for a in args)
    calls = function.bind_each(nsim, tuple(a.array if m else a for a, m in zip(args, each, strict=True)), each)
    if calls is None:
        return [bind(function, *(a.array[i:i + 1] if m else a for a, m in zip(args, each, strict=True)))
                for i in range(nsim)]
    return [[call] for call in calls]


def chain_each(*calls: list | None) -> list | None:
    """:func:`chain` of each simulation's calls, from lists of every simulation's (``bind_each``'s, a
    ``native_calls_each``'s); None where any is None."""
    if any(c is None for c in calls):
        return None
    return [[call for c in calls for call in c[i]] for i in range(len(calls[0]))] if calls else []


def chain(*calls: list | None) -> list | None:
    """The compiled calls of a period, in order (each a :func:`bind` or an ``AxisIO.native_calls``), or None where
    any of them is None: a controller's :meth:`Controller.native_calls`."""
    return None if any(c is None for c in calls) else [call for c in calls for call in c]


def period_calls(controllers: list, nsim: int) -> list | None:
    """What a control period of ``controllers`` calls, compiled, in order: for a batch whose controllers all split
    by simulation (:meth:`Controller.native_calls_of`), one list per simulation; else one list
    (:meth:`Controller.native_calls`); None where any controller's update is more than compiled calls."""
    each = chain_each(*(c.native_calls_each(nsim) for c in controllers)) if nsim > 1 else None
    return each if each is not None else chain(*(c.native_calls() for c in controllers))


def valve_table(valve: ProportionalValve) -> np.ndarray:
    """The valve's numbers a compiled controller needs: z1..z4, null, full scale, levels."""
    return np.array([*valve.zones_ma, valve.null_ma, valve.full_scale_ma, float(valve.levels)])


@njit(cache=True)
def demand_to_code(u, vt, deadband_compensation):
    """DAC code for a signed demand ``u`` (mA of opening, ``u > 0`` towards A); see :func:`opening_to_code`."""
    if deadband_compensation:
        if u > 0.0:
            i = vt[1] - u
        elif u < 0.0:
            i = vt[2] - u
        else:
            i = vt[4]
    else:
        i = vt[4] - u
    i = min(max(i, 0.0), vt[5])
    return min(max(math.floor(i / vt[5] * vt[6] + 0.5), 0.0), vt[6])


def opening_to_code(u: np.ndarray, valve: ProportionalValve, *, deadband_compensation: bool = True) -> np.ndarray:
    """DAC codes for signed valve demands ``u`` in mA of opening (``u > 0`` opens towards A).

    With dead-band compensation the demand starts at the edge of the closed zone
    (``z2 - u`` towards A, ``z3 - u`` towards B), so the smallest demand already
    opens the valve; without it the demand is taken from the zone's centre and
    must first cross the dead band (the seed's 500-600 mA).
    """
    vt = valve_table(valve)
    u = np.asarray(u, dtype=float)
    return np.vectorize(lambda x: demand_to_code(x, vt, deadband_compensation))(u)


class Controller(abc.ABC):
    """What the episode loop asks of a controller, vectorised over the simulations.

    Attributes:
      axes: the scene axes it drives (its ``reset``/``retarget`` targets follow their order);
        empty for a sequencer, which retargets other controllers.
    """

    axes: tuple[str, ...] = ()

    @abc.abstractmethod
    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        """Start a move: ``(nsim,)`` for one axis, ``(nsim, k)`` for k axes (``(nsim, naxis)`` all, for a sequencer)."""

    @abc.abstractmethod
    def update(self, t: float) -> None:
        """One control period at simulation time ``t``: read the sensors, write the valve commands."""

    def native_calls(self) -> list | None:
        """What :meth:`update` does, as the compiled calls it makes, in order (each ``NativeCall.bind``'s
        tuple), for the episode to make them without Python (:mod:`pneumanip.sim.periods`); None (the default)
        where ``update`` does more, or its functions are not compiled ahead. Valid until the next
        :meth:`reset` or :meth:`retarget` (their arrays may be replaced)."""
        return None

    @staticmethod
    def rows_of(i):
        """A per-simulation array's rows ``i`` (a slice: a view), or, for None, the array itself: a compiled call
        made from Python packs an argument anew when it is another object than its last call's (``NativeCall``),
        so the period by period loop passes the arrays themselves; for :data:`EACH`, the array marked as every
        simulation's (:func:`bind_each`)."""
        if i is EACH:
            return EachSim
        return (lambda a: a) if i is None else (lambda a: a[i])

    def native_calls_of(self, sim: int) -> list | None:
        """As :meth:`native_calls`, for simulation ``sim`` of a batch alone: calls that read and write only its
        rows, so that each simulation can run its periods on its own (:func:`pneumanip.sim.periods.batch_periods`);
        None (the default) where the update cannot be split so."""
        return None

    def native_calls_each(self, nsim: int) -> list | None:
        """:meth:`native_calls_of` of every simulation ``0 <= i < nsim``, a list of each one's calls; None where
        any is None. A controller whose calls take its arguments' rows (:meth:`rows_of`) makes them at once
        (:func:`bind_each`)."""
        calls = [self.native_calls_of(i) for i in range(nsim)]
        return None if any(c is None for c in calls) else calls

    def retarget(self, sims: np.ndarray, target) -> None:
        """New set-points for simulations ``sims`` mid-run (``(len(sims),)``, or ``(len(sims), k)``)."""
        raise NotImplementedError(f"{type(self).__name__} cannot be retargeted mid-run")

    def signals(self) -> dict[str, np.ndarray]:
        """Per-simulation ``(nsim,)`` signals for logging."""
        return {}

    def report(self, sim: int = 0) -> dict:
        """What the controller has to say about simulation ``sim`` at the end (JSON-able); none by default."""
        return {}


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """A registered controller: how a scene builds it for its main axis.

    Attributes:
      name: its name on the command line (``--controller``) and of its branch of the tree.
      description: one line for ``pneumanip scenes``.
      make: ``make(io, config, period_s) -> Controller`` for the axis behind ``io``; ``config`` is
        the scene's tree (the controller reads its parameters at ``config[name]``).
      params: its parameter dataclass (defaults join a scene's tree under ``name``), or None.
      valve: the valve kind it drives, ``"proportional"`` or ``"on-off"``, or None for any.
      unit: the axis unit its gains are in (``"m"``, ``"rad"``) or None for either.
      pressure: whether it reads the chamber pressure sensors.
      scenes: the scenes it is limited to (a design that needs one machine's geometry), or None.
      whole_scene: it drives every axis of the scene itself (``make`` then gets a list of every
        axis' AxisIO), instead of the main axis beside the scene's own controllers.
      tuning: its default search space for ``tune``, path -> (low, high, log-scaled), or None
        (a scene's own space for it comes first).
      gains: ``gains(plant, params) -> dict``, the gains it would run with on an
        :class:`~pneumanip.controllers.plant.AxisPlant` (``scenes --describe``), or None.
    """

    name: str
    description: str
    make: Callable
    params: type | None = None
    valve: str = "proportional"
    unit: str | None = None
    pressure: bool = True
    scenes: tuple[str, ...] | None = None
    tuning: dict | None = None
    whole_scene: bool = False
    gains: Callable | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "." in self.name:
            raise ConfigError(f"ControllerSpec.name must be a non-empty name without dots, got {self.name!r}")
        if self.valve not in ("proportional", "on-off", None):
            raise ConfigError(f"ControllerSpec({self.name!r}).valve must be 'proportional', 'on-off' or None, "
                              f"got {self.valve!r}")
        if self.unit not in (None, "m", "rad"):
            raise ConfigError(f"ControllerSpec({self.name!r}).unit must be 'm', 'rad' or None, got {self.unit!r}")
        if not callable(self.make):
            raise ConfigError(f"ControllerSpec({self.name!r}).make must be callable")
