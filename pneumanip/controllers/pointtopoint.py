"""Point-to-point control of an axis on an on/off valve, against its end stops.

The usual way to build short pneumatic axes that only need their two end
positions (pick-and-place Y, Z, rotation, gripper)::

    cmd = +1                      target at the upper stop  (push and hold)
    cmd = -1                      target at the lower stop
    cmd = sign(e) if |e| > band   target in between (a 5/3 closed-centre valve
          0       otherwise        traps the air once inside the band)
"""

import numpy as np

from pneumanip.controllers.base import AxisIO


class PointToPoint:
    """Bang-bang to the target, holding end stops; vectorised over nsim."""

    def __init__(self, io: AxisIO, lo: float, hi: float, band: float, *, period_s: float):
        self.io, self.lo, self.hi, self.band, self.period_s = io, lo, hi, band, period_s

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        self.target = np.asarray(target, dtype=float).copy()
        self.cmd = np.zeros_like(self.target)

    def update(self, t: float) -> None:
        self.io.sample()
        x = self.io.position()
        e = self.target - x
        inside = np.where(np.abs(e) > self.band, np.sign(e), 0.0)
        near_hi = self.target >= self.hi - self.band
        near_lo = self.target <= self.lo + self.band
        self.cmd = np.where(near_hi, 1.0, np.where(near_lo, -1.0, inside))
        self.io.write(self.cmd)

    def signals(self) -> dict[str, np.ndarray]:
        return {"command": self.cmd}
