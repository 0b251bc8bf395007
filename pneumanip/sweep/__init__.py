"""Many runs of a scene: the plan drawn up front (:mod:`~pneumanip.sweep.plan`), the runner
(:mod:`~pneumanip.sweep.runner`), the results file (:mod:`~pneumanip.sweep.results`), its table and Parquet file
(:mod:`~pneumanip.sweep.table`), percentiles
(:mod:`~pneumanip.sweep.summary`) and Ray (:mod:`~pneumanip.sweep.cluster`).
"""

from pneumanip._face import lazy

_FACE = {
    "Distribution": "plan",
    "Plan": "plan",
    "sweep": "runner",
    "Summary": "summary",
    "percentiles": "summary",
    "load": "table",
}

__getattr__ = lazy(__name__, _FACE)


__all__ = ["Distribution", "Plan", "Summary", "load", "percentiles", "sweep"]
