"""MJCF models shipped with the package, one folder per machine."""

from __future__ import annotations

import copy
import functools
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # mujoco loads when a model is built, not when scenes are listed or configured
    import mujoco

ROOT = Path(__file__).parent


def path(robot: str, file: str = "scene.xml") -> Path:
    """Path of ``mjcf/<robot>/<file>``."""
    return ROOT / robot / file


@functools.lru_cache(maxsize=16)
def _compiled(robot: str, file: str, without: tuple[str, ...]) -> mujoco.MjModel:
    import mujoco

    from pneumanip.errors import ConfigError

    f = path(robot, file)
    if not f.is_file():
        robots = sorted(p.name for p in ROOT.iterdir() if p.is_dir() and not p.name.startswith("_"))
        raise ConfigError(f"no MJCF file {file!r} for robot {robot!r} (robots: {', '.join(robots)})")
    try:
        if not without:
            return mujoco.MjModel.from_xml_path(str(f))
        spec = mujoco.MjSpec.from_file(str(f))
        leave_out(spec, without, str(f))
        return spec.compile()
    except ValueError as exc:  # MuJoCo's compiler error, one line
        raise ConfigError(f"{f}: MuJoCo cannot compile it: {str(exc).splitlines()[0]}") from None


def leave_out(spec, names, where: str) -> None:
    """Delete bodies (with everything they carry) or world geoms ``names`` from ``spec`` (an ``MjSpec``).

    Every name is checked before MuJoCo deletes anything: the world body, and a name that is neither a body
    nor a geom of the model, are refused (ConfigError)."""
    from pneumanip.errors import ConfigError
    from pneumanip.params.checks import did_you_mean

    elements = []
    for name in names:
        if name == "world" or name == spec.worldbody.name:
            raise ConfigError(f"{where}: without cannot leave out the world body {name!r} (allowed: the names of "
                              "bodies below it or of world geoms)")
        element = spec.body(name) or spec.geom(name)
        if element is None:
            known = [b.name for b in spec.bodies if b.name] + [g.name for g in spec.geoms if g.name]
            raise ConfigError(f"{where}: no body or geom {name!r} to leave out{did_you_mean(name, known)}")
        if list(names).count(name) > 1:
            raise ConfigError(f"{where}: without names {name!r} more than once (allowed: each name once)")
        elements.append(element)
    for element in elements:
        spec.delete(element)


def load(robot: str, file: str = "scene.xml", *, without: tuple[str, ...] = ()) -> mujoco.MjModel:
    """``mjcf/<robot>/<file>`` compiled: a fresh copy each call (compiled once per process).

    ``without``: names of bodies (with everything they carry) or world geoms left out of the
    model (through ``MjSpec``), for a scene that does not use them.
    """
    return copy.copy(_compiled(robot, file, tuple(without)))
