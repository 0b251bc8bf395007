"""Experimental optimisation on the simulator: the seed's section 3.2, done with many runs.

Search a controller's parameters (scipy's differential evolution, seeded,
Latin-hypercube start, at most ``budget`` evaluations) to
minimise the settling time, subject to the steady-state error staying inside
the band and the overshoot under a bound, each candidate judged over a Monte
Carlo batch of ``robust`` runs (payload, supply pressure and friction drawn
as in a sweep), not one lucky run::

    J(theta) = p90 over the batch of  t_settle  (or the duration if unsettled)
               + w_e max(0, e_ss - band) / band + w_o max(0, overshoot - o_max) / o_max
"""

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from scipy.optimize import differential_evolution

from pneumanip.errors import ConfigError
from pneumanip.metrics import settling_time
from pneumanip.scenes.base import Scene, run
from pneumanip.sweep import DEFAULT_VARIATIONS, Distribution, _pct, plan

# parameter -> (low, high, log-scaled) search ranges, per scene and controller
SPACES = {
    ("gantry", "two-phase"): {
        "two-phase.switch_fraction": (0.5, 0.95, False),
        "two-phase.kp1_ma_per_m": (100.0, 50000.0, True),
        "two-phase.phase1_limit_ma": (5.0, 200.0, True),
        "two-phase.kp2_ma_per_m": (10.0, 20000.0, True),
        "two-phase.ki2_ma_per_m_s": (10.0, 100000.0, True),
    },
    ("tsiclon", "lqr"): {
        "lqr.r3": (1e-15, 1e-11, True),
        "lqr.rho": (1e-18, 1e-14, True),
        "lqr.integral_time_s": (0.03, 1.0, True),
    },
    ("gantry", "servo"): {
        "servo.kp_ma_per_m": (3000.0, 100000.0, True),
        "servo.kv_ma_s_per_m": (300.0, 20000.0, True),
        "servo.kf_ma_per_n": (0.1, 10.0, True),
        "servo.ki_ma_per_m_s": (1000.0, 300000.0, True),
        "servo.integral_window_m": (0.2e-3, 5e-3, True),
    },
}


@dataclasses.dataclass
class TuneResult:
    """The best parameters, their cost, and every evaluation."""

    best: dict[str, float]
    cost: float
    default_cost: float
    evaluations: int
    history: list[tuple[dict, float]]
    interrupted: bool = False
    best_stats: dict = dataclasses.field(default_factory=dict)
    default_stats: dict = dataclasses.field(default_factory=dict)


def _cost(result, axis: str, band: float, overshoot_max: float, duration: float) -> float:
    ms = result.metrics[axis]
    if result.error is not None:
        return 10.0 * duration
    from pneumanip.metrics import settling_time

    k = [a.name for a in result.axes].index(axis)
    t = np.array([settling_time(result.t, result.position[:, i, k] - m.target, band) for i, m in enumerate(ms)])
    t = np.array([duration if v is None else v for v in t])
    e = np.array([m.steady_state_error for m in ms])
    o = np.array([m.overshoot for m in ms])
    pen = np.maximum(0.0, e - band) / band + np.maximum(0.0, o - overshoot_max) / overshoot_max
    return float(np.percentile(t, 90) + np.mean(pen))


