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

from pneumanip.errors import ConfigError, quote, short_repr


def _children(obj) -> dict[str, Any]:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return dict(obj)
    return {}


def leaf_items(obj, prefix: str = ""):
    """``(path, value, owner)`` of every settable leaf below ``obj``, in the tree's order; ``owner`` is
    the dataclass or dict that holds the leaf (its class docstring documents the field)."""
    for k, val in _children(obj).items():
        p = f"{prefix}{k}"
        if _children(val):
            yield from leaf_items(val, p + ".")
        else:
            yield p, val, obj


def leaf_paths(obj, prefix: str = "") -> list[str]:
    """Every settable leaf path below ``obj``."""
    return [p for p, _, _ in leaf_items(obj, prefix)]


def field_docs(cls) -> dict[str, str]:
    """Field name -> its text under ``Attributes:`` in ``cls``'s (Google-style) docstring, joined to one line.

    An entry may document several fields at once (``lo, hi: ...``).
    """
    import inspect
    import re

    doc = inspect.getdoc(cls) or ""
    out: dict[str, str] = {}
    current: list[str] = []
    for line in doc.partition("Attributes:")[2].splitlines():
        m = re.match(r"\s{2}(\w+(?:, \w+)*): (.*)", line)
        if m:
            current = [n.strip() for n in m.group(1).split(",")]
            for name in current:
                out[name] = m.group(2)
        elif current and line.startswith("    ") and line.strip():
            for name in current:
                out[name] += " " + line.strip()
        elif line.strip() and not line.startswith(" "):  # the next section
            break
    return out


def _unknown(path: str, root) -> ConfigError:
    options = leaf_paths(root)
    close = difflib.get_close_matches(path, options, n=3, cutoff=0.5)
    hint = f"; closest: {', '.join(close)}" if close else ""
    return ConfigError(f"unknown parameter {quote(path, 60)}{hint}")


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
    """``value`` as the type of ``old`` (text with units for numbers), or ConfigError naming ``path``."""
    if isinstance(old, bool):
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0"):
            return value.lower() in ("true", "1")
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{path} must be true or false, got {short_repr(value)}")
    if isinstance(old, (int, float)):
        if isinstance(value, str):
            from pneumanip.params.units import field_dimension, parse_value

            f = parse_value(value, what=path, dimension=field_dimension(path))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                f = float(value)
            except OverflowError:  # an integer of hundreds of digits
                raise ConfigError(f"{path} must be finite, got an integer of {len(str(value))} digits") from None
        else:
            raise ConfigError(f"{path} must be a number, got {short_repr(value)}")
        if not math.isfinite(f):
            raise ConfigError(f"{path} must be finite, got {short_repr(value)}")
        if isinstance(old, int):
            if f != int(f):
                raise ConfigError(f"{path} must be an integer, got {value!r}")
            return int(f)
        return f
    if isinstance(old, str):
        if not isinstance(value, str):
            raise ConfigError(f"{path} must be text, got {short_repr(value)}")
        return value
    if isinstance(value, str) and (old is None or isinstance(old, tuple)) and value.strip()[:1] == "[" \
            and value.strip()[-1:] == "]":  # a list from the command line: [0.5bar, 0.2bar]
        inner = value.strip()[1:-1]
        value = [item.strip() for item in inner.split(",")] if inner.strip() else []
    if isinstance(old, tuple) and isinstance(value, (tuple, list)):
        if len(value) != len(old):
            raise ConfigError(f"{path} takes {len(old)} values, got {len(value)}: {short_repr(value)}")
        return tuple(_coerce(o, v, f"{path}[{i}]") for i, (o, v) in enumerate(zip(old, value, strict=True)))
    if old is None and isinstance(value, (tuple, list)):  # an optional tuple of numbers, e.g. initial_gauge_pa
        return tuple(_coerce(0.0, v, f"{path}[{i}]") for i, v in enumerate(value))
    if isinstance(value, str) and value.strip()[:1] == "[":
        raise ConfigError(f"{path}: a list is written [A, B], each with its unit; got {short_repr(value)}")
    raise ConfigError(f"{path} cannot be set from the command line (it is a {type(old).__name__})")


def _optional_number(obj, name: str) -> bool:
    """Whether field ``name`` of dataclass ``obj`` is declared ``float | None``."""
    if not dataclasses.is_dataclass(obj):
        return False
    kind = {f.name: f.type for f in dataclasses.fields(obj)}.get(name)
    return kind in ("float | None", float | None)


def set_path(root, path: str, value):
    """A copy of ``root`` with the leaf at ``path`` set to ``value`` (validated)."""
    return set_paths(root, {path: value})


def set_paths(root, changes: dict):
    """A copy of ``root`` with every ``path: value`` of ``changes`` applied at once.

    Changes to one dataclass are applied together, so that coupled fields (a
    Coulomb force and the breakaway force it must not exceed) can move in one
    go; the result is validated by each rebuilt dataclass's ``__post_init__``.
    """

    def apply(obj, items, prefix):
        kids = _children(obj)
        direct, nested = {}, {}
        for parts, value, path in items:
            if parts[0] not in kids:
                raise _unknown(path, root)
            if len(parts) == 1:
                old = kids[parts[0]]
                if _children(old):
                    raise ConfigError(f"{path} is a group, not a value; e.g. {leaf_paths(old, path + '.')[0]}")
                if old is None and _optional_number(obj, parts[0]) and not isinstance(value, (tuple, list)):
                    old = 0.0  # a number that defaults to None (e.g. a gain designed from the plant): set as one
                direct[parts[0]] = _coerce(old, value, path)
            else:
                nested.setdefault(parts[0], []).append((parts[1:], value, path))
        new = {k: apply(kids[k], sub, f"{prefix}{k}.") for k, sub in nested.items()}
        new.update(direct)
        if isinstance(obj, Mapping):
            return {**obj, **new}
        return dataclasses.replace(obj, **new)

    if not changes:
        return root
    return apply(root, [(p.split("."), v, p) for p, v in changes.items()], "")
