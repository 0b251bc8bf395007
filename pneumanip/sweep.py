"""Monte Carlo sweeps: many runs of a scene with sampled parameters, in batches.

Every run's parameters and seed are drawn up front from one generator seeded
by the sweep's seed, so the results do not depend on how the runs are split
into batches (or onto which machine). Runs are stepped ``chunk`` at a time as
one :func:`~pneumanip.episode.run` batch; each finished run is appended
to the output file (JSON lines) at once, so a killed sweep keeps what
finished and ``resume`` runs only the rest. A diverged simulation is a
result (``"failed": true``), not the end of the sweep.
"""

import dataclasses
import json
import os
from collections.abc import Callable, Sequence

import numpy as np

from pneumanip.episode import run
from pneumanip.errors import ArgumentTypeError, ConfigError
from pneumanip.results import (  # noqa: F401  (the results file's API, also reached from here)
    LOST,
    ResultsFile,
    _drop_torn_tail,
    _versions,
    check_resume,
    done_indices,
    make_header,
    read_results,
)
from pneumanip.scenes.base import Scene, check_scene
from pneumanip.summary import METRICS, Summary, _pct, percentiles  # noqa: F401  (reached from here too)
from pneumanip.sweepdata import load
from pneumanip.units import parse_value

MAX_RUNS = 2_000_000


@dataclasses.dataclass(frozen=True)
class Distribution:
    """``uniform:a:b``, ``normal:mu:sigma`` or ``choice:a,b,c`` (values with units)."""

    kind: str
    args: tuple[float, ...]

    @classmethod
    def parse(cls, text: str, *, what: str = "distribution", dimension: str | None = None) -> "Distribution":
        """The distribution ``text`` describes; ``dimension``: the quantity its values must be (see
        :func:`pneumanip.units.parse_value`)."""
        from pneumanip._validate import arg_type

        arg_type("Distribution.parse", "text", text, str, "text such as 'uniform:23kg:60kg'")
        kind, _, rest = text.partition(":")
        kind = kind.strip().lower()
        if kind == "uniform":
            parts = rest.split(":")
            if len(parts) != 2:
                raise ConfigError(f"{what}: uniform takes uniform:LOW:HIGH, got {text!r}")
            a, b = (parse_value(p, what=what, dimension=dimension) for p in parts)
            if a > b:
                raise ConfigError(f"{what}: uniform low {a:g} is above high {b:g} in {text!r}")
            return cls("uniform", (a, b))
        if kind == "normal":
            parts = rest.split(":")
            if len(parts) != 2:
                raise ConfigError(f"{what}: normal takes normal:MEAN:SIGMA, got {text!r}")
            mu, sigma = (parse_value(p, what=what, dimension=dimension) for p in parts)
            if sigma < 0:
                raise ConfigError(f"{what}: normal sigma must be >= 0, got {sigma:g} in {text!r}")
            return cls("normal", (mu, sigma))
        if kind == "choice":
            values = [parse_value(p, what=what, dimension=dimension) for p in rest.split(",") if p.strip()]
            if not values:
                raise ConfigError(f"{what}: choice takes choice:A,B,..., got {text!r}")
            return cls("choice", tuple(values))
        raise ConfigError(f"{what}: unknown distribution {kind!r} in {text!r}; use uniform:a:b, normal:mu:sigma "
                          "or choice:a,b,c")

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.kind == "uniform":
            return rng.uniform(*self.args, size=n)
        if self.kind == "normal":
            return rng.normal(*self.args, size=n)
        return rng.choice(np.array(self.args), size=n)


class Plan(Sequence):
    """A sweep's planned runs, held as arrays (a seed and each sampled value per run: 8 bytes each).

    A sequence of run dicts ``{"index", "seed", "params"}``, made when asked for (an item, a slice,
    iteration), so a plan of two million runs takes tens of megabytes, not gigabytes.
    """

    def __init__(self, seeds: np.ndarray, samples: dict[str, np.ndarray], indices: np.ndarray | None = None):
        self.seeds, self.samples = seeds, samples
        self.indices = np.arange(len(seeds)) if indices is None else indices

    def __len__(self) -> int:
        return len(self.indices)

    def _run(self, i: int) -> dict:
        params = {p: float(v[i]) for p, v in self.samples.items()}
        return {"index": int(i), "seed": int(self.seeds[i]), "params": params}

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self._run(i) for i in self.indices[k]]
        return self._run(self.indices[k])

    def __iter__(self):
        return (self._run(i) for i in self.indices)

    def __eq__(self, other):
        if isinstance(other, Plan):
            return self.identity() == other.identity()
        if isinstance(other, (list, tuple)):
            return list(self) == list(other)
        return NotImplemented

    __hash__ = None

    def by_index(self, index: int) -> dict:
        """The run planned with ``index`` (whichever runs this plan holds)."""
        return self._run(index)

    def without(self, done: np.ndarray) -> "Plan":
        """The runs whose index is not marked in the boolean array ``done`` (by index)."""
        return Plan(self.seeds, self.samples, self.indices[~np.asarray(done, bool)[self.indices]])

    def identity(self) -> str:
        """A digest of every planned run (index, seed, sampled values), independent of any chunking."""
        import hashlib

        h = hashlib.sha256(np.ascontiguousarray(self.indices, "<i8").tobytes())
        h.update(np.ascontiguousarray(self.seeds[self.indices], "<i8").tobytes())
        for path in sorted(self.samples):
            h.update(path.encode() + b"\0" + np.ascontiguousarray(self.samples[path][self.indices], "<f8").tobytes())
        return "sha256:" + h.hexdigest()


