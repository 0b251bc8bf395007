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

from pneumanip.controllers import get_controller
from pneumanip.episode.loop import check_duration, run
from pneumanip.errors import ConfigError
from pneumanip.scenes.base import Scene, check_scene
from pneumanip.sweep.runner import Distribution, _pct, plan


@dataclasses.dataclass
class TuneResult:
    """The best parameters, their cost, and every evaluation."""

    best: dict[str, float]
    cost: float
    default_cost: float
    evaluations: int
    history: list[tuple[dict, float]]
    interrupted: bool = False
    interruption: BaseException | None = None
    """The KeyboardInterrupt (or the CLI's SIGTERM/SIGHUP subclass of it) that stopped the search."""
    best_stats: dict = dataclasses.field(default_factory=dict)
    default_stats: dict = dataclasses.field(default_factory=dict)


def search_space(scene: Scene, controller: str) -> dict[str, tuple[float, float, bool]]:
    """``controller``'s search space on ``scene``: the scene's own for it, else the controller's."""
    scene.check_controller(controller)
    space = scene.tuning.get(controller) or get_controller(controller).tuning
    if not space:
        tunable = [c for c in scene.controllers if scene.tuning.get(c) or get_controller(c).tuning]
        raise ConfigError(f"no search space for controller {controller!r} on scene {scene.name!r}; "
                          f"tunable here: {', '.join(tunable) or 'none'}")
    return space


ROBUST_CHUNK = 64
"""A candidate's Monte Carlo runs are stepped this many at a time (memory stays bounded however many)."""


def check_band(ax, band: float | None) -> float:
    """The band ``tune`` judges axis ``ax`` at (default: its own), checked: positive and below its range."""
    if band is not None and not (np.isfinite(band) and band > 0):
        raise ConfigError(f"--band must be a positive length, got {band!r}")
    band = ax.band if band is None else float(band)
    if band >= ax.hi - ax.lo:
        raise ConfigError(f"--band {band:g} {ax.unit} is not below the {ax.name} axis' range "
                          f"({ax.hi - ax.lo:g} {ax.unit}): every run would count as settled")
    return band


def _cost(ms: list, failed: bool, band: float, overshoot_max: float, duration: float) -> float:
    """The cost of one candidate from the judged axis' metrics (settling at ``band``) of its runs."""
    if failed:
        return 10.0 * duration
    t = np.array([duration if m.settling_time_s is None else m.settling_time_s for m in ms])
    e = np.array([m.steady_state_error for m in ms])
    o = np.array([m.overshoot for m in ms])
    pen = np.maximum(0.0, e - band) / band + np.maximum(0.0, o - overshoot_max) / overshoot_max
    return float(np.percentile(t, 90) + np.mean(pen))


