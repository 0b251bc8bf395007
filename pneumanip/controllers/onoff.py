"""Positioning on an on/off 5/3 closed-centre valve: full opening to a braking point short of the target, the
trapped air's rest point, then single shortest pulses from rest that never cross the target.

The valve has three commands (-1, 0, 1); its spool follows a command after the switching delay ``t_sw``
and a lag ``tau_s``. With ``e = r - x``, ``d`` the move's direction (``sign(e)`` at its start), ``v`` the
low-passed encoder speed and ``F`` the chambers' force from the pressure sensors, the axis approaches from one
side and aims to rest ``a = dx_min / 2`` short of the target, inside the band ``|e| <= dx_min``::

    move:    cmd = d      until d e <= (1 + m) d_stop(v*, acc) + a     (where |e| > 2 dx_min, at the start or at rest)
    brake:   cmd = -d     until d v <= a_b t_sw                        (the delay takes out the rest)
    settle:  rest point to the aim, the swing short of the target (below), until at rest
    pulse:   at rest:  |e| <= dx_min: hold;  |e| > 2 dx_min: move;  else one shortest pulse, cmd = sign(e) for t_on
    hold:    cmd = 0      at rest with |e| <= dx_min                   (the closed centre traps the air)

The braking point comes from the state the sensors give, the valve's delay ahead; joint-side, gear ``g``::

    acc      = (d (g F - f_bias) - g F_c) / M                            acceleration along the move
    v*       = v + max(acc, 0) / (2 pi f_v)                              the speed the estimate's low-pass lags
    t_d      = t_sw + tau_s,   v_1 = v* + acc t_d                        the valve still open for its delay
    j        = g (Fdot + k g v_1) / M                                    the deceleration's rate once reversed
    a_b      = (g (p_s A_rev - p_atm A_fwd) + g F_c + d f_bias) / M      the most the supply decelerates
    d_stop   = v* t_d + acc t_d^2 / 2 + the run at acceleration acc - j t down to -a_b, then -a_b, to rest

Once reversed, the chambers' force falls at the valve's rate ``Fdot`` and by the trapped air's compression
``k g v``; the deceleration is bounded by the supply's. Against runs on the commissioning grid's possible axes
(``benchmarks/onoff_stopping.py``, docs/commissioning.md) the model falls at most ``0.05 dx_min`` short of the
stop: the aim ``a`` takes that, so ``m`` is 0.

Settling, each along the move: the rest point's lead ``q`` over the carriage on the trapped air, the opening
still to come looked ahead, its swing ``R`` (a mass on that spring with Coulomb friction, the valve shut) and
the gap to the aim::

    q        = d (F + Fdot p - F_h) / (k g),  u = d v / w_n,  c_f = F_c / (k g),  w_n = sqrt(k g^2 / M)
    R(q, u)  = q - c_f + sqrt((q - c_f)^2 + u^2)            u >= 0  (how far forward it runs from here)
             = q - 3 c_f + sqrt((q + c_f)^2 + u^2)          u < 0   (back, then forward again)
    cmd      = -d   where R(q, u) > d e                              (the swing would pass the target)
             = d    where d e - a - q > delta / 2 and R(q + delta, u) <= d e
             = -d   where q - (d e - a) > delta / 2,  else 0;  a pulse lasts at least t_on

``p`` is the opening the valve has still to give, in seconds of full opening: the commands of the last ``t_sw``
and the spool's lag; ``F_h = f_bias / g`` the force that holds the axis; ``delta = Fdot t_on / (k g)`` the
shift of the rest point one shortest pulse makes. The pulse and the band come from the plant at reset
(:func:`onoff_plant`)::

    t_on     = t_sw + tau_s                                              the shortest full pulse
    dF_min   = Fdot t_on                                                 the force one pulse adds
    dx_min   = 2 (F_s + dF_min - F_c) / (k g)                            the most one pulse moves

``Fdot`` is the chambers' force rate at full opening with both chambers at the mean of supply and
atmosphere, ``k`` their stiffness at mid-stroke (:mod:`~pneumanip.controllers.plant`), ``F_s``,
``F_c`` the breakaway and Coulomb friction, ``m`` a braking margin. ``dx_min`` is a stick-slip step:
a carriage held by its seals at the edge of breakaway, given ``dF_min`` more, swings on the trapped
air's spring until Coulomb friction stops it at twice the excess over ``F_c`` (a mass on a spring
released from rest). A carriage at rest is held by at most ``F_s``, so one shortest pulse from rest moves it
at most ``dx_min``: fired only where ``|e| > dx_min``, it never crosses the target, and the axis comes to rest
up to ``dx_min`` short of it. That is the accuracy the valve gives (:func:`minimum_pulse_move`); where it
exceeds the travel, the valve cannot position the axis.

The module is over 400 lines because the plant's closed forms (braking, swing, pulse) and the per-period law
that applies them are one design, read together.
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

MOVE, BRAKE, PULSE, HOLD, SETTLE = 0.0, 1.0, 2.0, 3.0, 4.0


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

    def stopping_distance(self, speed: float, acceleration: float, direction: float) -> float:
        """``d_stop``, m (rad): how far the axis runs along ``direction`` from ``speed`` and ``acceleration``
        (along it) once the valve is reversed: ``acceleration`` for the valve's delay ``t_d``, then a deceleration
        that builds at ``j`` up to ``a_b`` (module docstring)."""
        td = self.switching_delay_s + self.spool_time_constant_s
        a0 = acceleration
        v1 = speed + a0 * td
        y = speed * td + 0.5 * a0 * td * td
        if v1 <= 0.0:
            return y
        ab = self.braking_deceleration(direction)
        j = self.gear * (self.force_rate_n_per_s + self.stiffness_n_per_m * self.gear * v1) / self.mass_kg
        tr = (a0 + ab) / j  # the ramp's end, where the deceleration reaches a_b
        ts = (a0 + math.sqrt(a0 * a0 + 2.0 * j * v1)) / j  # where the ramp alone would stop the axis
        if ts <= tr:
            return y + v1 * ts + a0 * ts**2 / 2 - j * ts**3 / 6
        v_r = v1 + a0 * tr - j * tr**2 / 2
        return y + v1 * tr + a0 * tr**2 / 2 - j * tr**3 / 6 + v_r**2 / (2.0 * ab)

    def as_dict(self) -> dict:
        """The plant's numbers with the derived ones (JSON-able)."""
        return {**dataclasses.asdict(self), "pulse_s": self.pulse_s, "minimum_pulse_move_m": minimum_pulse_move(self)}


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
    import mujoco

    from pneumanip.controllers.plant import first_model

    sim = io.sim
    model = first_model(sim)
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
      braking_margin: ``m``, the share added to ``d_stop`` before braking; 0: the aim short of the target takes
        the stopping model's error (module docstring).
      pulse_s: the shortest pulse's command time, s; None: ``t_on = t_sw + tau_s``.
      band_m: hold inside this error at rest, m; None: the minimum-pulse move ``dx_min``, the most one pulse
        from rest moves the axis (so a pulse fired outside it never crosses the target).
      aim_m: how far short of the target the braking point and the rest point aim, m; None: ``dx_min / 2``,
        the band's middle.
      rest_s: how long the axis must be at rest before it holds, pulses or moves again, s; assumed 0.04.
      rest_speed_m_s: "at rest" below this estimated speed; assumed 2 mm/s (as the servo's).
      remove_m: farther than this from the target (at the start, or at rest), move and brake instead of
        pulsing, m; None: ``2 dx_min``.
      velocity_filter_hz: the speed estimate's low-pass ``f_v``; assumed 40 Hz (as the servo's).
    """

    braking_margin: float = 0.0
    pulse_s: float | None = None
    band_m: float | None = None
    aim_m: float | None = None
    rest_s: float = 0.04
    rest_speed_m_s: float = 2e-3
    remove_m: float | None = None
    velocity_filter_hz: float = 40.0

    def __post_init__(self):
        n = type(self).__name__
        for f in dataclasses.fields(self):
            if getattr(self, f.name) is not None:
                v.nonnegative(n, f.name, getattr(self, f.name))
        v.positive(n, "velocity_filter_hz", self.velocity_filter_hz)
        for name in ("pulse_s", "band_m", "remove_m"):
            if getattr(self, name) is not None:
                v.positive(n, name, getattr(self, name))


def swing(lead: float, speed: float, friction: float) -> float:
    """``R(q, u)``: how far forward a carriage on the trapped air's spring runs with the valve shut, its rest point
    ``lead`` ahead, ``speed`` ``u = v / w_n`` and Coulomb friction ``friction`` ``c_f = F_c / (k g)`` (all lengths,
    along the move; module docstring); 0 where it never comes forward of where it is."""
    if speed >= 0.0:
        return max(lead - friction + math.hypot(lead - friction, speed), 0.0)
    return max(lead - 3.0 * friction + math.hypot(lead + friction, speed), 0.0)


def design(plant: OnOffPlant, p: OnOffServoParams) -> dict[str, float]:
    """The pulse, band, aim, re-move distance and a pulse's shift of the rest point for ``plant``: those ``p``
    gives, the rest by the module's rule."""
    dx = minimum_pulse_move(plant)
    pulse = plant.pulse_s if p.pulse_s is None else float(p.pulse_s)
    return {"pulse_s": pulse, "band_m": dx if p.band_m is None else float(p.band_m),
            "aim_m": 0.5 * dx if p.aim_m is None else float(p.aim_m),
            "remove_m": 2.0 * dx if p.remove_m is None else float(p.remove_m),
            "pulse_shift_m": plant.force_rate_n_per_s * pulse / (plant.stiffness_n_per_m * plant.gear),
            "minimum_pulse_move_m": dx}


