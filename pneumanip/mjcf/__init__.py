"""MJCF models shipped with the package, one folder per machine."""

import copy
import functools
from pathlib import Path

import mujoco

ROOT = Path(__file__).parent


def path(robot: str, file: str = "scene.xml") -> Path:
    """Path of ``mjcf/<robot>/<file>``."""
    return ROOT / robot / file


@functools.lru_cache(maxsize=16)
def _compiled(robot: str, file: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(path(robot, file)))


def load(robot: str, file: str = "scene.xml") -> mujoco.MjModel:
    """``mjcf/<robot>/<file>`` compiled: a fresh copy each call (compiled once per process)."""
    return copy.copy(_compiled(robot, file))
