"""pneumanip's pytest plugin: fixtures that run scenes and sweeps, and a failed run's step response drawn.

Fixtures: ``pneumanip_run`` (a factory: a scene, then ``run``'s options; values take units), ``pneumanip_sweep``
(a factory of seeded Monte Carlo sweeps, each run once per session however many tests ask for it) and
``pneumanip_seed`` (the test's seed: 0, or each of ``--pneumanip-seeds N`` for a test marked ``pneumanip_seeds``).
When a :class:`~pneumanip.testing.RequirementFailed` fails a test, the run at fault is run again as its
``pneumanip run ... --trace`` command and its step response (``pneumanip plot``'s figure) is written to
``--pneumanip-artifacts DIR`` (default ``.pneumanip-artifacts/``) and named in the failure's report.

Registered as the ``pytest11`` entry point ``pneumanip``; at import it loads pytest and the standard library only
(no numpy, MuJoCo, numba or matplotlib), because every pytest process of an environment with pneumanip loads it.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

ARTIFACTS = ".pneumanip-artifacts"
"""Where failure pictures go unless ``--pneumanip-artifacts`` says (assumed: a hidden folder beside the tests' run,
as ``.pytest_cache``)."""
SEEDS_MARKER = "pneumanip_seeds"
_SWEEPS = pytest.StashKey[dict]()


def pytest_addoption(parser) -> None:
    group = parser.getgroup("pneumanip")
    group.addoption("--pneumanip-artifacts", metavar="DIR", default=ARTIFACTS,
                    help="where a failed run's step-response picture and trace are written (default: "
                         f"{ARTIFACTS}/, relative to where pytest was started)")
    group.addoption("--pneumanip-seeds", metavar="N", type=int, default=None,
                    help=f"run each test marked {SEEDS_MARKER} over the seeds 0 .. N-1")


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", f"{SEEDS_MARKER}(n=1): run the test over the seeds 0 .. N-1 (N from "
                                       "--pneumanip-seeds, else n); pneumanip_run and pneumanip_sweep take the "
                                       "test's seed unless given one")
    n = config.getoption("pneumanip_seeds")
    if n is not None and n < 1:
        raise pytest.UsageError(f"--pneumanip-seeds must be at least 1, got {n}")
    config.stash[_SWEEPS] = {}


def pytest_generate_tests(metafunc) -> None:
    marker = metafunc.definition.get_closest_marker(SEEDS_MARKER)
    if marker is None:
        return
    n = metafunc.config.getoption("pneumanip_seeds")
    if n is None:
        n = marker.kwargs.get("n", marker.args[0] if marker.args else 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise pytest.UsageError(f"{metafunc.definition.nodeid}: {SEEDS_MARKER}(n) takes a number of seeds >= 1, "
                                f"got {n!r}")
    if "pneumanip_seed" not in metafunc.fixturenames:
        raise pytest.UsageError(f"{metafunc.definition.nodeid} is marked {SEEDS_MARKER} but uses none of "
                                "pneumanip_run, pneumanip_sweep, pneumanip_seed: its seeds would not differ")
    metafunc.parametrize("pneumanip_seed", list(range(n)), ids=[f"seed{s}" for s in range(n)])


@pytest.fixture
def pneumanip_seed() -> int:
    """The test's seed: 0, or each of 0 .. N-1 for a test marked ``pneumanip_seeds`` (``--pneumanip-seeds N``)."""
    return 0


@pytest.fixture
def pneumanip_run(pneumanip_seed):
    """A factory of runs: ``pneumanip_run(scene, *, duration_s=None, starts=None, targets=None, controller=None,
    seed=None, overrides=None, bands=None)`` -> ``RunResult`` (:func:`run_scene`; seed: the test's)."""

    def run(scene, *, duration_s=None, starts: dict | None = None, targets: dict | None = None,
            controller: str | None = None, seed: int | None = None, overrides: dict | None = None,
            bands: dict | None = None):
        return run_scene(scene, duration_s=duration_s, starts=starts, targets=targets, controller=controller,
                         seed=pneumanip_seed if seed is None else seed, overrides=overrides, bands=bands)

    return run


