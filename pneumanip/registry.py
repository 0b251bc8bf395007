"""The scenes and controllers ``pneumanip`` knows: its own, and any a Python package registers.

A package of the user's registers through entry points in its ``pyproject.toml``::

    [project.entry-points."pneumanip.scenes"]
    lift = "my_rig.scenes:Lift"                 # a Scene subclass (or a factory returning a Scene)

    [project.entry-points."pneumanip.controllers"]
    my-ctrl = "my_rig.control:SPEC"             # a ControllerSpec (or a factory returning one)

Entry points are read once, the first time a name is looked up; a built-in name cannot be
taken over. A controller fits a scene when its valve kind and unit match the scene's main
axis (and its ``scenes``, if it names any); its parameter dataclass joins the scene's tree
under its name, so ``--set my-ctrl.gain=...`` and ``tune`` reach it.
"""

import importlib
from collections.abc import Callable
from importlib import metadata

from pneumanip._validate import did_you_mean
from pneumanip.errors import ConfigError

_BUILTIN_SCENES = ("pneumanip.scenes.gantry", "pneumanip.scenes.pick", "pneumanip.scenes.tsiclon")
_BUILTIN_CONTROLLERS = ("pneumanip.controllers.twophase", "pneumanip.controllers.servo",
                        "pneumanip.controllers.trajectory",
                        "pneumanip.controllers.arm", "pneumanip.controllers.replay")

_GROUPS = ("pneumanip.scenes", "pneumanip.controllers")
_scenes: dict[str, Callable] = {}
_controllers: dict = {}
_from_plugins: set[tuple[str, str]] = set()  # ("scene" | "controller", name) registered by entry points
_loaded = False


def register_scene(factory: Callable) -> Callable:
    """Register a scene class (or a factory of scenes) under its scene's name; returns it (a decorator)."""
    name = factory().name
    if name in _scenes and _scenes[name] is not factory:
        raise ConfigError(f"scene {name!r} is registered twice")
    _scenes[name] = factory
    return factory


def register_controller(spec) -> object:
    """Register a :class:`~pneumanip.controllers.base.ControllerSpec`; returns it."""
    from pneumanip.controllers.base import ControllerSpec

    if not isinstance(spec, ControllerSpec):
        raise ConfigError(f"a registered controller must be a ControllerSpec, got {type(spec).__name__}")
    if spec.name in _controllers and _controllers[spec.name] is not spec:
        raise ConfigError(f"controller {spec.name!r} is registered twice")
    _controllers[spec.name] = spec
    return spec


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _BUILTIN_SCENES:
        importlib.import_module(module)
    for module in _BUILTIN_CONTROLLERS:
        m = importlib.import_module(module)
        for spec in getattr(m, "SPECS", None) or (m.SPEC,):
            register_controller(spec)
    _load_plugins()


def _load_plugins() -> None:
    for kind, group in zip(("scene", "controller"), _GROUPS, strict=True):
        for ep in metadata.entry_points(group=group):
            try:
                obj = ep.load()
            except Exception as exc:  # a broken third-party package is named, not a traceback
                raise ConfigError(f"entry point {ep.name!r} ({ep.value}) of group {group!r} failed to load: "
                                  f"{type(exc).__name__}: {exc}") from None
            if kind == "scene":
                name = obj().name
                if name in _scenes:
                    raise ConfigError(f"entry point {ep.name!r} ({ep.value}): scene {name!r} is already registered")
                _scenes[name] = obj
            else:
                from pneumanip.controllers.base import ControllerSpec

                spec = obj if isinstance(obj, ControllerSpec) else obj()
                if getattr(spec, "name", None) in _controllers:
                    raise ConfigError(f"entry point {ep.name!r} ({ep.value}): controller {spec.name!r} is "
                                      "already registered")
                register_controller(spec)
                name = spec.name
            _from_plugins.add((kind, name))


def reload_plugins() -> None:
    """Forget what entry points registered and read them again (after installing a package in-process)."""
    _load()
    for kind, name in _from_plugins:
        (_scenes if kind == "scene" else _controllers).pop(name, None)
    _from_plugins.clear()
    _load_plugins()


def scene_names() -> list[str]:
    """Every registered scene's name, sorted."""
    _load()
    return sorted(_scenes)


