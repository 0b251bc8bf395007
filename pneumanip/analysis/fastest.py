"""The positioning limit of a scene's main axis: the minimum-time open-loop valve sequence.

An open-loop sequence of four phases, in the direction of the move::

    s = +1            for t1      (full opening: accelerate)
    s = -1            for t2      (full the other way: brake)
    s = s3            for t3      (a short partial re-opening that balances the chambers
                                   below breakaway, so the trapped air does not push the
                                   carriage off again)
    s = 0             for tg      (closed, then
    s = s4            for t4       a second re-opening: searched only where no sequence of the
                                   first four phases settles. Near the end of the stroke the
                                   closed valve's leakage fills the small chamber faster than the
                                   large one, and the force it builds over a second or so drives
                                   the carriage back; the second re-opening takes it out)
    s = 0             after       (valve at null: closed centre, the seals hold the carriage)

is searched (shooting for the acceleration time, a grid for the rest, then scipy's differential
evolution; every step one MuJoCo batch of candidates on the scene's own plant, sensors,
valve and other axes) for the earliest time after
which the axis stays inside its settling band to the end of the horizon. The sequence knows the
plant exactly and needs no sensor: no controller can settle sooner by such a sequence, so its
time is the floor a controller's settling time is compared with (the ratio ``t / t_floor``).
It is a floor of this family of sequences, searched numerically: a richer sequence might go a
little lower.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import differential_evolution

from pneumanip.controllers.base import Controller, demand_to_code, valve_table
from pneumanip.episode.metrics import move_metrics, settling_time
from pneumanip.errors import ConfigError
from pneumanip.scenes.base import Scene

BOUNDS = ((0.01, 1.2), (0.0, 0.6), (-1.0, 1.0), (0.0, 0.3), (-1.0, 1.0), (0.0, 0.3), (0.0, 1.5))
"""Search bounds of ``(t1, t2, s3, t3, s4, t4, tg)``: s, s, opening, s, opening, s, s."""


@dataclasses.dataclass(frozen=True)
class Limit:
    """The best sequence found for one move.

    Attributes:
      time_s: its settling time (None if no candidate settled).
      t1_s, t2_s, s3, t3_s, s4, t4_s, tg_s: the sequence (module docstring), in the move's direction.
      steady_state_error: its final error at the end of the check horizon.
      overshoot: its overshoot (axis unit).
      horizon_s: the horizon the time was checked over.
      evaluations: simulations run.
    """

    start: float
    target: float
    time_s: float | None
    t1_s: float
    t2_s: float
    s3: float
    t3_s: float
    s4: float
    t4_s: float
    tg_s: float
    steady_state_error: float
    overshoot: float
    horizon_s: float
    evaluations: int

    def describe(self, unit: str = "m") -> str:
        k = 1e3 if unit == "m" else 1.0
        u = "mm" if unit == "m" else unit
        t = "never" if self.time_s is None else f"{self.time_s:.3f} s"
        return (f"limit {(self.target - self.start) * k:+.1f} {u} from {self.start * k:.1f} {u}: {t}; "
                f"full for {self.t1_s * 1e3:.1f} ms, full back for {self.t2_s * 1e3:.1f} ms, "
                f"{self.s3:+.3f} for {self.t3_s * 1e3:.1f} ms, closed for {self.tg_s * 1e3:.1f} ms, "
                f"{self.s4:+.3f} for {self.t4_s * 1e3:.1f} ms, then closed "
                f"(final error {self.steady_state_error * k:.3f} {u}, overshoot {self.overshoot * k:.2f} {u})")


def commands(lim: Limit, valve) -> list[tuple[float, int]]:
    """The sequence as ``(t_s, DAC code)`` rows of a commands file (``pneumanip run --commands``)."""
    vt = valve_table(valve)
    span, d = vt[1] - vt[0], (1.0 if lim.target >= lim.start else -1.0)
    t3 = lim.t1_s + lim.t2_s + lim.t3_s
    times = (0.0, lim.t1_s, lim.t1_s + lim.t2_s, t3, t3 + lim.tg_s, t3 + lim.tg_s + lim.t4_s)
    rows = []
    for t, s in zip(times, (1.0, -1.0, lim.s3, 0.0, lim.s4, 0.0), strict=True):
        code = int(demand_to_code(d * s * span, vt, True))
        if rows and t <= rows[-1][0]:
            rows[-1] = (rows[-1][0], code)
        else:
            rows.append((float(t), code))
    return rows


class _Sequence(Controller):
    """Open loop: each simulation's sequence (module docstring) as DAC codes."""

    def __init__(self, io, params: np.ndarray, direction: float):
        self.io, self.axes = io, (io.axis,)
        self.vt = valve_table(io.shared("valve", lambda d: d.valve))
        self.span = self.vt[1] - self.vt[0]
        p = np.atleast_2d(params)
        p = np.column_stack([p, np.zeros((p.shape[0], 7 - p.shape[1]))])  # four phases: no second re-opening
        self.t1, self.t2 = p[:, 0], p[:, 0] + p[:, 1]
        self.t3, self.s3 = self.t2 + p[:, 3], p[:, 2]
        self.tg = self.t3 + p[:, 6]
        self.t4, self.s4 = self.tg + p[:, 5], p[:, 4]
        self.direction = direction

    def reset(self, start, target):
        pass

    def update(self, t):
        s = np.where(t < self.t1, 1.0, np.where(t < self.t2, -1.0, np.where(
            t < self.t3, self.s3, np.where((t >= self.tg) & (t < self.t4), self.s4, 0.0))))
        u = self.direction * s * self.span
        self.io.write(np.array([demand_to_code(x, self.vt, True) for x in u]))