def tune(scene: Scene, controller: str, *, budget: int = 200, robust: int = 8, seed: int = 0,
         duration_s: float | None = None, overshoot_max: float | None = None, axis: str | None = None,
         band: float | None = None, nthread: int = 0,
         progress: Callable[[int, float], None] | None = None) -> TuneResult:
    """Search ``controller``'s parameters on ``scene``; see the module docstring.

    Args:
      budget: number of candidate evaluations (each a batch of ``robust`` runs).
      robust: Monte Carlo runs per candidate (the same draws for every candidate).
      overshoot_max: the overshoot bound (default: 5 x the band).
      axis: the axis judged (default: the scene's first).
      band: the settling and steady-state band (default: the axis').
    """
    space = SPACES.get((scene.name, controller))
    if space is None:
        raise ConfigError(f"no search space for controller {controller!r} on scene {scene.name!r}; "
                          f"tunable: {', '.join(f'{s}/{c}' for s, c in SPACES)}")
    if budget < 10:
        raise ConfigError(f"--budget must be at least 10 evaluations, got {budget}")
    if robust < 1:
        raise ConfigError(f"--robust must be at least 1, got {robust}")
    ax = scene.axis(axis) if axis else scene.axes[0]
    if band is not None and not (np.isfinite(band) and band > 0):
        raise ConfigError(f"--band must be a positive length, got {band!r}")
    band = ax.band if band is None else float(band)
    duration = duration_s or scene.duration_s
    omax = overshoot_max if overshoot_max is not None else 5 * band
    vary = {p: Distribution.parse(d) for p, d in DEFAULT_VARIATIONS.get(scene.name, {}).items()}
    runs = plan(scene, robust, vary, seed)
    values = {p: np.array([r["params"][p] for r in runs]) for p in vary}
    seeds = np.array([r["seed"] for r in runs])
    names = list(space)
    history: list[tuple[dict, float]] = []

    def decode(z):
        out = {}
        for name, zi in zip(names, z, strict=True):
            lo, hi, log = space[name]
            out[name] = float(math.exp(zi)) if log else float(zi)
        return out

    def batch(params: dict):
        return run(scene, controller=controller, duration_s=duration, overrides=params, nsim=robust, seeds=seeds,
                   vary=values, nthread=nthread)

    def evaluate(params: dict) -> float:
        return _cost(batch(params), ax.name, band, omax, duration)

    def stats(params: dict) -> tuple[float, dict]:
        """Cost and the Monte Carlo percentiles of the judged axis' metrics."""
        r = batch(params)
        ms = r.metrics[ax.name]
        k = [a.name for a in r.axes].index(ax.name)
        settle = [settling_time(r.t, r.position[:, i, k] - m.target, band) for i, m in enumerate(ms)]
        out = {"steady_state_error": _pct([m.steady_state_error for m in ms]),
               "settling_time_s": _pct([t for t in settle if t is not None]),
               "overshoot": _pct([m.overshoot for m in ms]), "unsettled": sum(t is None for t in settle),
               "band": band}
        return _cost(r, ax.name, band, omax, duration), out

    def objective(z):
        params = decode(z)
        c = evaluate(params)
        history.append((params, c))
        if progress:
            progress(len(history), min(h[1] for h in history))
        return c

    bounds = [(math.log(lo), math.log(hi)) if log else (lo, hi) for lo, hi, log in space.values()]
    # scipy's population is popsize x (number of parameters); generations = 1 + maxiter: stay in budget
    npar = len(names)
    popsize = max(1, min(15, budget // (4 * npar)))
    population = max(5, popsize * npar)  # scipy never uses fewer than 5 members
    maxiter = max(0, budget // population - 1)
    try:
        res = differential_evolution(objective, bounds, seed=seed, popsize=popsize, maxiter=maxiter,
                                     polish=False, tol=0.0, init="latinhypercube")
    except KeyboardInterrupt:  # Ctrl-C: the best candidate so far is a result too
        if not history:
            raise
        params, cost = min(history, key=lambda h: h[1])
        return TuneResult(best=params, cost=cost, default_cost=float("nan"), evaluations=len(history),
                          history=history, interrupted=True)
    best = decode(res.x)
    try:
        cost, best_stats = stats(best)
        default_cost, default_stats = stats({})
    except KeyboardInterrupt:  # the search finished: its result stands
        return TuneResult(best=best, cost=float(res.fun), default_cost=float("nan"), evaluations=len(history),
                          history=history, interrupted=True)
    return TuneResult(best=best, cost=cost, default_cost=default_cost, evaluations=len(history), history=history,
                      best_stats=best_stats, default_stats=default_stats)
