"""Running a scene: the loop (:mod:`~pneumanip.episode.loop`), each move's metrics
(:mod:`~pneumanip.episode.metrics`), the plausibility checks, the trace CSV and the live viewer.
"""

from pneumanip._face import lazy

_FACE = {
    "Episode": "loop",
    "RunResult": "result",
    "run": "loop",
    "MoveMetrics": "metrics",
}

__getattr__ = lazy(__name__, _FACE)


__all__ = ["Episode", "MoveMetrics", "RunResult", "run"]
