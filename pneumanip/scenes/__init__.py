"""Scene definitions: model + drives + controllers + task.

The built-in scenes (``gantry``, ``gantry-pick``, ``tsiclon``), a scene file (``.toml``) and any scene a
package registers (:mod:`pneumanip.registry`) are found by :func:`get_scene`; the loop that runs a scene is
:mod:`pneumanip.episode`.
"""

import threading

from pneumanip import registry
from pneumanip.errors import ConfigError
from pneumanip.params.checks import did_you_mean

_loaded = False
_loading = threading.RLock()  # threads that look names up at once wait for one to register them


def load_builtin_scenes() -> None:
    """Register pneumanip's own scenes (once per process), then the entry points' (once, or again after
    :func:`pneumanip.registry.reload_plugins`)."""
    global _loaded
    with _loading:
        if not _loaded:
            from pneumanip.scenes import gantry, pick, tsiclon  # noqa: F401  (each registers itself)
            _loaded = True
        registry.load_plugins(registry.SCENES)


def scene_names() -> list[str]:
    """Every registered scene's name, sorted."""
    load_builtin_scenes()
    return sorted(registry.scenes)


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
    digest of every source file, :func:`pneumanip._native.objects.sources_digest`), so no scene module (numpy, the
    controllers' kernels) is imported; else, and the first time, the scenes give it.
    """
    if registry.scenes or registry.controllers or registry.has_plugins():
        return [listing(get_scene(n)) for n in scene_names()]
    import json

    from pneumanip import _files
    from pneumanip._native import objects as _native

    path = _native.cache_dir() / f"listing-{_native.sources_digest()}.json"
    try:
        kept = json.loads(path.read_text())
        if _is_listing(kept):
            return kept
    except (OSError, ValueError):
        pass  # none yet, or not one this package wrote: listed again from the scenes
    scenes = [listing(get_scene(n)) for n in scene_names()]
    if _files.write_atomic(path, json.dumps(scenes).encode()):  # where it cannot, the next lists them again
        _files.keep_newest(sorted(path.parent.glob("listing-*.json")), 4)  # older sources' listings
    return scenes


def _is_listing(kept) -> bool:
    """Whether ``kept`` has the shape :func:`listing` gives every scene: a non-empty list of such objects."""
    keys = {"name": str, "description": str, "axes": list, "controllers": list, "default_controller": str}
    return (isinstance(kept, list) and bool(kept) and all(isinstance(s, dict) and all(isinstance(s.get(k), t)
            for k, t in keys.items()) for s in kept) and all(isinstance(a, dict) and {"name", "unit"} <= set(a)
                                                             for s in kept for a in s["axes"]))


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
        from pneumanip.scenes.file import load_scene_file

        return load_scene_file(name)
    load_builtin_scenes()
    if name not in registry.scenes:
        raise ConfigError(f"unknown scene {name!r} (scenes: {', '.join(scene_names())})"
                          f"{did_you_mean(name, registry.scenes)}")
    return registry.scenes[name]()



def __getattr__(name: str):
    # Axis and Scene load with numpy and MuJoCo when asked for: listing the scenes from the cache needs neither
    if name in ("Axis", "Scene"):
        from pneumanip.scenes import base

        return getattr(base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Axis", "Scene", "get_scene", "listing", "load_builtin_scenes", "scene_listing", "scene_names"]
