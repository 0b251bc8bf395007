"""numba's ``njit`` and ``vectorize``, applied at the first call: importing a module costs no numba.

Importing numba takes about 0.5 s and loading a kernel from its cache more; ``pneumanip scenes``
and a scene's parameter tree need neither. A function decorated here is a :class:`Lazy` until
any lazy function is first called (or :func:`ready` is), when numba is imported, every lazy
``njit`` function becomes its numba dispatcher and each pneumanip module's global names that held
a :class:`Lazy` are rebound to it (a vectorized function when it is itself first called), so
compiled code calling compiled code resolves to numba's objects as before: the compiled code, its
cache and its results are numba's own. ``f.py_func`` is the undecorated function, with or without
numba.

numba's cache lives beside the source (``__pycache__``) where that is writable and otherwise in a
user-wide cache directory (numba's own fallback; ``NUMBA_CACHE_DIR`` overrides both).
"""

import functools
import sys

_lazies: list["Lazy"] = []
_ready = False


class Lazy:
    """A function that numba compiles once it, or any lazy function, is first called; calls it."""

    def __init__(self, func, kind, options):
        self.py_func = func
        self._kind, self._options = kind, options
        self._real = None
        functools.update_wrapper(self, func)

    def __call__(self, *args, **kwargs):
        if self._real is None:
            self._realise()
        return self._real(*args, **kwargs)

    def __getattr__(self, name):  # numba's own attributes (signatures, inspect_types, ...)
        if name.startswith("__") or name in ("_real", "_kind", "_options", "py_func"):
            raise AttributeError(name)
        self._realise()
        return getattr(self._real, name)

    def _realise(self) -> None:
        ready()
        if self._real is None:  # a vectorized function: numba compiles it for its signatures at once
            import numba

            signatures, options = self._options
            self._real = numba.vectorize(signatures, **options)(self.py_func)
            _rebind()


def _rebind() -> None:
    """Every pneumanip module's names that hold a realised :class:`Lazy` now hold numba's object."""
    for module in list(sys.modules.values()):
        if not getattr(module, "__name__", "").startswith("pneumanip"):
            continue
        g = vars(module)
        for name, value in list(g.items()):
            if isinstance(value, Lazy) and value._real is not None:
                g[name] = value._real


def ready() -> None:
    """Import numba and turn every lazy ``njit`` function into numba's dispatcher (each compiles, or loads
    from numba's cache, at its first call; a vectorized function at its own first call)."""
    global _ready
    if _ready:
        return
    import numba

    _ready = True
    for lazy in _lazies:
        if lazy._kind == "njit":
            lazy._real = numba.njit(**lazy._options)(lazy.py_func)
    _rebind()


def njit(**options):
    """``numba.njit(**options)``, applied when numba is first needed."""

    def decorate(func):
        if _ready:
            import numba

            return numba.njit(**options)(func)
        lazy = Lazy(func, "njit", options)
        _lazies.append(lazy)
        return lazy

    return decorate


def vectorize(signatures, **options):
    """``numba.vectorize(signatures, **options)``, applied when the function is first called."""

    def decorate(func):
        lazy = Lazy(func, "vectorize", (signatures, options))
        if _ready:
            lazy._realise()
            return lazy._real
        return lazy

    return decorate
