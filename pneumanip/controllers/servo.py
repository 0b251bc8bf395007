"""A stronger servo for the long axis: position, velocity and force feedback with integral action.

The classic state feedback of servo-pneumatics (position-velocity-
acceleration, with the acceleration measured as the chambers' force
``F = A_A p_A - A_B p_B`` from two pressure sensors), plus integral action,
dead-band compensation and a hold band::

    r_s, v_s, a_s = the shaped set-point (below), its speed and acceleration
    e   = r - x_meas
    v^  = low-pass(d x_meas / dt)                    (first order, f_v)
    F_d = F^ - M / g a_s                             (the force less what the set-point's acceleration asks)
    u   = K_p (r_s - x_meas) - K_v (v^ - v_s) - K_f (F_d - F_lp) + I
    I  += K_i e dt          (only within the integration window |e| <= w,
                             clamped to u_h +- its limit; frozen inside the hold band)

The set-point is shaped by a braking curve: ``r_s`` runs towards the target ``r`` at ``a_b`` and its speed never
exceeds ``sqrt(2 a_b (|r - r_s| - d_c / 2))``, linear at ``k_s`` within ``d_c = a_b / k_s^2``, with ``a_b`` a
share of the deceleration the plant's full opening gives against its friction and weight (:func:`brake_accel`).
A step set-point brakes on the linear line ``v = (K_p / K_v) e``, which asks a deceleration
``(K_p / K_v)^2 |e|`` that grows with the distance: a long, heavy move at full speed then asks for more than
the valve makes, and the full valve stops the carriage short of the target, from where the slow position pole
creeps it in. A move within ``e_c = a_b (K_v / K_p)^2``, where that line asks no more than ``a_b``, keeps the
step (``r_s = r`` at once). The set-point's acceleration is taken out of the force the force feedback damps, so
its high-pass does not hold the braking force when the set-point stops.

``F_lp`` is the force low-passed at ``f_hp``, starting from the force that holds the
axis at its start (its weight), so the force feedback builds that force at once and
then damps the pneumatic spring without holding the carriage off target against the
seal friction. The integral starts at ``u_h``, the demand that holds the axis at rest against its
weight (the plant's ``holding_demand_ma``: the valve's leak alone would equalise the chambers and let
a load sink), so the position loop needs no error to carry it. Inside the hold band (``|e| <= band``,
at rest) the valve is set to ``u_h``: the closed-centre valve (0 on a level axis) traps the
air and the seal friction holds the carriage, which avoids the stick-slip hunting a pure integrator
shows.
"""

