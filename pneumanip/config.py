"""Dotted-path access to a scene's parameter tree of frozen dataclasses and dicts.

``set_path(cfg, "drives.x.friction.static_n", 30.0)`` returns a new tree with
that leaf replaced; every dataclass on the way is rebuilt through its
``__post_init__``, so the new value is validated like a default. An unknown
path raises :class:`ConfigError` naming the closest valid paths.
"""

import dataclasses
import difflib
import math
from collections.abc import Mapping
from typing import Any

from pneumanip.errors import ConfigError


def _children(obj) -> dict[str, Any]:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return dict(obj)
    return {}


def leaf_paths(obj, prefix: str = "") -> list[str]:
    """Every settable leaf path below ``obj``."""
    out = []
    for k, val in _children(obj).items():
        p = f"{prefix}{k}"
        kids = _children(val)
        out.extend(leaf_paths(val, p + ".") if kids else [p])
    return out


def _unknown(path: str, root) -> ConfigError:
    options = leaf_paths(root)
    close = difflib.get_close_matches(path, options, n=3, cutoff=0.5)
    hint = f"; closest: {', '.join(close)}" if close else ""
    return ConfigError(f"unknown parameter {path!r}{hint}")


def get_path(root, path: str):
    """The value at dotted ``path``."""
    obj = root
    for part in path.split("."):
        kids = _children(obj)
        if part not in kids:
            raise _unknown(path, root)
        obj = kids[part]
    return obj


def _coerce(old, value, path: str):
    if isinstance(old, bool):
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0"):
            return value.lower() in ("true", "1")
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{path} must be true or false, got {value!r}")
    if isinstance(old, int) and not isinstance(old, bool):
        f = float(value)
        if f != int(f):
            raise ConfigError(f"{path} must be an integer, got {value!r}")
        return int(f)
    if isinstance(old, float):
        f = float(value)
        if not math.isfinite(f):
            raise ConfigError(f"{path} must be finite, got {value!r}")
        return f
    if isinstance(old, str):
        return str(value)
    if isinstance(old, tuple) and isinstance(value, (tuple, list)):
        return tuple(value)
    raise ConfigError(f"{path} cannot be set from the command line (it is a {type(old).__name__})")


def set_path(root, path: str, value):
    """A copy of ``root`` with the leaf at ``path`` set to ``value`` (validated)."""
    parts = path.split(".")

    def rebuild(obj, i):
        kids = _children(obj)
        if parts[i] not in kids:
            raise _unknown(path, root)
        old = kids[parts[i]]
        if i == len(parts) - 1:
            if _children(old):
                raise ConfigError(f"{path} is a group, not a value; e.g. {leaf_paths(old, path + '.')[0]}")
            new = _coerce(old, value, path)
        else:
            new = rebuild(old, i + 1)
        if isinstance(obj, Mapping):
            return {**obj, parts[i]: new}
        return dataclasses.replace(obj, **{parts[i]: new})

    return rebuild(root, 0)