def listing(scene) -> dict:
    """What ``pneumanip scenes`` lists of ``scene``: its name, description, axes (name, unit), the controllers
    that fit it (:func:`controllers_for`) and its default controller."""
    return {"name": scene.name, "description": scene.description,
            "axes": [{"name": a.name, "unit": a.unit} for a in scene.axes],
            "controllers": list(scene.controllers), "default_controller": scene.default_controller}


def scene_listing() -> list[dict]:
    """:func:`listing` of every registered scene, by name.

    Before any scene or controller is registered in the process and without entry points of either group, it
    is read from pneumanip's user cache where it was written for this very package (its file named by the
    digest of every source file, :func:`pneumanip._native.sources_digest`), so no scene module (numpy, the
    controllers' kernels) is imported; else, and the first time, the scenes give it.
    """
    if _scenes or _controllers or any(metadata.entry_points(group=g) for g in _GROUPS):
        return [listing(get_scene(n)) for n in scene_names()]
    import json

    from pneumanip import _files, _native

    path = _native.cache_dir() / f"listing-{_native.sources_digest()}.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        pass
    scenes = [listing(get_scene(n)) for n in scene_names()]
    if _files.write_atomic(path, json.dumps(scenes).encode()):  # where it cannot, the next lists them again
        _files.keep_newest(sorted(path.parent.glob("listing-*.json")), 4)  # older sources' listings
    return scenes


def _check_scene_file(name: str) -> None:
    """Refuse a scene file that does not exist, naming the closest ``.toml`` files beside where it would be."""
    from pathlib import Path

    path = Path(name)
    if path.is_file():
        return
    folder = path.parent if path.parent.is_dir() else None
    files = sorted(str(p) if str(path.parent) != "." else p.name for p in folder.glob("*.toml")) if folder else []
    where = f"no folder {str(path.parent)!r}" if folder is None else \
        f"scene files there: {', '.join(files[:8])}" if files else "no .toml files there"
    raise ConfigError(f"scene file {name!r} not found ({where}){did_you_mean(str(name), files)}")


def get_scene(name: str):
    """The scene called ``name``, or read from ``name`` if it is a ``.toml`` scene file; unknown names list
    the scenes and the closest."""
    if name.endswith(".toml"):
        _check_scene_file(name)
        return importlib.import_module("pneumanip.scenes.file").load_scene_file(name)
    _load()
    if name not in _scenes:
        raise ConfigError(f"unknown scene {name!r} (scenes: {', '.join(scene_names())}){did_you_mean(name, _scenes)}")
    return _scenes[name]()


def controller_names() -> list[str]:
    """Every registered controller's name, sorted."""
    _load()
    return sorted(_controllers)


def get_controller(name: str):
    """The :class:`~pneumanip.controllers.base.ControllerSpec` called ``name``."""
    _load()
    if name not in _controllers:
        raise ConfigError(f"unknown controller {name!r} (controllers: {', '.join(controller_names())})"
                          f"{did_you_mean(name, _controllers)}")
    return _controllers[name]


def fits(spec, scene) -> bool:
    """Whether controller ``spec`` can drive ``scene``'s main axis."""
    from pneumanip.actuators.valves import PROPORTIONAL  # with numpy: not needed to list the built-in scenes

    axis = scene.axis(scene.main_axis)
    drive = scene.default_config()["drives"][axis.drive]
    kind = "proportional" if drive.valve.kind == PROPORTIONAL else "on-off"
    return (spec.valve in (None, kind) and spec.unit in (None, axis.unit)
            and (spec.scenes is None or scene.name in spec.scenes))


def controller_specs_for(scene) -> list:
    """The specs of the registered controllers that fit ``scene``."""
    _load()
    return [_controllers[n] for n in controllers_for(scene)]


def controllers_for(scene) -> tuple[str, ...]:
    """The registered controllers that fit ``scene``: the scene's default first, then by name, those that
    drive the whole scene (``replay``) last."""
    _load()
    names = [n for n in sorted(_controllers, key=lambda n: (_controllers[n].whole_scene, n))
             if fits(_controllers[n], scene)]
    if scene.default_controller in names:
        names.remove(scene.default_controller)
        names.insert(0, scene.default_controller)
    return tuple(names)


__all__ = ["controller_names", "controllers_for", "get_controller", "get_scene", "register_controller",
           "register_scene", "reload_plugins", "scene_names"]
