"""The layer that couples pneumatic drives to MuJoCo actuators each step.

Per MuJoCo step of length ``dt``, at the state of time ``t`` and before MuJoCo
steps to ``t + dt`` (see :mod:`pneumanip.sim.simulation`), :meth:`PneumaticLayer.step`:

1. integrates every chamber from the previous step to ``t`` in ``nsubstep``
   substeps, with the piston volumes following the previous position to this
   one linearly and each port seeing the spool through its line's delay
   (:mod:`.chamber`);
2. writes ``F(p_A, p_B) - B v(t)`` into the actuator's ``ctrl`` and the dry
   friction envelope at ``v(t)`` into the joint's or tendon's ``frictionloss``;
3. moves each valve (DAC, dither, hysteresis, spool lag) under the new
   command, which acts over the coming step, and records the spool's start and
   goal for the step.

The force is the one of the pressures at ``t``, so that with MuJoCo's semi-implicit Euler step the
coupling is the leapfrog scheme, second order in ``dt``; every input of that force is second order
or exact, each a flag of :attr:`PneumaticLayer.scheme` (``_kernel.SCHEME_ALL``), and the first step
after a reset is half a kick. After ``mj_step`` a drive's joint past its range is stopped there,
rigidly and without rebound (:meth:`PneumaticLayer._take_end_stops`). The derivation, the error
budget and the measurements: docs/physics.md, "The step". Every state is an ``(nsim, ndrive)``
array; one simulation is ``nsim = 1``.

This module is over 400 lines because the layer is one class whose parts share its arrays: the set-up
of the model's constraints on the drives' joints (dry friction, end stops), the compiled loop's frame,
the start's and the present's states, and the named views.
"""

import mujoco
import numpy as np

from pneumanip._native import jit as _jit
from pneumanip.actuators import _kernel as kernel
from pneumanip.actuators.air import R_AIR
from pneumanip.actuators.columns import PARAM_COLUMNS, STATE_COLUMNS, STRUCTURAL, Binding, actuator_of, pack
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import NMAP, run_generators, stroke_maps
from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.errors import ConfigError, SimulationDiverged
from pneumanip.params.checks import did_you_mean


def _per_sim(drives, nsim: int) -> list[list[PneumaticDrive]]:
    """``drives`` as ``nsim`` lists: one list shared by all, or one list per simulation."""
    drives = list(drives)
    if drives and not isinstance(drives[0], PneumaticDrive):
        if len(drives) != nsim:
            raise ConfigError(f"drives: one list per simulation needs {nsim} lists, got {len(drives)}")
        return [list(ds) for ds in drives]
    return [drives] * nsim


def _actuator_trees(m: mujoco.MjModel, a: int) -> list[int]:
    """The kinematic trees actuator ``a`` of ``m`` acts on, by its transmission."""
    trn, ids, kind = int(m.actuator_trntype[a]), m.actuator_trnid[a], mujoco.mjtTrn
    if trn in (int(kind.mjTRN_JOINT), int(kind.mjTRN_JOINTINPARENT)) or (trn == int(kind.mjTRN_SO3) and ids[1] < 0):
        bodies = [m.jnt_bodyid[ids[0]]]
    elif trn == int(kind.mjTRN_TENDON):
        return [int(t) for t in m.tendon_treeid[ids[0], :min(int(m.tendon_treenum[ids[0]]), 2)]]
    elif trn == int(kind.mjTRN_BODY):
        bodies = [ids[0]]
    else:  # sites: site, slider-crank, and any other a site names
        bodies = [m.site_bodyid[i] for i in ids if i >= 0]
    return [int(m.body_treeid[b]) for b in bodies if m.body_treeid[b] >= 0]


def _initial_state(d: PneumaticDrive) -> tuple:
    """A drive's start in the layer's state: ``((p_A, p_B, p_reservoir), command, ((state column, value), ...))``,
    valves at null (a 5/2 valve, which has no centre, where its pressures say: every spool column and record on that
    side)."""
    pa, pb = d.initial_pressures()
    if d.valve.kind == PROPORTIONAL:
        return (pa, pb, d.supply_pa), d.valve.code(d.valve.null_ma), ((kernel.IPLAY, d.valve.null_ma),)
    if d.valve.positions == 2:
        side = 1.0 if pa >= pb else -1.0
        cols = (kernel.SPOOL, kernel.GOAL, kernel.PENDING, kernel.S_EFF, kernel.S_EFF_B, kernel.SREF, kernel.S_BUF_A,
                kernel.S_BUF_B)
        return (pa, pb, d.supply_pa), side, tuple((c, side) for c in cols)
    return (pa, pb, d.supply_pa), 0.0, ()


_STEPPED = tuple(getattr(mujoco, f"get_mjcb_{name}") for name in ("control", "passive", "act_dyn", "act_gain",
                                                                    "act_bias", "sensor", "contactfilter"))
