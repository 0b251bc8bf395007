"""Positioning on an on/off 5/3 closed-centre valve: bang-bang with a braking point, then minimum pulses.

The valve has three commands (-1, 0, 1); its spool follows a command after the switching delay ``t_sw``
and a lag ``tau_s``. With ``e = r - x``, ``d = sign(e)``, ``v`` the low-passed encoder speed, ``F`` the
chambers' force from the pressure sensors and ``Fdot^`` its low-passed rate::

    move:   cmd = d            until |e| <= (1 + m) d_stop(|v|)       (only where |e| > 2 dx_min at the start)
    brake:  cmd = -d           until |v| <= a_b t_sw                  (the delay takes out the rest)
    pulse:  sigma = e - (F + Fdot^ t_sw - F_h) / (k g) - 2 zeta v / w_n
            cmd = sign(sigma)  where |sigma| > dF_min / (2 k g), else 0; a pulse lasts at least t_on
    hold:   cmd = 0            at rest with |e| <= dx_min / 2        (the closed centre traps the air)

``sigma`` is the target's distance from the point the carriage comes to rest at on the trapped air's
spring, the valve's delay looked ahead; ``F_h = f_bias / g`` the force that holds the axis. The braking
point and the pulse come from the plant at reset (:func:`onoff_plant`), joint-side, gear ``g``::

    a_b      = (g (p_s A_rev - p_atm A_fwd) + g F_c + d f_bias) / M      braking deceleration
    t_p      = (p_s - p_atm) (A_A + A_B) / Fdot                          force reversal time
    d_stop   = v (t_sw + tau_s + t_p / 2) + v^2 / (2 a_b)                stopping distance from speed v
    t_on     = t_sw + tau_s                                              the shortest full pulse
    dF_min   = Fdot t_on                                                 the force one pulse adds
    dx_min   = 2 (F_s + dF_min - F_c) / (k g)                            the most one pulse moves
    w_n      = sqrt(k g^2 / M)

``Fdot`` is the chambers' force rate at full opening with both chambers at the mean of supply and
atmosphere, ``k`` their stiffness at mid-stroke (:mod:`~pneumanip.controllers.plant`), ``F_s``,
``F_c`` the breakaway and Coulomb friction, ``m`` a braking margin. ``dx_min`` is a stick-slip step:
a carriage held by its seals at the edge of breakaway, given ``dF_min`` more, swings on the trapped
air's spring until Coulomb friction stops it at twice the excess over ``F_c`` (a mass on a spring
released from rest). It is the accuracy the valve gives (:func:`minimum_pulse_move`); where it exceeds
the travel, the valve cannot position the axis.
"""

import dataclasses
import math

import numpy as np

from pneumanip.actuators.air import P_ATM
from pneumanip.actuators.flow_inverse import chamber_rates_at, plant_row
from pneumanip.actuators.sensors import PressureSensor
from pneumanip.controllers.base import AxisIO, Controller, ControllerSpec
from pneumanip.errors import ConfigError
from pneumanip.params import checks as v

MOVE, BRAKE, PULSE, HOLD = 0.0, 1.0, 2.0, 3.0


@dataclasses.dataclass(frozen=True)
class OnOffPlant:
    """One on/off-valve slide axis as :class:`OnOffServo` designs for it (module docstring), SI, joint-side.

    Attributes:
      mass_kg: ``M``.  bias_n: ``f_bias`` (qfrc_bias at rest).  gear: ``g``.
      area_a_m2, area_b_m2: the piston areas.  supply_pa: ``p_s``, absolute.
      stiffness_n_per_m: ``k``, piston-side.  force_rate_n_per_s: ``Fdot``, piston-side.
      static_n, coulomb_n: ``F_s``, ``F_c``, piston-side (the drive's scale applied).
      switching_delay_s, spool_time_constant_s: the valve's ``t_sw``, ``tau_s``.
    """

    mass_kg: float
    bias_n: float
    gear: float
    area_a_m2: float
    area_b_m2: float
    supply_pa: float
    stiffness_n_per_m: float
    force_rate_n_per_s: float
    static_n: float
    coulomb_n: float
    switching_delay_s: float
    spool_time_constant_s: float

    @property
    def pulse_s(self) -> float:
        """``t_on = t_sw + tau_s``: the shortest command that opens the valve fully and closes it again, s."""
        return self.switching_delay_s + self.spool_time_constant_s

    def braking_deceleration(self, direction: float) -> float:
        """``a_b`` for a move in ``direction`` (+1 or -1), m/s^2 (rad/s^2), at least 1e-3 of gravity's."""
        fwd, rev = (self.area_a_m2, self.area_b_m2) if direction > 0 else (self.area_b_m2, self.area_a_m2)
        f = self.gear * (self.supply_pa * rev - P_ATM * fwd + self.coulomb_n) + direction * self.bias_n
        return max(f / self.mass_kg, 1e-2)

    @property
    def reversal_s(self) -> float:
        """``t_p``: the time the valve takes to turn the chambers' force from one end to the other, s."""
        return (self.supply_pa - P_ATM) * (self.area_a_m2 + self.area_b_m2) / self.force_rate_n_per_s

    def stopping_distance(self, speed: float, direction: float) -> float:
        """``d_stop``, m (rad): how far the axis runs from ``speed`` once the valve is reversed."""
        t = self.switching_delay_s + self.spool_time_constant_s + 0.5 * self.reversal_s
        return speed * t + speed**2 / (2.0 * self.braking_deceleration(direction))

    def as_dict(self) -> dict:
        """The plant's numbers with the derived ones (JSON-able)."""
        return {**dataclasses.asdict(self), "pulse_s": self.pulse_s, "reversal_s": self.reversal_s,
                "minimum_pulse_move_m": minimum_pulse_move(self)}


