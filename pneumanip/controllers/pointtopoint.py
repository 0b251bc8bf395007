"""Point-to-point control of axes on on/off valves, against their end stops.

The usual way to build short pneumatic axes that only need their two end
positions (pick-and-place Y, Z, rotation, gripper)::

    cmd = +1                      target at the upper stop  (push and hold)
    cmd = -1                      target at the lower stop
    cmd = sign(e) if |e| > band   target in between (a 5/3 closed-centre valve
          0       otherwise        traps the air once inside the band)

One controller serves a group of such axes, so the group costs one call.
"""

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.sensors import quantise
from pneumanip.controllers.base import EACH, AxisIO, Controller, bind, bind_each


@njit(cache=True, any_layout=True)  # one version for one simulation's qpos and a batch's
def _update(qpos, qi, res, lo, hi, band, target, cmd, jd, out):
    for i in range(qpos.shape[0]):
        for k in range(qi.shape[0]):
            x = quantise(qpos[i, qi[k]], res[k])
            r = target[i, k]
            e = r - x
            if r >= hi[k] - band[k]:
                c = 1.0
            elif r <= lo[k] + band[k]:
                c = -1.0
            elif abs(e) > band[k]:
                c = 1.0 if e > 0 else -1.0
            else:
                c = 0.0
            out[i, k] = c
            cmd[i, jd[k]] = c


class PointToPoint(Controller):
    """Bang-bang to the target, holding end stops; for several axes at once."""

    def __init__(self, ios: list[AxisIO], lo, hi, band, *, period_s: float):
        self.ios, self.period_s = ios, period_s
        self.axes = tuple(io.axis for io in ios)
        self.qi = np.array([io.qi for io in ios])
        self.jd = np.array([io.j for io in ios])
        self.res = np.array([io.encoder.resolution_m for io in ios])
        self.lo, self.hi, self.band = (np.asarray(a, dtype=float) for a in (lo, hi, band))
        self.sim = ios[0].sim

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        """``start``, ``target``: ``(nsim, naxis)`` for the group's axes."""
        self.target = np.array(target, dtype=float).reshape(self.sim.nsim, -1)
        self.cmd = np.zeros_like(self.target)

    def retarget(self, sims, target) -> None:
        """New set-points ``(len(sims), naxis)`` of the group's axes for simulations ``sims``."""
        self.target[sims] = target

    def update(self, t: float) -> None:
        _update(*self._args())

    def _args(self, i: slice | None = None) -> tuple:
        """The update's arguments, the per-simulation ones of simulations ``i`` (None: all)."""
        r = self.rows_of(i)
        return (r(self.sim.qpos), self.qi, self.res, self.lo, self.hi, self.band, r(self.target),
                r(self.sim.layer.cmd), self.jd, r(self.cmd))

    def native_calls(self) -> list | None:
        return bind(_update, *self._args())

    def native_calls_of(self, sim: int) -> list | None:
        return bind(_update, *self._args(slice(sim, sim + 1)))

    def native_calls_each(self, nsim: int) -> list | None:
        return bind_each(_update, nsim, *self._args(EACH))

    def signals(self) -> dict[str, np.ndarray]:
        return {f"command_{k}": self.cmd[:, k] for k in range(self.cmd.shape[1])}
