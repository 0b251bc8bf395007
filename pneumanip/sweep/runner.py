"""Monte Carlo sweeps: many runs of a scene with sampled parameters, in batches.

Every run's parameters and seed are drawn up front from one generator seeded
by the sweep's seed, so the results do not depend on how the runs are split
into batches (or onto which machine). Runs are stepped ``chunk`` at a time as
one :func:`~pneumanip.episode.loop.run` batch; each finished run is appended
to the output file (JSON lines) at once, so a killed sweep keeps what
finished and ``resume`` runs only the rest. A diverged simulation is a
result (``"failed": true``), not the end of the sweep.
"""

import json
import os
from collections.abc import Callable

import numpy as np

from pneumanip.episode.loop import run
from pneumanip.errors import ArgumentTypeError, ConfigError
from pneumanip.scenes.base import Scene, check_scene
from pneumanip.sweep.plan import MAX_RUNS, Distribution, Plan, check_batch, plan  # noqa: F401  (reached from here too)
from pneumanip.sweep.results import (  # noqa: F401  (the results file's API, also reached from here)
    LOST,
    ResultsFile,
    _drop_torn_tail,
    _versions,
    check_resume,
    done_indices,
    make_header,
    read_results,
)
from pneumanip.sweep.summary import METRICS, Summary, _pct, percentiles  # noqa: F401  (reached from here too)
from pneumanip.sweep.table import load


def _summaries(result, runs) -> list[dict]:
    out = []
    for k, r in enumerate(runs):
        rec = {**r, "failed": False, "air_consumption_nl": float(result.air_nl[k]), "axes": {}}
        for a in result.axes:
            m = result.metrics[a.name][k]
            rec["axes"][a.name] = {"steady_state_error": m.steady_state_error, "settling_time_s": m.settling_time_s,
                                   "overshoot": m.overshoot, "final": m.final}
        if result.warnings and result.warnings[k]:
            rec["warnings"] = list(result.warnings[k])
        out.append(rec)
    return out


def estimate_seconds(scene: Scene, runs: list[dict], *, controller: str | None, duration_s: float | None,
                     overrides: dict | None, batches: int, parallel: int = 1, nthread: int = 0) -> float:
    """Wall time of ``batches`` batches like ``runs`` (run ``parallel`` at a time), measured on a short
    batch of ``runs`` (a few hundredths of a second simulated, building included), s."""
    import time

    duration = scene.duration_s if duration_s is None else float(duration_s)
    probe = min(duration, max(0.05, 20 * scene.control_period_s))
    vary = {p: np.array([r["params"][p] for r in runs]) for p in runs[0]["params"]}
    t0 = time.perf_counter()
    r = run(scene, controller=controller, duration_s=probe, overrides=overrides, nsim=len(runs),
            seeds=np.array([r["seed"] for r in runs]), vary=vary, nthread=nthread, trajectory=False)
    build = max(0.0, time.perf_counter() - t0 - r.wall_s)
    per_batch = build + r.wall_s * duration / max(r.duration_s, 1e-9)
    return per_batch * batches / max(1, parallel)


def run_chunk(scene: Scene, runs: list[dict], *, controller: str | None, duration_s: float | None,
              overrides: dict | None, nthread: int = 0, progress: Callable[[float], None] | None = None
              ) -> list[dict]:
    """Run one batch of planned runs; a diverged simulation is retried alone and recorded as failed.

    ``progress`` is called with the fraction of the batch done, now and then.
    """
    vary = {p: np.array([r["params"][p] for r in runs]) for p in runs[0]["params"]}
    seeds = np.array([r["seed"] for r in runs])
    try:
        result = run(scene, controller=controller, duration_s=duration_s, overrides=overrides, nsim=len(runs),
                     seeds=seeds, vary=vary, nthread=nthread, trajectory=False, progress=progress)
    except ConfigError as exc:
        if not str(exc).startswith("simulation "):  # not one run's tree: the sweep's own input
            raise
        if len(runs) == 1:  # a run whose varied values make an invalid tree (plan() checks a sample)
            return [{**runs[0], "failed": True, "error": str(exc).split(": ", 1)[-1]}]
        return _one_by_one(scene, runs, controller, duration_s, overrides, nthread)
    if result.error is None:
        return _summaries(result, runs)
    if len(runs) == 1:
        return [{**runs[0], "failed": True, "error": result.error}]
    return _one_by_one(scene, runs, controller, duration_s, overrides, nthread)


