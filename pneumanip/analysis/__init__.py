"""Questions asked of a scene by many runs: tuning (:mod:`~pneumanip.analysis.tuning`), the fastest move
(:mod:`~pneumanip.analysis.fastest`), sensitivity to assumptions (:mod:`~pneumanip.analysis.sensitivity`) and an axis
as a linear state-space model (:mod:`~pneumanip.analysis.statespace`).
"""

from pneumanip._face import lazy

_FACE = {
    "tune": "tuning",
    "find_limit": "fastest",
    "linearise": "statespace",
}

__getattr__ = lazy(__name__, _FACE)


__all__ = ["find_limit", "linearise", "tune"]
