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

from pneumanip._native.jit import njit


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
    the band (the settling time's interpolation) is always at hand. A block is folded in one compiled pass
    over each simulation's samples (:func:`_fold`), as they lie in memory.
    """

    def __init__(self, x0, target, start, band, t0):
        self.target, self.start, self.band = np.array(target, float), np.array(start, float), np.array(band, float)
        self.t0 = float(t0)
        self.direction = np.sign(self.target - x0)
        self.direction[self.direction == 0] = 1.0
        shape = self.target.shape
        self.over = np.full(shape, -np.inf)
        self.moved = np.zeros(shape)
        self.final = np.array(x0, float)
        self.t_out = np.full(shape, np.nan)  # the last sample outside the band, and the one after it
        self.e_out = np.full(shape, np.nan)
        self.t_next = np.full(shape, np.nan)
        self.e_next = np.full(shape, np.nan)
        self.any_out = np.zeros(shape, np.int64)  # 1 where a sample was outside the band (int64: compiled ahead)
        self.last_out = np.zeros(shape, np.int64)  # 1 where the last sample is

    def fold(self, t, x) -> None:
        """Fold in the samples ``x (n, nsim, naxis)`` at times ``t (n,)`` (any strides)."""
        t = np.asarray(t, float)
        x = np.asarray(x, float)
        if not x.flags.writeable:  # the compiled fold takes writeable arrays (it writes none of these)
            x = x.copy()
        _fold(t if t.flags.writeable else t.copy(), x, self.target, self.start, self.direction, self.band,
              self.over, self.moved, self.final, self.t_out, self.e_out, self.t_next, self.e_next, self.any_out,
              self.last_out)

    def every_metric(self) -> list[list[MoveMetrics]]:
        """:meth:`metrics` of every axis (outer) and simulation (inner), worked out for all at once (the same
        numbers: the same operations, each rounded as there)."""
        nsim, naxis = self.final.shape
        band = np.broadcast_to(self.band, (nsim, naxis))
        e0, e1 = self.e_out, self.e_next
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(e0 != e1, (e0 - band) / (e0 - e1), 1.0)
        crossed = self.t_out + w * (self.t_next - self.t_out) - self.t0
        settle = np.where(self.last_out != 0, np.nan, np.where(self.any_out != 0, crossed, 0.0))
        columns = (self.target, self.final, np.abs(self.final - self.target), settle, band,
                   np.where(self.over > 0.0, self.over, 0.0))  # max(0.0, over): a NaN gives 0.0
        tables = [c.T.tolist() for c in columns]
        last = (self.last_out != 0).T.tolist()
        return [[MoveMetrics(target=r, final=f, steady_state_error=e, settling_time_s=None if out else st,
                             settling_band=b, overshoot=o)
                 for r, f, e, st, b, o, out in zip(*(t[k] for t in tables), last[k], strict=True)]
                for k in range(naxis)]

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


@njit(cache=True, any_layout=True)  # called from Python only: compiled ahead
def _fold(t, x, target, start, direction, band, over, moved, final, t_out, e_out, t_next, e_next, any_out, last_out):
    """:class:`BlockMetrics`' running metrics with the block ``x (n, nsim, naxis)`` folded in, as numpy's
    ``np.maximum(over, np.max(direction * (x - target), axis=0))`` and the like give them (a NaN propagates):
    for each simulation and axis, one pass over its samples."""
    n, nsim, naxis = x.shape
    for i in range(nsim):
        for k in range(naxis):
            r, s0, d, b = target[i, k], start[i, k], direction[i, k], band[k]
            hi, far, last, nan_hi, nan_far = -np.inf, 0.0, -1, False, False
            for j in range(n):  # without branches: a NaN is noted, and made the extreme after the pass
                v = x[j, i, k]
                e = v - r
                de = d * e
                dx = abs(v - s0)
                nan_hi |= de != de
                nan_far |= dx != dx
                hi = de if de > hi else hi
                far = dx if dx > far else far
                last = j if abs(e) > b else last
            hi = np.nan if nan_hi else hi
            far = np.nan if nan_far else far
            if hi > over[i, k] or hi != hi:
                over[i, k] = hi
            if far > moved[i, k] or far != far:
                moved[i, k] = far
            final[i, k] = x[n - 1, i, k]
            if last >= 0:
                nxt = min(last + 1, n - 1)
                t_out[i, k], e_out[i, k] = t[last], abs(x[last, i, k] - r)
                t_next[i, k], e_next[i, k] = t[nxt], abs(x[nxt, i, k] - r)
                any_out[i, k] = 1
            last_out[i, k] = 1 if last == n - 1 else 0
