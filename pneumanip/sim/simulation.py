"""Stepping MuJoCo and the pneumatic layer together, one or many simulations.

Each step is: the layer (and, every control period, the controllers) at the
current state, then ``mj_step``, whose constraints are built with the friction
envelope the layer has just written. Pistons on hinge or slide joints are read
from ``qpos``/``qvel``, which are current after ``mj_step``; derived fields
(``xpos``, sensors) are, as with ``mj_step``, those of the step's start. A drive
on any other transmission (tendon, slider-crank) needs MuJoCo's
``actuator_length`` at the new state: then each step adds the position and
velocity stages (in a persistent batch, which keeps them between calls).

The steps of one call (a control period) are one compiled loop of the layer and
MuJoCo's C ``mj_step`` (:meth:`PneumaticLayer.steps_with_mujoco`): called
through ctypes with the ``MjData`` of one simulation, and for many run by
MuJoCo's C batch on its own threads (``mjb_apply``, :mod:`pneumanip._native.mjbatch`),
each simulation's layer inside its thread. The same function either way, so a
batch equals its simulations run one at a time, bit for bit. Both paths expose
the same ``(nsim, ...)`` arrays, so everything above this module is one code path.
One simulation or a batch can go further (:meth:`Simulation.periods`): many control
periods in one C call, each the controllers' compiled updates and then the loop
(:mod:`pneumanip.sim.periods`; a batch's through ``mjb_apply``), the same calls as
from Python.
"""

import contextlib
import copy
import ctypes

import mujoco
import numpy as np

from pneumanip._native.mjbatch import CBatch
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.layer import PneumaticLayer
from pneumanip.errors import ConfigError, SimulationDiverged

_WARNING_NAMES = [mujoco.mjtWarning(i).name for i in range(mujoco.mjtWarning.mjNWARNING.value)]
# warnings that invalidate a run; the others (e.g. inertia) are reported at load
_FATAL = [
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
]
_FATAL_INDEX = np.array([int(w) for w in _FATAL])


_zero_clock = None


@contextlib.contextmanager
def stage_timers_off():
    """MuJoCo's stage timers off while the block steps: the physics is the same, ``d.timer`` reads zero.

    MuJoCo 4 times every stage of each step with its own clock (``d.timer``), about 30 clock reads per
    ``mj_step``: 0.75 us of the gantry's 4.7 us and of bench.xml's 2.2 us on this project's machine
    (benchmarks/bench_layer.py). Here its clock (``mjcb_time``) is a C function returning 0 until the block
    ends. A clock already set (the user's own) is left as it is; the batch's threads read the same one.
    """
    global _zero_clock
    if mujoco.get_mjcb_time() is not None:
        yield
        return
    if _zero_clock is None:
        from pneumanip._native import objects as _native

        _zero_clock = _native.from_ir("pneumanip_zero_clock", "define double @pneumanip_zero_clock() {\n"
                                      "  ret double 0.0\n}\n", "float64()").ctypes
    mujoco.set_mjcb_time(_zero_clock)
    try:
        yield
    finally:
        if mujoco.get_mjcb_time() is _zero_clock:  # unless someone set their own clock meanwhile
            mujoco.set_mjcb_time(None)


def contacts_possible(model: mujoco.MjModel) -> bool:
    """Whether MuJoCo's collision stage can ever find a contact in ``model``: an explicit pair, a flex, or two
    geoms one of whose ``contype`` shares a bit with the other's ``conaffinity`` (MuJoCo's filter)."""
    if model.npair or model.nflex:
        return True
    ct, ca = model.geom_contype.astype(np.int64), model.geom_conaffinity.astype(np.int64)
    for bit in range(32):
        a, b = np.flatnonzero(ct & (1 << bit)), np.flatnonzero(ca & (1 << bit))
        if a.size and b.size and not (a.size == b.size == 1 and a[0] == b[0]):  # a geom never meets itself
            return True
    return False


def clock_after(clock: float, n: int, inc: float) -> float:
    """``clock`` after ``n`` periods adding ``inc`` each, one at a time as :meth:`Simulation.step` adds them: the same
    bits, since ``np.add.accumulate`` adds in order (2000 periods: about 10 us, where a Python loop takes 60)."""
    if n < 16:
        for _ in range(n):
            clock += inc
        return clock
    terms = np.full(n + 1, inc)
    terms[0] = clock
    return float(np.add.accumulate(terms)[-1])