def tune(scene: Scene, controller: str, *, budget: int = 200, robust: int = 8, seed: int = 0,
         duration_s: float | None = None, overshoot_max: float | None = None, axis: str | None = None,
         band: float | None = None, nthread: int = 0,
         progress: Callable[[int, float], None] | None = None,
         on_best: Callable[[dict, float, int], None] | None = None) -> TuneResult:
    """Search ``controller``'s parameters on ``scene``; see the module docstring.

    Args:
      budget: number of candidate evaluations (each a batch of ``robust`` runs).
      robust: Monte Carlo runs per candidate (the same draws for every candidate).
      overshoot_max: the overshoot bound (default: 5 x the band).
      axis: the axis judged (default: the scene's first).
      band: the settling and steady-state band (default: the axis').
      progress: called after each evaluation with their number and the best cost so far.
      on_best: called with the parameters, cost and evaluation number whenever a candidate beats
        every earlier one (to keep the best so far somewhere safe as the search goes).
    """
    from pneumanip.params import checks as v

    check_scene("tune", scene)
    v.arg_type("tune", "controller", controller, str, "a controller name")
    budget = v.arg_int("tune", "budget", budget)
    robust = v.arg_int("tune", "robust", robust)
    v.arg_int("tune", "seed", seed, 0, 2**63 - 1)
    v.arg_int("tune", "nthread", nthread, 0)
    for name, value in (("duration_s", duration_s), ("overshoot_max", overshoot_max), ("band", band)):
        v.arg_number("tune", name, value, none=True)
    v.arg_type("tune", "axis", axis, str, "an axis name", none=True)
    v.arg_callable("tune", "progress", progress)
    v.arg_callable("tune", "on_best", on_best)
    space = search_space(scene, controller)
    if budget < 10:
        raise ConfigError(f"--budget must be at least 10 evaluations, got {budget}")
    if robust < 1:
        raise ConfigError(f"--robust must be at least 1, got {robust}")
    ax = scene.axis(axis) if axis else scene.axes[0]
    band = check_band(ax, band)
    duration = check_duration(scene.duration_s if duration_s is None else duration_s)
    if duration < scene.control_period_s:
        raise ConfigError(f"duration must be at least one control period ({scene.control_period_s:g} s), "
                          f"got {duration:g} s")
    omax = overshoot_max if overshoot_max is not None else 5 * band
    vary = {p: Distribution.parse(d) for p, d in scene.variations.items()}
    runs = plan(scene, robust, vary, seed, controller=controller)
    values, seeds = runs.samples, runs.seeds
    names = list(space)
    history: list[tuple[dict, float]] = []

    def decode(z):
        out = {}
        for name, zi in zip(names, z, strict=True):
            lo, hi, log = space[name]
            out[name] = float(math.exp(zi)) if log else float(zi)
        return out

    def batch(params: dict) -> tuple[list, bool]:
        """The judged axis' metrics (settling at ``band``) of the candidate's runs, and whether one failed."""
        ms = []
        for a in range(0, robust, ROBUST_CHUNK):
            part = slice(a, a + ROBUST_CHUNK)
            r = run(scene, controller=controller, duration_s=duration, overrides=params, nsim=len(seeds[part]),
                    seeds=seeds[part], vary={p: v[part] for p, v in values.items()}, nthread=nthread,
                    trajectory=False, bands={ax.name: band})
            if r.error is not None:
                return ms, True
            ms.extend(r.metrics[ax.name])
        return ms, False

    def evaluate(params: dict) -> float:
        return _cost(*batch(params), band, omax, duration)

    def stats(params: dict) -> tuple[float, dict]:
        """Cost and the Monte Carlo percentiles of the judged axis' metrics."""
        ms, failed = batch(params)
        settle = [m.settling_time_s for m in ms]
        out = {"steady_state_error": _pct([m.steady_state_error for m in ms]),
               "settling_time_s": _pct([t for t in settle if t is not None]),
               "overshoot": _pct([m.overshoot for m in ms]), "unsettled": sum(t is None for t in settle),
               "band": band}
        return _cost(ms, failed, band, omax, duration), out

    raised: list[BaseException] = []

    def objective(z):
        params = decode(z)
        try:
            c = evaluate(params)
        except Exception as exc:  # scipy wraps what the objective raises in its own RuntimeError: keep ours
            raised.append(exc)
            raise
        best = min((h[1] for h in history), default=math.inf)
        history.append((params, c))
        if on_best and c < best:
            on_best(params, c, len(history))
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
    except Exception:
        if raised:
            raise raised[0] from None
        raise
    except KeyboardInterrupt as exc:  # Ctrl-C: the best candidate so far is a result too
        if not history:
            raise
        params, cost = min(history, key=lambda h: h[1])
        return TuneResult(best=params, cost=cost, default_cost=float("nan"), evaluations=len(history),
                          history=history, interrupted=True, interruption=exc)
    best = decode(res.x)
    try:
        cost, best_stats = stats(best)
        default_cost, default_stats = stats({})
    except KeyboardInterrupt as exc:  # the search finished: its result stands
        return TuneResult(best=best, cost=float(res.fun), default_cost=float("nan"), evaluations=len(history),
                          history=history, interrupted=True, interruption=exc)
    return TuneResult(best=best, cost=cost, default_cost=default_cost, evaluations=len(history), history=history,
                      best_stats=best_stats, default_stats=default_stats)
