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

import contextlib
import functools
import sys
import time

from pneumanip._native.dispatchers import cache_option, compiling_ahead, record

_lazies: list["Lazy"] = []
_ready = False
loading_s = 0.0
"""Seconds this process has spent making lazy functions real (loading their objects, compiling): what a timed
run leaves out of its time (:func:`pneumanip.episode.loop.run`)."""
_depth = 0


@contextlib.contextmanager
def _loading():
    """Add the block's wall time to :data:`loading_s` (once, where such blocks nest)."""
    global loading_s, _depth
    t0 = time.perf_counter()
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if not _depth:
            loading_s += time.perf_counter() - t0

class Lazy:
    """A function that numba compiles once it, or any lazy function, is first called; calls it."""

    def __init__(self, func, kind, options, before=None):
        self.py_func = func
        self._kind, self._options, self._before = kind, options, before
        self._real = None
        functools.update_wrapper(self, func)

    def __call__(self, *args, **kwargs):
        if self._real is None:
            with _loading():
                if self._kind == "njit-any-layout":
                    self._realise_for(args)
                else:
                    self._realise()
        return self._real(*args, **kwargs)

    def _realise_for(self, args) -> None:
        """Compile for ``args``' types with every array typed as any layout, and only that version; with
        ``cache`` and arguments that are arrays and numbers, compiled ahead (:mod:`pneumanip._native.objects`)."""
        from pneumanip._native import objects as _native

        name = f"{self.py_func.__module__}.{self.py_func.__qualname__}"
        kinds = _native.call_types(args) if self._options.get("cache") else None
        if kinds is not None and (native := _native.load_call(name, self.py_func, kinds)) is not None:
            self._real = native
            _rebind()
            return
        ready()
        import numba
        from numba.core import types

        from pneumanip._native import build as _native_build

        def relax(t):
            return t.copy(layout="A") if isinstance(t, types.Array) and t.layout != "A" else t

        with compiling_ahead() if kinds is not None else contextlib.nullcontext():
            dispatcher = record(numba.njit(**cache_option(self._options))(self.py_func))
            dispatcher.compile(tuple(relax(numba.typeof(a)) for a in args))
            dispatcher.disable_compile()  # later calls convert to that version (a C array to any layout)
            native = None if kinds is None else _native_build.build_call(name, dispatcher, kinds, cache=True)
        self._real = dispatcher if native is None else native
        _rebind()

    @property
    def _numba_type_(self):
        """To numba, compiling code that calls a layout-free function before Python has: its own dispatcher."""
        if self._kind != "njit-any-layout":
            self._realise()
            return self._real._numba_type_
        import numba
        from numba.core import types

        ready()
        if "_numba_dispatcher" not in vars(self):
            self._numba_dispatcher = record(numba.njit(**cache_option(self._options))(self.py_func))
        return types.Dispatcher(self._numba_dispatcher)

    def __getattr__(self, name):  # numba's own attributes (signatures, inspect_types, ...)
        if name.startswith("__") or name in ("_real", "_kind", "_options", "_before", "py_func"):
            raise AttributeError(name)
        if self._real is None and self._kind == "njit-any-layout":  # (numba's compiler asks hasattr of callees)
            raise AttributeError(f"{name}: {self.__name__} is compiled for the types of its first call: call it first")
        self._realise()
        return getattr(self._real, name)

    def _realise(self) -> None:
        if self._real is None and self._kind == "cfunc":
            self._real = _c_function(self)
            _rebind()
            return
        ready()
        if self._real is None and self._kind == "njit-any-layout":
            raise TypeError(f"{self.__name__} is compiled for the types of its first call: call it first")
        if self._real is None:  # one with signatures: numba compiles it for them at once, so only when called
            import numba

            if self._before is not None:  # what its compiled code needs bound first (MuJoCo's C functions)
                self._before()

            signatures, options = self._options
            make = numba.vectorize if self._kind == "vectorize" else numba.njit
            self._real = make(signatures, **cache_option(options))(self.py_func)
            if self._kind != "vectorize":
                record(self._real)
            _rebind()


def _c_function(lazy: Lazy):
    """A ``cfunc=True`` function: loaded from its object in pneumanip's cache without numba
    (:mod:`pneumanip._native.objects`), else compiled by numba now and its object saved there (with ``cache``)."""
    from pneumanip._native import objects as _native

    signature, options = lazy._options
    options = dict(options)
    libraries = tuple(options.pop("libraries", tuple)())
    cache = options.pop("cache", False)
    name = f"{lazy.py_func.__module__}.{lazy.py_func.__qualname__}"
    source = _native.own_source(lazy.py_func)
    if cache and (function := _native.load(name, signature, libraries, source=source)) is not None:
        return function
    ready()
    import numba

    if lazy._before is not None:  # what its compiled code needs bound first (MuJoCo's C functions)
        lazy._before()
    with compiling_ahead() if cache else contextlib.nullcontext():
        function = numba.cfunc(signature, cache=False, **options)(lazy.py_func)  # the object below is its cache
    if cache:
        from pneumanip._native import build as _native_build

        _native_build.save(name, signature, libraries, function, source=source)
    return function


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
            lazy._real = record(numba.njit(**lazy._options)(lazy.py_func))
    _rebind()


def njit(signature: str | None = None, *, any_layout: bool = False, before=None, **options):
    """``numba.njit(**options)``, applied when numba is first needed.

    With a ``signature`` (numba's string form, e.g. ``"int64(float64[:, :], float64)"``), numba
    compiles that one version when the function is first called and converts other layouts to
    it (a C-contiguous array to ``[:, :]``), instead of compiling one version per layout: one
    simulation's arrays and a batch's strided views then run the same machine code.
    ``any_layout=True`` does the same with the types of the first call's arguments (every array
    as any layout), for a function called from Python only, always with the same kinds of
    arguments (a controller's update); a call with other types is numba's TypeError.
    ``cfunc=True`` (with a ``signature``): a C function, ``numba.cfunc`` (its ``address`` for C callers,
    ``ctypes`` for Python); with ``cache=True`` compiled ahead: its machine code is kept in pneumanip's user
    cache and later processes load it without importing numba (:mod:`pneumanip._native.objects`). ``libraries``
    (with ``cfunc``): a function giving the paths of the C libraries the code calls by name.
    ``before`` (with a ``signature``): called just before numba compiles or loads the function, which
    then stays lazy until its first call even once numba is running (it may need what ``before``
    binds: MuJoCo's C functions, for the compiled loop that calls mj_step).
    """

    def decorate(func):
        if any_layout:
            return Lazy(func, "njit-any-layout", options)
        if signature is not None:
            kind = "cfunc" if options.pop("cfunc", False) else "njit-signature"
            lazy = Lazy(func, kind, (signature, options), before)
            if _ready and before is None:
                lazy._realise()
                return lazy._real
            return lazy
        if _ready:
            import numba

            return record(numba.njit(**cache_option(options))(func))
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


def compiled(func):
    """numba's object for ``func`` (compiling it now if it has a signature), for a hot call from Python."""
    if isinstance(func, Lazy):
        with _loading():
            func._realise()
        return func._real
    return func
