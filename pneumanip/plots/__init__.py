"""Figures of runs and sweeps (``pneumanip plot``), drawn with matplotlib without a display (Agg).

A run, from its recording (``.rrd``) or its trace (``.csv``, :mod:`pneumanip.episode.trace`): the step
response of one axis, four panels on one time axis: position and target; the error
``target - position`` at its own scale (um or deg, linear inside a few settling bands and
logarithmic beyond, so a 170 mm overshoot and a 20 um steady state read on one axis) with the band
and the settling instant; the chamber pressures (bar abs); the valve current (mA), or the valve
command of an on/off valve.

A sweep, from its results (``.jsonl``, one run a line as ``pneumanip sweep --out`` writes them, or a
``.parquet``: the flat table ``pneumanip sweep --out runs.parquet`` writes, or the same records
nested): per axis, histograms of the steady-state error and of the settling time with the band and
the p50, p95 and p99 marked; the percentiles are :func:`pneumanip.sweep.runner.percentiles`, the numbers
``pneumanip sweep`` prints.

The data stay SI until drawn; the figure's size in pixels is fixed (:data:`STEP_SIZE_PX`,
:data:`SWEEP_ROW_PX`). Needs matplotlib (the ``plot`` extra); :func:`require_matplotlib` says so in
one line.
"""

from __future__ import annotations

from pathlib import Path

from pneumanip.errors import ConfigError
from pneumanip.plots.figures import (
    DPI,
    STEP_SIZE_PX,
    SWEEP_ROW_PX,
    error_ticks,
    error_unit,
    fmt_error,
    require_matplotlib,
    step_figure,
    sweep_figure,
)
from pneumanip.plots.read import Step, read_step_csv, read_step_rrd, read_sweep, sweep_scene

OUTPUTS = (".png", ".svg", ".pdf")


def plot(path, out=None, *, axis: str | None = None, scene: str | None = None) -> Path:
    """Draw ``path`` (a ``.rrd`` recording, a ``.csv`` trace, or a sweep's ``.jsonl``/``.parquet``) to ``out``.

    ``out`` defaults to ``path`` with the suffix ``.png``. Returns the file written.

    Raises:
      ConfigError: the input is missing or not one of those, an axis or scene is unknown, or
        matplotlib is not installed.
    """
    path = Path(path)
    out = path.with_suffix(".png") if out is None else Path(out)
    if out.suffix.lower() not in OUTPUTS:
        raise ConfigError(f"plot -o {out}: the file must end in {', '.join(OUTPUTS)}")
    if not path.is_file():
        raise ConfigError(f"plot {path}: no such file")
    kind = path.suffix.lower()
    if kind not in (".rrd", ".csv", ".jsonl", ".json", ".parquet"):
        raise ConfigError(f"plot {path}: expected a .rrd recording, a .csv trace, or a sweep's .jsonl or .parquet")
    require_matplotlib()
    if kind == ".rrd":
        fig = step_figure(read_step_rrd(path, axis))
    elif kind == ".csv":
        fig = step_figure(read_step_csv(path, axis))
    else:
        runs = read_sweep(path)
        fig = sweep_figure(runs, sweep_scene(runs, scene), [axis] if axis else None, source=path.name)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(out, dpi=DPI)
    return out


__all__ = ["STEP_SIZE_PX", "SWEEP_ROW_PX", "Step", "error_ticks", "error_unit", "fmt_error", "plot",
           "read_step_csv", "read_step_rrd", "read_sweep", "require_matplotlib", "step_figure", "sweep_figure",
           "sweep_scene"]
