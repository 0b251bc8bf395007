"""A package's face: the names it hands on from its modules, each module loaded when a name is first asked for."""

import importlib


def lazy(package: str, names: dict[str, str]):
    """A module ``__getattr__`` for ``package``: ``name`` from submodule ``names[name]``, imported when asked for
    (importing the package loads none of them)."""

    def __getattr__(name: str):
        if name in names:
            return getattr(importlib.import_module(f"{package}.{names[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