@pytest.fixture
def pneumanip_sweep(request, pneumanip_seed, tmp_path_factory):
    """A factory of sweeps: ``pneumanip_sweep(scene, *, n, vary=None, seed=None, controller=None, duration_s=None,
    overrides=None, chunk=64)`` -> :class:`~pneumanip.testing.SweepRun` (:func:`run_sweep`; seed: the test's).
    A sweep asked for again with the same arguments in the same pytest run is not run again."""
    cache = request.config.stash[_SWEEPS]

    def sweep(scene, *, n: int, vary: dict | None = None, seed: int | None = None, controller: str | None = None,
              duration_s=None, overrides: dict | None = None, chunk: int = 64):
        seed = pneumanip_seed if seed is None else seed
        key = (_scene_key(scene), n, _items(vary), seed, controller, repr(duration_s), _items(overrides), chunk)
        if key not in cache:
            out = tmp_path_factory.mktemp("pneumanip-sweep") / "runs.jsonl"
            cache[key] = run_sweep(scene, n=n, vary=vary, seed=seed, controller=controller, duration_s=duration_s,
                                   overrides=overrides, chunk=chunk, out=out)
        return cache[key]

    return sweep


def _items(mapping) -> tuple | None:
    return None if mapping is None else tuple(sorted((str(k), repr(v)) for k, v in mapping.items()))


def _scene_key(scene):
    if isinstance(scene, (str, os.PathLike)):
        text = os.fspath(scene)
        return str(Path(text).resolve()) if text.endswith(".toml") else text
    return ("object", id(scene), scene)  # the scene itself kept: its id is not reused while cached


def run_scene(scene, *, duration_s=None, starts: dict | None = None, targets: dict | None = None,
              controller: str | None = None, seed: int = 0, overrides: dict | None = None,
              bands: dict | None = None):
    """One run of ``scene`` with its trajectory kept, remembered so that a failure prints its command.

    Args:
      scene: a registered scene's name, a ``.toml`` scene file, or a Scene.
      duration_s: simulated time (``"1.5s"``, or s); default: the scene's.
      starts, targets: positions by axis name (``{"x": "225mm"}``, or SI); axes not named keep the scene's task.
      controller: default: the scene's.
      seed: the run's seed.
      overrides: dotted path -> value, as ``--set`` takes them (``{"payload_kg": "60kg"}``).
      bands: settling bands by axis name for the metrics (``{"x": "0.1mm"}``); default: each axis' own.

    Returns:
      ``pneumanip.episode.run``'s ``RunResult``.
    """
    from pneumanip.episode import run
    from pneumanip.params.units import axis_dimension
    from pneumanip.testing.invocation import Invocation, quantity, remember, resolve_scene

    f = "pneumanip_run"
    obj = resolve_scene(scene)
    duration = None if duration_s is None else quantity(f, "duration_s", duration_s, "time")

    def by_axis(name, given, **kw):
        return {a: quantity(f, f"{name}[{a!r}]", v, axis_dimension(obj.axis(a).unit), **kw)
                for a, v in (given or {}).items()}

    starts, targets = by_axis("starts", starts, signed=True), by_axis("targets", targets, signed=True)
    result = run(obj, duration_s=duration, starts=starts, targets=targets, controller=controller, seed=seed,
                 overrides=overrides, bands=by_axis("bands", bands) or None, trajectory=True)
    remember(result, Invocation(scene, result.controller, seed, duration, starts, targets, dict(overrides or {})))
    return result


def run_sweep(scene, *, n: int, vary: dict | None = None, seed: int = 0, controller: str | None = None,
              duration_s=None, overrides: dict | None = None, chunk: int = 64, out):
    """A seeded Monte Carlo sweep of ``scene``, its runs written to the results file ``out`` (JSON lines).

    Args:
      n: the number of runs.
      vary: dotted path -> distribution (``"uniform:23kg:60kg"``, or a ``pneumanip.sweep.Distribution``);
        default: the scene's own variations, as ``pneumanip sweep`` without ``--vary``.
      seed: the sweep's seed (every run's parameters and seed are drawn from it).
      controller, duration_s, overrides: as :func:`run_scene`'s.
      chunk: runs stepped together.

    Returns:
      A :class:`~pneumanip.testing.SweepRun`.
    """
    from pneumanip.params.units import field_dimension
    from pneumanip.sweep import runner as sw
    from pneumanip.testing.assertions import SweepRun
    from pneumanip.testing.invocation import cli_value, quantity, resolve_scene, scene_argument

    f = "pneumanip_sweep"
    obj = resolve_scene(scene)
    duration = None if duration_s is None else quantity(f, "duration_s", duration_s, "time")
    texts = dict(obj.variations if vary is None else vary)
    dists = {p: d if isinstance(d, sw.Distribution) else
             sw.Distribution.parse(d, what=f"{f}(): vary[{p!r}]", dimension=field_dimension(p))
             for p, d in texts.items()}
    plan = sw.plan(obj, n, dists, seed, overrides, controller=controller)
    words = ["pneumanip", "sweep", scene_argument(scene) or obj.name, "--n", str(n), "--seed", str(seed)]
    words += ["--controller", controller] if controller else []
    words += ["--duration", cli_value(duration, "time")] if duration is not None else []
    words += [w for p, d in dists.items() for w in ("--vary", f"{p}={d.kind}:{_args(d, p)}")]
    words += [w for p, v in (overrides or {}).items() for w in ("--set", f"{p}={v}")]
    header = sw.make_header(obj, controller=controller, duration_s=duration, overrides=overrides, seed=seed, n=n,
                            vary=dists, runs=plan, command=shlex.join(words))
    results = sw.ResultsFile(str(out), header, obj, plan, resume=False)
    try:
        records = sw.sweep(obj, plan, controller=controller, duration_s=duration, overrides=overrides, out=results,
                           chunk=chunk)
    finally:
        results.close()
    return SweepRun(records, header, Path(out), scene)