def _one_by_one(scene, runs, controller, duration_s, overrides, nthread) -> list[dict]:
    out = []
    for r in runs:  # isolate the diverged simulation(s)
        out.extend(run_chunk(scene, [r], controller=controller, duration_s=duration_s, overrides=overrides,
                             nthread=nthread))
    return out


def sweep(scene: Scene, runs: list[dict], *, controller=None, duration_s=None, overrides=None,
          out: "str | ResultsFile | None" = None, chunk: int = 64, nthread: int = 0,
          on_result: Callable[[int], None] | None = None, executor=None,
          on_records: Callable[[list[dict]], None] | None = None, keep: bool = True,
          on_partial: Callable[[float], None] | None = None) -> list[dict]:
    """Run ``runs`` (from :func:`plan`) in chunks; append each result to ``out`` as it finishes.

    Args:
      out: a path (JSON lines appended, no header), a :class:`ResultsFile`, or None.
      on_result: called with the number of runs of each finished chunk.
      on_records: called with each finished chunk's records (after they were written).
      keep: return the records (sorted by index); False returns ``[]`` and keeps nothing
        (memory stays bounded however many runs; use ``on_records``).
      on_partial: called now and then with the runs of the chunk being stepped that are done, a
        fraction (the local executor only): a progress bar moves, and estimates, from the first runs.
    """
    from pneumanip.params import checks as v

    check_scene("sweep", scene)
    v.arg_type("sweep", "runs", runs, (list, tuple, Plan), "a list of planned runs (from plan())")
    for r in runs[:1]:
        if not (isinstance(r, dict) and {"index", "seed", "params"} <= set(r)):
            raise ArgumentTypeError(f"sweep(): runs must be planned runs (dicts with index, seed, params, from "
                                    f"plan()), got {type(r).__name__}")
    chunk = v.arg_int("sweep", "chunk", chunk, 1)
    v.arg_int("sweep", "nthread", nthread, 0)
    v.arg_number("sweep", "duration_s", duration_s, none=True)
    v.arg_type("sweep", "controller", controller, str, "a controller name", none=True)
    v.arg_mapping("sweep", "overrides", overrides)
    v.arg_type("sweep", "out", out, (str, os.PathLike, ResultsFile), "a path or a ResultsFile", none=True)
    for name, fn in (("on_result", on_result), ("on_records", on_records), ("executor", executor),
                     ("on_partial", on_partial)):
        v.arg_callable("sweep", name, fn)
    out = os.fspath(out) if isinstance(out, os.PathLike) else out
    chunks = (runs[i:i + chunk] for i in range(0, len(runs), chunk))  # made as they are run
    results = []
    fh = None
    if isinstance(out, ResultsFile):
        write = out.write
    elif out:
        _drop_torn_tail(out)
        fh = open(out, "a")

        def write(recs):
            fh.write("".join(json.dumps(r) + "\n" for r in recs))
            fh.flush()
    else:
        write = None
    try:
        if executor is None:
            def partial(c):
                return None if on_partial is None else (lambda f: on_partial(f * len(c)))

            stream = (run_chunk(scene, c, controller=controller, duration_s=duration_s, overrides=overrides,
                                nthread=nthread, progress=partial(c)) for c in chunks)
        else:
            stream = executor(scene.name, chunks, controller=controller, duration_s=duration_s,
                              overrides=overrides)
        for recs in stream:
            if keep:
                results.extend(recs)
            if write:
                write(recs)
            if on_records:
                on_records(recs)
            if on_result:
                on_result(len(recs))
    finally:
        if fh:
            fh.close()
    return sorted(results, key=lambda r: r["index"])


__all__ = ["Distribution", "Plan", "ResultsFile", "Summary", "load", "make_header", "percentiles", "plan",
           "read_results", "sweep"]
