"""Questions asked of a scene by many runs: tuning (:mod:`~pneumanip.analysis.tuning`), the fastest move
(:mod:`~pneumanip.analysis.fastest`), sensitivity to assumptions (:mod:`~pneumanip.analysis.sensitivity`) and an axis
as a linear state-space model (:mod:`~pneumanip.analysis.statespace`).
"""

_FACE = {
    "tune": "tuning",
    "find_limit": "fastest",
    "linearise": "statespace",
}


def __getattr__(name: str):
    # the names load with their module when first asked for: importing the package loads none of them
    if name in _FACE:
        import importlib

        return getattr(importlib.import_module(f"pneumanip.analysis.{_FACE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ['find_limit', 'linearise', 'tune']