def _args(d, path: str) -> str:
    from pneumanip.params.units import field_dimension
    from pneumanip.testing.invocation import cli_value

    sep = "," if d.kind == "choice" else ":"
    return sep.join(cli_value(v, field_dimension(path)) for v in d.args)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    exc = call.excinfo.value if call.excinfo is not None else None
    if call.when != "call" or not hasattr(exc, "invocation") or not hasattr(exc, "sweep_path"):
        return
    report.sections.append(("pneumanip", "\n".join(artifacts(item.config, item.nodeid, exc))))


def artifacts(config, nodeid: str, exc) -> list[str]:
    """Write the failed run's step response (and a sweep's histograms) for test ``nodeid``; lines naming them."""
    root = Path(config.getoption("pneumanip_artifacts"))
    folder = (root if root.is_absolute() else config.invocation_params.dir / root) / _safe(nodeid)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return ["no step-response picture: matplotlib is not installed (pip install 'pneumanip[plot]')"]
    folder.mkdir(parents=True, exist_ok=True)
    lines = []
    try:
        lines += step_picture(folder, exc)
    except Exception as e:  # the picture must not hide the failure it illustrates
        lines.append(f"no step-response picture: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}")
    if exc.sweep_path is not None:
        from pneumanip.plots import plot
        from pneumanip.testing.invocation import scene_argument

        try:
            drawn = plot(exc.sweep_path, folder / "sweep.png", axis=exc.axis,
                         scene=scene_argument(exc.invocation.scene))
            lines.append(f"the sweep's histograms: {drawn}")
        except Exception as e:  # as above
            lines.append(f"no sweep picture: {type(e).__name__}: {e}")
    return lines


def _safe(nodeid: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", nodeid).strip("_")[:150]


def step_picture(folder: Path, exc) -> list[str]:
    """The step response of ``exc``'s run at fault, to ``folder/<axis>.png``: run again as its ``pneumanip run``
    command with ``--trace`` (then the pressures and the valve are drawn too), else from its kept trajectory."""
    import dataclasses
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from pneumanip.plots import Step, read_step_csv, step_figure

    inv, axis = exc.invocation, exc.axis
    png, csv = folder / f"{axis}.png", folder / f"{axis}.csv"
    argv, why = inv.argv()
    lines = []
    if argv is not None:
        from pneumanip.cli import main

        csv.unlink(missing_ok=True)
        with redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()) as err:
            main(["run", *argv, "--trace", str(csv), "--no-progress"])
        if not csv.is_file():
            raise RuntimeError(f"pneumanip run {shlex.join(argv)} wrote no trace: {err.getvalue().strip()}")
        step = read_step_csv(csv, axis)
        lines.append(f"its trace (pneumanip run ... --trace): {csv}")
    else:
        result = exc.result
        if result is None or result.position is None:
            raise RuntimeError(f"the run kept no trajectory and {why}")
        names = [a.name for a in result.axes]
        a = result.axes[names.index(axis)]
        step = Step(source="the test's run", title=f"{result.scene} / {result.controller} / seed {inv.seed}",
                    axis=axis, unit=a.unit, drive=a.drive, t=result.t,
                    position=result.position[:, exc.sim, names.index(axis)],
                    target=float(result.target[exc.sim, names.index(axis)]), band=a.band)
    if exc.band is not None:
        step = dataclasses.replace(step, band=exc.band)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = step_figure(step)
    FigureCanvasAgg(fig)
    fig.savefig(png)
    return [f"step response of {axis}: {png}", *lines]
