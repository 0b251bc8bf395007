"""The layer that couples pneumatic drives to MuJoCo actuators each step.

Per MuJoCo step of length ``dt``, at the state of time ``t`` and before MuJoCo
steps to ``t + dt`` (see :mod:`pneumanip.sim`), :meth:`PneumaticLayer.step`:

1. integrates every chamber from the previous step to ``t`` in ``nsubstep``
   substeps (exact compression, exponential-Euler flow: see :mod:`.chamber`),
   with the piston volumes interpolated from the previous position to this;
2. writes ``F(p_A, p_B) - B v`` into the actuator's ``ctrl`` and the dry
   friction envelope into the joint's or tendon's ``frictionloss``;
3. moves each valve (DAC, dither, hysteresis, spool lag, line delay) under the
   new command, which acts over the coming step.

The force MuJoCo integrates over ``[t, t + dt]`` is the one of the pressures
at ``t``: a first-order explicit coupling, stable because the pneumatic
spring (a few Hz) is far below ``1/dt``. Every state is an ``(nsim, ndrive)``
array; one simulation is ``nsim = 1``.
"""

import mujoco
import numpy as np

from pneumanip._validate import did_you_mean
from pneumanip.actuators import _kernel as K
from pneumanip.actuators.air import R_AIR
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import NMAP
from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.errors import ConfigError, SimulationDiverged


