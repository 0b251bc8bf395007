"""Positioning metrics of a set-point move, from sampled trajectories.

For a move from ``x0`` to target ``r`` sampled at times ``t`` (the move starts
at ``t[0]``), with error ``e = x - r``:

- final: the last sample, ``x[-1]``;
- steady-state error: ``|r - final|``;
- settling time: the time from the start after which ``|e|`` stays inside the
  band ``b`` (linear interpolation of the last crossing); None if the last
  sample is outside the band;
- overshoot: the largest excursion past the target in the direction of the
  move, ``max(0, max(sign(r - x0) (x - r)))``, in the axis' unit.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class MoveMetrics:
    """Metrics of one axis of one simulation, SI units (m or rad, s)."""

    target: float
    final: float
    steady_state_error: float
    settling_time_s: float | None
    settling_band: float
    overshoot: float

    def as_dict(self, unit: str) -> dict:
        return {"unit": unit, **dataclasses.asdict(self)}


def settling_time(t: np.ndarray, error: np.ndarray, band: float) -> float | None:
    """Time from ``t[0]`` after which ``|error| <= band`` holds to the end; None if never."""
    outside = np.abs(error) > band
    if outside[-1]:
        return None
    if not outside.any():
        return 0.0
    k = int(np.nonzero(outside)[0][-1])  # last sample outside
    e0, e1 = abs(error[k]), abs(error[k + 1])
    w = (e0 - band) / (e0 - e1) if e0 != e1 else 1.0
    return float(t[k] + w * (t[k + 1] - t[k]) - t[0])


def move_metrics(t: np.ndarray, x: np.ndarray, target: float, band: float) -> MoveMetrics:
    """Metrics of one move; ``t (n,)`` and ``x (n,)`` from the move's start."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    e = x - target
    direction = np.sign(target - x[0]) or 1.0
    over = float(max(0.0, np.max(direction * e)))
    return MoveMetrics(
        target=float(target),
        final=float(x[-1]),
        steady_state_error=float(abs(e[-1])),
        settling_time_s=settling_time(t, e, band),
        settling_band=float(band),
        overshoot=over,
    )
