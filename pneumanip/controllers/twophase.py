"""The seed's two-phase controller for a long linear axis (section 3.2).

Phase 1, until the carriage has covered ``f`` (80 %) of the travel, a
high-gain proportional controller; phase 2, the approach, a PI controller
with a small proportional gain::

    e = r - x_meas
    u = sat_u1(K_p1 e)                          while |x_meas - x_0| < f |r - x_0|
    u = K_p2 e + K_i integral(e dt)             after (latched)

``sat_u1`` limits the phase-1 opening (the speed the approach must brake
from: a closed valve stops the carriage on its trapped air within about
``v / omega_pneumatic``). ``u`` is a valve demand in mA of opening
(``u > 0`` towards A, i.e. +x), turned into a current across the dead band
(500-600 mA) and a 12-bit code by
:func:`~pneumanip.controllers.base.opening_to_code`. The integral is clamped
(anti-windup) and frozen while the valve saturates.
"""

import dataclasses

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.sensors import quantise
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
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class TwoPhaseParams:
    """Gains of the two-phase controller.

    The gains are the best of a 60-candidate random search on the gantry's
    X axis (125 mm, 25 mm and 500 mm moves; 3 s each; seed 1), with the
    seed's switch point kept at 80 %. No candidate reached the seed's 0.3 mm:
    see the gantry README.

    Attributes:
      switch_fraction: fraction of the travel after which phase 2 starts; 0.8, the seed.
      kp1_ma_per_m: phase-1 ("high") gain, mA/m.
      phase1_limit_ma: largest phase-1 demand, mA (200: the valve fully open).
      kp2_ma_per_m: phase-2 ("small") gain, mA/m.
      ki2_ma_per_m_s: phase-2 integral gain, mA/(m s).
      integral_limit_ma: anti-windup clamp of the integral term, mA; assumed 60, 30 % of the
        200 mA linear zone.
      deadband_compensation: jump the valve's closed zone (the seed's 500-600 mA).
    """

    switch_fraction: float = 0.8
    kp1_ma_per_m: float = 8100.0
    phase1_limit_ma: float = 64.0
    kp2_ma_per_m: float = 28.0
    ki2_ma_per_m_s: float = 12.0
    integral_limit_ma: float = 60.0
    deadband_compensation: bool = True

    def __post_init__(self):
        n = type(self).__name__
        v.in_range(n, "switch_fraction", self.switch_fraction, 0.0, 1.0)
        v.nonnegative(n, "kp1_ma_per_m", self.kp1_ma_per_m)
        v.nonnegative(n, "phase1_limit_ma", self.phase1_limit_ma)
        v.nonnegative(n, "kp2_ma_per_m", self.kp2_ma_per_m)
        v.nonnegative(n, "ki2_ma_per_m_s", self.ki2_ma_per_m_s)
        v.nonnegative(n, "integral_limit_ma", self.integral_limit_ma)


@njit(cache=True, any_layout=True)  # one version for one simulation's qpos and a batch's
def _update(qpos, qi, res, noise, sigma, start, target, phase2, integral, u_out, g, vt, cmd, j):
    frac, kp1, lim1, kp2, ki, ilim, dt, db = g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7] != 0.0
    span = vt[1] - vt[0]
    for i in range(qpos.shape[0]):
        x = quantise(qpos[i, qi] + sigma * noise[i, 0], res)
        e = target[i] - x
        if abs(x - start[i]) >= frac * abs(target[i] - start[i]):
            phase2[i] = 1.0
        if phase2[i] != 0.0:
            u = kp2 * e + integral[i]
            if not (abs(u) >= span and (e > 0) == (integral[i] > 0)):
                integral[i] = min(max(integral[i] + ki * e * dt, -ilim), ilim)
        else:
            u = min(max(kp1 * e, -lim1), lim1)
        u = min(max(u, -span), span)
        u_out[i] = u
        cmd[i, j] = demand_to_code(u, vt, db)


class TwoPhase(Controller):
    """The seed's two-phase controller on one proportional-valve axis, vectorised over nsim."""

    def __init__(self, params: TwoPhaseParams, io: AxisIO, period_s: float):
        self.params, self.io, self.period_s = params, io, period_s
        self.axes = (io.axis,)
        self.vt = io.shared("valve zones and DAC", lambda d: valve_table(d.valve))
        p = params
        self.g = np.array([p.switch_fraction, p.kp1_ma_per_m, p.phase1_limit_ma, p.kp2_ma_per_m,
                           p.ki2_ma_per_m_s, p.integral_limit_ma, period_s, float(p.deadband_compensation)])

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        """Start a move from ``start`` to ``target``, both ``(nsim,)``."""
        self.start = np.array(start, dtype=float)
        self.target = np.array(target, dtype=float)
        n = self.start.shape[0]
        self.phase2 = np.zeros(n)
        self.integral = np.zeros(n)
        self.u = np.zeros(n)

    def retarget(self, sims, target) -> None:
        """A new move for simulations ``sims``, from where each is now: phase 1 again, integral cleared."""
        self.start[sims] = self.io.position()[sims]
        self.target[sims] = target
        self.phase2[sims] = 0.0
        self.integral[sims] = 0.0

    def update(self, t: float) -> None:
        """One control period: read the encoder, write the DAC code."""
        self.io.sample()
        _update(*self._args())

    def _args(self, i: slice | None = None) -> tuple:
        """The update's arguments, the per-simulation ones of simulations ``i`` (None: all)."""
        r = self.rows_of(i)
        io = self.io
        return (r(io.sim.qpos), io.qi, io.encoder.resolution_m, r(io.noise), io.encoder.noise_m, r(self.start),
                r(self.target), r(self.phase2), r(self.integral), r(self.u), self.g, self.vt, r(io.sim.layer.cmd),
                io.j)

    def native_calls(self) -> list | None:
        return chain(self.io.native_calls(), bind(_update, *self._args()))

    def native_calls_of(self, sim: int) -> list | None:
        return chain(self.io.native_calls_of(sim), bind(_update, *self._args(slice(sim, sim + 1))))

    def native_calls_each(self, nsim: int) -> list | None:
        return chain_each(self.io.native_calls_each(nsim), bind_each(_update, nsim, *self._args(EACH)))

    def signals(self) -> dict[str, np.ndarray]:
        """Per-simulation signals for logging: phase (1 or 2) and demand (mA)."""
        return {"phase": 1.0 + self.phase2, "demand_ma": self.u}


SPEC = ControllerSpec(
    "two-phase", "the seed's two-phase controller: P until 80 % of the travel, then PI (section 3.2)",
    lambda io, config, period_s: TwoPhase(config["two-phase"], io, period_s),
    params=TwoPhaseParams, valve="proportional", unit="m", pressure=False)
