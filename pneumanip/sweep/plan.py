"""A sweep's plan: every run's index, seed and sampled parameters, drawn up front from one generator and validated.

The runs do not depend on how they are split into batches or onto which machine: the plan is drawn
once, from the sweep's seed, before anything runs.
"""

import dataclasses
from collections.abc import Sequence

import numpy as np

from pneumanip.actuators.friction import coulomb_above_breakaway
from pneumanip.errors import ConfigError
from pneumanip.params.units import parse_value
from pneumanip.scenes.base import Scene, check_scene

MAX_RUNS = 2_000_000


@dataclasses.dataclass(frozen=True)
class Distribution:
    """``uniform:a:b``, ``normal:mu:sigma`` or ``choice:a,b,c`` (values with units)."""

    kind: str
    args: tuple[float, ...]

    @classmethod
    def parse(cls, text: str, *, what: str = "distribution", dimension: str | None = None) -> "Distribution":
        """The distribution ``text`` describes; ``dimension``: the quantity its values must be (see
        :func:`pneumanip.params.units.parse_value`)."""
        from pneumanip.params.checks import arg_type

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
    from pneumanip.params import checks as v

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
        bad = coulomb_above_breakaway(np.broadcast_to(static, (n,)), np.broadcast_to(coulomb, (n,)))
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
