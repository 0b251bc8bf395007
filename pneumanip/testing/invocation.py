"""What a run was asked, kept so that a failure can print the ``pneumanip run`` command that reproduces it.

Also the helpers the assertions share: a value with units read as SI, figures printed in the axis' unit.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shlex
import weakref
from pathlib import Path

from pneumanip.errors import ArgumentTypeError, ConfigError


@dataclasses.dataclass(frozen=True)
class Invocation:
    """What one run was asked: enough to run it again, from Python or as ``pneumanip run``.

    Attributes:
      scene: as given: a registered scene's name, a ``.toml`` scene file, or a Scene object.
      controller: the controller (None: the scene's default).
      seed: the run's seed.
      duration_s: simulated time, s (None: the scene's).
      starts, targets: positions by axis name, SI (m or rad); axes not named keep the scene's task.
      overrides: dotted path -> value (text with units, or an SI number), as ``--set`` takes them.
      complete: False when the overrides are not known (a ``RunResult`` from ``run()`` does not keep them).
    """

    scene: object
    controller: str | None = None
    seed: int = 0
    duration_s: float | None = None
    starts: dict = dataclasses.field(default_factory=dict)
    targets: dict = dataclasses.field(default_factory=dict)
    overrides: dict = dataclasses.field(default_factory=dict)
    complete: bool = True

    def argv(self) -> tuple[list[str] | None, str]:
        """The ``pneumanip run`` arguments that reproduce the run, and "" ; or None and why there are none."""
        from pneumanip.params.units import axis_dimension, field_dimension

        scene = scene_argument(self.scene)
        if scene is None:
            return None, "a Scene object that is neither registered nor read from a scene file has no command"
        out = [scene]
        if self.controller:
            out += ["--controller", self.controller]
        out += ["--seed", str(int(self.seed))]
        if self.duration_s is not None:
            out += ["--duration", cli_value(self.duration_s, "time")]
        units = axis_units(self.scene)
        for flag, positions in (("--start", self.starts), ("--target", self.targets)):
            for name, value in positions.items():
                out += [flag, f"{name}={cli_value(value, axis_dimension(units.get(name, '')))}"]
        for path, value in self.overrides.items():
            if isinstance(value, str):
                text = value
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                text = cli_value(float(value), field_dimension(path))
            else:
                return None, f"the override {path} = {type(value).__name__} has no command-line text"
            out += ["--set", f"{path}={text}"]
        return out, ""

    def command(self) -> str:
        """``pneumanip run ...`` reproducing the run (quoted for a shell), or a sentence saying why there is none."""
        args, why = self.argv()
        if args is None:
            return f"(no command reproduces it: {why})"
        note = "" if self.complete else "  (and the overrides it ran with: they are not known here)"
        return shlex.join(["pneumanip", "run", *args]) + note


def scene_argument(scene) -> str | None:
    """The scene as the command line names it: its registered name or its scene file; None for another Scene."""
    if isinstance(scene, os.PathLike):
        scene = os.fspath(scene)
    if isinstance(scene, str):
        if not scene.endswith(".toml"):
            return scene
        path = Path(scene).resolve()
        rel = os.path.relpath(path)
        return rel if not rel.startswith("..") else str(path)
    path = getattr(scene, "path", None)
    if isinstance(path, Path) and path.suffix == ".toml":
        return scene_argument(str(path))
    from pneumanip.scenes import get_scene, scene_names

    name = getattr(scene, "name", None)
    if name in scene_names() and type(get_scene(name)) is type(scene):
        return name
    return None


def cli_value(value: float, dimension: str) -> str:
    """``value`` (SI) as the command line reads it back exactly: ``"125mm"``, ``"1.5s"``, else the bare SI number."""
    from pneumanip.params.units import format_value, parse_value

    text = format_value(float(value), dimension)
    try:
        if parse_value(text) == float(value):
            return text
    except ConfigError:
        pass
    return repr(float(value))


def axis_units(scene) -> dict:
    """Each axis' unit of ``scene`` (a name, a scene file or a Scene); {} when it cannot be read."""
    try:
        obj = resolve_scene(scene)
    except ConfigError:
        return {}
    return {a.name: a.unit for a in obj.axes}


def resolve_scene(scene):
    """The Scene of ``scene``: a registered name or a ``.toml`` scene file (str or path), or a Scene itself."""
    from pneumanip.scenes import get_scene

    if isinstance(scene, (str, os.PathLike)):
        return get_scene(os.fspath(scene))
    if not (hasattr(scene, "axes") and hasattr(scene, "name")):
        raise ArgumentTypeError(f"scene must be a scene's name, a .toml scene file or a Scene, got "
                                f"{type(scene).__name__}")
    return scene


_INVOCATIONS: dict[int, Invocation] = {}


def remember(result, invocation: Invocation) -> None:
    """Keep what ``result`` was asked (its failure messages print the whole command) for as long as it lives."""
    _INVOCATIONS[id(result)] = invocation
    weakref.finalize(result, _INVOCATIONS.pop, id(result), None)


def invocation_of(result, sim: int = 0) -> Invocation:
    """What ``result`` was asked: as remembered by :func:`remember`, else what the result itself says."""
    known = _INVOCATIONS.get(id(result))
    if known is not None:
        return known
    axes = [a.name for a in result.axes]
    starts = {} if result.position is None else {n: float(result.position[0, sim, k]) for k, n in enumerate(axes)}
    targets = {n: float(result.target[sim, k]) for k, n in enumerate(axes)}
    try:  # the positions that are the scene's own task need no flag
        s0, r0 = resolve_scene(result.scene).default_task()
        starts = {n: v for n, v in starts.items() if not math.isclose(v, s0.get(n, math.nan), abs_tol=1e-9)}
        targets = {n: v for n, v in targets.items() if v != r0.get(n)}
    except ConfigError:
        pass
    every = result.duration_s / max(1, len(result.t) - 1) if result.t is not None else 1e-3
    duration = round(round(result.duration_s / every) * every, 9)  # whole control periods, without the sum's error
    return Invocation(result.scene, result.controller, int(result.seed) + sim, duration, starts, targets,
                      complete=False)


def fmt(value: float | None, unit: str) -> str:
    """A position or an error (SI) in the axis' unit as the command line prints it: ``225.000 mm``, ``30.000 deg``."""
    if value is None:
        return "-"
    if not math.isfinite(value):
        return "never" if unit == "s" else f"{value}"
    if unit == "m":
        return f"{value * 1e3:.3f} mm"
    if unit == "rad":
        return f"{math.degrees(value):.3f} deg"
    return f"{value:.3f} {unit}".rstrip()


def quantity(f: str, name: str, value, dimension: str, *, positive: bool = True, signed: bool = False) -> float:
    """``value`` (text with units, or an SI number) as SI, checked to be ``dimension`` and positive (or >= 0, or,
    ``signed``, any finite value)."""
    from pneumanip.params.units import parse_value

    if isinstance(value, str):
        si = parse_value(value, what=f"{f}(): {name}", dimension=dimension)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        si = float(value)
    else:
        raise ArgumentTypeError(f"{f}(): {name} must be a value with a unit (e.g. '0.3mm', '0.5s') or an SI number, "
                                f"got {type(value).__name__}")
    if not math.isfinite(si) or (not signed and (si < 0 or (positive and si == 0))):
        raise ConfigError(f"{f}(): {name} must be {'positive' if positive else 'at least 0'}, got {value!r}")
    return si


def check_axis(f: str, name, axes: list[str], what: str) -> str:
    """``name`` if it is one of ``axes``, else ConfigError naming them."""
    if not isinstance(name, str) or name not in axes:
        raise ConfigError(f"{f}(): axis {name!r} is not one of {what} (axes: {', '.join(axes)})")
    return name


__all__ = ["Invocation", "axis_units", "check_axis", "cli_value", "fmt", "invocation_of", "quantity", "remember",
           "resolve_scene", "scene_argument"]