import copy
import dataclasses
import math

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.air import P_ATM
from pneumanip.actuators.sensors import PressureSensor, quantise
from pneumanip.controllers.base import (
    EACH,
    AxisIO,
    Controller,
    ControllerSpec,
    bind,
    bind_each,
    chain,
    chain_each,
    demand_to_code,
    valve_table,
)
from pneumanip.controllers.plant import AxisPlant, axis_plant
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class ServoParams:
    """Gains of the position-velocity-force servo.

    A gain left None is designed at each reset from the plant the scene gives
    (:mod:`~pneumanip.controllers.plant`: moved mass ``M``, gear ``g``, chamber stiffness ``k``,
    force-rate gain ``K_q``) by pole placement: the closed loop of the plant with
    ``u = K_p e - K_v v - K_f F`` has the characteristic polynomial::

        s^3 + K_q K_f s^2 + g (K_q K_v + k g) / M s + g K_q K_p / M
            = (s + p_1) (s^2 + 2 zeta_f w_f s + w_f^2)

    with ``p_1 = position_pole_ratio w_n`` and ``w_f = min(force_pole_ratio w_n, force_pole_max_rad_s)``,
    so ``K_f = (p_1 + 2 zeta_f w_f) / K_q``, ``K_v = max(0, ((w_f^2 + 2 zeta_f w_f p_1) M / g - k g) / K_q)``,
    ``K_p = p_1 w_f^2 M / (g K_q)``, and ``K_i = ki_ratio_per_s K_p``. A gain given (``--set``, a scene file's
    ``[set]``, a scene's own defaults) is used as given.

    Attributes:
      kp_ma_per_m: position gain, mA/m; None: designed.
      kv_ma_s_per_m: velocity gain, mA s/m; None: designed.
      kf_ma_per_n: force (pressure) gain, mA/N; None: designed.
      ki_ma_per_m_s: integral gain, mA/(m s); None: designed.
      position_pole_ratio: ``p_1 / w_n``, the design's real pole over the plant's natural frequency
        ``w_n``; 1.32, the real pole (5.74 rad/s) the gantry's hand-tuned gains (its scene's ``GANTRY_SERVO``)
        place on its 46 kg plant (``w_n`` 4.34 rad/s).
      force_pole_ratio: ``w_f / w_n``, the design's complex pair over ``w_n``; 15.4, the gantry's (67 rad/s).
      force_pole_max_rad_s: the most ``w_f`` may be, rad/s; 67, the gantry's pair: the fastest known to work
        with this valve, the 40 Hz velocity filter and the 1 kHz loop.
      force_damping: ``zeta_f``, that pair's damping ratio; 1, by a scan on 12 generated plants
        (``tests/oracles/generated_plants.py``, seed 1): at the gantry's 0.61 five of them overshoot by 2-15 %
        of the travel (the long, light and gravity-assisted moves that saturate the valve), at 1 none by 1 %.
      ki_ratio_per_s: ``K_i / K_p`` of the design, 1/s; 1, by the same scan: at 0.3 (the gantry's 0.177 and
        above) the vertical axes sink against the valve's leak and stop outside their band, at 3 some hunt.
      brake_fraction: ``a_b`` over the deceleration the plant's full opening gives, ``(g (A_min (p_s - p_atm) -
        F_c) - |f_bias|) / M`` (:func:`brake_accel`); 0.35, by a scan on docs/commissioning.md's 1.3 m move of
        54.9 kg (0.5: 0.56 mm off at its end, 0.35: 0.11 mm) and the gantry's 250 mm move (0.5 overshoots
        10 mm, 0.35 none).
      brake_corner_rad_s: ``k_s``, the braking curve's linear slope near the target, 1/s; 10, by the same scan
        (at a fraction of 0.5, 5 left that move 0.69 mm off, 20 0.57 mm with 19 mm of overshoot on the gantry's).
      brake_accel_m_s2: ``a_b``, the braking curve's deceleration, m/s^2 (rad/s^2 on a hinge); None: designed
        (``brake_fraction``).
      integral_limit_ma: anti-windup clamp, mA; assumed 80, 40 % of the 200 mA linear zone.
      integral_window_m: integrate only this close to the target, m, where the braking curve's set-point moves at
        most ``k_s`` times it (10 mm/s), so the integral does not wind up during the fast part of a move; 1 mm,
        by a scan on the 44 generated plants of tests/controllers/test_plant_gains.py: at 0.35 mm two of them
        end 0.37 and 0.51 mm off (band 0.3 mm), just outside the window (one stuck by its seals, one creeping
        in on the position loop alone), at 0.5 mm two others, at 2 mm three (one overshooting 1.8 % of its
        travel), at 1 mm none.
      hold_band_m: close the valve inside this error at rest; 20 um, one encoder count.
      hold_speed_m_s: "at rest" below this estimated speed; assumed 2 mm/s, a tenth of
        an encoder count per control period.
      velocity_filter_hz: cut-off of the velocity estimate's low-pass; assumed 40 Hz, above
        the loop's few hertz and below the 50 Hz dither and the encoder's count noise.
      force_highpass_hz: corner below which the force feedback lets go, Hz; None: the plant's ``w_n / 2 pi``,
        so the pneumatic mode is damped but held friction and weight are not fought.
    """

    kp_ma_per_m: float | None = None
    kv_ma_s_per_m: float | None = None
    kf_ma_per_n: float | None = None
    ki_ma_per_m_s: float | None = None
    position_pole_ratio: float = 1.32
    force_pole_ratio: float = 15.4
    force_pole_max_rad_s: float = 67.0
    force_damping: float = 1.0
    ki_ratio_per_s: float = 1.0
    brake_fraction: float = 0.35
    brake_accel_m_s2: float | None = None
    brake_corner_rad_s: float = 10.0
    integral_limit_ma: float = 80.0
    integral_window_m: float = 1e-3
    hold_band_m: float = 20e-6
    hold_speed_m_s: float = 2e-3
    velocity_filter_hz: float = 40.0
    force_highpass_hz: float | None = None

    def __post_init__(self):
        n = type(self).__name__
        for f in dataclasses.fields(self):
            if getattr(self, f.name) is not None:
                v.nonnegative(n, f.name, getattr(self, f.name))
        for name in ("velocity_filter_hz", "position_pole_ratio", "force_pole_ratio", "force_pole_max_rad_s",
                     "force_damping", "brake_fraction", "brake_corner_rad_s"):
            v.positive(n, name, getattr(self, name))
        if self.brake_accel_m_s2 is not None:
            v.positive(n, "brake_accel_m_s2", self.brake_accel_m_s2)


