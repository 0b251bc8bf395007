"""Compiled ahead: numba's machine code kept as object files, loaded later without numba.

numba compiles :func:`steps_with_mujoco` (the layer and MuJoCo's ``mj_step`` in one C function) in
some 20 s, and even from numba's own cache a run pays numba's import, its target's start-up (which
imports scipy.linalg) and the cache's load: about 0.9 s of a 1.5 s run. Here such a function is
compiled once by numba, its whole LLVM module (every callee linked in) emitted as one ELF object
and written to a user cache directory, and every later process loads that object with llvmlite's
JIT linker alone (0.1 s, numba never imported). The same LLVM module gives the same machine code,
so a loaded function computes what numba's does, bit for bit (tests/native/test_native.py). The same goes
for a function Python calls with arrays and numbers (a controller's update): :class:`NativeCall`.

An object's name carries a digest of everything its code depends on: every source file of the
pneumanip package (numba's own cache keys only on the function's own file, which goes stale when a
callee in another file changes), the function's name and signature, numba's and llvmlite's
versions, the Python version, the platform, and the CPU numba compiles for with its features.
Anything else in the cache directory is never read. The directory is ``PNEUMANIP_CACHE_DIR``, else
``$XDG_CACHE_HOME/pneumanip``, else ``~/.cache/pneumanip``: per user, so a read-only install works;
where it cannot be written the function is compiled in every process, as before. After the user
cache, :data:`SHIPPED` is looked in: the objects a wheel carries, compiled for the generic CPU of
its platform when it was built (``hatch_build.py``), so a fresh install's first run compiles
nothing. An object is written to a temporary file and renamed into place, so a killed process
leaves none half-written; one that does not match the SHA-256 its note records (a damaged file:
LLVM's linker would crash on it) or does not load is compiled again and replaced, and one of the user cache
is linked only with a stamp this user's pneumanip gave it (:mod:`pneumanip._native.stamps`).

What the object needs at load: the C libraries it calls (``libraries``: MuJoCo's), the C maths
library (already in the process), the Python C API, and numba's C helpers, which live in two of
numba's extension modules; those are loaded here as plain extension modules (``numba._helperlib``
and numba's runtime), without importing the numba package, and their functions declared to the
linker under the names numba's code uses, as numba itself does. Compiling and writing objects is
:mod:`pneumanip._native.build`'s (it imports numba).

This module is over 400 lines because what loads an object and what calls it share one linker and its state:
the digest that names an object, the checks before one is linked (note, SHA-256, stamp), llvmlite's engine
with numba's C helpers, and :class:`NativeCall` with the argument rows it packs for compiled periods.
"""

import ctypes
import functools
import hashlib
import json
import operator
import os
import sys
import threading
from pathlib import Path

from pneumanip._files import cache_dir, object_folder  # noqa: F401  (the cache, reached from here too)

FORMAT = 2  # this module's way of writing objects; a change here changes every digest
_PACKAGE = Path(__file__).parents[1]  # the package: every digest holds its sources
_engine = None  # llvmlite's JIT linker, holding every loaded object's code for the life of the process
_lock = threading.RLock()  # LLVM's linker is not thread-safe, and llvmlite's calls let other threads run
_sources = None
loaded: dict[str, Path] = {}  # function name -> the object file it was loaded from, in this process


class NativeFunction:
    """A C function loaded from an object file: its ``address``, and ``ctypes`` to call it from Python."""

    def __init__(self, name: str, address: int, ctype, path: Path, note: dict):
        self.__name__, self.address, self.path, self.note = name, address, path, note
        self.ctypes = ctype(address)

    def __repr__(self) -> str:
        return f"<native {self.__name__} at {self.address:#x} from {self.path}>"


def package_sources() -> bytes:
    """Every ``.py`` file of the package, each as its path and content (what compiled code may call)."""
    global _sources
    if _sources is None:
        h = hashlib.sha256()
        for path in sorted(_PACKAGE.rglob("*.py")):
            h.update(str(path.relative_to(_PACKAGE)).encode() + b"\0" + path.read_bytes() + b"\0")
        _sources = h.digest()
    return _sources


