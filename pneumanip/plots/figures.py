"""The figures of ``pneumanip plot``: a step response and a sweep's histograms (matplotlib, no display)."""

from __future__ import annotations

import math

import numpy as np

from pneumanip.errors import ConfigError
from pneumanip.plots.read import Step

DPI = 100
STEP_SIZE_PX = (1200, 1000)
"""Width and height of a step-response figure, pixels."""
SWEEP_ROW_PX = (1200, 420)
"""Width, and height per axis, of a sweep figure, pixels."""

_BLUE, _GREY, _RED, _GREEN, _ORANGE, _PINK = "#1f77b4", "#7f7f7f", "#d62728", "#2ca02c", "#ff7f0e", "#e377c2"


def require_matplotlib() -> None:
    """Raise ConfigError (one line) when matplotlib is not installed."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ConfigError("plot needs matplotlib, which is not installed: pip install 'pneumanip[plot]'") from None


MICRO = "\u00b5m"


def error_unit(unit: str, largest: float = 0.0) -> tuple[str, float]:
    """The unit an error is drawn in and its factor from SI: um for m (mm from ``largest`` = 1 mm), deg for rad."""
    if unit == "m":
        return ("mm", 1e3) if largest >= 1e-3 else (MICRO, 1e6)
    return {"rad": ("deg", 180.0 / math.pi)}.get(unit, (unit or "SI", 1.0))


def fmt_error(value: float, unit: str) -> str:
    """An error (SI) in the unit it reads best in: ``28.6 um``, ``6.69 mm``, ``0.52 deg``."""
    u, f = error_unit(unit, abs(value))
    return f"{value * f:.3g} {u}"


def position_unit(unit: str) -> tuple[str, float]:
    """The unit a position is drawn in and the factor from SI: mm for m, deg for rad."""
    return {"m": ("mm", 1e3), "rad": ("deg", 180.0 / math.pi)}.get(unit, (unit or "SI", 1.0))


def error_ticks(unit: str, factor: float):
    """Tick labels of an error axis drawn in ``factor`` times SI, each in the unit it reads best in."""

    def label(value, pos=None):
        return "0" if value == 0 else fmt_error(value / factor, unit)

    return label


def _figure(width_px: int, height_px: int):
    from matplotlib.figure import Figure

    return Figure(figsize=(width_px / DPI, height_px / DPI), dpi=DPI, layout="constrained")


def step_figure(step: Step):
    """The step response of ``step`` (a matplotlib Figure of :data:`STEP_SIZE_PX`)."""
    from pneumanip.episode.metrics import move_metrics

    fig = _figure(*STEP_SIZE_PX)
    ax_pos, ax_err, ax_p, ax_v = fig.subplots(4, 1, sharex=True, height_ratios=[3, 3, 2, 2])
    pu, pf = position_unit(step.unit)
    eu, ef = error_unit(step.unit)  # um below the band's scale, read by the formatter beyond
    ax_pos.plot(step.t, step.position * pf, color=_BLUE, lw=1.8, label=f"{step.axis} position")
    head = f"{step.title}: " if step.title.strip(" /") else ""
    ax_pos.set_title(f"{head}{step.axis} step response ({step.source})", fontsize=11)
    if step.target is not None:
        ax_pos.axhline(step.target * pf, color=_GREY, lw=1.2, ls="--", label=f"{step.axis} target")
        e = (step.target - step.position) * ef
        ax_err.plot(step.t, e, color=_RED, lw=1.5, label=f"{step.axis} error = target - position")
        if step.band is not None:
            b = step.band * ef
            ax_err.axhspan(-b, b, color=_GREEN, alpha=0.15, lw=0)
            for y in (-b, b):
                ax_err.axhline(y, color=_GREEN, lw=1.0)
            ax_err.set_yscale("symlog", linthresh=b, linscale=2.0)
            lim = max(4 * b, float(np.max(np.abs(e))) * 1.5)
            ax_err.set_ylim(-lim, lim)
            ax_err.yaxis.set_major_formatter(error_ticks(step.unit, ef))
            m = move_metrics(step.t, step.position, step.target, step.band)
            settle = "never" if m.settling_time_s is None else f"{m.settling_time_s:.2f} s"
            if m.settling_time_s is not None:
                ax_err.axvline(step.t[0] + m.settling_time_s, color=_GREEN, lw=1.0, ls=":")
            band = fmt_error(step.band, step.unit)
            ax_err.plot([], [], color=_GREEN, lw=1.0, label=f"settling band ±{band}")
            ax_err.set_title(f"{step.axis} error: steady state {fmt_error(m.steady_state_error, step.unit)}, "
                             f"settled into ±{band}: {settle}, overshoot {fmt_error(m.overshoot, step.unit)}",
                             fontsize=10, loc="left")
        ax_err.set_ylabel("error")
        ax_err.legend(loc="upper right", fontsize=9)
    else:
        ax_err.text(0.5, 0.5, "the file gives no target: no error to draw", transform=ax_err.transAxes,
                    ha="center", va="center", color=_GREY)
        ax_err.set_yticks([])
    ax_pos.set_ylabel(f"{step.axis} position ({pu})")
    ax_pos.legend(loc="lower right", fontsize=9)
    if step.p_a is not None and step.p_b is not None:
        ax_p.plot(step.t, step.p_a * 1e-5, color=_BLUE, lw=1.3, label=f"{step.drive} chamber A")
        ax_p.plot(step.t, step.p_b * 1e-5, color=_ORANGE, lw=1.3, label=f"{step.drive} chamber B")
        ax_p.set_ylim(0, math.floor(max(np.max(step.p_a), np.max(step.p_b)) * 1e-5) + 1)
        ax_p.legend(loc="lower right", fontsize=9, ncols=2)
    ax_p.set_ylabel("pressure (bar abs)")
    if step.valve is not None:
        ax_v.plot(step.t, step.valve, color=_PINK, lw=0.9)
    ax_v.set_ylabel(step.valve_label.split(" (")[0].replace("valve ", "") +
                    (" (mA)" if "current" in step.valve_label else ""))
    ax_v.set_title(f"{step.drive} {step.valve_label}", fontsize=9, loc="left")
    ax_v.set_xlabel("simulated time (s)")
    for ax in (ax_pos, ax_err, ax_p, ax_v):
        ax.grid(alpha=0.3)
    return fig


def sweep_figure(runs: list[dict], scene, axes: list[str] | None = None, source: str = ""):
    """Histograms of the steady-state error and the settling time per axis (default: the scene's main axis)."""
    from pneumanip.sweep.runner import percentiles

    names = axes or [scene.main_axis]
    known = {a.name: a for a in scene.axes}
    for n in names:
        if n not in known:
            raise ConfigError(f"plot {source}: no axis {n!r} (axes: {', '.join(known)})")
    stats = percentiles(runs)
    ok = [r for r in runs if not r.get("failed")]
    fig = _figure(SWEEP_ROW_PX[0], SWEEP_ROW_PX[1] * len(names) + 60)
    grid = fig.subplots(len(names), 2, squeeze=False)
    fig.suptitle(f"{scene.name}: {len(runs)} runs, {stats['failed']} failed ({source})", fontsize=12)
    for row, name in zip(grid, names, strict=True):
        a = known[name]
        raw = np.array([r["axes"][name]["steady_state_error"] for r in ok], float)
        eu, ef = error_unit(a.unit, float(np.percentile(raw, 50)) if len(raw) else 0.0)
        err = raw * ef
        settle = [r["axes"][name]["settling_time_s"] for r in ok]
        times = np.array([v for v in settle if v is not None], float)
        unsettled = len(settle) - len(times)
        pct = stats["axes"].get(name, {}) if ok else {}
        _histogram(row[0], err, a.band * ef, {k: v * ef for k, v in pct.get("steady_state_error", {}).items()
                                              if v is not None}, eu, "steady-state error")
        row[0].set_title(f"{name} steady-state error ({eu}), band {fmt_error(a.band, a.unit)}: "
                         f"{int(np.sum(raw <= a.band))} of {len(raw)} runs inside", fontsize=10)
        _histogram(row[1], times, None, {k: v for k, v in pct.get("settling_time_s", {}).items() if v is not None},
                   "s", "settling time")
        row[1].set_title(f"{name} settling time into ±{fmt_error(a.band, a.unit)} (s): {unsettled} of "
                         f"{len(settle)} runs never settled", fontsize=10)
    return fig


def _histogram(ax, values, band, pct: dict, unit: str, what: str) -> None:
    if len(values):
        ax.hist(values, bins=min(40, max(5, len(values) // 5)), color="#9ecae1", edgecolor=_BLUE, lw=0.5)
    else:
        ax.text(0.5, 0.5, f"no {what} to draw", transform=ax.transAxes, ha="center", va="center", color=_GREY)
    if band is not None:
        ax.axvline(band, color=_GREEN, lw=2.0, label=f"band {band:.3g} {unit}")
    for key, style in (("p50", "-"), ("p95", "--"), ("p99", ":")):
        if key in pct:
            ax.axvline(pct[key], color=_RED, lw=1.5, ls=style, label=f"{key} {pct[key]:.3g} {unit}", gid=key)
    ax.set_xlabel(f"{what} ({unit})")
    ax.set_ylabel("runs")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=9, loc="upper right")


__all__ = ["STEP_SIZE_PX", "SWEEP_ROW_PX", "error_ticks", "error_unit", "fmt_error", "require_matplotlib",
           "step_figure", "sweep_figure"]
