"""The numba dispatchers pneumanip makes, and whether their caches are set aside while code is compiled ahead.

:mod:`pneumanip._native.jit` makes the dispatchers and records each here; :mod:`pneumanip._native.build`
asks whether any of them loaded from numba's own cache before it keeps an object it built.
"""

import contextlib

_made: list = []  # every numba dispatcher made here: their caches are set aside while code is compiled ahead
_fresh = 0  # > 0 while code is compiled ahead (:func:`compiling_ahead`): numba's own cache is not used


def record(obj):
    """``obj``, a numba dispatcher just made, recorded for :func:`compiling_ahead`."""
    _made.append(obj)
    return obj


def cache_option(options: dict) -> dict:
    return {**options, "cache": False} if _fresh and options.get("cache") else options


@contextlib.contextmanager
def compiling_ahead():
    """While code is compiled ahead: every numba function it calls compiles from its source, none loads from
    numba's own cache, which keys on a function's own file only (a callee edited in another file would come
    back stale from it, and then be kept in an object named by the new sources' digest)."""
    global _fresh
    from numba.core.caching import NullCache
    from numba.core.compiler_lock import global_compiler_lock

    with global_compiler_lock:  # one build at a time, and no other thread's compile while the caches are aside
        swapped = [(d, d._cache) for d in _made if not isinstance(getattr(d, "_cache", None), (NullCache, type(None)))]
        for d, _ in swapped:
            d._cache = NullCache()
        _fresh += 1
        try:
            yield
        finally:
            _fresh -= 1
            for d, cache in swapped:
                d._cache = cache


def stale_callees() -> bool:
    """Whether any numba function here loaded a version from numba's own cache in this process: compiled code
    built now may have linked it in, and it keys on its own file only, so an object built now is not kept."""
    return any(sum(getattr(d, "_cache_hits", {}).values()) for d in _made)