def sources_digest() -> str:
    """The digest of :func:`package_sources` (hex): what names a cache entry made for this very package."""
    return package_sources().hex()[:24]


def _numba_dir() -> Path:
    import importlib.util

    return Path(importlib.util.find_spec("numba").origin).parent  # found, not imported


def _target(generic: bool) -> tuple[str, str]:
    """The CPU numba compiles for and its features, as numba's configuration reads them (``NUMBA_CPU_NAME``,
    ``NUMBA_CPU_FEATURES``; none for the generic CPU), or the generic CPU's."""
    name = "generic" if generic else os.environ.get("NUMBA_CPU_NAME") or _host()[0]
    features = None if generic else os.environ.get("NUMBA_CPU_FEATURES")
    if features is None:
        features = "" if name.lower() == "generic" else _host()[1]
    return name, features


@functools.cache
def _host() -> tuple[str, str]:
    """This machine's CPU name and features, as LLVM reads them (once)."""
    import llvmlite.binding as llvm

    return llvm.get_host_cpu_name(), llvm.get_host_cpu_features().flatten()


def own_source(py_func) -> str:
    """The source of ``py_func``'s own file where it lies outside the package (whose sources every digest
    holds): a function of a test or a plugin, so that editing it changes its objects' digest."""
    try:
        path = Path(py_func.__code__.co_filename).resolve()
        return "" if _PACKAGE.resolve() in path.parents else path.read_text(errors="replace")
    except (AttributeError, OSError):
        return ""


def digest(qualname: str, signature: str, libraries: tuple[str, ...] = (), generic: bool = False,
           source: str = "") -> str:
    """The digest naming one function's object: see the module's docstring for what goes in. ``generic``: for
    the generic CPU of this architecture (the objects a wheel ships), not the one numba compiles for here;
    ``source``: :func:`own_source`."""
    h = hashlib.sha256()
    for part in (str(FORMAT), qualname, signature, *(Path(lib).name for lib in libraries), *_toolchain(),
                 *_target(generic), *_numba_settings(), source):
        h.update(part.encode() + b"\0")
    h.update(package_sources())
    return h.hexdigest()[:24]


@functools.cache
def _toolchain() -> tuple[str, ...]:
    """numba's, llvmlite's, numpy's and Python's versions and the platform (read once: they cannot change)."""
    import llvmlite
    import llvmlite.binding as llvm
    import numpy

    python = f"{sys.implementation.name} {sys.version_info[0]}.{sys.version_info[1]}"  # the C API's version
    return ((_numba_dir() / "_version.py").read_text(), llvmlite.__version__, numpy.__version__, python,
            llvm.get_process_triple())