GAINS = ("kp_ma_per_m", "kv_ma_s_per_m", "kf_ma_per_n", "ki_ma_per_m_s")
"""What :func:`design_gains` designs where the parameters leave it None."""


def design_gains(plant: AxisPlant, p: ServoParams) -> dict[str, float]:
    """The four gains for ``plant``: those ``p`` gives, the rest by the pole placement of :class:`ServoParams`."""
    M, g, k, kq = plant.mass_kg, plant.gear, plant.stiffness_n_per_m, plant.force_rate_n_s_per_ma
    wn = plant.natural_frequency_rad_s
    p1, wf, zf = p.position_pole_ratio * wn, min(p.force_pole_ratio * wn, p.force_pole_max_rad_s), p.force_damping
    kp = p1 * wf**2 * M / (g * kq)
    designed = {"kp_ma_per_m": kp,
                "kv_ma_s_per_m": max(0.0, ((wf**2 + 2 * zf * wf * p1) * M / g - k * g) / kq),
                "kf_ma_per_n": (p1 + 2 * zf * wf) / kq,
                "ki_ma_per_m_s": p.ki_ratio_per_s * (kp if p.kp_ma_per_m is None else p.kp_ma_per_m)}
    return {name: designed[name] if getattr(p, name) is None else float(getattr(p, name)) for name in GAINS}


def brake_accel(plant: AxisPlant, p: ServoParams) -> float:
    """``a_b``, the braking curve's deceleration (m/s^2): ``p.brake_accel_m_s2`` where given, else
    ``brake_fraction`` of what full opening makes on the smaller piston area against the Coulomb friction and
    the weight, ``(g (A_min (p_s - p_atm) - F_c) - |f_bias|) / M`` (at least 1 N's worth)."""
    if p.brake_accel_m_s2 is not None:
        return float(p.brake_accel_m_s2)
    force = plant.gear * (min(plant.area_a_m2, plant.area_b_m2) * (plant.supply_pa - P_ATM) - plant.coulomb_n)
    return p.brake_fraction * max(force - abs(plant.bias_n), 1.0) / plant.mass_kg


@njit(cache=True, any_layout=True)  # one version for one simulation's qpos and a batch's
def _update(qpos, qi, res, p_a, p_b, j, sens, noise, target, st, u_out, g, vt, cmd):
    kp, kv, kf, ki, ilim, win, hband, hspeed, alpha, beta, dt, area_a, area_b, f_hold, u_hold, k_s = (
        g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8], g[9], g[10], g[11], g[12], g[13], g[14], g[15])
    enc_sigma, p_res, p_sigma = sens[0], sens[1], sens[2]
    span = vt[1] - vt[0]
    for i in range(qpos.shape[0]):
        x = quantise(qpos[i, qi] + enc_sigma * noise[i, 0], res)
        pa = quantise(p_a[i] + p_sigma * noise[i, 1], p_res)
        pb = quantise(p_b[i] + p_sigma * noise[i, 2], p_res)
        force = area_a * pa - area_b * pb
        s = st[i]  # x_prev, v, integral, f_lp, started, r_s, v_s, a_b, M / g
        a_b, m_g = s[7], s[8]
        e_c = a_b * (kv / kp) ** 2 if kp > 0.0 else math.inf
        d_c = a_b / k_s**2  # the braking curve's corner: linear at k_s within, sqrt(2 a_b (|d| - d_c / 2)) beyond
        if s[4] == 0.0:
            s[0], s[2], s[3], s[4], s[5], s[6] = x, u_hold, f_hold, 1.0, x, 0.0
            if abs(target[i] - x) <= e_c:  # the step's linear braking asks no more than a_b
                s[5] = target[i]
        s[1] += alpha * ((x - s[0]) / dt - s[1])
        s[0] = x
        # the shaped set-point r_s, v_s: towards the target at a_b, its speed never above sqrt(2 a_b |target - r_s|)
        d = target[i] - s[5]
        v_old = s[6]
        if d != 0.0 or s[6] != 0.0:
            curve = k_s * abs(d) if abs(d) <= d_c else math.sqrt(2.0 * a_b * (abs(d) - 0.5 * d_c))
            vs = min(abs(s[6]) + a_b * dt, curve) if s[6] * d >= 0.0 else 0.0
            s[6] = math.copysign(vs, d)
            s[5] += s[6] * dt
            if (target[i] - s[5]) * d <= 0.0 or abs(d) <= 1e-9:
                s[5], s[6] = target[i], 0.0
        f_dyn = force - m_g * (s[6] - v_old) / dt  # the force less what the set-point's acceleration asks
        s[3] += beta * (f_dyn - s[3])
        e = target[i] - x
        hold = abs(e) <= hband and abs(s[1]) < hspeed
        if not hold and abs(e) <= win:
            s[2] = min(max(s[2] + ki * e * dt, u_hold - ilim), u_hold + ilim)
        if hold:
            u = u_hold
        else:
            u = kp * (s[5] - x) - kv * (s[1] - s[6]) - kf * (f_dyn - s[3]) + s[2]
            u = min(max(u, -span), span)
        u_out[i] = u
        cmd[i, j] = demand_to_code(u, vt, True)


