"""Running a scene: the loop (:mod:`~pneumanip.episode.loop`), each move's metrics
(:mod:`~pneumanip.episode.metrics`), the plausibility checks, the trace CSV and the live viewer.
"""

_FACE = {
    "Episode": "loop",
    "RunResult": "loop",
    "run": "loop",
    "MoveMetrics": "metrics",
}


def __getattr__(name: str):
    # the names load with their module when first asked for: importing the package loads none of them
    if name in _FACE:
        import importlib

        return getattr(importlib.import_module(f"pneumanip.episode.{_FACE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ['Episode', 'MoveMetrics', 'RunResult', 'run']