def _since_check_after(since: int, n: int, every: int, check_every: int) -> int:
    """The steps since the last warnings check after ``n`` periods of ``every`` steps, each adding ``every`` and
    a check (in C, none new) restarting the count once it reaches ``check_every``."""
    if n == 0:
        return since
    first = max(1, -(-(check_every - since) // every))  # the periods to the first check
    if n < first:
        return since + n * every
    return (n - first) % -(-check_every // every) * every


class Simulation:
    """``nsim`` simulations of ``model`` driven by pneumatic ``drives``.

    Args:
      model: the MjModel; copied, so per-simulation writes never touch it. Where no two of its geoms can
        collide (:func:`contacts_possible`), the copy's collision stage is off (``mjDSBL_CONTACT``): it
        would find nothing, at 5-7 % of ``mj_step``; the same bits. Decided here: geoms made to collide
        afterwards (``sim.model.geom_contype``) need a new Simulation.
      drives: the pneumatic drives, bound to actuators by name.
      nsim: number of simulations.
      nthread: threads of the batch (0: all cores); unused for one simulation.
      nsubstep: chamber substeps per MuJoCo step.
      seeds: ``(nsim,)`` seeds of the per-run variation of the layer (default 0, 1, ...).
      keyframe: name of the keyframe to start from, or None for the model's defaults.
      rigid_stops: the drives' joints' ranges as the layer's rigid end stops, or (False) MuJoCo's limits.
      sleep: idle drives sleep (the layer's :attr:`~pneumanip.actuators.layer.PneumaticLayer.sleep`: True, False
        or drive names), and, where the model has MuJoCo's island sleeping on (``mjENBL_SLEEP``), a tree whose
        drives all sleep sleeps in MuJoCo too (:meth:`~pneumanip.actuators.layer.PneumaticLayer.let_trees_sleep`,
        decided here: it shapes the copy and the batch); False steps every drive and every drive's tree at every
        step.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        drives: list[PneumaticDrive],
        *,
        nsim: int = 1,
        nthread: int = 0,
        nsubstep: int = 2,
        seeds=None,
        keyframe: str | None = "home",
        rigid_stops: bool = True,
        sleep: bool | list[str] = False,
    ):
        self.model = copy.copy(model)
        if not contacts_possible(self.model):
            self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        self.nsim = nsim
        self.layer = PneumaticLayer(self.model, drives, nsim=nsim, nsubstep=nsubstep, seeds=seeds,
                                    rigid_stops=rigid_stops, sleep=sleep)
        islands_sleep = bool(self.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)
        self.sleeping_trees = self.layer.let_trees_sleep() if sleep and islands_sleep else ()
        """The ids of the kinematic trees that may sleep in MuJoCo once all their drives sleep."""
        if islands_sleep and not self.layer.a_tree_may_sleep():  # nothing would: a batch need not keep its MjData
            self.model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
            islands_sleep = False
        from pneumanip._native.mjbatch import field_offsets

        field_offsets()  # what the compiled loop reads, found once per process, now: not in a run's first step
        self.dt = float(self.model.opt.timestep)
        # MuJoCo's warning counters are read every check_every steps (and by check_warnings())
        self.check_every = max(1, int(round(0.01 / self.dt)))
        self._key = -1
        if keyframe is not None:
            self._key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if self._key < 0:
                keys = [self.model.key(i).name for i in range(self.model.nkey)]
                raise ConfigError(f"keyframe {keyframe!r} not in the model (keyframes: {keys})")
        if nsim == 1:
            self.data = mujoco.MjData(self.model)
            self.batch = None
            d, m = self.data, self.model
            self.qpos, self.qvel = d.qpos[None, :], d.qvel[None, :]
            self.ctrl = d.ctrl[None, :]
            self.alen, self.avel = d.actuator_length[None, :], d.actuator_velocity[None, :]
            self.fdof, self.ften = m.dof_frictionloss[None, :], m.tendon_frictionloss[None, :]
            self.sensordata = d.sensordata[None, :]
            self.xpos, self.xquat = d.xpos[None], d.xquat[None]
        else:
            self.data = None
            # pistons on joints are read from qpos/qvel, so the batch need not keep derived fields
            # current; other transmissions need actuator_length after each step: a persistent batch;
            # so does island sleeping, whose state (which bodies sleep, for how long) lives in mjData
            persistent = not self.layer.joint_mode or islands_sleep
            b = self.batch = CBatch(self.model, nsim=nsim, nthread=nthread, persistent=persistent)
            self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
            self.alen, self.avel = b.bind("actuator_length"), b.bind("actuator_velocity")
            self.fdof = b.expand("dof_frictionloss")
            self.ften = b.expand("tendon_frictionloss") if self.model.ntendon else np.zeros((nsim, 0))
            self.sensordata = b.bind("sensordata")
            self.xpos, self.xquat = b.bind("xpos"), b.bind("xquat")
            self._time = b.bind("time")
        self.reset()

    # --------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time, s (every simulation of a batch shares it; a reset one restarts)."""
        return float(self.data.time) if self.batch is None else float(self._time.min())

    def times(self) -> np.ndarray:
        """``(nsim,)`` each simulation's MuJoCo time, a live view (:attr:`time` is their earliest)."""
        if self.batch is not None:
            return self._time
        from pneumanip._native.mjbatch import field_offsets

        cell = (ctypes.c_double * 1).from_address(self.data._address + field_offsets()["d.time"])
        return np.frombuffer(cell, np.float64)

    def qpos_index(self, joint: str) -> int:
        """Address in ``qpos`` of ``joint``'s (first) coordinate."""
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if jid < 0:
            names = [self.model.joint(i).name for i in range(self.model.njnt)]
            raise ConfigError(f"joint {joint!r} not in the model (joints: {', '.join(names)})")
        return int(self.model.jnt_qposadr[jid])

    def expand(self, field: str) -> np.ndarray:
        """A model field with per-simulation values, ``(nsim, ...)``, live.

        For one simulation this is the (copied) model's own array.
        """
        if self.batch is None:
            return getattr(self.model, field)[None]
        return self.batch.expand(field)

    def reset(self, qpos: np.ndarray | None = None) -> None:
        """Back to the keyframe (or ``qpos``, ``(nsim, nq)``), valves at null, chambers initial."""
        if self.batch is None:
            if self._key >= 0:
                mujoco.mj_resetDataKeyframe(self.model, self.data, self._key)
            else:
                mujoco.mj_resetData(self.model, self.data)
            if qpos is not None:
                self.qpos[:] = qpos
            mujoco.mj_forward(self.model, self.data)
        else:
            stage = mujoco.mjtStage.mjSTAGE_NONE if qpos is not None else mujoco.mjtStage.mjSTAGE_ACC
            self.batch.reset(keyframe=self._key, stage=stage)
            if qpos is not None:
                self.qpos[:] = qpos
                self.batch.forward()
        self.layer.reset()
        self._nwarn = np.zeros((self.nsim, len(_FATAL)), np.int64)
        self._since_check = 0
        self._clock = self.time  # what the time should be; MuJoCo's own restarts on a reset

    def step(self, nstep: int = 1) -> None:
        """Advance every simulation by ``nstep`` MuJoCo steps with the current valve commands."""
        layer = self.layer
        pos = self.qpos if layer.joint_mode else self.alen  # for the masses of the first step after a reset
        if self.batch is None:  # one compiled loop of layer.step and mj_step
            layer.steps_with_mujoco(self.model, self.data, nstep, pos)
        else:  # the same loop, in the batch's threads
            layer.steps_in_batch(self.batch, nstep, pos)
        self._clock += nstep * self.dt
        self._since_check += nstep
        # MuJoCo resets a simulation whose state goes bad (its time restarts): look at once
        if self._since_check >= self.check_every or self.time < self._clock - 0.5 * self.dt:
            self.check_warnings()

    def air_drawn_kg(self) -> np.ndarray:
        """``(nsim,)`` air drawn from the supply by all drives so far, kg, a sleeping drive's counted to the last step
        as an awake drive's is: its chambers brought there (the compiled loop called for no step) and the layer's
        state then put back as it was, so reading it changes nothing that follows."""
        layer = self.layer
        if layer.ndrive == 0 or layer._fresh or not layer.state("asleep").any():
            return layer.supply_mass()
        saved = layer.snapshot()
        if self.batch is None:
            layer.steps_with_mujoco(self.model, self.data, 0, self.qpos if layer.joint_mode else self.alen)
        else:
            layer.steps_in_batch(self.batch, 0, self.qpos if layer.joint_mode else self.alen)
        drawn = layer.supply_mass()
        layer.restore(saved)
        return drawn

    def periods(self, calls: list, qidx, t_log: np.ndarray, pos: np.ndarray, extra=(), xlog=None):
        """Control periods of this simulation or batch in one C call each chunk: a
        :class:`pneumanip.sim.periods.Periods` of the period's compiled ``calls`` (the controllers'
        ``native_calls``), logging ``qpos[qidx]`` and the time into ``t_log``, ``pos`` (and ``extra`` into
        ``xlog``, as ``Periods`` says); run with :meth:`run_periods`."""
        from pneumanip.sim.periods import Periods

        self.layer._frame_for(1, self.qpos if self.layer.joint_mode else self.alen)  # the loop and its frame, made once
        return Periods(self, calls, qidx, t_log, pos, extra, xlog, fatal=_FATAL_INDEX)

    def run_periods(self, periods, every: int, n: int, row: int) -> tuple[int, Exception | None]:
        """``n`` control periods of ``every`` steps with ``periods`` (:meth:`periods`), logged from ``row + 1``:
        ``(done, error)``, the periods completed as :meth:`step` would count them and the exception it would
        have raised after them (or None). MuJoCo's warnings are read in C where :meth:`step` reads them."""
        from pneumanip.sim.periods import BATCH_FAILED, CALL_RAISED, LAYER_FAILED, WARNED

        layer = self.layer
        layer._frame_for(every, self.qpos if layer.joint_mode else self.alen, periods=True)
        done, status, which = periods.run(n, every, row, self._since_check)
        self._clock = clock_after(self._clock, done, every * self.dt)
        self._since_check = _since_check_after(self._since_check, done, every, self.check_every)
        # a period that did not complete raised before step()'s checks (the completed ones had none new, but a
        # last one that found one, or where MuJoCo reset a simulation, which completes its period)
        if status in (LAYER_FAILED, BATCH_FAILED):  # the layer stopped: its error, as steps_with_mujoco raises it
            try:
                if status == BATCH_FAILED:
                    self.batch._check(which, "the layer's step")
                layer._check(lambda i: float(self.data.time) if self.batch is None else float(self._time[i]))
            except SimulationDiverged as exc:
                return done, exc
        if status == CALL_RAISED:  # as NativeCall raises it
            return done, RuntimeError(f"{periods.functions[which].__name__} raised an exception inside its compiled "
                                      "code (numba printed it above)")
        if done and (status == WARNED or self.time < self._clock - 0.5 * self.dt):
            try:
                self.check_warnings()
            except SimulationDiverged as exc:
                return done - 1, exc
        return done, None

    def warnings(self) -> np.ndarray:
        """``(nsim, nfatal)`` counts of the MuJoCo warnings that invalidate a run."""
        if self.batch is None:  # MjData's warning counts as a live array (5 us less than reading each)
            return self.data.warning.number[_FATAL_INDEX][None]
        return self.batch.warning[:, _FATAL_INDEX, 1]  # (lastinfo, number)

    def check_warnings(self) -> None:
        """Raise :class:`SimulationDiverged` if MuJoCo warned since the last check."""
        self._since_check = 0
        now = self.warnings()
        new = now > self._nwarn
        if new.any():
            i, k = np.argwhere(new)[0]
            self._nwarn[:] = now  # in place: compiled periods read it
            raise SimulationDiverged(
                f"simulation {i}: MuJoCo warning {_FATAL[k].name} by t = {self._clock:.4f} s (MuJoCo reset it)",
                time=self._clock, sim=int(i), what=_FATAL[k].name,
            )
