"""A stronger servo for the long axis: position, velocity and force feedback with integral action.

The classic state feedback of servo-pneumatics (position-velocity-
acceleration, with the acceleration measured as the chambers' force
``F = A_A p_A - A_B p_B`` from two pressure sensors), plus integral action,
dead-band compensation and a hold band::

    e   = r - x_meas
    v^  = low-pass(d x_meas / dt)                    (first order, f_v)
    u   = K_p e - K_v v^ - K_f (F^ - F_lp) + I
    I  += K_i e dt          (only within the integration window |e| <= w,
                             clamped; frozen inside the hold band)

``F_lp`` is the force low-passed at ``f_hp``, so the force feedback damps the
pneumatic spring without holding the carriage off target against the seal
friction. Inside the hold band (``|e| <= band``, at rest) the valve is
closed: the closed-centre valve traps the air and the seal friction holds
the carriage, which avoids the stick-slip hunting a pure integrator shows.
"""

import dataclasses
import math

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.sensors import PressureSensor, quantise
from pneumanip.controllers.base import AxisIO, Controller, ControllerSpec, bind, chain, demand_to_code, valve_table
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class ServoParams:
    """Gains of the position-velocity-force servo.

    Start values from pole placement on the linearised X axis (46 kg, pneumatic
    stiffness about 1.3 kN/m, force-rate gain about 30 N/s per mA: a triple pole
    near -20 rad/s gives K_p = 12000, K_v = 1700, K_f = 2), then tuned on the
    nonlinear plant by ``pneumanip tune gantry --controller servo --budget 250
    --robust 4 --duration 2.5 --band 0.05mm`` (seed 0; the 125 mm move with
    payload, supply and friction varied; 320 evaluations, cost 1.85 s against
    13.6 s for the start values). When the drive model was grounded (the lines by Fanno flow pass
    56 % more air), the freer axis overshot the long moves by 10-19 mm: the velocity gain was
    raised from 11700 to 13000 and the integral gain from 5100 to 12000 by a scan on the eight
    moves of the gantry README (``docs/gantry_moves.py``): no overshoot, every move within
    0.044 mm, settled in 1.1-2.3 s.

    Attributes:
      kp_ma_per_m: position gain, mA/m.
      kv_ma_s_per_m: velocity gain, mA s/m.
      kf_ma_per_n: force (pressure) gain, mA/N.
      ki_ma_per_m_s: integral gain, mA/(m s).
      integral_limit_ma: anti-windup clamp, mA; assumed 80, 40 % of the 200 mA linear zone.
      integral_window_m: integrate only this close to the target, m; the
        integral must not wind up during the fast part of a move.
      hold_band_m: close the valve inside this error at rest; 20 um, one encoder count.
      hold_speed_m_s: "at rest" below this estimated speed; assumed 2 mm/s, a tenth of
        an encoder count per control period.
      velocity_filter_hz: cut-off of the velocity estimate's low-pass; assumed 40 Hz, above
        the loop's few hertz and below the 50 Hz dither and the encoder's count noise.
      force_highpass_hz: corner below which the force feedback lets go; assumed 1 Hz, near
        the axis' 0.8 Hz pneumatic mode, so the mode is damped but held friction is not fought.
    """

    kp_ma_per_m: float = 67800.0
    kv_ma_s_per_m: float = 13000.0
    kf_ma_per_n: float = 5.0
    ki_ma_per_m_s: float = 12000.0
    integral_limit_ma: float = 80.0
    integral_window_m: float = 0.35e-3
    hold_band_m: float = 20e-6
    hold_speed_m_s: float = 2e-3
    velocity_filter_hz: float = 40.0
    force_highpass_hz: float = 1.0

    def __post_init__(self):
        n = type(self).__name__
        for f in dataclasses.fields(self):
            v.nonnegative(n, f.name, getattr(self, f.name))
        v.positive(n, "velocity_filter_hz", self.velocity_filter_hz)


@njit(cache=True, any_layout=True)  # one version for one simulation's qpos and a batch's
def _update(qpos, qi, res, p_a, p_b, j, sens, noise, target, st, u_out, g, vt, cmd):
    kp, kv, kf, ki, ilim, win, hband, hspeed, alpha, beta, dt, area_a, area_b = (
        g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8], g[9], g[10], g[11], g[12])
    enc_sigma, p_res, p_sigma = sens[0], sens[1], sens[2]
    span = vt[1] - vt[0]
    for i in range(qpos.shape[0]):
        x = quantise(qpos[i, qi] + enc_sigma * noise[i, 0], res)
        pa = quantise(p_a[i] + p_sigma * noise[i, 1], p_res)
        pb = quantise(p_b[i] + p_sigma * noise[i, 2], p_res)
        force = area_a * pa - area_b * pb
        s = st[i]  # x_prev, v, integral, f_lp, started
        if s[4] == 0.0:
            s[0], s[3], s[4] = x, force, 1.0
        s[1] += alpha * ((x - s[0]) / dt - s[1])
        s[0] = x
        s[3] += beta * (force - s[3])
        e = target[i] - x
        hold = abs(e) <= hband and abs(s[1]) < hspeed
        if not hold and abs(e) <= win:
            s[2] = min(max(s[2] + ki * e * dt, -ilim), ilim)
        if hold:
            u = 0.0
        else:
            u = kp * e - kv * s[1] - kf * (force - s[3]) + s[2]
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
        c = io.shared("cylinder", lambda d: d.cylinder)
        p = params
        alpha = 1.0 - math.exp(-2 * math.pi * p.velocity_filter_hz * period_s)
        beta = 1.0 - math.exp(-2 * math.pi * p.force_highpass_hz * period_s)
        self.g = np.array([p.kp_ma_per_m, p.kv_ma_s_per_m, p.kf_ma_per_n, p.ki_ma_per_m_s,
                           p.integral_limit_ma, p.integral_window_m, p.hold_band_m, p.hold_speed_m_s,
                           alpha, beta, period_s, c.area_a * c.count, c.area_b * c.count])
        self.vt = io.shared("valve zones and DAC", lambda d: valve_table(d.valve))
        self.sens = np.array([io.encoder.noise_m, io.pressure.resolution_pa, io.pressure.noise_pa])

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        self.target = np.array(target, dtype=float)
        n = self.target.shape[0]
        self.st = np.zeros((n, 5))
        self.u = np.zeros(n)

    def retarget(self, sims, target) -> None:
        """New set-points for simulations ``sims``; the integral starts afresh."""
        self.target[sims] = target
        self.st[sims, 2] = 0.0

    def update(self, t: float) -> None:
        self.io.sample()
        _update(*self._args())

    def _args(self) -> tuple:
        io = self.io
        return (io.sim.qpos, io.qi, io.encoder.resolution_m, io.p_a, io.p_b, io.j, self.sens, io.noise,
                self.target, self.st, self.u, self.g, self.vt, io.sim.layer.cmd)

    def native_calls(self) -> list | None:
        return chain(self.io.native_calls(), bind(_update, *self._args()))

    def signals(self) -> dict[str, np.ndarray]:
        return {"demand_ma": self.u, "velocity_m_s": self.st[:, 1]}


SPEC = ControllerSpec(
    "servo", "position, velocity and chamber-force feedback with a windowed integral (beyond the seed)",
    lambda io, config, period_s: Servo(config["servo"], io, period_s),
    params=ServoParams, valve="proportional", unit="m", pressure=True)
