"""The seed's two-phase controller for a long linear axis (section 3.2).

Phase 1, until the carriage has covered ``f`` (80 %) of the travel, a
high-gain proportional controller; phase 2, the approach, a PI controller
with a small proportional gain::

    e = r - x_meas
    u = K_p1 e                                  while |x_meas - x_0| < f |r - x_0|
    u = K_p2 e + K_i integral(e dt)             after (latched)

``u`` is a valve demand in mA of opening (``u > 0`` towards A, i.e. +x),
turned into a current across the dead band (500-600 mA) and a 12-bit code by
:func:`~pneumanip.controllers.base.opening_to_code`. The integral is clamped
(anti-windup) and frozen while the valve saturates.
"""

import dataclasses

import numpy as np

from pneumanip import _validate as v
from pneumanip.controllers.base import AxisIO, opening_to_code


@dataclasses.dataclass(frozen=True)
class TwoPhaseParams:
    """Gains of the two-phase controller.

    Attributes:
      switch_fraction: fraction of the travel after which phase 2 starts; 0.8, the seed.
      kp1_ma_per_m: phase-1 gain; assumed 20 mA/mm: fully open (200 mA) 10 mm
        before the switch point's remaining travel on any move over 50 mm.
      kp2_ma_per_m: phase-2 ("small") gain, mA/m.
      ki2_ma_per_m_s: phase-2 integral gain, mA/(m s).
      integral_limit_ma: anti-windup clamp of the integral term, mA.
      deadband_compensation: jump the valve's closed zone (the seed's 500-600 mA).
    """

    switch_fraction: float = 0.8
    kp1_ma_per_m: float = 20000.0
    kp2_ma_per_m: float = 4000.0
    ki2_ma_per_m_s: float = 40000.0
    integral_limit_ma: float = 60.0
    deadband_compensation: bool = True

    def __post_init__(self):
        n = type(self).__name__
        v.in_range(n, "switch_fraction", self.switch_fraction, 0.0, 1.0)
        v.nonnegative(n, "kp1_ma_per_m", self.kp1_ma_per_m)
        v.nonnegative(n, "kp2_ma_per_m", self.kp2_ma_per_m)
        v.nonnegative(n, "ki2_ma_per_m_s", self.ki2_ma_per_m_s)
        v.nonnegative(n, "integral_limit_ma", self.integral_limit_ma)


class TwoPhase:
    """The seed's two-phase controller on one proportional-valve axis, vectorised over nsim."""

    def __init__(self, params: TwoPhaseParams, io: AxisIO, period_s: float):
        self.params, self.io, self.period_s = params, io, period_s
        self.valve = io.drive.valve

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        """Start a move from ``start`` to ``target``, both ``(nsim,)``."""
        self.start = np.asarray(start, dtype=float).copy()
        self.target = np.asarray(target, dtype=float).copy()
        n = self.start.shape[0]
        self.phase2 = np.zeros(n, bool)
        self.integral = np.zeros(n)
        self.u = np.zeros(n)

    def update(self, t: float) -> None:
        """One control period: read the encoder, write the DAC code."""
        p = self.params
        self.io.sample()
        x = self.io.position()
        e = self.target - x
        travel = np.abs(self.target - self.start)
        self.phase2 |= np.abs(x - self.start) >= p.switch_fraction * travel
        span = self.valve.zones_ma[1] - self.valve.zones_ma[0]
        u1 = p.kp1_ma_per_m * e
        u2 = p.kp2_ma_per_m * e + self.integral
        u = np.where(self.phase2, u2, u1)
        saturated = np.abs(u) >= span
        grow = self.phase2 & ~(saturated & (np.sign(e) == np.sign(self.integral)))
        self.integral = np.where(
            grow, np.clip(self.integral + p.ki2_ma_per_m_s * e * self.period_s,
                          -p.integral_limit_ma, p.integral_limit_ma), self.integral,
        )
        self.u = np.clip(u, -span, span)
        self.io.write(opening_to_code(self.u, self.valve, deadband_compensation=p.deadband_compensation))

    def signals(self) -> dict[str, np.ndarray]:
        """Per-simulation signals for logging: phase (1 or 2) and demand (mA)."""
        return {"phase": np.where(self.phase2, 2, 1), "demand_ma": self.u}
