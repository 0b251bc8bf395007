"""Scene definitions: model + drives + controllers + task. Importing this registers them."""

from pneumanip.scenes import gantry, pick  # noqa: E402,F401  (register "gantry", "gantry-pick")
from pneumanip.scenes.base import Axis, RunResult, Scene, get_scene, register, run, scene_names

try:  # the arm's scene registers itself when present
    from pneumanip.scenes import tsiclon  # noqa: F401
except ImportError:  # pragma: no cover
    pass

__all__ = ["Axis", "RunResult", "Scene", "get_scene", "register", "run", "scene_names"]