class PneumaticLayer:
    """Pneumatic drives of ``nsim`` simulations of one MuJoCo model.

    Args:
      model: the MjModel the drives act in (read for names and transmissions).
      drives: the drives, each bound by name to one of the model's actuators.
      nsim: number of simulations.
      nsubstep: chamber substeps per MuJoCo step (the step is the model's timestep).
      seeds: ``(nsim,)`` seeds of the per-run friction variation, one per
        simulation (default ``0, 1, ...``), so a batch equals the same runs
        one at a time.

    Attributes:
      P: ``(nsim x ndrive x NPAR)`` parameters; per-simulation values may be
        written (see :meth:`set`).
      S: ``(nsim x ndrive x NSTATE)`` states.
      cmd: ``(nsim x ndrive)`` valve commands: DAC codes for proportional
        valves, -1/0/1 for on/off valves.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        drives: list[PneumaticDrive],
        *,
        nsim: int = 1,
        nsubstep: int = 2,
        seeds=None,
    ):
        if not isinstance(nsim, int) or nsim < 1:
            raise ConfigError(f"nsim must be an integer >= 1, got {nsim!r}")
        if not isinstance(nsubstep, int) or not 1 <= nsubstep <= 1000:
            raise ConfigError(f"nsubstep must be an integer in [1, 1000], got {nsubstep!r}")
        names = [d.name for d in drives]
        if len(set(names)) != len(names):
            raise ConfigError(f"drive names must be unique, got {names}")
        self.model = model
        self.drives = list(drives)
        self.names = names
        self.nsim = nsim
        self.ndrive = len(drives)
        self.nsubstep = nsubstep
        self.dt = float(model.opt.timestep)
        self.act = np.zeros(self.ndrive, np.int64)
        self.fkind = np.zeros(self.ndrive, np.int64)
        self.fid = np.zeros(self.ndrive, np.int64)
        act_names = [model.actuator(i).name for i in range(model.nu)]
        for j, d in enumerate(drives):
            aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, d.actuator)
            if aid < 0:
                raise ConfigError(
                    f"drive {d.name!r}: actuator {d.actuator!r} not in the model "
                    f"(actuators: {', '.join(act_names) or 'none'}){did_you_mean(d.actuator, act_names)}"
                )
            if model.actuator_dyntype[aid] != mujoco.mjtDyn.mjDYN_NONE or (
                model.actuator_gaintype[aid] != mujoco.mjtGain.mjGAIN_FIXED
                or model.actuator_biastype[aid] != mujoco.mjtBias.mjBIAS_NONE
                or model.actuator_gainprm[aid, 0] != 1.0
            ):
                raise ConfigError(
                    f"drive {d.name!r}: actuator {d.actuator!r} must be a motor "
                    "(no dynamics, gain 1, no bias) so that ctrl is the piston force"
                )
            if model.actuator_ctrllimited[aid]:
                raise ConfigError(
                    f"drive {d.name!r}: actuator {d.actuator!r} must not be ctrllimited; "
                    "the pneumatic force is limited by the pressures"
                )
            free_or_ball = (int(mujoco.mjtJoint.mjJNT_BALL), int(mujoco.mjtJoint.mjJNT_FREE))
            on_joint = int(model.actuator_trntype[aid]) in (int(mujoco.mjtTrn.mjTRN_JOINT),
                                                            int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
            if on_joint and int(model.jnt_type[model.actuator_trnid[aid, 0]]) in free_or_ball:
                raise ConfigError(f"drive {d.name!r}: actuator {d.actuator!r} drives a ball or free joint; a "
                                  "cylinder needs a hinge or slide joint, a tendon or a slider-crank")
            self.act[j] = aid
            if d.friction.model == "lugre":
                self.fkind[j] = K.FRICTION_LUGRE  # a force law: any transmission
            elif d.friction.static_n > 0 or d.friction.coulomb_n > 0:
                trn = model.actuator_trntype[aid]
                tid = model.actuator_trnid[aid, 0]
                if trn == mujoco.mjtTrn.mjTRN_JOINT:
                    self.fkind[j] = K.FRICTION_DOF
                    self.fid[j] = model.jnt_dofadr[tid]
                elif trn == mujoco.mjtTrn.mjTRN_TENDON:
                    self.fkind[j] = K.FRICTION_TENDON
                    self.fid[j] = tid
                else:
                    raise ConfigError(
                        f"drive {d.name!r}: dry friction needs a joint or tendon transmission; "
                        f"actuator {d.actuator!r} has another (set friction static_n = coulomb_n = 0)"
                    )
        self.P = np.zeros((nsim, self.ndrive, K.NPAR))
        self.MAP = np.ones((nsim, self.ndrive, NMAP))
        for j, d in enumerate(drives):
            self.P[:, j, :] = self._params(d, model, int(self.act[j]))
        # Pistons on hinge or slide joints are read from qpos/qvel directly (exact, and current
        # right after mj_step); any other transmission from MuJoCo's actuator_length/velocity.
        trn = model.actuator_trntype[self.act] if self.ndrive else np.zeros(0)
        jid = model.actuator_trnid[self.act, 0] if self.ndrive else np.zeros(0, int)
        self.joint_mode = bool(np.all(trn == mujoco.mjtTrn.mjTRN_JOINT)) and bool(
            np.all(np.isin(model.jnt_type[jid], (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE))))
        self.idx = np.zeros((self.ndrive, K.NIDX), np.int64)
        self.idx[:, K.I_ACT], self.idx[:, K.I_FKIND], self.idx[:, K.I_FID] = self.act, self.fkind, self.fid
        if self.joint_mode:
            self.idx[:, K.I_POS] = model.jnt_qposadr[jid]
            self.idx[:, K.I_VEL] = model.jnt_dofadr[jid]
            self.P[:, :, K.GEAR] = model.actuator_gear[self.act, 0]
        else:
            self.idx[:, K.I_POS] = self.idx[:, K.I_VEL] = self.act
            self.P[:, :, K.GEAR] = 1.0
        self.reseed(np.arange(nsim) if seeds is None else seeds)
        nbuf = int(self.P[:, :, [K.DELAY_STEPS, K.DELAY_B]].max()) + 1 if self.ndrive else 1
        self.BUF = np.zeros((nsim, self.ndrive, nbuf))
        self.S = K.empty_state(nsim, self.ndrive)
        self.cmd = np.zeros((nsim, self.ndrive))
        # serial on purpose: numba's thread pool, spinning after each parallel region, takes the
        # cores from MuJoCo's batch threads (measured: 7.9 against 6.4 us per simulation-step at 1024)
        self._step = K.step
        self.reset()

    def reseed(self, seeds) -> None:
        """Draw each simulation's friction scale and map from its seed, ``(nsim,)``."""
        seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        if seeds.shape != (self.nsim,):
            raise ConfigError(f"seeds must have shape ({self.nsim},), got {seeds.shape}")
        if np.any(seeds < 0):
            raise ConfigError(f"seeds must be >= 0, got {int(seeds.min())}")
        factor = self.P[:, :, K.F_SCALE] / self.run_scale if hasattr(self, "run_scale") else 1.0
        self.seeds = seeds
        self.run_scale = np.ones((self.nsim, self.ndrive))
        for i in range(self.nsim):
            rng = np.random.default_rng([int(seeds[i]), 0x5EED])
            for j, d in enumerate(self.drives):
                scale, fmap = d.friction.sample(rng)
                self.run_scale[i, j] = scale
                self.MAP[i, j] = fmap
        self.P[:, :, K.F_SCALE] = self.run_scale * factor  # a scene's friction_scale survives a reseed

    def _params(self, d: PneumaticDrive, model, aid: int) -> np.ndarray:
        p = np.zeros(K.NPAR)
        c, vlv = d.cylinder, d.valve
        p[K.AREA_A], p[K.AREA_B] = c.area_a, c.area_b
        p[K.STROKE], p[K.COUNT], p[K.X0] = c.stroke_m, c.count, d.length_at_zero_m
        p[K.VDEAD_A] = c.dead_volume_a_m3 * c.count + d.tube_a.volume_m3
        p[K.VDEAD_B] = c.dead_volume_b_m3 * c.count + d.tube_b.volume_m3
        p[K.P_SUP], p[K.T_SUP] = d.supply_pa, d.supply_temperature_k
        p[K.P_EXH], p[K.T_EXH] = d.exhaust_pa, d.thermo.wall_temperature_k
        p[K.VKIND] = vlv.kind
        p[K.C_MAX] = vlv.conductance
        p[K.C_LEAK] = vlv.conductance * vlv.leakage_fraction
        p[K.B_CRIT], p[K.M_SUB] = vlv.critical_ratio, vlv.subsonic_index
        p[K.R_LAM] = vlv.laminar_ratio
        p[K.TAU_SPOOL] = vlv.spool_time_constant_s
        if vlv.kind == PROPORTIONAL:
            p[K.HYST], p[K.FS_MA], p[K.LEVELS] = vlv.hysteresis_ma, vlv.full_scale_ma, vlv.levels
            p[K.DITHER_A], p[K.DITHER_HZ] = vlv.dither_amplitude_ma, vlv.dither_hz
            p[K.Z1], p[K.Z2], p[K.Z3], p[K.Z4] = vlv.zones_ma
        else:
            p[K.POSITIONS], p[K.SW_DELAY] = vlv.positions, vlv.switching_delay_s
        ct_a, ct_b = d.tube_a.conductance, d.tube_b.conductance
        p[K.INV_C2_TA] = 0.0 if np.isinf(ct_a) else 1.0 / ct_a**2
        p[K.INV_C2_TB] = 0.0 if np.isinf(ct_b) else 1.0 / ct_b**2
        p[K.DELAY_STEPS] = int(round(d.tube_a.delay_s / model.opt.timestep))
        p[K.DELAY_B] = int(round(d.tube_b.delay_s / model.opt.timestep))
        p[K.THERMO] = d.thermo.code
        p[K.NPOLY], p[K.HA_WALL], p[K.T_WALL] = (
            d.thermo.polytropic_exponent, d.thermo.wall_heat_w_k, d.thermo.wall_temperature_k,
        )
        f = d.friction
        p[K.F_STATIC], p[K.F_COULOMB] = f.static_n, f.coulomb_n
        p[K.V_STRIBECK], p[K.B_VISC], p[K.F_SCALE] = f.stribeck_velocity_m_s, f.viscous_n_s_m, 1.0
        p[K.F_GEAR] = abs(model.actuator_gear[aid, 0])
        p[K.SIGMA0], p[K.SIGMA1] = f.lugre_stiffness_n_m, f.lugre_damping_n_s_m
        return p

    def reset(self) -> None:
        """Return every drive to its initial pressures; masses are set at the first step."""
        self.S[:] = K.empty_state(self.nsim, self.ndrive)
        self.BUF[:] = 0.0
        for j, d in enumerate(self.drives):
            pa, pb = d.initial_pressures()
            self.S[:, j, K.PA], self.S[:, j, K.PB] = pa, pb
            if d.valve.kind == PROPORTIONAL:
                self.cmd[:, j] = d.valve.code(d.valve.null_ma)
                self.S[:, j, K.IPLAY] = d.valve.null_ma
            elif d.valve.positions == 2:  # a 5/2 valve has no centre: it starts where its pressures say
                side = 1.0 if pa >= pb else -1.0
                self.cmd[:, j] = side
                self.S[:, j, K.SPOOL] = self.S[:, j, K.GOAL] = self.S[:, j, K.PENDING] = side
                self.S[:, j, K.S_EFF] = self.S[:, j, K.S_EFF_B] = self.S[:, j, K.SREF] = side
                self.BUF[:, j, :] = side
            else:
                self.cmd[:, j] = 0.0
        self._fresh = self.ndrive > 0  # masses are set from the first step's positions

    def _init_masses(self, pos: np.ndarray) -> None:
        P, S = self.P, self.S
        x = P[:, :, K.GEAR] * pos[:, self.idx[:, K.I_POS]] - P[:, :, K.X0]
        x = np.clip(x, 0.0, P[:, :, K.STROKE])
        va = P[:, :, K.VDEAD_A] + P[:, :, K.COUNT] * P[:, :, K.AREA_A] * x
        vb = P[:, :, K.VDEAD_B] + P[:, :, K.COUNT] * P[:, :, K.AREA_B] * (P[:, :, K.STROKE] - x)
        T = P[:, :, K.T_SUP]
        S[:, :, K.MA] = S[:, :, K.PA] * va / (R_AIR * T)
        S[:, :, K.MB] = S[:, :, K.PB] * vb / (R_AIR * T)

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
            self._init_masses(pos)
            self._fresh = False
        bad = self._step(self.P, self.S, self.MAP, self.BUF, self.cmd, pos, vel, ctrl, fdof, ften, self.idx,
                         float(t), self.dt, self.nsubstep)
        if bad:
            i, j = divmod(bad - 1, self.ndrive)
            s = self.S[i, j]
            raise SimulationDiverged(
                f"simulation {i} diverged at t = {t:.4f} s in drive {self.names[j]!r}: "
                f"p_A = {s[K.PA]:.6g} Pa, p_B = {s[K.PB]:.6g} Pa, m_A = {s[K.MA]:.3g} kg, "
                f"m_B = {s[K.MB]:.3g} kg (allowed: 0 < p < 10 x supply, m > 0)",
                time=float(t), sim=int(i), what=f"{self.names[j]}.pressure",
            )

    # named read-outs -------------------------------------------------------
    def index(self, drive: str) -> int:
        """Index of the drive called ``drive``."""
        try:
            return self.names.index(drive)
        except ValueError:
            raise ConfigError(
                f"unknown drive {drive!r}; drives: {', '.join(self.names)}{did_you_mean(drive, self.names)}"
            ) from None

    def pressures(self, drive: str) -> np.ndarray:
        """``(nsim x 2)`` absolute chamber pressures (A, B) of ``drive``, Pa."""
        j = self.index(drive)
        return self.S[:, j, [K.PA, K.PB]]

    def supply_mass(self) -> np.ndarray:
        """``(nsim,)`` air drawn from the supply by all drives so far, kg."""
        return self.S[:, :, K.SUPPLY_MASS].sum(axis=1)

    def set(self, drive: str, param: int, values) -> None:
        """Write per-simulation values of parameter index ``param`` (a ``_kernel`` constant)."""
        if param in (K.DELAY_STEPS, K.DELAY_B, K.VKIND, K.THERMO):
            raise ConfigError("the line delay, valve kind and thermodynamic model are fixed when the layer is "
                              "built; build it from drives with the values wanted")
        self.P[:, self.index(drive), param] = values
