"""MJCF models shipped with the package, one folder per machine."""

from pathlib import Path

import mujoco

ROOT = Path(__file__).parent


def path(robot: str, file: str = "scene.xml") -> Path:
    """Path of ``mjcf/<robot>/<file>``."""
    return ROOT / robot / file


def load(robot: str, file: str = "scene.xml") -> mujoco.MjModel:
    """Compile ``mjcf/<robot>/<file>``."""
    return mujoco.MjModel.from_xml_path(str(path(robot, file)))