def minimum_pulse_move(plant: OnOffPlant) -> float:
    """``dx_min = 2 (F_s + Fdot t_on - F_c) / (k g)``: the most one shortest pulse moves the axis, m (rad)."""
    df = plant.force_rate_n_per_s * plant.pulse_s
    return 2.0 * (plant.static_n + df - plant.coulomb_n) / (plant.stiffness_n_per_m * plant.gear)


def drive_onoff_plant(drive, mass_kg: float, bias_n: float = 0.0, gear: float = 1.0) -> OnOffPlant:
    """The :class:`OnOffPlant` of ``drive`` (a 5/3 on/off valve) moving ``mass_kg`` against ``bias_n``."""
    vt = drive.valve
    if getattr(vt, "positions", None) != 3:
        raise ConfigError(f"drive {drive.name!r}: on/off positioning needs a 5/3 closed-centre valve "
                          f"(valve.positions = 3), got {getattr(vt, 'positions', type(vt).__name__)!r}: a 5/2 valve "
                          "cannot hold the carriage between its end stops")
    if not (mass_kg > 0.0 and math.isfinite(mass_kg)):
        raise ConfigError(f"drive {drive.name!r}: the moved mass must be > 0 kg to design, got {mass_kg:g}")
    if not gear > 0.0:
        raise ConfigError(f"drive {drive.name!r}: on/off positioning is designed for a positive gear, got {gear:g}")
    c = drive.cylinder
    aa, ab = c.area_a * c.count, c.area_b * c.count
    va, vb = drive.chamber_volumes(0.5 * c.stroke_m)
    pm = 0.5 * (drive.supply_pa + P_ATM)
    k = drive.thermo.gamma * pm * (aa**2 / va + ab**2 / vb)
    P = plant_row(drive)
    dpa, dpb = chamber_rates_at(1.0, pm, pm, va, vb, P)
    fdot = aa * dpa - ab * dpb
    f = drive.friction
    return OnOffPlant(mass_kg=float(mass_kg), bias_n=float(bias_n), gear=float(gear), area_a_m2=aa, area_b_m2=ab,
                      supply_pa=drive.supply_pa, stiffness_n_per_m=k, force_rate_n_per_s=float(fdot),
                      static_n=f.static_n * f.scale, coulomb_n=f.coulomb_n * f.scale,
                      switching_delay_s=vt.switching_delay_s, spool_time_constant_s=vt.spool_time_constant_s)


def onoff_plant(io: AxisIO) -> OnOffPlant:
    """The :class:`OnOffPlant` of the axis behind ``io`` as its first simulation stands now: the joint-space mass
    matrix' diagonal and ``qfrc_bias`` at its ``qpos`` with its body masses (as :func:`.plant.axis_plant`)."""
    import copy

    import mujoco

    sim = io.sim
    model = copy.copy(sim.model)
    model.body_mass[:] = sim.expand("body_mass")[0]
    data = mujoco.MjData(model)
    data.qpos[:] = sim.qpos[0]
    mujoco.mj_forward(model, data)
    dof = int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, io.joint)])
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    drive = io.drives[0]
    aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, drive.actuator)
    gear = float(model.actuator_gear[aid, 0]) if aid >= 0 else 1.0
    return drive_onoff_plant(drive, float(M[dof, dof]), float(data.qfrc_bias[dof]), gear)