class Servo(Controller):
    """Position-velocity-force servo with integral action on one proportional-valve axis."""

    def __init__(self, params: ServoParams, io: AxisIO, period_s: float):
        self.params, self.io, self.period_s = params, io, period_s
        self.axes = (io.axis,)
        if io.pressure is None:
            io.pressure = PressureSensor()
        self.cylinder = io.shared("cylinder", lambda d: d.cylinder)
        self.vt = io.shared("valve zones and DAC", lambda d: valve_table(d.valve))
        self.sens = np.array([io.encoder.noise_m, io.pressure.resolution_pa, io.pressure.noise_pa])
        self.plant: AxisPlant | None = None
        self.gains: dict[str, float] = {}

    def _design(self) -> None:
        """The gains for the plant as the first simulation stands (at its start, on a reset)."""
        p, c, dt = self.params, self.cylinder, self.period_s
        designed = any(getattr(p, n) is None for n in (*GAINS, "force_highpass_hz"))
        self.plant = axis_plant(self.io) if designed else None
        self.gains = design_gains(self.plant, p) if self.plant is not None else {n: getattr(p, n) for n in GAINS}
        alpha = 1.0 - math.exp(-2 * math.pi * p.velocity_filter_hz * dt)
        f_hp = p.force_highpass_hz
        if f_hp is None:
            f_hp = self.plant.natural_frequency_rad_s / (2 * math.pi)
        self.gains["force_highpass_hz"] = f_hp
        self.gains["brake_accel_m_s2"] = brake_accel(self.plant if self.plant is not None else axis_plant(self.io), p)
        beta = 1.0 - math.exp(-2 * math.pi * f_hp * dt)
        gn = self.gains
        self.g = np.array([gn["kp_ma_per_m"], gn["kv_ma_s_per_m"], gn["kf_ma_per_n"], gn["ki_ma_per_m_s"],
                           p.integral_limit_ma, p.integral_window_m, p.hold_band_m, p.hold_speed_m_s,
                           alpha, beta, dt, c.area_a * c.count, c.area_b * c.count, self._holding_force(),
                           self._holding_demand(), p.brake_corner_rad_s])

    def _plant(self) -> AxisPlant:
        """The plant the gains were designed for, else the axis' as it stands (the gains all given)."""
        return self.plant if self.plant is not None else axis_plant(self.io)

    def _holding_force(self) -> float:
        """The chambers' force ``A_A p_A - A_B p_B`` that holds the axis at its start (its weight through the
        gear, and the atmosphere on the rod's area), N: where the force feedback's low-pass starts."""
        plant = self.plant if self.plant is not None else axis_plant(self.io)
        c = self.cylinder
        return plant.bias_n / plant.gear + P_ATM * c.count * (c.area_a - c.area_b)

    def _holding_demand(self) -> float:
        """``u_h``, mA: the plant's holding demand where the plant was read, else 0 (gains all given)."""
        return self.plant.holding_demand_ma if self.plant is not None else 0.0

    def _braking(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(a_b, M / g)``, each ``(n,)``: the braking curve's deceleration and the moved mass over the gear of
        every simulation, its own masses, drive and start (:func:`brake_accel`)."""
        import mujoco

        io, p = self.io, self.params
        sim = io.sim
        masses = sim.expand("body_mass")
        own = sim.batch is not None and not all(np.array_equal(m, sim.model.body_mass) for m in masses)
        model = copy.copy(sim.model) if own else sim.model  # a batch's masses differ: written into a copy
        data = mujoco.MjData(model)
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, io.drives[0].actuator)
        gear = float(model.actuator_gear[aid, 0]) if aid >= 0 else 1.0
        dof = int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, io.joint)])
        full = np.zeros((model.nv, model.nv))
        a_b, m_g = np.zeros(n), np.zeros(n)
        base = self._plant()
        done = {}  # simulations alike (masses, start, drive) brake alike: worked out once
        for i in range(n):
            key = (masses[i].tobytes(), sim.qpos[i].tobytes(), id(io.drives[i]))
            if key in done:
                a_b[i], m_g[i] = done[key]
                continue
            if own:
                model.body_mass[:] = masses[i]
            data.qpos[:] = sim.qpos[i]
            mujoco.mj_forward(model, data)
            mujoco.mj_fullM(model, data, full)
            d = io.drives[i]
            c = d.cylinder
            plant = dataclasses.replace(base, mass_kg=float(full[dof, dof]), bias_n=float(data.qfrc_bias[dof]),
                                        gear=gear, area_a_m2=c.area_a * c.count, area_b_m2=c.area_b * c.count,
                                        supply_pa=d.supply_pa, coulomb_n=d.friction.coulomb_n * d.friction.scale)
            a_b[i], m_g[i] = done[key] = brake_accel(plant, p), plant.mass_kg / gear
        return a_b, m_g

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        self._design()
        self.target = np.array(target, dtype=float)
        n = self.target.shape[0]
        self.st = np.zeros((n, 9))
        self.st[:, 7], self.st[:, 8] = self._braking(n)
        self.u = np.zeros(n)

    def retarget(self, sims, target) -> None:
        """New set-points for simulations ``sims``; the integral starts afresh."""
        self.target[sims] = target
        self.st[sims, 2] = self.g[14]
        self.st[sims, 5], self.st[sims, 6] = self.st[sims, 0], self.st[sims, 1]
        e_c = self.st[sims, 7] * (self.g[1] / self.g[0]) ** 2 if self.g[0] > 0.0 else np.inf
        step = np.abs(self.target[sims] - self.st[sims, 0]) <= e_c
        self.st[sims, 5] = np.where(step, self.target[sims], self.st[sims, 5])

    def update(self, t: float) -> None:
        self.io.sample()
        _update(*self._args())

    def _args(self, i: slice | None = None) -> tuple:
        """The update's arguments, the per-simulation ones of simulations ``i`` (None: all)."""
        r = self.rows_of(i)
        io = self.io
        return (r(io.sim.qpos), io.qi, io.encoder.resolution_m, r(io.p_a), r(io.p_b), io.j, self.sens, r(io.noise),
                r(self.target), r(self.st), r(self.u), self.g, self.vt, r(io.sim.layer.cmd))

    def native_calls(self) -> list | None:
        return chain(self.io.native_calls(), bind(_update, *self._args()))

    def native_calls_of(self, sim: int) -> list | None:
        return chain(self.io.native_calls_of(sim), bind(_update, *self._args(slice(sim, sim + 1))))

    def native_calls_each(self, nsim: int) -> list | None:
        return chain_each(self.io.native_calls_each(nsim), bind_each(_update, nsim, *self._args(EACH)))

    def signals(self) -> dict[str, np.ndarray]:
        return {"demand_ma": self.u, "velocity_m_s": self.st[:, 1]}

    def report(self, sim: int = 0) -> dict:
        """The gains the run used (and the plant they were designed for, where any was)."""
        out = {"gains": dict(self.gains)}
        if self.plant is not None:
            out["plant"] = self.plant.as_dict()
        return out


SPEC = ControllerSpec(
    "servo", "position, velocity and chamber-force feedback with a windowed integral (beyond the seed)",
    lambda io, config, period_s: Servo(config["servo"], io, period_s),
    params=ServoParams, valve="proportional", unit="m", pressure=True,
    gains=lambda plant, params: {**design_gains(plant, params), "force_highpass_hz": (
        params.force_highpass_hz if params.force_highpass_hz is not None
        else plant.natural_frequency_rad_s / (2 * math.pi)), "brake_accel_m_s2": brake_accel(plant, params)})