"""What MuJoCo's callbacks a step runs are (``mjcb_*``; its clock, ``mjcb_time``, aside: it times, it moves
nothing), each read by its getter."""
_FROZEN_SENSORS = frozenset(int(t) for t in (
    mujoco.mjtSensor.mjSENS_JOINTPOS, mujoco.mjtSensor.mjSENS_JOINTVEL, mujoco.mjtSensor.mjSENS_ACTUATORPOS,
    mujoco.mjtSensor.mjSENS_ACTUATORVEL))
"""Sensors of quantities a sleeping tree holds still."""


def _may_freeze(model: mujoco.MjModel) -> bool:
    """Whether a step of ``model`` with every tree asleep is MuJoCo's time advanced alone, as far as the model
    goes (:attr:`PneumaticLayer.frozen_steps`)."""
    opt, enable = model.opt, mujoco.mjtEnableBit
    return (bool(opt.enableflags & enable.mjENBL_SLEEP) and not opt.enableflags & enable.mjENBL_ENERGY
            and bool(opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT)  # no contacts to keep or drop
            and model.nplugin == 0 and opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
            and all(int(t) in _FROZEN_SENSORS for t in model.sensor_type))


class PneumaticLayer:
    """Pneumatic drives of ``nsim`` simulations of one MuJoCo model.

    Args:
      model: the MjModel the drives act in (read for names and transmissions).
      drives: the drives, each bound by name to one of the model's actuators; one list for
        every simulation, or ``nsim`` lists (same names and structure, values per simulation).
      nsim: number of simulations.
      nsubstep: chamber substeps per MuJoCo step (the step is the model's timestep).
      seeds: ``(nsim,)`` seeds of the per-run friction variation, one per
        simulation (default ``0, 1, ...``), so a batch equals the same runs
        one at a time.
      rigid_stops: the drives' joints' ranges as rigid, inelastic end stops (:meth:`_take_end_stops`);
        False keeps the model's own (soft) limits.
      sleep: idle drives sleep in the compiled loop (:attr:`sleep`, ``_kernel.SLEEP``); a run
        (:func:`pneumanip.episode.loop.run`) sets it, by default on.

    The kernel's arrays are private: read :meth:`state` and :meth:`param` by name; valve
    commands go to :attr:`cmd`, ``(nsim x ndrive)``: DAC codes for proportional valves,
    -1/0/1 for on/off valves. :attr:`scheme` holds the step's corrections (module docstring),
    ``_kernel.SCHEME_ALL`` by default; clearing flags is for measuring the error budget. :attr:`sleep`: idle
    drives sleep in the compiled loop's steps (:meth:`steps_with_mujoco`, :meth:`steps_in_batch`): a drive whose
    valve cannot move under its command, with its piston still, integrates its chambers over many steps at once,
    its pressures lagging by at most ``_kernel.SLEEP_P_LAG``; :meth:`step` and :meth:`state_at` bring it to the
    step. False steps every drive at every step. :meth:`let_trees_sleep` lets the drives' trees sleep in MuJoCo too.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        drives,
        *,
        nsim: int = 1,
        nsubstep: int = 2,
        seeds=None,
        rigid_stops: bool = True,
        sleep: bool = False,
    ):
        if not isinstance(nsim, int) or nsim < 1:
            raise ConfigError(f"nsim must be an integer >= 1, got {nsim!r}")
        if not isinstance(nsubstep, int) or not 1 <= nsubstep <= 1000:
            raise ConfigError(f"nsubstep must be an integer in [1, 1000], got {nsubstep!r}")
        per_sim = _per_sim(drives, nsim)
        drives = per_sim[0]
        names = [d.name for d in drives]
        if len(set(names)) != len(names):
            raise ConfigError(f"drive names must be unique, got {names}")
        for i, ds in enumerate(per_sim):
            if [d.name for d in ds] != names or [d.actuator for d in ds] != [d.actuator for d in drives]:
                raise ConfigError(f"drives of simulation {i} must have the names and actuators of simulation 0 "
                                  f"({names}), got {[d.name for d in ds]}")
        self.model = model
        self.drives_per_sim = per_sim
        self.drives = tuple(drives)
        """The drives of simulation 0; every simulation's share names and structure."""
        self.names = names
        self.nsim = nsim
        self.ndrive = len(drives)
        self.nsubstep = nsubstep
        self.dt = float(model.opt.timestep)
        self.act = np.zeros(self.ndrive, np.int64)
        self.fkind = np.zeros(self.ndrive, np.int64)
        self.fid = np.zeros(self.ndrive, np.int64)
        for j, d in enumerate(drives):
            aid = actuator_of(model, d)
            self.act[j] = aid
            column = [ds[j] for ds in per_sim]
            lugre = {c.friction.model == "lugre" for c in column}
            if len(lugre) > 1:
                raise ConfigError(f"drive {d.name!r}: friction.model cannot vary per simulation (it shapes the layer)")
            if lugre.pop():
                self.fkind[j] = kernel.FRICTION_LUGRE  # a force law: any transmission
            elif any(c.friction.static_n > 0 or c.friction.coulomb_n > 0 for c in column):
                trn = model.actuator_trntype[aid]
                tid = model.actuator_trnid[aid, 0]
                if trn == mujoco.mjtTrn.mjTRN_JOINT:
                    self.fkind[j] = kernel.FRICTION_DOF
                    self.fid[j] = model.jnt_dofadr[tid]
                elif trn == mujoco.mjtTrn.mjTRN_TENDON:
                    self.fkind[j] = kernel.FRICTION_TENDON
                    self.fid[j] = tid
                else:
                    raise ConfigError(
                        f"drive {d.name!r}: dry friction needs a joint or tendon transmission; "
                        f"actuator {d.actuator!r} has another (set friction static_n = coulomb_n = 0)"
                    )
        self._stiffen_friction(per_sim)
        # Pistons on hinge or slide joints are read from qpos/qvel directly (exact, and current
        # right after mj_step); any other transmission from MuJoCo's actuator_length/velocity.
        trn = model.actuator_trntype[self.act] if self.ndrive else np.zeros(0)
        jid = model.actuator_trnid[self.act, 0] if self.ndrive else np.zeros(0, int)
        self.joint_mode = bool(np.all(trn == mujoco.mjtTrn.mjTRN_JOINT)) and bool(
            np.all(np.isin(model.jnt_type[jid], (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE))))
        self._stops = self._take_end_stops(jid, rigid_stops)
        self._P = np.zeros((nsim, self.ndrive, kernel.NPAR))
        self._MAP = np.ones((nsim, self.ndrive, NMAP))
        bindings = [Binding(self.dt, float(model.actuator_gear[a, 0]), self.joint_mode, nsubstep) for a in self.act]
        for i, ds in enumerate(per_sim):
            for j, d in enumerate(ds):
                self._P[i, j] = pack(d, bindings[j]) if i == 0 or d is not drives[j] else self._P[0, j]
        for name in STRUCTURAL:
            col = self._P[:, :, PARAM_COLUMNS[name]]
            bad = np.nonzero(np.any(col != col[:1], axis=0))[0]
            if bad.size:
                raise ConfigError(f"drive {names[bad[0]]!r}: {name} differs between simulations; it shapes the "
                                  "layer (valve kind and positions, thermodynamic model, line delays), so it "
                                  "cannot vary per simulation: run one batch per value")
        self.idx = np.zeros((self.ndrive, kernel.NIDX), np.int64)
        self.idx[:, kernel.I_ACT], self.idx[:, kernel.I_FKIND] = self.act, self.fkind
        self.idx[:, kernel.I_FID] = self.fid
        if self.joint_mode:
            self.idx[:, kernel.I_POS] = model.jnt_qposadr[jid]
            self.idx[:, kernel.I_VEL] = model.jnt_dofadr[jid]
        else:
            self.idx[:, kernel.I_POS] = self.idx[:, kernel.I_VEL] = self.act
        self._scale = self._P[:, :, kernel.F_SCALE].copy()  # each drive's own friction.scale
        self.reseed(np.arange(nsim) if seeds is None else seeds)
        # the valve's record of each step, back to the longest line delay (fractional, in steps)
        nbuf = int(np.floor(self._P[:, :, [kernel.DELAY_STEPS, kernel.DELAY_B]].max())) + 2 if self.ndrive else 2
        self._BUF = np.zeros((nsim, self.ndrive, nbuf, 2))
        self.scheme = kernel.SCHEME_ALL
        self.sleep = sleep
        self._S = kernel.empty_state(nsim, self.ndrive)
        self.cmd = np.zeros((nsim, self.ndrive))
        self._starts = None  # the drives' start, made at the first reset (_initial_states)
        # step() (the layer alone, serial) loads its kernel at its first call: a run steps with the loop below
        self._step = None
        self._loop = _jit.compiled(kernel.steps_with_mujoco)  # a C function: one simulation's and a batch's
        self._frame, self._dt_cell = None, np.array([self.dt])  # what it reads, made at its first call
        self._bad, self._done = np.zeros(nsim, np.int64), np.zeros(nsim, np.int64)
        self._kick, self._scratch = np.zeros(nsim, np.int64), np.zeros((nsim, max(model.nv, 1)))
        self._since_python = np.ones(nsim, np.int64)  # the loop's FR_FRESH: 1 until a step since the frame was set
        self._frozen_model = False  # _may_freeze, with the frame
        self.reset()

    @property
    def sleep(self) -> tuple[str, ...]:
        """The drives that may sleep in the compiled loop's steps (``_kernel.SLEEP``), by name. Set it to True
        (every drive), False (none) or a collection of drive names."""
        return tuple(n for n, k in zip(self.names, self.idx[:, kernel.I_SLEEP], strict=True) if k)

    @sleep.setter
    def sleep(self, which) -> None:
        if isinstance(which, bool):
            self.idx[:, kernel.I_SLEEP] = int(which)
            return
        names = [which] if isinstance(which, str) else list(which)
        for n in names:
            self.index(n)  # an unknown name: ConfigError naming the drives
        self.idx[:, kernel.I_SLEEP] = [int(n in names) for n in self.names]

    def _take_end_stops(self, jid: np.ndarray, rigid_stops: bool) -> np.ndarray:
        """``(nsim, ndrive, NSTOP)``: each drive's joint's range (-inf and inf where it has none; zeros without
        ``joint_mode``) and 1 where the loop makes it a rigid,
        perfectly inelastic stop (``_kernel._end_stops``, which keeps its own columns there): every limited hinge
        or slide joint a drive acts on, whose MuJoCo limit is switched off in the model (the caller's copy) so
        that only the loop's stop acts; none with ``rigid_stops`` False. A joint an equality couples to another
        (the gantry's jaws) keeps MuJoCo's limit: the stop's impulse would not reach the coupled joint.

        A soft limit (``solreflimit``) is a spring and damper of a few milliseconds, resolved in a handful of
        steps at 1 ms and in hundreds at 0.02 ms, so the same impact ends millimetres apart at the two steps;
        the rigid stop puts the carriage at rest at the stop at any step. Its restitution, 0, is assumed: a
        critically damped bumper returns nothing either, and no rebound is documented for the cylinders' end
        cushioning.
        """
        stops = np.zeros((self.nsim, self.ndrive, kernel.NSTOP))
        if not self.joint_mode:
            return stops
        m = self.model
        for j, k in enumerate(jid):
            stops[:, j, [kernel.ST_LO, kernel.ST_HI]] = m.jnt_range[k] if m.jnt_limited[k] else (-np.inf, np.inf)
        if not rigid_stops:
            return stops
        joint_eq = m.eq_type == mujoco.mjtEq.mjEQ_JOINT
        coupled = set(m.eq_obj1id[joint_eq].tolist()) | set(m.eq_obj2id[joint_eq].tolist())
        for j, k in enumerate(jid):
            if m.jnt_limited[k] and k not in coupled:
                stops[:, j, [kernel.ST_LO, kernel.ST_HI, kernel.ST_RIGID]] = (*self.model.jnt_range[k], 1.0)
                self.model.jnt_limited[k] = 0
        return stops

    def let_trees_sleep(self) -> tuple[int, ...]:
        """Where the model has MuJoCo's island sleeping on (``mjENBL_SLEEP``), let the tree of every drive's joint
        sleep once all its drives sleep, in the model (the caller's copy, before its ``MjData`` or batch is made
        and before the first step); returns those trees (none where sleeping is off).

        A drive's tree may sleep (``mjSLEEP_ALLOWED``) where it drives a hinge or slide joint (``joint_mode``),
        every actuator acting on the tree is a drive and no tendon with stiffness or damping reaches it (MuJoCo's
        own reasons for ``auto`` to keep a tree awake), unless the model says ``never``; trees without drives keep
        MuJoCo's rules. Its drives' dofs, and the dofs a joint equality ties to theirs, weigh nothing in MuJoCo's
        velocity test (``dof_length`` 0): their rest is the drives' to judge (a drive sleeps once its piston has
        moved under ``_kernel.SLEEP_X`` a step), which the velocities a rigid end stop leaves on joints coupled to
        the stopped one through the mass matrix do not disturb. The compiled loop holds the tree awake while any
        of its drives is awake or its joint's friction and ends may not hold it (``_kernel._hold_trees``)."""
        m = self.model
        if self._frame is not None:
            raise ConfigError("let_trees_sleep must come before the layer's first step")
        if not (m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP and self.joint_mode) or np.any(
                m.tendon_treenum > 2):  # MuJoCo never lets such a tendon's trees sleep
            return ()
        jid = m.actuator_trnid[self.act, 0]
        tree_of_joint = m.body_treeid[m.jnt_bodyid]
        acted = {}  # tree -> the actuators acting on it
        for a in range(m.nu):
            for t in _actuator_trees(m, a):
                acted.setdefault(t, set()).add(a)
        for k in range(m.ntendon):
            if m.tendon_stiffness[k] != 0.0 or m.tendon_damping[k] != 0.0:
                for t in m.tendon_treeid[k, :min(int(m.tendon_treenum[k]), 2)]:
                    acted.setdefault(int(t), set()).add(-1)  # not a drive: the tree stays as MuJoCo has it
        drives = set(self.act.tolist())
        trees = tuple(sorted(t for t in set(tree_of_joint[jid].tolist()) if acted.get(t, set()) <= drives
                             and int(m.tree_sleep_policy[t]) != int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)))
        joint_eq = np.flatnonzero(m.eq_type == mujoco.mjtEq.mjEQ_JOINT)
        for j, k in enumerate(jid):
            if tree_of_joint[k] not in trees:
                continue
            self.idx[j, kernel.I_TREE] = 1
            m.dof_length[m.jnt_dofadr[k]] = 0.0
            for e in joint_eq:
                if k in (m.eq_obj1id[e], m.eq_obj2id[e]):
                    for tied in (m.eq_obj1id[e], m.eq_obj2id[e]):
                        if tied >= 0:
                            m.dof_length[m.jnt_dofadr[tied]] = 0.0
        m.tree_sleep_policy[list(trees)] = mujoco.mjtSleepPolicy.mjSLEEP_ALLOWED
        return trees

    def a_tree_may_sleep(self) -> bool:
        """Whether any kinematic tree of the model may ever sleep in MuJoCo: one MuJoCo lets sleep (after
        :meth:`let_trees_sleep`), no drive on it kept awake (a drive that may not sleep holds its tree awake:
        ``_kernel._hold_trees``). A model with sleeping on in which none may steps as the same model with sleeping
        off, to the bit."""
        m = self.model
        allowed = (int(mujoco.mjtSleepPolicy.mjSLEEP_ALLOWED), int(mujoco.mjtSleepPolicy.mjSLEEP_AUTO_ALLOWED))
        held = set()
        if self.joint_mode and self.ndrive:
            trees = m.body_treeid[m.jnt_bodyid[m.actuator_trnid[self.act, 0]]]
            held = {int(t) for t, may in zip(trees, self.idx[:, kernel.I_SLEEP], strict=True) if not may}
        return any(int(m.tree_sleep_policy[t]) in allowed and t not in held for t in range(m.ntree))

    def _stiffen_friction(self, per_sim) -> None:
        """Set the friction constraint of every joint or tendon a drive's dry friction acts on: its time
        constant (``Friction.solref_time_s``; 0: two timesteps) and impedance (``stiction_impedance``),
        in the model, which is the caller's copy (:class:`~pneumanip.sim.simulation.Simulation` makes one)."""
        for j, d in enumerate(per_sim[0]):
            if self.fkind[j] not in (kernel.FRICTION_DOF, kernel.FRICTION_TENDON):
                continue
            pairs = {(ds[j].friction.solref_time_s, ds[j].friction.stiction_impedance) for ds in per_sim}
            if len(pairs) > 1:
                raise ConfigError(f"drive {d.name!r}: friction.solref_time_s and stiction_impedance cannot vary per "
                                  "simulation (they are model fields)")
            tc, imp = pairs.pop()
            tc = tc or 2.0 * self.dt
            if tc < 2.0 * self.dt:
                raise ConfigError(f"drive {d.name!r}: friction.solref_time_s = {tc:g} s is below two timesteps "
                                  f"({2 * self.dt:g} s), which MuJoCo's solver does not accept; use 0 for that")
            solimp = (imp, imp, 0.001, 0.5, 2.0)
            if self.fkind[j] == kernel.FRICTION_DOF:
                self.model.dof_solref[self.fid[j]] = (tc, 1.0)
                self.model.dof_solimp[self.fid[j]] = solimp
            else:
                self.model.tendon_solref_fri[self.fid[j]] = (tc, 1.0)
                self.model.tendon_solimp_fri[self.fid[j]] = solimp

    def drive(self, name: str, sim: int) -> PneumaticDrive:
        """The drive called ``name`` in simulation ``sim``."""
        return self.drives_per_sim[sim][self.index(name)]

    def reseed(self, seeds) -> None:
        """Draw each simulation's friction scale and map from its seed, ``(nsim,)``."""
        seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        if seeds.shape != (self.nsim,):
            raise ConfigError(f"seeds must have shape ({self.nsim},), got {seeds.shape}")
        if np.any(seeds < 0):
            raise ConfigError(f"seeds must be >= 0, got {int(seeds.min())}")
        self.seeds = seeds
        self.run_scale = np.ones((self.nsim, self.ndrive))
        amplitude, modes = np.zeros((self.nsim, self.ndrive)), np.zeros((self.nsim, self.ndrive, 2, 3))
        # each simulation's draws from its own generator, default_rng([seed, RUN_KEY]); their maps in one go
        for i, rng in enumerate(run_generators(seeds)):
            for j, d in enumerate(self.drives_per_sim[i]):
                self.run_scale[i, j], modes[i, j] = d.friction.draw(rng)
                amplitude[i, j] = d.friction.map_amplitude
        self._MAP[:] = stroke_maps(amplitude.reshape(-1), modes.reshape(-1, 2, 3)).reshape(self._MAP.shape)
        self._P[:, :, kernel.F_SCALE] = self.run_scale * self._scale
        if hasattr(self, "_S"):  # no friction envelope of the old draw reused (made after the first draw)
            self._S[:, :, kernel.F_ENV] = 0.0

    def reset(self) -> None:
        """Return every drive to its initial pressures; masses are set at the first step."""
        S = self._S
        S[:] = kernel.empty_state(self.nsim, self.ndrive)
        self._BUF[:] = 0.0
        self._stops[:, :, kernel.ST_R] = -1.0  # no impact pending
        if self._starts is None:
            self._starts = self._initial_states()
        pressures, cmd, columns, (bi, bj, side) = self._starts
        S[:, :, kernel.PA], S[:, :, kernel.PB], S[:, :, kernel.P_RES] = pressures
        self.cmd[:] = cmd
        for col, (ii, jj, values) in columns.items():
            S[ii, jj, col] = values
        self._BUF[bi, bj] = side[:, None, None]
        self._fresh = self.ndrive > 0  # masses are set from the first step's positions
        # the first step a half kick (_kernel.HALF_KICK); RK4's qvel is the velocity at the step's end, no leapfrog's
        self._kick[:] = self.ndrive > 0 and self.model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4

    def _initial_states(self) -> tuple:
        """Every simulation's drives' start as :meth:`reset` writes it (the drives do not change after the layer is
        made; each distinct drive worked out once): ``(p_A, p_B, p_reservoir)`` and the commands, ``(nsim, ndrive)``
        each; per state column, the simulations, drives and values :func:`_initial_state` sets; the simulations,
        drives and side of every 5/2 valve, whose valve record starts on that side."""
        pressures, cmd = np.zeros((3, self.nsim, self.ndrive)), np.zeros((self.nsim, self.ndrive))
        where: dict[int, tuple[PneumaticDrive, list, list]] = {}  # each distinct drive, and where it is
        for i, ds in enumerate(self.drives_per_sim):
            for j, d in enumerate(ds):
                at = where.get(id(d))
                if at is None:
                    at = where[id(d)] = (d, [], [])
                at[1].append(i)
                at[2].append(j)
        columns: dict[int, tuple[list, list, list]] = {}
        two = ([], [], [])
        for d, ii, jj in where.values():
            ii, jj = np.array(ii, np.intp), np.array(jj, np.intp)
            start_p, start_cmd, at_start = _initial_state(d)
            pressures[:, ii, jj] = np.array(start_p)[:, None]
            cmd[ii, jj] = start_cmd
            for col, value in at_start:
                for into, v in zip(columns.setdefault(col, ([], [], [])), (ii, jj, np.full(ii.size, value)),
                                   strict=True):
                    into.append(v)
            if d.valve.kind != PROPORTIONAL and d.valve.positions == 2:
                for into, v in zip(two, (ii, jj, np.full(ii.size, start_cmd)), strict=True):
                    into.append(v)

        def joined(parts, dtype):
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

        as_arrays = {col: (joined(ii, np.intp), joined(jj, np.intp), joined(vv, float))
                     for col, (ii, jj, vv) in columns.items()}
        return pressures, cmd, as_arrays, (joined(two[0], np.intp), joined(two[1], np.intp), joined(two[2], float))

    def end_stop(self, drive: str) -> tuple[float, float] | None:
        """The rigid end stops (lower, upper) of ``drive``'s joint in its ``qpos`` unit, or None where it has none."""
        j = self.index(drive)
        if not self._stops[0, j, kernel.ST_RIGID]:
            return None
        return float(self._stops[0, j, kernel.ST_LO]), float(self._stops[0, j, kernel.ST_HI])

    def resume(self) -> None:
        """Take the next step as one within a run, not a reset's first: MuJoCo's whole kick, ``qvel`` read as
        the velocity half a step back (for a state written mid-run, e.g. a linearisation's)."""
        self._kick[:] = 0

    def set_masses_from_pressures(self, pos: np.ndarray) -> None:
        """Each chamber's mass from its pressure at the supply temperature and its volume at ``pos`` (as
        :meth:`step` takes it), now, as the first step after a reset would: masses written later are kept."""
        self._fresh = False
        P, S = self._P, self._S
        x = P[:, :, kernel.GEAR] * pos[:, self.idx[:, kernel.I_POS]] - P[:, :, kernel.X0]
        va, vb = kernel.chamber_volumes.py_func(P, np.clip(x, 0.0, P[:, :, kernel.STROKE]))  # numpy: no kernel to load
        T = P[:, :, kernel.T_SUP]
        S[:, :, kernel.MA] = S[:, :, kernel.PA] * va / (R_AIR * T)
        S[:, :, kernel.MB] = S[:, :, kernel.PB] * vb / (R_AIR * T)

    def step(self, t, pos, vel, ctrl, fdof, ften) -> None:
        """Advance every drive by one MuJoCo step; see the module docstring.

        Args:
          t: the simulation time of the current positions, s.
          pos, vel: ``(nsim x nq)`` qpos and ``(nsim x nv)`` qvel at ``t`` when ``joint_mode``,
            else ``(nsim x nu)`` actuator lengths and velocities.
          ctrl: ``(nsim x nu)`` controls, written.
          fdof: ``(nsim x nv)`` dof friction loss, written where drives act on joints.
          ften: ``(nsim x ntendon)`` tendon friction loss, written likewise.

        Raises:
          SimulationDiverged: a chamber left the physically possible range.
        """
        if self._fresh:
            self.set_masses_from_pressures(pos)
        if self._step is None:
            self._step = _jit.compiled(kernel.step)  # numba's dispatcher itself, not the lazy stand-in (_native.jit)
        bad = self._step(self._P, self._S, self._MAP, self._BUF, self.cmd, pos, vel, ctrl, fdof, ften, self.idx,
                         float(t), self.dt, self.nsubstep, self.scheme)
        if bad:
            self._diverged(bad, t)

    def state_at(self, t: float, pos, vel) -> np.ndarray:
        """Every drive's state at the time ``t`` of ``pos, vel`` (as for :meth:`step`), a copy.

        After a step the layer's chambers are at the step's start, a step behind MuJoCo's ``qpos``; this brings a
        copy of them to ``pos`` as the next step will (the same integration, which the next command does not
        enter), so its pressures and ``x_m`` are at ``t``. ``(nsim, ndrive, nstate)``; columns as
        :data:`STATE_COLUMNS`; its valve states are the next step's under the present command.
        """
        S = self._S.copy()
        if self._fresh:  # nothing integrated yet: the chambers are at the reset's instant
            return S
        if self._step is None:
            self._step = _jit.compiled(kernel.step)
        pos, vel = np.asarray(pos, float), np.asarray(vel, float)
        ctrl, fdof, ften = (np.zeros((self.nsim, n)) for n in (self.model.nu, self.model.nv, self.model.ntendon))
        self._step(self._P, S, self._MAP, self._BUF.copy(), self.cmd.copy(), pos, vel, ctrl, fdof, ften, self.idx,
                   float(t), self.dt, self.nsubstep, self.scheme)
        return S

    def steps_with_mujoco(self, model: mujoco.MjModel, data: mujoco.MjData, nstep: int, pos) -> None:
        """``nstep`` times :meth:`step` then ``mj_step`` (without ``joint_mode`` also its position and velocity
        stages) on one simulation, one compiled loop via ctypes; ``model`` the layer's, ``pos`` as for :meth:`step`."""
        if self.nsim != 1:
            raise ConfigError("steps_with_mujoco steps one simulation; a batch steps with steps_in_batch")
        frame, self._done[0] = self._frame_for(nstep, pos), -1  # -1 unless the loop returns (see _check)
        self._c_loop(model._address, data._address, 0, self._frame_address)
        if frame[kernel.FR_FAILED] or self._done[0] < 0:
            self._check(lambda i: float(data.time))

    def steps_in_batch(self, batch, nstep: int, pos) -> None:
        """:meth:`steps_with_mujoco` on every simulation of ``batch`` (a ``CBatch`` expanding the friction losses
        the step writes) in its threads, the same bits; raises for the first that failed."""
        if batch.nsim != self.nsim:
            raise ConfigError(f"the batch has {batch.nsim} simulations, the layer {self.nsim}")
        frame, self._done[:] = self._frame_for(nstep, pos), -1
        batch.apply(self._loop.address, self._frame_address)
        if frame[kernel.FR_FAILED] or self._done.min() < 0:
            self._check(lambda i: float(batch.bind("time")[i]))

    def _frame_for(self, nstep: int, pos, *, periods: bool = False) -> np.ndarray:
        """The frame the compiled loop reads for ``nstep`` steps a call (made once: its arrays stay in place);
        ``periods``: for the calls of control periods from C (:meth:`.Simulation.run_periods`), many a frame."""
        if self._frame is None:
            from pneumanip._native.mjbatch import field_offsets

            self._frame = kernel.loop_frame(self._P, self._S, self._MAP, self._BUF, self.cmd, self.idx, self._dt_cell,
                                        self._bad, self._done, self._kick, self._scratch, self._stops,
                                        self.model, self.nsubstep, self.joint_mode,
                                        field_offsets(), self._since_python)
            self._frozen_model = self.joint_mode and bool(self._frame[kernel.FR_TREES]) and _may_freeze(self.model)
            self._frame_address, self._c_loop = self._frame.ctypes.data, self._loop.ctypes
        if self._fresh:
            self.set_masses_from_pressures(pos)
        self._frame[kernel.FR_NSTEP] = nstep
        self._frame[kernel.FR_SCHEME] = self.scheme | (kernel.SLEEP if self.idx[:, kernel.I_SLEEP].any() else 0)
        self._frame[kernel.FR_FROZEN] = (nstep > 1 or periods) and self.frozen_steps  # a call of one step: its first
        self._since_python[:] = 1
        return self._frame

    @property
    def frozen_steps(self) -> bool:
        """Whether the compiled loop may take a step of the model whose every tree sleeps (and stays asleep) as
        MuJoCo's step takes it, the time advanced and nothing else (``_kernel._frozen``), from the second step of a
        call on: where its drives' trees may sleep in MuJoCo, the model has no plugin, no energy, no contacts (its
        collision stage off: a ``Simulation`` turns it off where no two geoms can touch), no sensor but of
        joints' and actuators' positions and velocities (frozen with their trees), steps with a one-stage
        integrator at the layer's step, and no MuJoCo callback that a step would run is set."""
        return (self._frozen_model and self.model.opt.timestep == self.dt
                and not any(callback() is not None for callback in _STEPPED))

    def _check(self, time_of) -> None:
        """SimulationDiverged for the first simulation the loop stopped, or that raised in it (numba prints it)."""
        if self._frame[kernel.FR_FAILED]:
            i = int(np.flatnonzero(self._bad)[0])
            bad, self._bad[:], self._frame[kernel.FR_FAILED] = int(self._bad[i]), 0, 0
            self._diverged(bad, time_of(i))
        if self._done.min() < 0:
            i = int(np.flatnonzero(self._done < 0)[0])
            raise SimulationDiverged(f"simulation {i}: the compiled step raised at t = {time_of(i):.4f} s (printed "
                                     "above)", time=time_of(i), sim=i, what="step")

    def _diverged(self, bad: int, t: float):
        """Raise :class:`SimulationDiverged` for the kernel's ``bad`` flag at time ``t``."""
        i, j = divmod(bad - 1, self.ndrive)
        s = self._S[i, j]
        raise SimulationDiverged(
            f"simulation {i} diverged at t = {t:.4f} s in drive {self.names[j]!r}: "
            f"p_A = {s[kernel.PA]:.6g} Pa, p_B = {s[kernel.PB]:.6g} Pa, m_A = {s[kernel.MA]:.3g} kg, "
            f"m_B = {s[kernel.MB]:.3g} kg (allowed: 0 < p < 10 x supply, m > 0)",
            time=float(t), sim=int(i), what=f"{self.names[j]}.pressure",
        )

    # named views -----------------------------------------------------------
    def index(self, drive: str) -> int:
        """Index of the drive called ``drive``."""
        try:
            return self.names.index(drive)
        except ValueError:
            raise ConfigError(
                f"unknown drive {drive!r}; drives: {', '.join(self.names)}{did_you_mean(drive, self.names)}"
            ) from None

    @staticmethod
    def _column(table: dict, name: str, what: str) -> int:
        if name not in table:
            raise ConfigError(f"unknown layer {what} {name!r} (known: {', '.join(table)}){did_you_mean(name, table)}")
        return table[name]

    def state(self, name: str, drive: str | None = None) -> np.ndarray:
        """State ``name`` (:data:`STATE_COLUMNS`): ``(nsim,)`` of ``drive``, or ``(nsim x ndrive)``.

        A view, live as the layer steps; write with :meth:`set_state`.
        """
        col = self._column(STATE_COLUMNS, name, "state")
        return self._S[:, :, col] if drive is None else self._S[:, self.index(drive), col]

    def set_state(self, name: str, values, drive: str | None = None) -> None:
        """Overwrite state ``name`` (``(nsim,)`` of ``drive`` or ``(nsim x ndrive)``), e.g. for a linearisation."""
        col = self._column(STATE_COLUMNS, name, "state")
        if drive is None:
            self._S[:, :, col] = values
        else:
            self._S[:, self.index(drive), col] = values

    def param(self, name: str, drive: str | None = None) -> np.ndarray:
        """Kernel parameter ``name`` (:data:`COLUMNS`) as used: ``(nsim,)`` of ``drive`` or ``(nsim x ndrive)``.

        Read-only (a copy): parameters reach the kernel only from the drives' dataclasses.
        """
        col = self._column(PARAM_COLUMNS, name, "parameter")
        return (self._P[:, :, col] if drive is None else self._P[:, self.index(drive), col]).copy()

    def pressures(self, drive: str) -> np.ndarray:
        """``(nsim x 2)`` absolute chamber pressures (A, B) of ``drive``, Pa."""
        j = self.index(drive)
        return self._S[:, j, [kernel.PA, kernel.PB]]

    def snapshot(self) -> np.ndarray:
        """A copy of every drive's state, for :meth:`restore`."""
        return self._S.copy()

    def restore(self, snapshot: np.ndarray) -> None:
        """Every drive's state as :meth:`snapshot` took it."""
        self._S[:] = snapshot

    def supply_mass(self) -> np.ndarray:
        """``(nsim,)`` air drawn from the supply by all drives so far, kg."""
        return self._S[:, :, kernel.SUPPLY_MASS].sum(axis=1)
