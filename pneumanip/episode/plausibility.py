"""What a run could not do as asked, and physical quantities outside their plausible range.

:func:`run_warnings` gives, per simulation, sentences starting with what they are about (``axis x
did not move: ...``, ``axis x never settled: ...``, ``air drawn is implausible: ...``, ``drive x: a
chamber pressure is implausible: ...``); :func:`pneumanip.episode.loop.run` reports them in
``RunResult.warnings``.
"""

import numpy as np

PRESSURE_LIMITS = (1e3, 3.0)
"""A chamber pressure is implausible below 1 kPa absolute or above 3 x its supply's absolute pressure."""
AIR_MARGIN = 10.0
"""Air drawn is implausible beyond this many times what every valve at its nominal flow passes in the run."""


class PressureExtremes:
    """The lowest and highest chamber pressure of each simulation and drive, sampled now and then."""

    def __init__(self, layer):
        self.lo = np.full((layer.nsim, len(layer.names)), np.inf)
        self.hi = np.full((layer.nsim, len(layer.names)), -np.inf)
        self.supply = layer.param("supply_pa")

    @staticmethod
    def columns(layer) -> tuple[np.ndarray, np.ndarray]:
        """The ``(nsim, ndrive)`` chamber pressures A and B, live views of the layer's state, in the order sampled."""
        return layer.state("p_a_pa"), layer.state("p_b_pa")

    def sample(self, layer) -> None:
        """Fold the pressures as they are into the extremes (compiled periods do the same in C:
        :meth:`pneumanip.sim.periods.Periods.sample_extremes`)."""
        for p in self.columns(layer):
            np.minimum(self.lo, p, out=self.lo)
            np.maximum(self.hi, p, out=self.hi)


def _fmt(value: float, unit: str) -> str:
    return f"{value * 1e3:.3f} mm" if unit == "m" else f"{np.degrees(value):.3f} deg"


STILL_COUNTS = 5
"""An axis that moved less than this many encoder counts from its start did not move."""


def run_warnings(axes, duration, moved, start, target, metrics, air, extremes, config, drives,
                 resolutions=None) -> list[list[str]]:
    """Per simulation: the axes that did not move or never settled, and implausible physical quantities.

    ``resolutions``: each axis' encoder count (default 20 um); an axis asked to move that moved less than
    :data:`STILL_COUNTS` counts did not move."""
    resolutions = [20e-6] * len(axes) if resolutions is None else resolutions
    nsim = target.shape[0]
    out: list[list[str]] = [[] for _ in range(nsim)]
    flow = sum(d.valve.nominal_flow_lpm for d in config["drives"].values())  # normal l/min, all valves
    air_max = AIR_MARGIN * flow * max(duration, 1e-3) / 60.0
    band, counts = np.array([a.band for a in axes]), STILL_COUNTS * np.asarray(resolutions, float)
    # the simulations with anything to say, found for all at once (the sentences below, simulation by simulation)
    flagged = ((np.abs(target - start) > band) & (moved < counts)).any(1)
    flagged |= np.array([[m.settling_time_s is None for m in metrics[a.name]] for a in axes]).reshape(len(axes),
                                                                                                       nsim).any(0)
    flagged |= ~np.isfinite(air) | (air > air_max)
    flagged |= ((extremes.lo < PRESSURE_LIMITS[0]) | (extremes.hi > PRESSURE_LIMITS[1] * extremes.supply)).any(1)
    for i in np.flatnonzero(flagged):
        for k, a in enumerate(axes):
            asked = abs(target[i, k] - start[i, k])
            m = metrics[a.name][i]
            if asked > a.band and moved[i, k] < STILL_COUNTS * resolutions[k]:
                out[i].append(f"axis {a.name} did not move: asked to go from {_fmt(start[i, k], a.unit)} to "
                              f"{_fmt(target[i, k], a.unit)}, it stayed within {_fmt(moved[i, k], a.unit)} of its "
                              "start (is the supply too low, the friction or the load too high?)")
            elif m.settling_time_s is None:
                out[i].append(f"axis {a.name} never settled: it ended {_fmt(m.steady_state_error, a.unit)} from its "
                              f"target, outside its {_fmt(a.band, a.unit)} band, after {duration:.3g} s")
        if not np.isfinite(air[i]) or air[i] > air_max:
            out[i].append(f"air drawn is implausible: {air[i]:.4g} normal litres in {duration:.3g} s, more than "
                          f"{AIR_MARGIN:g} times what the valves pass at their nominal flow ({air_max:.4g}); a "
                          "parameter is outside its physical range")
        for j, d in enumerate(drives):
            lo, hi, sup = extremes.lo[i, j], extremes.hi[i, j], extremes.supply[i, j]
            if lo < PRESSURE_LIMITS[0] or hi > PRESSURE_LIMITS[1] * sup:
                out[i].append(f"drive {d}: a chamber pressure is implausible: it went from {lo / 1e5:.4g} to "
                              f"{hi / 1e5:.4g} bar absolute with a supply of {sup / 1e5:.4g} bar; a parameter is "
                              "outside its physical range")
    return out
