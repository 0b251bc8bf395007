"""A sweep's statistics: per axis and metric the p50, p95, p99 and max over its runs.

:class:`Summary` keeps, by run index, only what the percentiles need (a few floats per run), so a
sweep's summary comes from memory however many runs; :func:`percentiles` does the same from a list
of run records.
"""

import numpy as np

from pneumanip.errors import ArgumentTypeError

METRICS = ("steady_state_error", "settling_time_s", "overshoot")


class Summary:
    """The metrics of a sweep's runs, kept as arrays by run index: what :func:`percentiles` needs, no more.

    A run added twice (a lost run run again by ``--resume``) counts once, with its last record.
    Memory: about ``8 n (3 axes + 1) + 2 n`` bytes, however long the runs.
    """

    def __init__(self, n: int):
        self.n = int(n)
        self._axes: list[str] | None = None
        self._m = None  # (n, naxis, metric), allocated with the first run that did not fail
        self._present = np.zeros(self.n, dtype=bool)
        self._failed = np.zeros(self.n, dtype=bool)
        self._air = np.full(self.n, np.nan)
        self._warned = np.zeros(self.n, dtype=np.uint64)  # bit b: the run has warning kind self._kinds[b]
        self._kinds: list[str] = []

    def add(self, records) -> None:
        for r in records:
            i = r["index"]
            if not 0 <= i < self.n:
                continue
            self._present[i] = True
            self._failed[i] = bool(r.get("failed"))
            self._warned[i] = self._bits(r.get("warnings") or ())
            if self._failed[i]:
                continue
            if self._m is None:
                self._axes = list(r["axes"])
                self._m = np.full((self.n, len(self._axes), len(METRICS)), np.nan)
            for k, name in enumerate(self._axes):
                m = r["axes"][name]
                self._m[i, k] = [np.nan if m[x] is None else m[x] for x in METRICS]
            self._air[i] = r["air_consumption_nl"]

    def _bits(self, warnings) -> int:
        bits = 0
        for w in warnings:
            kind = str(w).split(":", 1)[0]  # "axis x never settled", "drive x", "air drawn is implausible"
            if kind not in self._kinds:
                if len(self._kinds) == 63:
                    kind = "other warnings"
                    if kind not in self._kinds:
                        self._kinds.append(kind)
                else:
                    self._kinds.append(kind)
            bits |= 1 << self._kinds.index(kind)
        return bits

    def warnings(self) -> list[str]:
        """One line per kind of warning: how many of the runs had it."""
        out = []
        for b, kind in enumerate(self._kinds):
            k = int(((self._warned[self._present] >> np.uint64(b)) & np.uint64(1)).sum())
            if k:
                out.append(f"{kind} in {k} of {self.count} runs")
        return out

    @property
    def count(self) -> int:
        """Runs held (each index once)."""
        return int(self._present.sum())

    def stats(self) -> dict:
        """As :func:`percentiles`."""
        ok = self._present & ~self._failed
        axes, unsettled = {}, 0
        if ok.any():
            for k, name in enumerate(self._axes):
                axes[name] = {}
                for j, metric in enumerate(METRICS):
                    vals = self._m[ok, k, j]
                    if metric == "settling_time_s":
                        unsettled += int(np.isnan(vals).sum())
                        vals = vals[~np.isnan(vals)]
                    axes[name][metric] = _pct(vals)
        return {"axes": axes, "unsettled": unsettled, "failed": int((self._present & self._failed).sum()),
                "air_consumption_nl": _pct(self._air[ok]), "warnings": self.warnings()}



def percentiles(results: list[dict]) -> dict:
    """Per axis and metric: p50, p95, p99 and max over the runs that did not fail.

    Settling percentiles are over the runs that settled; ``unsettled`` counts the others.
    """
    from pneumanip.params import checks as v

    v.arg_type("percentiles", "results", results, (list, tuple), "a list of run records (from sweep())")
    if results and not all(isinstance(r, dict) for r in results):
        raise ArgumentTypeError("percentiles(): results must be run records (dicts, from sweep())")
    ok = [r for r in results if not r.get("failed")]
    axes = {}
    unsettled = 0
    if ok:
        for name in ok[0]["axes"]:
            axes[name] = {}
            for metric in METRICS:
                vals = [r["axes"][name][metric] for r in ok]
                if metric == "settling_time_s":
                    unsettled += sum(v is None for v in vals)
                    vals = [v for v in vals if v is not None]
                axes[name][metric] = _pct(vals)
    air = _pct([r["air_consumption_nl"] for r in ok])
    return {"axes": axes, "unsettled": unsettled, "failed": len(results) - len(ok), "air_consumption_nl": air}


def _pct(vals) -> dict:
    if len(vals) == 0:
        return {"p50": None, "p95": None, "p99": None, "max": None}
    v = np.asarray(vals, dtype=float)
    return {"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)),
            "p99": float(np.percentile(v, 99)), "max": float(v.max())}


__all__ = ["METRICS", "Summary", "percentiles"]