def simulate(scene: Scene, start: float, target: float, params: np.ndarray, horizon_s: float, *,
             overrides: dict | None = None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(t, x)``: the main axis' positions ``x (nsample, n)`` at times ``t`` under each sequence
    ``params (n, 4)`` or ``(n, 7)`` (one batch), over ``horizon_s``."""
    params = np.atleast_2d(np.asarray(params, dtype=float))
    n = params.shape[0]
    cfg = scene.configure(overrides)
    configs = scene.per_sim_configs(cfg, None, n)
    s0, r0 = scene.default_task()
    main = scene.main_axis
    starts, targets = {**s0, main: start}, {**r0, main: target}
    scene.check_positions(starts, "start")
    scene.check_positions(targets, "target")
    seeds = np.full(n, seed, dtype=np.int64)
    sim = scene.build(configs, seeds=seeds)
    ctrls = scene.build_controllers(scene.default_controller, cfg, sim, seeds)
    axes = scene.axes
    names = [a.name for a in axes]
    key = next(k for k, c in ctrls.items() if tuple(c.axes) == (main,))
    ctrls[key] = _Sequence(ctrls[key].io, params, 1.0 if target >= start else -1.0)
    qidx = np.array([sim.qpos_index(a.joint) for a in axes])
    start_v = np.array([[starts[a] for a in names]] * n, dtype=float)
    target_v = np.array([[targets[a] for a in names]] * n, dtype=float)
    qpos = np.array(sim.qpos)
    qpos[:, qidx] = start_v
    sim.reset(qpos)
    for ctl in sorted(ctrls.values(), key=lambda c: not c.axes):
        cols = [names.index(a) for a in ctl.axes]
        if not cols:
            ctl.reset(start_v, target_v)
        elif len(cols) == 1:
            ctl.reset(start_v[:, cols[0]], target_v[:, cols[0]])
        else:
            ctl.reset(start_v[:, cols], target_v[:, cols])
    every = max(1, int(round(scene.control_period_s / sim.dt)))
    ncontrol = int(round(horizon_s / (sim.dt * every)))
    k = names.index(main)
    t_log = np.zeros(ncontrol + 1)
    pos = np.zeros((ncontrol + 1, n))
    pos[0] = sim.qpos[:, qidx[k]]
    for c in range(ncontrol):
        t = sim.time
        for ctl in ctrls.values():
            ctl.update(t)
        sim.step(every)
        t_log[c + 1] = sim.time
        pos[c + 1] = sim.qpos[:, qidx[k]]
    return t_log, pos


def costs(t: np.ndarray, x: np.ndarray, target: float, band: float, tail_s: float = 0.3) -> np.ndarray:
    """Each sequence's settling time, or where it does not settle a continuous stand-in.

    With ``b`` the largest error over the last ``tail_s`` (at least the band), the cost is the
    settling time into ``b`` plus ``0.3 s ln(b / band)``: the settling time itself for a sequence
    that settles, and for one that does not a cost falling as it ends nearer the target.
    """
    e = np.abs(x - target)
    b = np.maximum(band, e[t >= t[-1] - tail_s].max(axis=0))
    out = np.empty(x.shape[1])
    for i in range(x.shape[1]):
        out[i] = settling_time(t, e[:, i], b[i]) + 0.3 * np.log(b[i] / band)
    return out


def default_horizon(distance: float) -> float:
    """A horizon long enough for the sequence to arrive and show it stays: 0.6 s + 1.5 s sqrt(d / m)."""
    return 0.6 + 1.5 * float(np.sqrt(abs(distance)))


def find_limit(scene: Scene, start: float, target: float, *, horizon_s: float | None = None,
               overrides: dict | None = None, seed: int = 0, refine: int = 20, batch: int = 32,
               progress=None) -> Limit:
    """The minimum-time sequence from ``start`` to ``target`` on the main axis (module docstring).

    The search, each step one batch of ``batch`` or more simulations: shooting for the
    acceleration time ``t1`` after which full braking stops the carriage at the target (two
    rounds of a grid), a grid of braking times near the stop and of re-openings, then
    ``refine`` generations of scipy's differential evolution (``batch`` candidates, vectorised)
    on ``(t1, t2, s3, t3)`` in a box around the best, within :data:`BOUNDS`; where no candidate of
    the grid settles, first a grid of second re-openings ``(tg, s4, t4)`` after the best and the
    refinement on all seven; the best is
    checked again over a horizon 1 s longer (it must stay).
    """
    if start == target:
        raise ConfigError("limit: start and target are equal; there is no move")
    horizon = default_horizon(target - start) if horizon_s is None else float(horizon_s)
    band = scene.axis(scene.main_axis).band
    count = [0]

    tail = [None]  # the last batch's largest error over its tail

    def cost(z):  # vectorised: z (4 or 6, S)
        t, x = simulate(scene, start, target, z.T, horizon, overrides=overrides, seed=seed)
        count[0] += x.shape[1]
        if progress is not None:
            progress(count[0])
        tail[0] = np.abs(x[t >= t[-1] - 0.3] - target).max(axis=0)
        return costs(t, x, target, band)

    d = 1.0 if target >= start else -1.0
    # 1. shooting: accelerate for t1, then brake for good; where does the carriage stop?
    lo1, hi1 = BOUNDS[0]
    t1 = np.linspace(lo1, min(hi1, horizon - 0.1), batch)
    for _ in range(2):
        z = np.column_stack([t1, np.full_like(t1, BOUNDS[1][1]), np.zeros_like(t1), np.zeros_like(t1)])
        t, x = simulate(scene, start, target, z, horizon, overrides=overrides, seed=seed)
        count[0] += x.shape[1]
        reach = (d * (x - start)).max(axis=0)  # the furthest point: where it stops under full braking
        k = int(np.searchsorted(reach, abs(target - start)))
        k = min(max(k, 1), len(t1) - 1)
        a, b = t1[k - 1], t1[k]
        t1 = np.linspace(a - 0.5 * (b - a), b + 0.5 * (b - a), batch)
    w = (abs(target - start) - reach[k - 1]) / max(reach[k] - reach[k - 1], 1e-12)
    t1s = float(t1[k - 1] + np.clip(w, 0.0, 1.0) * (t1[k] - t1[k - 1]))
    kmax = np.argmax(d * (x - start), axis=0)
    t_stop = float(t[kmax[min(k, len(kmax) - 1)]])
    # 2. the braking time and the balancing re-opening, on a grid around the shot
    g2 = np.clip(t_stop - t1s + np.linspace(-0.06, 0.02, 5), *BOUNDS[1])
    g3 = np.linspace(0.0, 1.0, 6)
    g4 = np.array([0.005, 0.015, 0.03, 0.05, 0.08, 0.12])
    z = np.array([[t1s, a2, a3, a4, 0.0, 0.0, 0.0] for a2 in g2 for a3 in g3 for a4 in g4])
    f = cost(z.T)
    k = int(np.argmin(f))
    best, fbest, settled = z[k], float(f[k]), bool(tail[0][k] <= band)
    # 2b. where none of those settles, a second re-opening on a grid after the best
    ndim = 4
    if not settled:
        ndim = 7
        z = np.array([[*best[:4], a5, a6, a7] for a5 in np.linspace(-0.4, 0.4, 9)
                      for a6 in (0.005, 0.01, 0.02, 0.04, 0.08) for a7 in (0.0, 0.4, 0.8, 1.2)])
        f = cost(z.T)
        k = int(np.argmin(f))
        if f[k] < fbest:
            best, fbest = z[k], float(f[k])
    # 3. refinement: scipy's differential evolution in a box around the best, one batch a generation
    lo, hi = np.array(BOUNDS[:ndim]).T
    half = 0.08 * (hi - lo)
    box = list(zip(np.maximum(best[:ndim] - half, lo), np.minimum(best[:ndim] + half, hi), strict=True))
    if refine > 0:
        rng = np.random.default_rng(seed)
        blo, bhi = np.array(box).T
        init = np.clip(best[:ndim] + 0.3 * half * rng.standard_normal((batch, ndim)), blo, bhi)
        init[0] = best[:ndim]
        res = differential_evolution(cost, box, maxiter=refine, init=init, seed=seed, polish=False,
                                     vectorized=True, updating="deferred", tol=0.0, atol=0.0)
        if res.fun < fbest:
            best, fbest = np.concatenate([res.x, np.zeros(7 - ndim)]), float(res.fun)
    t, x = simulate(scene, start, target, best[None, :], horizon + 1.0, overrides=overrides, seed=seed)
    m = move_metrics(t, x[:, 0], target, band)
    count[0] += 1
    return Limit(start=float(start), target=float(target), time_s=m.settling_time_s, t1_s=float(best[0]),
                 t2_s=float(best[1]), s3=float(best[2]), t3_s=float(best[3]), s4=float(best[4]),
                 t4_s=float(best[5]), tg_s=float(best[6]),
                 steady_state_error=m.steady_state_error, overshoot=m.overshoot, horizon_s=horizon + 1.0,
                 evaluations=count[0])
