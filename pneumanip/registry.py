"""The scenes and controllers ``pneumanip`` knows, as registered: its own, and any a Python package registers.

A package of the user's registers through entry points in its ``pyproject.toml``::

    [project.entry-points."pneumanip.scenes"]
    lift = "my_rig.scenes:Lift"                 # a Scene subclass (or a factory returning a Scene)

    [project.entry-points."pneumanip.controllers"]
    my-ctrl = "my_rig.control:SPEC"             # a ControllerSpec (or a factory returning one)

This module holds what is registered; the lookups that load pneumanip's own scenes and controllers first
are :func:`pneumanip.scenes.get_scene` and :func:`pneumanip.controllers.get_controller`. Entry points are
read once, after the built-ins, so a built-in name cannot be taken over. A controller fits a scene when its
valve kind and unit match the scene's main axis (and its ``scenes``, if it names any); its parameter
dataclass joins the scene's tree under its name, so ``--set my-ctrl.gain=...`` and ``tune`` reach it.
"""

import sys
from collections.abc import Callable
from importlib import metadata

from pneumanip.errors import ConfigError

SCENES, CONTROLLERS = "pneumanip.scenes", "pneumanip.controllers"  # the entry points' groups
scenes: dict[str, Callable] = {}
controllers: dict = {}
_from_plugins: set[tuple[str, str]] = set()  # (group, name) registered by entry points
_read: set[str] = set()  # the groups whose entry points have been read


def register_scene(factory: Callable) -> Callable:
    """Register a scene class (or a factory of scenes) under its scene's name; returns it (a decorator)."""
    name = factory().name
    if name in scenes and scenes[name] is not factory:
        raise ConfigError(f"scene {name!r} is registered twice")
    scenes[name] = factory
    return factory


def register_controller(spec) -> object:
    """Register a :class:`~pneumanip.controllers.base.ControllerSpec`; returns it."""
    from pneumanip.controllers.base import ControllerSpec

    if not isinstance(spec, ControllerSpec):
        raise ConfigError(f"a registered controller must be a ControllerSpec, got {type(spec).__name__}")
    if spec.name in controllers and controllers[spec.name] is not spec:
        raise ConfigError(f"controller {spec.name!r} is registered twice")
    controllers[spec.name] = spec
    return spec


def has_plugins() -> bool:
    """Whether any installed package declares entry points of either group."""
    return any(metadata.entry_points(group=g) for g in (SCENES, CONTROLLERS))


def load_plugins(group: str) -> None:
    """Register the entry points of ``group`` (:data:`SCENES` or :data:`CONTROLLERS`), once per process."""
    if group in _read:
        return
    _read.add(group)
    for ep in metadata.entry_points(group=group):
        try:
            name = _register(group, ep)
        except (Exception, SystemExit) as exc:  # a broken package is named and left out; the rest work
            why = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ConfigError) else str(exc)
            sys.stderr.write(f"pneumanip: warning: entry point {ep.name!r} ({ep.value}) of group {group!r} is "
                             f"left out: {why}\n")
            continue
        _from_plugins.add((group, name))


def _register(group: str, ep) -> str:
    """Register what entry point ``ep`` of ``group`` names; its scene's or controller's name."""
    obj = ep.load()
    if not callable(obj) and group == SCENES:
        raise ConfigError(f"it names {type(obj).__name__} {obj!r}, not a Scene class or factory")
    if group == SCENES:
        name = obj().name
        if name in scenes:
            raise ConfigError(f"scene {name!r} is already registered")
        scenes[name] = obj
        return name
    from pneumanip.controllers.base import ControllerSpec

    spec = obj if isinstance(obj, ControllerSpec) else obj() if callable(obj) else obj
    if getattr(spec, "name", None) in controllers:
        raise ConfigError(f"controller {spec.name!r} is already registered")
    register_controller(spec)
    return spec.name


def reload_plugins() -> None:
    """Forget what entry points registered and read them again (after installing a package in-process).

    The groups already read are read again at once; the others when their lookups first load the built-ins.
    """
    read = sorted(_read)
    for group, name in _from_plugins:
        (scenes if group == SCENES else controllers).pop(name, None)
    _from_plugins.clear()
    _read.clear()
    for group in read:
        load_plugins(group)


__all__ = ["CONTROLLERS", "SCENES", "has_plugins", "load_plugins", "register_controller", "register_scene",
           "reload_plugins"]