@dataclasses.dataclass(frozen=True)
class OnOffServoParams:
    """Settings of :class:`OnOffServo`; a value left None is designed from the plant at reset.

    Attributes:
      braking_margin: ``m``, the share added to ``d_stop`` before braking; assumed 0.2 (the chambers are not
        at the mean pressure the reversal time assumes).
      pulse_s: the shortest pulse's command time, s; None: ``t_on = t_sw + tau_s``.
      band_m: hold inside this error at rest, m; None: half the minimum-pulse move ``dx_min / 2``.
      rest_s: how long the axis must be at rest before it holds or moves again, s; assumed 0.04.
      rest_speed_m_s: "at rest" below this estimated speed; assumed 2 mm/s (as the servo's).
      remove_m: farther than this from the target (at the start, or at rest), move and brake instead of
        pulsing, m; None: ``2 dx_min``.
      velocity_filter_hz: the speed estimate's low-pass; assumed 40 Hz (as the servo's).
      damping: ``zeta``, the speed's weight ``2 zeta / w_n`` in ``sigma``; 0.5, by a scan on the commissioning
        grid (``draw_many(3, 12)``, on/off valves): at 1 four of its nine possible plants settle without
        overshoot (three at 0.5), but the long moves end 27-74 mm off, the 1.3 m one at 74 mm of its 82 mm
        band; at 2 that one ends 149 mm off, outside it.
    """

    braking_margin: float = 0.2
    pulse_s: float | None = None
    band_m: float | None = None
    rest_s: float = 0.04
    rest_speed_m_s: float = 2e-3
    remove_m: float | None = None
    velocity_filter_hz: float = 40.0
    damping: float = 0.5

    def __post_init__(self):
        n = type(self).__name__
        for f in dataclasses.fields(self):
            if getattr(self, f.name) is not None:
                v.nonnegative(n, f.name, getattr(self, f.name))
        v.positive(n, "velocity_filter_hz", self.velocity_filter_hz)
        for name in ("pulse_s", "band_m", "remove_m"):
            if getattr(self, name) is not None:
                v.positive(n, name, getattr(self, name))


def design(plant: OnOffPlant, p: OnOffServoParams) -> dict[str, float]:
    """The pulse, band, re-move distance and dead zone of ``sigma`` for ``plant``: those ``p`` gives, the rest by
    the module's rule."""
    dx = minimum_pulse_move(plant)
    return {"pulse_s": plant.pulse_s if p.pulse_s is None else float(p.pulse_s),
            "band_m": 0.5 * dx if p.band_m is None else float(p.band_m),
            "remove_m": 2.0 * dx if p.remove_m is None else float(p.remove_m),
            "dead_m": 0.5 * plant.force_rate_n_per_s * plant.pulse_s / (plant.stiffness_n_per_m * plant.gear),
            "minimum_pulse_move_m": dx}