def _numba_settings() -> list[str]:
    """What configures numba's code generation here (bounds checks, optimisation level, vector units, ...):
    every ``NUMBA_*`` variable but where caches go, and a ``.numba_config.yaml`` in the working directory."""
    settings = [f"{k}={v}" for k, v in sorted(os.environ.items())
                if k.startswith("NUMBA_") and k not in ("NUMBA_CACHE_DIR", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")]
    try:
        settings.append(Path(".numba_config.yaml").read_text())
    except OSError:
        pass
    return settings


SHIPPED = _PACKAGE / "_ahead"  # a wheel's objects for the generic CPU (hatch_build.py), read-only


def _object_path(qualname: str, key: str, folder: Path) -> Path:
    return folder / f"{qualname}-{key}.o"


def _ctype(signature: str):
    """The ctypes function type of a numba C signature such as ``void(intp, intp, int32, intp)``."""
    names = {"void": None, "intp": ctypes.c_ssize_t, "int64": ctypes.c_int64, "int32": ctypes.c_int32,
             "float64": ctypes.c_double}
    ret, args = signature.split("(", 1)
    return ctypes.CFUNCTYPE(names[ret.strip()], *(names[a.strip()] for a in args.rstrip(")").split(",") if a.strip()))


def _linker():
    """llvmlite's JIT linker, with numba's C helpers and the Python C API declared (once per process)."""
    global _engine
    if _engine is None:
        import importlib.util

        import llvmlite.binding as llvm

        llvm.initialize_native_target()
        llvm.initialize_native_asmprinter()
        here = _numba_dir()
        for module, prefix in (("_helperlib", "numba_"), ("core/runtime/_nrt_python", "NRT_")):
            name = "numba." + module.replace("/", ".")
            if (ext := sys.modules.get(name)) is None:  # the extension module alone (its package imports numba)
                spec = importlib.util.spec_from_file_location(name, next(here.glob(f"{module}.cpython-*")))
                ext = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(ext)
            for name, address in ext.c_helpers.items():
                llvm.add_symbol(prefix + name, address)
            if prefix == "NRT_":
                ext.memsys_use_cpython_allocator()  # as numba's runtime starts: its allocator is Python's
        target = llvm.Target.from_default_triple().create_target_machine()
        _engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), target)
    return _engine


def from_ir(name: str, ir: str, signature: str) -> NativeFunction:
    """A C function written in LLVM IR (a few lines; compiled here by llvmlite, in about a millisecond)."""
    import llvmlite.binding as llvm

    with _lock:
        engine = _linker()
        engine.add_module(llvm.parse_assembly(ir))
        engine.finalize_object()
        address = engine.get_function_address(name)
    return NativeFunction(name, address, _ctype(signature), Path("<ir>"), {})


def load(qualname: str, signature: str, libraries: tuple[str, ...], c_signature: str | None = None,
         source: str = "") -> NativeFunction | None:
    """The function from its object in the user cache, else from the objects a wheel shipped (for the generic
    CPU), or None where neither has one that loads. ``c_signature``: its C signature where ``signature`` (what
    the digest takes) is another."""
    folder = object_folder()
    paths = [] if folder is None else [_object_path(qualname, digest(qualname, signature, libraries, source=source),
                                                    folder)]
    for path in (*paths, _object_path(qualname, digest(qualname, signature, libraries, True, source), SHIPPED)):
        if (found := _load_object(path, libraries, stamped=path.parent != SHIPPED)) is not None:
            note, address = found
            loaded[qualname] = path
            return NativeFunction(qualname, address, _ctype(c_signature or signature), path, note)
    return None


def _load_object(path: Path, libraries: tuple[str, ...], stamped: bool) -> tuple[dict, int] | None:
    """The note and the function's address of the object at ``path``, or None (none, damaged or foreign).
    ``stamped``: one of the user cache, linked only with its stamp (:mod:`pneumanip._native.stamps`)."""
    from pneumanip._files import trusted
    from pneumanip._native import stamps

    meta = path.with_suffix(".json")
    if not (path.is_file() and meta.is_file() and trusted(path) and trusted(meta) and trusted(path.parent)):
        return None  # missing, or another user's (or writable by others): never linked into this process
    try:
        note = json.loads(meta.read_text())
        obj = path.read_bytes()
        if hashlib.sha256(obj).hexdigest() != note["sha256"]:
            return None  # LLVM's linker would crash the process on a damaged object, so it never sees one
        if stamped and not stamps.stamped(path, note):
            return None  # not of this user's pneumanip: its note made to match, or another key's
        address = _link(obj, note["symbol"], libraries)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError):
        return None  # compiled again (and replaced in the user cache) by the caller
    return (note, address) if address else None


def _link(obj: bytes, symbol: str, libraries: tuple[str, ...]) -> int:
    """The address of ``symbol`` once the object ``obj`` is linked into this process (0 where it is not in it)."""
    import llvmlite.binding as llvm

    with _lock:
        engine = _linker()
        for library in libraries:
            llvm.load_library_permanently(library)
        engine.add_object_file(llvm.ObjectFileRef.from_data(obj))
        engine.finalize_object()
        return engine.get_function_address(symbol)


