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

:class:`BlockMetrics` gives the same numbers, bit for bit, from blocks of samples folded in as a run
goes, so a run need not keep its trajectory.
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


class BlockMetrics:
    """The move metrics of every simulation and axis (:func:`move_metrics`), from blocks
    of samples folded in as the run goes, bit for bit what the whole trajectory gives.

    Each block starts with the last sample of the one before, so the sample after the last one outside
    the band (the settling time's interpolation) is always at hand.
    """

    def __init__(self, x0, target, start, band, t0):
        self.target, self.band, self.t0, self.start = target, band, float(t0), start
        self.direction = np.sign(target - x0)
        self.direction[self.direction == 0] = 1.0
        shape = target.shape
        self.over = np.full(shape, -np.inf)
        self.moved = np.zeros(shape)
        self.final = np.array(x0, float)
        self.t_out = np.full(shape, np.nan)  # the last sample outside the band, and the one after it
        self.e_out = np.full(shape, np.nan)
        self.t_next = np.full(shape, np.nan)
        self.e_next = np.full(shape, np.nan)
        self.any_out = np.zeros(shape, bool)
        self.last_out = np.zeros(shape, bool)

    def fold(self, t, x) -> None:
        e = x - self.target
        np.maximum(self.over, np.max(self.direction * e, axis=0), out=self.over)
        np.maximum(self.moved, np.max(np.abs(x - self.start), axis=0), out=self.moved)
        self.final = x[-1].copy()
        outside = np.abs(e) > self.band
        has = outside.any(axis=0)
        if has.any():
            n = len(t)
            k = n - 1 - np.argmax(outside[::-1], axis=0)  # the last sample outside, where there is one
            kn = np.minimum(k + 1, n - 1)
            ii, jj = np.nonzero(has)
            kk, kkn = k[ii, jj], kn[ii, jj]
            self.t_out[ii, jj], self.e_out[ii, jj] = t[kk], np.abs(e[kk, ii, jj])
            self.t_next[ii, jj], self.e_next[ii, jj] = t[kkn], np.abs(e[kkn, ii, jj])
            self.any_out |= has
        self.last_out = outside[-1]

    def metrics(self, i: int, k: int) -> MoveMetrics:
        final, target, band = float(self.final[i, k]), float(self.target[i, k]), float(self.band[k])
        if self.last_out[i, k]:
            settle = None
        elif not self.any_out[i, k]:
            settle = 0.0
        else:  # as pneumanip.episode.metrics.settling_time: interpolate the last crossing
            e0, e1 = self.e_out[i, k], self.e_next[i, k]
            w = (e0 - band) / (e0 - e1) if e0 != e1 else 1.0
            t0, t1 = self.t_out[i, k], self.t_next[i, k]
            settle = float(t0 + w * (t1 - t0) - self.t0)
        return MoveMetrics(target=target, final=final, steady_state_error=float(abs(final - target)),
                           settling_time_s=settle, settling_band=band, overshoot=float(max(0.0, self.over[i, k])))