class OnOffServo(Controller):
    """Bang-bang with a braking point, then pulses on the trapped air's rest point, on one on/off 5/3 valve axis
    (module docstring)."""

    def __init__(self, params: OnOffServoParams, io: AxisIO, period_s: float):
        self.params, self.io, self.period_s = params, io, period_s
        self.axes = (io.axis,)
        if io.pressure is None:
            io.pressure = PressureSensor()
        io.shared("valve", lambda d: d.valve)
        if getattr(io.drives[0].valve, "positions", None) != 3:
            drive_onoff_plant(io.drives[0], 1.0)  # raises, naming the valve
        self.plant: OnOffPlant | None = None
        self.gains: dict[str, float] = {}

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        self.plant = onoff_plant(self.io)
        self.gains = design(self.plant, self.params)
        self.target = np.array(target, dtype=float)
        n = self.target.shape[0]
        self.state = np.full(n, MOVE)
        self.clock = np.zeros(n)  # time in the state, s
        self.rest = np.zeros(n)  # time at rest, s
        self.x_prev = np.full(n, np.nan)
        self.vel = np.zeros(n)
        self.f_prev = np.full(n, np.nan)
        self.frate = np.zeros(n)
        self.dir = np.zeros(n)
        self.cmd = np.zeros(n)
        self.npulse = np.zeros(n)
        self.alpha = 1.0 - math.exp(-2 * math.pi * self.params.velocity_filter_hz * self.period_s)

    def retarget(self, sims, target) -> None:
        """New set-points for simulations ``sims``: each moves again."""
        self.target[sims] = target
        self.state[sims] = MOVE
        self.clock[sims] = 0.0

    def update(self, t: float) -> None:
        self.io.sample()
        x = self.io.position()
        pr = self.io.pressures()
        pl0 = self.plant
        force = pl0.area_a_m2 * pr[:, 0] - pl0.area_b_m2 * pr[:, 1] - P_ATM * (pl0.area_a_m2 - pl0.area_b_m2)
        f_hold = pl0.bias_n / pl0.gear
        first = np.isnan(self.f_prev)
        self.f_prev[first] = force[first]
        self.frate += self.alpha * ((force - self.f_prev) / self.period_s - self.frate)
        self.f_prev[:] = force
        kj = pl0.stiffness_n_per_m * pl0.gear
        wn = math.sqrt(pl0.stiffness_n_per_m * pl0.gear**2 / pl0.mass_kg)
        dt, p, g, pl = self.period_s, self.params, self.gains, self.plant
        first = np.isnan(self.x_prev)
        self.x_prev[first] = x[first]
        self.vel += self.alpha * ((x - self.x_prev) / dt - self.vel)
        self.x_prev[:] = x
        for i in range(x.shape[0]):
            e, vi = self.target[i] - x[i], self.vel[i]
            self.clock[i] += dt
            self.rest[i] = self.rest[i] + dt if abs(vi) < p.rest_speed_m_s else 0.0
            s = self.state[i]
            if s == MOVE and self.clock[i] <= dt:
                self.dir[i] = 1.0 if e > 0 else -1.0
                if abs(e) <= g["remove_m"]:  # a short move: the rest-point law alone
                    s = self._to(i, PULSE)
            if s == MOVE:
                d = self.dir[i]
                towards = max(d * vi, 0.0)
                if d * e <= (1.0 + p.braking_margin) * pl.stopping_distance(towards, d):
                    s = self._to(i, BRAKE if towards > p.rest_speed_m_s else PULSE)
            if s == BRAKE:
                d = self.dir[i]
                if d * vi <= pl.braking_deceleration(d) * pl.switching_delay_s:
                    s = self._to(i, PULSE)
            if s == PULSE:
                # the carriage's rest point on the trapped air, a switching delay ahead
                sigma = e - (force[i] + self.frate[i] * pl.switching_delay_s - f_hold) / kj - 2.0 * p.damping * vi / wn
                on = self.dir[i] != 0.0 and self.clock[i] < g["pulse_s"]
                if not on:
                    c = 0.0 if abs(sigma) <= g["dead_m"] else (1.0 if sigma > 0 else -1.0)
                    if c != 0.0 and c != self.cmd[i]:
                        self.npulse[i] += 1
                        self.clock[i] = 0.0
                    self.dir[i] = c
                if self.rest[i] >= p.rest_s and self.dir[i] == 0.0:
                    if abs(e) > g["remove_m"]:
                        s = self._to(i, MOVE)
                        self.dir[i] = 1.0 if e > 0 else -1.0
                    elif abs(e) <= g["band_m"]:
                        s = self._to(i, HOLD)
            if s == HOLD and self.rest[i] >= p.rest_s and abs(e) > g["band_m"]:
                s = self._to(i, PULSE)
            self.cmd[i] = self.dir[i] if s in (MOVE, PULSE) else -self.dir[i] if s == BRAKE else 0.0
        self.io.write(self.cmd)

    def _to(self, i: int, state: float) -> float:
        if state != self.state[i]:
            self.state[i], self.clock[i], self.rest[i] = state, 0.0, 0.0
            if state == PULSE:
                self.dir[i] = 0.0  # sigma decides the first pulse
        return state

    def signals(self) -> dict[str, np.ndarray]:
        return {"command": self.cmd, "state": self.state, "velocity_m_s": self.vel}

    def report(self, sim: int = 0) -> dict:
        """The design the run used, the plant it was made for, and the pulses simulation ``sim`` took."""
        return {"gains": dict(self.gains), "plant": self.plant.as_dict(), "pulses": int(self.npulse[sim])}


SPEC = ControllerSpec(
    "on-off-servo", "on/off 5/3 valves: bang-bang with a braking point, then pulses on the trapped air's rest point",
    lambda io, config, period_s: OnOffServo(config["on-off-servo"], io, period_s),
    params=OnOffServoParams, valve="on-off", unit="m", pressure=True)