# A function called from Python with arrays and numbers (a controller's update, ``njit(any_layout=True)``) is
# compiled ahead as a C function of one argument: the address of a row of 8-byte words holding, for each of its
# arguments in order, an array's data address, shape and strides (in bytes) or a number's value. NativeCall
# writes that row from the arguments and calls the C function through ctypes; an array's words are written
# again only when a different array object comes in at its place (the row keeps the array alive meanwhile, so
# its memory cannot move or be reused). The C function rebuilds each array as numba's any-layout array of the
# same dtype and dimension and calls the function's compiled code with them: the version numba compiles for
# those argument types, so the same machine code and the same bits as calling numba's dispatcher.
_DTYPES = ("float64", "int64", "uint64")


def call_types(args) -> tuple[str, ...] | None:
    """The argument kinds a Python-called function is compiled for (``'float64[2]'``: a 2-d array of floats,
    ``'int64'``: an integer), or None where an argument is of another kind (numba then runs it itself)."""
    import numpy as np

    kinds = []
    for a in args:
        if type(a) is np.ndarray:
            if a.dtype.name not in _DTYPES or not (a.dtype.isnative and a.flags.writeable and a.flags.aligned) \
                    or a.ndim == 0:
                return None
            kinds.append(f"{a.dtype.name}[{a.ndim}]")
        elif type(a) in (float, np.float64):
            kinds.append("float64")
        elif type(a) in (int, np.int64):
            kinds.append("int64")
        else:
            return None
    return tuple(kinds)


def _words(kind: str) -> int:
    return 1 + 2 * int(kind.split("[")[1][:-1]) if "[" in kind else 1


@functools.cache
def _data_word() -> int:
    """The byte offset, in an ndarray's object, of the word holding its data address (numpy's
    ``PyArrayObject_fields.data``, the first after the object's header), or 0 where a probe's word there does not
    hold it. Found by value: arrays and strided views at offsets into another's memory, each against
    ``ctypes.data``."""
    import numpy as np

    at = object.__basicsize__  # the header: reference count and type, as CPython lays out every object
    base = np.zeros((5, 7))
    probes = (base, base[1:, 2], base[3:, ::2], base[4], np.zeros(0, np.int64))
    if sys.implementation.name == "cpython" and all(
            ctypes.c_void_p.from_address(id(p) + at).value == p.ctypes.data for p in probes):
        return at
    return 0


def data_address(a) -> int:
    """ndarray ``a``'s data address (any strides), as ``a.ctypes.data`` gives it: read in the array's object
    (0.5 us) where :func:`_data_word` found where, else ``a.ctypes.data`` (1.4 us or more)."""
    import numpy as np

    if not isinstance(a, np.ndarray):
        raise TypeError(f"data_address: a must be a numpy array, got {type(a).__name__}")
    at = _data_word()
    return (ctypes.c_void_p.from_address(id(a) + at).value or 0) if at else a.ctypes.data