FULL_CHECK = 2000
"""Plans up to this many runs have every run's parameter tree validated up front; larger ones their
varied values' extremes, the dry-friction pairs and this many runs spread over the plan (a run whose
tree is still invalid is recorded as failed when it runs)."""


def plan(scene: Scene, n: int, vary: dict[str, Distribution], seed: int, overrides: dict | None = None, *,
         controller: str | None = None) -> Plan:
    """The ``n`` runs of a sweep: index, seed and sampled parameters of each, drawn up front and validated.

    Validated: each varied path at its extremes, each run's dry-friction pair, the parameter tree of
    every run (of :data:`FULL_CHECK` runs spread over a larger plan), and a batch of the runs at the
    varied paths' extremes built with ``controller``'s controllers (what a batch shares, it must
    share), before anything runs or is written.
    """
    from pneumanip import _validate as v

    check_scene("plan", scene)
    v.arg_int("plan", "n", n)
    v.arg_mapping("plan", "vary", vary, none=False)
    for path, d in vary.items():
        v.arg_type("plan", f"vary[{path!r}]", d, Distribution, "a Distribution (Distribution.parse('uniform:a:b'))")
    v.arg_int("plan", "seed", seed)
    v.arg_mapping("plan", "overrides", overrides)
    v.arg_type("plan", "controller", controller, str, "a controller name", none=True)
    if seed < 0 or seed >= 2**63:
        raise ConfigError(f"--seed must be an integer in [0, 2^63), got {seed}")
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    if n > MAX_RUNS:
        raise ConfigError(f"--n must be at most {MAX_RUNS:,} per sweep (plans are kept in memory), got {n:,}; "
                          "split larger studies into sweeps with different --seed")
    cfg = scene.configure(overrides)
    rng = np.random.default_rng(seed)
    seeds = rng.integers(0, 2**31 - 1, size=n)
    samples = {p: d.sample(rng, n) for p, d in vary.items()}
    for path, values in samples.items():  # each path alone at its extremes: the dataclass's own rules
        scene.per_sim_configs(cfg, {path: np.array([values.min(), values.max()])}, 2)
    for name, drive in cfg.get("drives", {}).items():  # each run's pair of dry-friction values
        static = samples.get(f"drives.{name}.friction.static_n", drive.friction.static_n)
        coulomb = samples.get(f"drives.{name}.friction.coulomb_n", drive.friction.coulomb_n)
        bad = np.nonzero(np.broadcast_to(coulomb, (n,)) > np.broadcast_to(static, (n,)))[0]
        if bad.size:
            raise ConfigError(f"drive {name!r}: the varied friction gives coulomb_n above static_n in {bad.size} of "
                              f"{n} runs (first: run {bad[0]}); narrow the ranges")
    if samples:
        ends = {int(k) for v in samples.values() for k in (np.argmin(v), np.argmax(v))}
        checked = sorted(ends | set(np.linspace(0, n - 1, min(n, FULL_CHECK)).round().astype(int).tolist()))
        scene.per_sim_configs(cfg, {p: v[checked] for p, v in samples.items()}, len(checked))  # raises on any
        ends = sorted(ends)
        configs = scene.per_sim_configs(cfg, {p: v[ends] for p, v in samples.items()}, len(ends))
        check_batch(scene, configs, controller, seeds[ends])
    return Plan(seeds, samples)


def check_batch(scene: Scene, configs: list[dict], controller: str | None, seeds) -> None:
    """Build (without stepping) a batch of ``configs`` and its controllers: raise what a run would."""
    controller = scene.check_controller(controller)
    sim = scene.build(configs, seeds=np.asarray(seeds, dtype=np.int64), nthread=1)
    scene.build_controllers(controller, configs[0], sim, np.asarray(seeds, dtype=np.int64))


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
    from pneumanip import _validate as v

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
