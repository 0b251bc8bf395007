"""A stronger servo for the long axis: position, velocity and force feedback with integral action.

The classic state feedback of servo-pneumatics (position-velocity-
acceleration, with the acceleration measured as the chambers' force
``F = A_A p_A - A_B p_B`` from two pressure sensors), plus integral action,
dead-band compensation and a hold band::

    e   = r - x_meas
    v^  = low-pass(d x_meas / dt)                    (first order, f_v)
    u   = K_p e - K_v v^ - K_f (F^ - F_i) + I
    I  += K_i e dt          (clamped; frozen inside the hold band)

``F_i`` is the force the integral term has settled on, so the force feedback
damps the pneumatic spring without fighting the friction the carriage is
held against. Inside the hold band (``|e| <= band``, at rest) the valve is
closed: the closed-centre valve traps the air and the seal friction holds
the carriage, which avoids the stick-slip hunting a pure integrator shows.
"""

import dataclasses
import math

import numpy as np

from pneumanip import _validate as v
from pneumanip.actuators.sensors import PressureSensor
from pneumanip.controllers.base import AxisIO, opening_to_code


@dataclasses.dataclass(frozen=True)
class ServoParams:
    """Gains of the position-velocity-force servo (tuned on the seed's X axis, assumed).

    Attributes:
      kp_ma_per_m: position gain, mA/m.
      kv_ma_s_per_m: velocity gain, mA s/m.
      kf_ma_per_n: force (pressure) gain, mA/N.
      ki_ma_per_m_s: integral gain, mA/(m s).
      integral_limit_ma: anti-windup clamp, mA.
      hold_band_m: close the valve inside this error at rest; 20 um, one encoder count.
      hold_speed_m_s: "at rest" below this estimated speed.
      velocity_filter_hz: cut-off of the velocity estimate's low-pass.
    """

    kp_ma_per_m: float = 20000.0
    kv_ma_s_per_m: float = 400.0
    kf_ma_per_n: float = 0.5
    ki_ma_per_m_s: float = 50000.0
    integral_limit_ma: float = 80.0
    hold_band_m: float = 20e-6
    hold_speed_m_s: float = 2e-3
    velocity_filter_hz: float = 40.0

    def __post_init__(self):
        n = type(self).__name__
        for f in dataclasses.fields(self):
            v.nonnegative(n, f.name, getattr(self, f.name))
        v.positive(n, "velocity_filter_hz", self.velocity_filter_hz)


class Servo:
    """Position-velocity-force servo with integral action on one proportional-valve axis."""

    def __init__(self, params: ServoParams, io: AxisIO, period_s: float):
        self.params, self.io, self.period_s = params, io, period_s
        self.valve = io.drive.valve
        if io.pressure is None:
            io.pressure = PressureSensor()
        c = io.drive.cylinder
        self.area_a, self.area_b = c.area_a * c.count, c.area_b * c.count

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        self.target = np.asarray(target, dtype=float).copy()
        n = self.target.shape[0]
        self.x_prev = np.asarray(start, dtype=float).copy()
        self.v = np.zeros(n)
        self.integral = np.zeros(n)
        self.f_int = np.zeros(n)
        self.u = np.zeros(n)
        self.alpha = 1.0 - math.exp(-2 * math.pi * self.params.velocity_filter_hz * self.period_s)

    def update(self, t: float) -> None:
        p = self.params
        io = self.io
        io.sample()
        x = io.position()
        pr = io.pressures()
        force = self.area_a * pr[:, 0] - self.area_b * pr[:, 1]
        self.v += self.alpha * ((x - self.x_prev) / self.period_s - self.v)
        self.x_prev = x
        e = self.target - x
        hold = (np.abs(e) <= p.hold_band_m) & (np.abs(self.v) < p.hold_speed_m_s)
        span = self.valve.zones_ma[1] - self.valve.zones_ma[0]
        self.integral = np.where(
            hold, self.integral,
            np.clip(self.integral + p.ki_ma_per_m_s * e * self.period_s, -p.integral_limit_ma, p.integral_limit_ma),
        )
        # the force the loop settles on while the integral holds still: slow tracking
        self.f_int += 0.02 * (force - self.f_int)
        u = p.kp_ma_per_m * e - p.kv_ma_s_per_m * self.v - p.kf_ma_per_n * (force - self.f_int) + self.integral
        self.u = np.where(hold, 0.0, np.clip(u, -span, span))
        io.write(opening_to_code(self.u, self.valve))

    def signals(self) -> dict[str, np.ndarray]:
        return {"demand_ma": self.u, "velocity_m_s": self.v}