class NativeCall:
    """A Python-called function compiled ahead: called with the kinds of arguments it was compiled for; returns
    nothing or a number (``returns``). To numba, when compiled code calls it, it is numba's own dispatcher of
    ``py_func`` (``_numba_type_``), which numba then compiles for that caller's arguments as usual."""

    def __init__(self, py_func, address: int, kinds: tuple[str, ...], returns: str, path: Path | None):
        import threading

        import numpy as np

        self.py_func, self.address, self.kinds, self.returns, self.path = py_func, address, kinds, returns, path
        self.__name__ = py_func.__name__
        self._dispatcher = None
        # after the arguments: the result, then a word the C function sets as it returns (an exception inside it
        # is printed by numba and returns early, which leaves the word 0: raised here instead of lost)
        self._row = np.zeros(sum(map(_words, kinds)) + 2, np.int64)
        self._held = [None] * len(kinds)
        # an array argument's dtype (native byte order: a swapped one compares unequal) and dimension
        self._arrays = [(np.dtype(k.split("[")[0]), int(k.split("[")[1][:-1])) if "[" in k else None for k in kinds]
        self._shapes = [None] * len(kinds)  # an array reshaped in place is packed again
        self._lock = threading.Lock()  # one row per function: two threads' calls take turns
        argv = ctypes.c_void_p(self._row.ctypes.data)
        c = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(address)
        # the call unrolled over the arguments (a loop costs more than the C function at a controller's size)
        lines, at, names = [], 0, [f"a{i}" for i in range(len(kinds))]
        for i, kind in enumerate(kinds):
            if "[" in kind:
                lines.append(f"if a{i} is not held[{i}] or a{i}.shape != shapes[{i}]: pack({i}, {at}, a{i})")
            else:
                lines.append(f"f[{at}] = a{i}" if kind == "float64" else f"w[{at}] = index(a{i})")
            at += _words(kind)
        lines += [f"w[{at + 1}] = 0", "c(argv)", f"if w[{at + 1}] == 0: raised()"]
        result = {"none": None, "float64": f"f.item({at})", "int64": f"w.item({at})", "bool": f"w.item({at}) != 0"}
        if result[returns] is not None:
            lines.append(f"return {result[returns]}")
        src = f"def call({', '.join(names)}):\n with lock:\n" + "".join(f"  {line}\n" for line in lines)
        namespace = {"held": self._held, "shapes": self._shapes, "pack": self._pack, "w": self._row,
                     "f": self._row.view(np.float64), "lock": self._lock, "c": c, "argv": argv,
                     "index": operator.index, "raised": self._raised}
        exec(compile(src, f"<native call of {self.__name__}>", "exec"), namespace)
        self._call = namespace["call"]
        self._c = c  # kept alive with the row
        self._bind = self._binder(np)

    def _binder(self, np):
        """:meth:`bind`'s row writer for these kinds, unrolled over the arguments as the call is: each array checked
        as :meth:`_pack` checks it, then every word of the row (an array's address, shape and strides, a number's
        value, the result and the done word at 0) written by one ``struct.pack_into`` in native order."""
        import struct

        lines, words, names = [], [], [f"a{i}" for i in range(len(self.kinds))]
        word = _data_word()
        for i, kind in enumerate(self.kinds):
            if "[" in kind:
                n = self._arrays[i][1]
                lines.append(f"if type(a{i}) is not ndarray or a{i}.dtype != dtypes[{i}] or a{i}.ndim != {n} "
                             f"or not (a{i}.flags.writeable and a{i}.flags.aligned): refuse({i}, a{i})")
                address = f"(at(id(a{i}) + {word}).value or 0)" if word else f"a{i}.ctypes.data"  # data_address's
                words.append(f"{address}, *a{i}.shape, *a{i}.strides")
            else:
                words.append(f"a{i}" if kind == "float64" else f"index(a{i})")
        fmt = "=" + "".join("d" if k == "float64" else "q" * _words(k) for k in self.kinds) + "qq"
        lines += [f"row = empty({self._row.size}, int64)", f"pack(fmt, row, 0, {', '.join([*words, '0', '0'])})",
                  "return row"]
        src = f"def bind({', '.join(names)}):\n" + "".join(f" {line}\n" for line in lines)
        namespace = {"ndarray": np.ndarray, "dtypes": [a and a[0] for a in self._arrays], "refuse": self._refuse,
                     "at": ctypes.c_void_p.from_address, "index": operator.index, "empty": np.empty, "int64": np.int64,
                     "pack": struct.pack_into, "fmt": fmt}
        exec(compile(src, f"<native bind of {self.__name__}>", "exec"), namespace)
        return namespace["bind"]

    def __call__(self, *args):
        return self._call(*args)

    @property
    def _numba_type_(self):
        from numba import njit, types

        from pneumanip._native.dispatchers import cache_option, record

        if self._dispatcher is None:
            self._dispatcher = record(njit(**cache_option({"cache": True}))(self.py_func))
        return types.Dispatcher(self._dispatcher)

    def bind(self, *args) -> tuple:
        """``(address, row, done_word, args, self)``: the C function and a row of its own holding ``args``, checked
        as a call checks them, for compiled code to call (:mod:`pneumanip.sim.periods`); the caller keeps them alive."""
        if len(args) != len(self.kinds):
            raise TypeError(f"{self.__name__}: {len(args)} arguments; it was compiled for {len(self.kinds)}")
        row = self._bind(*args)
        return self.address, row, len(row) - 1, args, self

    def bind_each(self, nsim: int, args: tuple, each: tuple[bool, ...]) -> list[tuple] | None:
        """:meth:`bind` for each of ``nsim`` simulations at once: simulation ``i``'s arguments are ``args``, those
        marked in ``each`` (arrays of ``nsim`` rows) as their rows ``i:i + 1``. Row ``i`` is simulation 0's, checked
        and written as :meth:`bind` writes it, with each marked array's address ``i`` of its first strides on: the
        words :meth:`bind` writes for those rows, made in one go. None where a marked array's first stride is not
        a whole number of its elements (a row's alignment could then differ from the first's)."""
        import numpy as np

        if len(args) != len(self.kinds) or len(each) != len(args):
            raise TypeError(f"{self.__name__}: {len(args)} arguments; it was compiled for {len(self.kinds)}")
        step = np.zeros(self._row.size, np.int64)
        first, at = [], 0
        for a, marked, kind in zip(args, each, self.kinds, strict=True):
            if marked:
                if not (isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] == nsim):
                    raise TypeError(f"{self.__name__}: an argument of every simulation needs {nsim} rows, got "
                                    f"{getattr(a, 'shape', type(a).__name__)}")
                if a.strides[0] % a.itemsize:
                    return None
                step[at] = a.strides[0]
                a = a[0:1]
            first.append(a)
            at += _words(kind)
        row = self._bind(*first)
        table = row + np.arange(nsim, dtype=np.int64)[:, None] * step
        return [(self.address, table[i], row.size - 1, args, self) for i in range(nsim)]

    def _pack(self, i: int, at: int, a) -> None:
        import numpy as np

        dtype, n = self._arrays[i]  # the dtype compared as an object: its name costs 2.6 us to look up
        if type(a) is not np.ndarray or a.dtype != dtype or a.ndim != n or not (a.flags.writeable and a.flags.aligned):
            self._refuse(i, a)
        w = self._row
        w[at], w[at + 1:at + 1 + n], w[at + 1 + n:at + 1 + 2 * n] = data_address(a), a.shape, a.strides
        self._held[i], self._shapes[i] = a, a.shape

    def _refuse(self, i: int, a) -> None:
        import numpy as np

        got = f"{a.dtype.name}[{a.ndim}]" if isinstance(a, np.ndarray) else type(a).__name__
        raise TypeError(f"{self.__name__}: argument {i} is {got}; it was compiled for a writeable {self.kinds[i]}")

    def _raised(self):
        raise RuntimeError(f"{self.__name__} raised an exception inside its compiled code (numba printed it above)")

    def __repr__(self) -> str:
        return f"<native {self.__name__}({', '.join(self.kinds)}) -> {self.returns} from {self.path}>"


def _signature(kinds: tuple[str, ...]) -> str:
    return "(" + ", ".join(kinds) + ")"


def load_call(qualname: str, py_func, kinds: tuple[str, ...]) -> NativeCall | None:
    """A Python-called function from its object in the cache, or None."""
    function = load(qualname, _signature(kinds), (), "void(intp)", own_source(py_func))
    if function is None:
        return None
    return NativeCall(py_func, function.address, kinds, function.note["returns"], function.path)
