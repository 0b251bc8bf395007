"""Assertions of a controller's positioning, read as its requirement: a move settles, a sweep's percentile stays under.

A failed requirement raises :class:`RequirementFailed` (an ``AssertionError``, so pytest reports a failure) whose
message gives the figures in the axis' unit (mm for a slide, deg for a hinge, s) and the ``pneumanip run`` command
that reproduces the run; bad use (an unknown axis or metric, a value of the wrong quantity) raises
:class:`~pneumanip.errors.ConfigError` in one line naming what is allowed. Values take units as the command line
does (``"0.3mm"``, ``"0.5s"``, ``"0.1deg"``); a bare number is SI.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shlex
from pathlib import Path

from pneumanip.errors import ArgumentTypeError, ConfigError, PneumanipError
from pneumanip.testing.invocation import (
    Invocation,
    axis_units,
    check_axis,
    fmt,
    invocation_of,
    quantity,
    resolve_scene,
)


class RequirementFailed(PneumanipError, AssertionError):
    """A run or a sweep does not meet the requirement asserted; the message gives the figures and the command.

    Attributes:
      invocation: the :class:`Invocation` of the run at fault (for a sweep: its worst run).
      axis: the axis asserted on.
      result: the run's ``RunResult`` (None for a sweep's run).
      band: the settling band asserted, SI (m or rad); None: the axis' own.
      sim: the simulation of ``result`` at fault.
      sweep_path: the sweep's results file (None for a run, or a sweep given as a list of records).
    """

    def __init__(self, message: str, *, invocation: Invocation, axis: str, result=None, band: float | None = None,
                 sim: int = 0, sweep_path=None):
        super().__init__(message)
        self.invocation, self.axis, self.result, self.band, self.sim = invocation, axis, result, band, sim
        self.sweep_path = sweep_path


def assert_settles(result, axis: str, *, band=None, within=None, overshoot=None, sim: int = 0) -> None:
    """Assert that ``axis`` of the run ``result`` settled into ``band`` within ``within`` and overshot at most
    ``overshoot``.

    Args:
      result: a ``RunResult`` (``pneumanip.episode.run``, or the ``pneumanip_run`` fixture).
      axis: the axis' name.
      band: the settling band, in the axis' unit (``"0.3mm"``, ``"0.1deg"``); default: the band the run measured
        (the axis' own unless ``run(bands=...)``). Another band is measured on the run's kept trajectory.
      within: the latest settling time allowed from the move's start (``"0.5s"``); None: settling at all.
      overshoot: the largest excursion past the target allowed, in the axis' unit; None: no limit.
      sim: which simulation of a batch.

    Raises:
      RequirementFailed: the run did not settle into the band, settled later, overshot more, or diverged.
      ConfigError: an unknown axis, a value of the wrong quantity or sign, a band the run cannot measure.
    """
    __tracebackhide__ = True  # pytest shows the test's line, not this function's
    f = "assert_settles"
    if not all(hasattr(result, n) for n in ("axes", "metrics", "target", "error")):
        raise ArgumentTypeError(f"{f}(): result must be a RunResult (from pneumanip.episode.run or the "
                                f"pneumanip_run fixture), got {type(result).__name__}")
    names = [a.name for a in result.axes]
    check_axis(f, axis, names, f"the result's (scene {result.scene!r})")
    nsim = len(result.metrics[axis])
    if not (isinstance(sim, int) and 0 <= sim < nsim):
        raise ConfigError(f"{f}(): sim must be an integer in [0, {nsim}), got {sim!r}")
    k = names.index(axis)
    unit = result.axes[k].unit
    from pneumanip.params.units import axis_dimension

    dim = axis_dimension(unit)
    m = result.metrics[axis][sim]
    band_si = m.settling_band if band is None else quantity(f, "band", band, dim)
    limit = None if within is None else quantity(f, "within", within, "time")
    over_max = None if overshoot is None else quantity(f, "overshoot", overshoot, dim, positive=False)
    if band_si != m.settling_band:
        m = _measure(f, result, sim, k, band_si)
    failed = []
    if result.error:
        failed.append(f"the simulation failed: {result.error}")
    if m.settling_time_s is None:
        failed.append(f"it never settled into ±{fmt(band_si, unit)}")
    elif limit is not None and m.settling_time_s > limit:
        failed.append(f"it settled into ±{fmt(band_si, unit)} after {m.settling_time_s:.3f} s, later than "
                      f"{limit:.3f} s")
    if over_max is not None and m.overshoot > over_max:
        failed.append(f"it overshot by {fmt(m.overshoot, unit)}, more than {fmt(over_max, unit)}")
    if not failed:
        return
    inv = invocation_of(result, sim)
    start = None if result.position is None else float(result.position[0, sim, k])
    st = "never" if m.settling_time_s is None else f"{m.settling_time_s:.3f} s"
    inside = "inside" if m.steady_state_error <= band_si else "outside"
    rows = [("target", fmt(m.target, unit), "" if start is None else f"from {fmt(start, unit)}"),
            ("final", fmt(m.final, unit), ""),
            ("error", fmt(m.steady_state_error, unit), f"against the band ±{fmt(band_si, unit)}: {inside}"),
            ("settling time", st, f"against the limit {'none' if limit is None else f'{limit:.3f} s'}"),
            ("overshoot", fmt(m.overshoot, unit),
             f"against the limit {'none' if over_max is None else fmt(over_max, unit)}")]
    head = (f"axis {axis} of {result.scene} did not settle as required ({result.controller}, seed {inv.seed}, "
            f"{result.duration_s:.3f} s simulated): {'; '.join(failed)}")
    body = "\n".join(f"  {label:14s} {value:>12s}  {note}".rstrip() for label, value, note in rows)
    raise RequirementFailed(f"{head}\n{body}\n  reproduce: {inv.command()}", invocation=inv, axis=axis,
                            result=result, band=band_si, sim=sim)


def _measure(f: str, result, sim: int, k: int, band: float):
    """The move's metrics in another ``band``, from the run's kept trajectory."""
    if result.t is None or result.position is None:
        measured = result.metrics[result.axes[k].name][sim].settling_band
        raise ConfigError(f"{f}(): band {band!r} is not the band the run measured ({measured!r}) and the run kept no "
                          "trajectory to measure another on; run it with trajectory=True, or bands={axis: band}")
    from pneumanip.episode.metrics import move_metrics

    return move_metrics(result.t, result.position[:, sim, k], float(result.target[sim, k]), band)



@dataclasses.dataclass(frozen=True)
class SweepRun:
    """A finished Monte Carlo sweep: its run records, its results file's header and the file.

    Attributes:
      records: one run record per run, by index (``pneumanip.sweep.sweep``'s: index, seed, params, failed, axes).
      header: the results file's header (scene, controller, duration, overrides, seed, n, variations).
      path: the results file (JSON lines), or None.
      scene: the scene as given (a name, a scene file or a Scene), for commands and units.
    """

    records: list
    header: dict | None
    path: Path | None
    scene: object


def sweep_data(f: str, results, scene=None) -> SweepRun:
    """``results`` as a :class:`SweepRun`: a SweepRun, a list of run records, or a results file (.jsonl, .parquet)."""
    if isinstance(results, SweepRun):
        return results if scene is None else dataclasses.replace(results, scene=scene)
    if isinstance(results, (list, tuple)):
        if not all(isinstance(r, dict) and "index" in r for r in results):
            raise ArgumentTypeError(f"{f}(): results must be run records (from pneumanip.sweep.sweep), a results "
                                    "file (.jsonl, .parquet) or the pneumanip_sweep fixture's result")
        return SweepRun(list(results), None, None, scene)
    if not isinstance(results, (str, os.PathLike)):
        raise ArgumentTypeError(f"{f}(): results must be a sweep's run records, its results file (.jsonl, .parquet) "
                                f"or the pneumanip_sweep fixture's result, got {type(results).__name__}")
    path = Path(results)
    if not path.is_file():
        raise ConfigError(f"{f}(): no results file {str(path)!r}")
    from pneumanip.plots import read_sweep

    records = read_sweep(path)
    if path.suffix.lower() == ".parquet":
        import json

        import pyarrow.parquet as pq

        meta = pq.read_schema(path).metadata or {}
        header = json.loads(meta[b"pneumanip_results"]) if b"pneumanip_results" in meta else None
    else:
        from pneumanip.sweep.results import read_results

        header = read_results(str(path))[0]
    if scene is None and header is not None:
        scene = header.get("scene")
        files = [w for w in shlex.split(str(header.get("command", ""))) if w.endswith(".toml")]
        if files:
            scene = files[0]
    return SweepRun(records, header, path, scene)


def assert_sweep(results, metric: str, *, percentile: float, below, allow_unsettled: int = 0,
                 allow_failed: int = 0, scene=None) -> None:
    """Assert that ``percentile`` of a sweep's ``metric`` is below ``below``, and that every run settled and ran.

    ``assert_sweep(runs, "x.steady_state_error", percentile=95, below="0.05mm")``. A run that never settled on the
    axis counts as an infinitely long settling time; percentiles interpolate linearly between runs (numpy's
    default, the numbers ``pneumanip sweep`` prints).

    Args:
      results: the ``pneumanip_sweep`` fixture's result, ``pneumanip.sweep.sweep``'s run records, or a results
        file: ``runs.jsonl`` or ``runs.parquet``.
      metric: ``AXIS.METRIC``, METRIC one of ``steady_state_error``, ``settling_time_s``, ``overshoot``.
      percentile: in (0, 100].
      below: the limit, strictly above the percentile: in the axis' unit (``"0.05mm"``), a time for the
        settling time (``"0.8s"``).
      allow_unsettled: runs allowed to end outside the axis' band (default 0: a sweep with unsettled runs fails).
      allow_failed: runs allowed to have diverged (default 0).
      scene: the sweep's scene (a name, a scene file or a Scene) when the results do not say it.

    Raises:
      RequirementFailed: the percentile is not below the limit, or more runs than allowed did not settle or failed.
      ConfigError: an unknown axis or metric, a limit of the wrong quantity, results without that axis.
    """
    import numpy as np

    from pneumanip.params.units import axis_dimension
    from pneumanip.sweep.summary import METRICS

    __tracebackhide__ = True
    f = "assert_sweep"
    data = sweep_data(f, results, scene)
    ok = [r for r in data.records if not r.get("failed")]
    axes = list(ok[0]["axes"]) if ok else []
    if not isinstance(metric, str) or metric.partition(".")[2] not in METRICS:
        raise ConfigError(f"{f}(): unknown metric {metric!r}: give AXIS.METRIC, METRIC one of {', '.join(METRICS)} "
                          f"(axes: {', '.join(axes) or 'none: every run failed'})")
    axis, _, name = metric.partition(".")
    if ok:
        check_axis(f, axis, axes, "the sweep's")
    if isinstance(percentile, bool) or not isinstance(percentile, (int, float)) or not 0 < percentile <= 100:
        raise ConfigError(f"{f}(): percentile must be a number in (0, 100], got {percentile!r}")
    for what, n in (("allow_unsettled", allow_unsettled), ("allow_failed", allow_failed)):
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ConfigError(f"{f}(): {what} must be a number of runs (an integer >= 0), got {n!r}")
    unit = axis_units(data.scene).get(axis)
    if unit is None and isinstance(below, str) and name != "settling_time_s":
        unit = {"length": "m", "angle": "rad"}.get(_dimension_of(below), None)
    if unit is None and name != "settling_time_s":
        raise ConfigError(f"{f}(): the unit of axis {axis!r} is unknown (scene {data.scene!r}): pass scene= (a name, "
                          "a scene file or a Scene) or give below with its unit (mm or deg)")
    dim = "time" if name == "settling_time_s" else axis_dimension(unit)
    limit = quantity(f, "below", below, dim, positive=False)
    shown = "s" if name == "settling_time_s" else unit
    failed = [r for r in data.records if r.get("failed")]
    unsettled = [r for r in ok if r["axes"][axis]["settling_time_s"] is None]
    values = np.array([math.inf if v is None else float(v) for v in (r["axes"][axis][name] for r in ok)])
    value = _percentile(values, percentile) if len(values) else math.nan
    wrong = []
    if not value < limit:
        wrong.append(f"{metric} p{percentile:g} is {fmt(value, shown)}, not below {fmt(limit, shown)}")
    if len(unsettled) > allow_unsettled:
        wrong.append(f"{len(unsettled)} of {len(ok)} runs never settled on {axis} (allowed {allow_unsettled})")
    if len(failed) > allow_failed:
        wrong.append(f"{len(failed)} of {len(data.records)} runs failed (allowed {allow_failed})")
    if not wrong:
        return
    worst = (failed[0] if not ok or (len(failed) > allow_failed and value < limit) else
             unsettled[0] if unsettled and name == "settling_time_s" else ok[int(np.argmax(values))])
    raise _sweep_failure(data, metric, axis, unit, shown, values, limit, worst, wrong, len(failed), len(unsettled))


def _dimension_of(text: str) -> str | None:
    from pneumanip.params.units import DIMENSIONS

    word = text.strip().lstrip("0123456789.+-eE ").lower()
    return next((d for d, units in DIMENSIONS.items() if word in units), None)


def _percentile(values, q: float) -> float:
    """numpy's linear percentile of ``values``, infinite where the rank falls between infinite values."""
    import numpy as np

    v = np.sort(values)
    if math.isinf(v[min(len(v) - 1, math.ceil((len(v) - 1) * q / 100))]):
        return math.inf
    return float(np.percentile(v, q))


def _sweep_failure(data: SweepRun, metric, axis, unit, shown, values, limit, worst, wrong, nfailed, nunsettled):
    """The :class:`RequirementFailed` of a sweep: its figures and the worst run's, with the command reproducing it."""
    import numpy as np

    from pneumanip.params.units import field_dimension, format_value

    h = data.header or {}
    stats = ", ".join(f"p{q} {fmt(_percentile(values, q), shown)}" for q in (50, 95, 99)) if len(values) else "-"
    over = int(np.sum(~(values < limit)))
    lines = [f"sweep of {h.get('scene', getattr(data.scene, 'name', data.scene))} ({len(data.records)} runs, "
             f"controller {h.get('controller', '?')}, seed {h.get('seed', '?')}): {'; '.join(wrong)}",
             f"  {metric}: {stats}, max {fmt(float(values.max()) if len(values) else None, shown)}; "
             f"{over} of {len(values)} runs at or above {fmt(limit, shown)}",
             f"  runs failed {nfailed}, never settled on {axis} {nunsettled}"]
    params = ", ".join(f"{p}={format_value(v, field_dimension(p))}" for p, v in worst.get("params", {}).items())
    lines.append(f"  worst run: index {worst['index']}, seed {worst['seed']}" + (f", {params}" if params else ""))
    target, band = _task(data.scene, axis)
    if worst.get("failed"):
        lines.append(f"    the simulation failed: {worst.get('error')}")
    else:
        m = worst["axes"][axis]
        st = m["settling_time_s"]
        lines += [f"    target {fmt(target, unit)}, final {fmt(m['final'], unit)}, error "
                  f"{fmt(m['steady_state_error'], unit)} against the band ±{fmt(band, unit)}",
                  f"    settling time {'never' if st is None else f'{st:.3f} s'}, "
                  f"overshoot {fmt(m['overshoot'], unit)}"]
    inv = Invocation(data.scene, h.get("controller"), int(worst["seed"]), h.get("duration_s"),
                     overrides={**(h.get("overrides") or {}), **worst.get("params", {})}, complete=bool(h))
    lines.append(f"  reproduce it: {inv.command()}")
    if data.path is not None:
        lines.append(f"  the sweep's runs: {data.path}")
    return RequirementFailed("\n".join(lines), invocation=inv, axis=axis, sweep_path=data.path)


def _task(scene, axis: str) -> tuple[float | None, float | None]:
    """The sweep's target of ``axis`` (the scene's task: a sweep moves every run the same) and its band."""
    try:
        obj = resolve_scene(scene)
        return float(obj.default_task()[1][axis]), float(obj.axis(axis).band)
    except (ConfigError, KeyError, TypeError):
        return None, None


__all__ = ["RequirementFailed", "SweepRun", "assert_settles", "assert_sweep", "sweep_data"]