class OnOffServo(Controller):
    """Full opening to a braking point short of the target, the trapped air's rest point, then single shortest
    pulses from rest that never cross the target, on one on/off 5/3 valve axis (module docstring)."""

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
        self.clock = np.zeros(n)  # time in the state, or since the pulse began, s
        self.rest = np.zeros(n)  # time at rest, s
        self.x_prev = np.full(n, np.nan)
        self.vel = np.zeros(n)
        self.way = np.zeros(n)  # the move's direction d
        self.dir = np.zeros(n)  # the command a pulse holds
        self.cmd = np.zeros(n)
        self.npulse = np.zeros(n)
        nhist = max(1, round(self.plant.switching_delay_s / self.period_s))
        self.hist = np.zeros((n, nhist))  # the commands of the last switching delay, oldest first
        self.spool = np.zeros(n)  # the opening the spool's lag gives the commands that reached it
        self.alpha = 1.0 - math.exp(-2 * math.pi * self.params.velocity_filter_hz * self.period_s)
        self.beta = 1.0 - math.exp(-self.period_s / max(self.plant.spool_time_constant_s, 1e-9))

    def retarget(self, sims, target) -> None:
        """New set-points for simulations ``sims``: each moves again."""
        self.target[sims] = target
        self.state[sims] = MOVE
        self.clock[sims] = 0.0

    def sense(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Read the sensors and advance the estimates: ``(x, F, p)``, each ``(nsim,)``: the positions, the
        chambers' force (piston-side) and the opening the valve has still to give (s of full opening)."""
        self.io.sample()
        x = self.io.position()
        pr = self.io.pressures()
        pl = self.plant
        force = pl.area_a_m2 * pr[:, 0] - pl.area_b_m2 * pr[:, 1] - P_ATM * (pl.area_a_m2 - pl.area_b_m2)
        first = np.isnan(self.x_prev)
        self.x_prev[first] = x[first]
        self.vel += self.alpha * ((x - self.x_prev) / self.period_s - self.vel)
        self.x_prev[:] = x
        self.spool += self.beta * (self.hist[:, 0] - self.spool)
        return x, force, self.hist.sum(axis=1) * self.period_s + self.spool * pl.spool_time_constant_s

    def stopping_distance(self, i: int, force: float) -> float:
        """``d_stop`` of simulation ``i`` as it moves now along its direction, the chambers' force ``force``:
        :meth:`OnOffPlant.stopping_distance` from ``v*`` and ``acc`` (module docstring), m (rad)."""
        pl, d = self.plant, self.way[i]
        acc = (d * (pl.gear * force - pl.bias_n) - pl.gear * pl.coulomb_n) / pl.mass_kg
        lag = 1.0 / (2 * math.pi * self.params.velocity_filter_hz)
        return pl.stopping_distance(max(d * self.vel[i], 0.0) + max(acc, 0.0) * lag, acc, d)

    def write(self) -> None:
        """Send the commands and keep them for the valve's delay."""
        self.hist[:, :-1] = self.hist[:, 1:]
        self.hist[:, -1] = self.cmd
        self.io.write(self.cmd)

    def update(self, t: float) -> None:
        x, force, pending = self.sense()
        dt, p, g, pl = self.period_s, self.params, self.gains, self.plant
        for i in range(x.shape[0]):
            e, vi = self.target[i] - x[i], self.vel[i]
            self.clock[i] += dt
            self.rest[i] = self.rest[i] + dt if abs(vi) < p.rest_speed_m_s else 0.0
            s = self.state[i]
            if s == MOVE and self.clock[i] <= dt:
                self.way[i] = 1.0 if e > 0 else -1.0
                if abs(e) <= g["remove_m"]:  # a short move: single pulses from rest
                    s = self._to(i, PULSE)
            d = self.way[i]
            if s == MOVE and d * e <= (1.0 + p.braking_margin) * self.stopping_distance(i, force[i]) + g["aim_m"]:
                s = self._to(i, BRAKE if d * vi > p.rest_speed_m_s else SETTLE)
            if s == BRAKE and d * vi <= pl.braking_deceleration(d) * pl.switching_delay_s:
                s = self._to(i, SETTLE)
            if s == SETTLE:
                f_net = force[i] + pl.force_rate_n_per_s * pending[i] - pl.bias_n / pl.gear
                s = self._settle(i, d * e, d * f_net, d * vi)
            if s == PULSE:
                s = self._step(i, e)
            if s == HOLD and self.rest[i] >= p.rest_s and abs(e) > g["band_m"]:
                s = self._to(i, PULSE)
            self.cmd[i] = self.dir[i] if s in (PULSE, SETTLE) else d if s == MOVE else -d if s == BRAKE else 0.0
        self.write()

    def _settle(self, i: int, ahead: float, f_net: float, speed: float) -> float:
        """The rest point to the aim, the swing short of the target (module docstring): ``ahead`` the target's
        distance, ``f_net`` the chambers' net force with the opening still to come, ``speed``, each along the
        move; at rest, single pulses."""
        p, g, pl = self.params, self.gains, self.plant
        on = self.dir[i] != 0.0 and self.clock[i] < g["pulse_s"]
        if self.rest[i] >= p.rest_s and not on:
            return self._to(i, PULSE)
        if not on:
            kj = pl.stiffness_n_per_m * pl.gear
            q, u, cf = f_net / kj, speed / math.sqrt(kj * pl.gear / pl.mass_kg), pl.coulomb_n / kj
            gap, delta = ahead - g["aim_m"], g["pulse_shift_m"]
            c = 0.0
            if swing(q, u, cf) > ahead or q - gap > 0.5 * delta:
                c = -1.0
            elif gap - q > 0.5 * delta and swing(q + delta, u, cf) <= ahead:
                c = 1.0
            c *= self.way[i]
            if c != 0.0 and c != self.cmd[i]:
                self.npulse[i] += 1
                self.clock[i] = 0.0
            self.dir[i] = c
        return SETTLE

    def _step(self, i: int, e: float) -> float:
        """At rest: hold inside the band, move again from farther than ``remove_m``, else one shortest pulse
        towards the target; a pulse, once begun, lasts ``t_on``."""
        p, g = self.params, self.gains
        if self.dir[i] != 0.0 and self.clock[i] >= g["pulse_s"]:
            self.dir[i] = 0.0
        if self.dir[i] != 0.0 or self.rest[i] < p.rest_s or self.clock[i] < g["pulse_s"] + p.rest_s:
            return PULSE
        if abs(e) <= g["band_m"]:
            return self._to(i, HOLD)
        if abs(e) > g["remove_m"]:
            self.way[i] = 1.0 if e > 0 else -1.0
            return self._to(i, MOVE)
        self.dir[i] = 1.0 if e > 0 else -1.0
        self.clock[i] = 0.0
        self.npulse[i] += 1
        return PULSE

    def _to(self, i: int, state: float) -> float:
        if state != self.state[i]:
            self.state[i], self.clock[i], self.rest[i], self.dir[i] = state, 0.0, 0.0, 0.0
        return state

    def signals(self) -> dict[str, np.ndarray]:
        return {"command": self.cmd, "state": self.state, "velocity_m_s": self.vel}

    def report(self, sim: int = 0) -> dict:
        """The design the run used, the plant it was made for, the pulses simulation ``sim`` took, and the accuracy
        the design gives: at rest up to ``accuracy_m`` (the band) short of the target, on the near side."""
        return {"gains": dict(self.gains), "plant": self.plant.as_dict(), "pulses": int(self.npulse[sim]),
                "accuracy_m": self.gains["band_m"], "accuracy_side": "near"}


SPEC = ControllerSpec(
    "on-off-servo", "on/off 5/3 valves: full opening to a braking point short of the target, the trapped air's rest "
    "point, then single pulses from rest that never cross it",
    lambda io, config, period_s: OnOffServo(config["on-off-servo"], io, period_s),
    params=OnOffServoParams, valve="on-off", unit="m", pressure=True)
