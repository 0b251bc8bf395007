"""Many runs of a scene: the plan drawn up front (:mod:`~pneumanip.sweep.plan`), the runner
(:mod:`~pneumanip.sweep.runner`), the results file (:mod:`~pneumanip.sweep.results`), its table and Parquet file
(:mod:`~pneumanip.sweep.table`), percentiles
(:mod:`~pneumanip.sweep.summary`) and Ray (:mod:`~pneumanip.sweep.cluster`).
"""

_FACE = {
    "Distribution": "plan",
    "Plan": "plan",
    "sweep": "runner",
    "Summary": "summary",
    "percentiles": "summary",
    "load": "table",
}


def __getattr__(name: str):
    # the names load with their module when first asked for: importing the package loads none of them
    if name in _FACE:
        import importlib

        return getattr(importlib.import_module(f"pneumanip.sweep.{_FACE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ['Distribution', 'Plan', 'Summary', 'load', 'percentiles', 'sweep']
