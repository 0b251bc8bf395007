"""Compiling ahead, the numba side of :mod:`pneumanip._native.objects`: write a freshly compiled C function's object,
and compile the C function through which Python calls a function of arrays and numbers (see ``_native``).

Only a process that compiles imports this module (and numba); one that loads objects needs ``_native`` alone.
"""

import dis
import hashlib
import json
import sys
from pathlib import Path

from pneumanip._files import warn_once, write_atomic
from pneumanip._native import stamps
from pneumanip._native.objects import (
    NativeCall,
    _object_path,
    _signature,
    _target,
    _words,
    digest,
    object_folder,
    own_source,
)


def save(qualname: str, signature: str, libraries: tuple[str, ...], cfunc, returns: str | None = None,
         source: str = "") -> Path | None:
    """Write numba's freshly compiled C function ``cfunc`` (``numba.cfunc(..., cache=False)``) as one object
    with its callees, and a JSON note of how it was made; None where the cache cannot be written."""
    library = cfunc._library
    obj = library._codegen._tm.emit_object(library._final_module)  # the whole module: every callee linked in
    if b"missing Environment" in obj:
        return None  # its code reads numba's run-time environment (an exception with values, a print): not outside
    if (library._codegen._get_host_cpu_name(), library._codegen._tm_features) != _target(False):
        return None  # numba's configuration changed after it started: the digest would name another CPU
    from pneumanip._native.dispatchers import stale_callees

    if stale_callees():
        return None  # a callee came from numba's cache before this build, whose own file may have changed since
    if (folder := object_folder()) is None:
        return None  # not a folder of the user's own: nothing is kept where another could replace it
    path = _object_path(qualname, digest(qualname, signature, libraries, source=source), folder)
    import llvmlite
    import numba

    note = {"symbol": cfunc.native_name, "function": qualname, "signature": signature,
            "sha256": hashlib.sha256(obj).hexdigest(), "returns": returns,
            "made_by": f"pneumanip {_version()} with numba {numba.__version__}, llvmlite {llvmlite.__version__}, "
                       f"Python {sys.version.split()[0]}",
            "cpu": " ".join(part for part in _target(False) if part),  # name and features numba compiled for
            "libraries": [Path(lib).name for lib in libraries]}
    if (mark := stamps.stamp(folder, note["sha256"])) is not None:
        note["stamp"] = mark  # from numba's own compile in this process: what later processes may link
    # the note first, the object last: a note without its object is never read
    if not (write_atomic(path.with_suffix(".json"), json.dumps(note, indent=1).encode()) and write_atomic(path, obj)):
        warn_once(folder, f"pneumanip: warning: the cache {folder} cannot be written (read-only or full): "
                          "compiled kernels are not kept and every run compiles them (about 20 s)")
        return None
    _prune(path.parent, qualname)
    return path


KEEP = 4  # objects kept per function: a few source trees or versions side by side (worktrees, a venv)


def _prune(folder: Path, qualname: str) -> None:
    """Remove all but the :data:`KEEP` newest objects of ``qualname`` (older sources' or versions' digests), and
    temporary files over an hour old (a process killed while writing)."""
    import time

    try:
        old = sorted(folder.glob(f"{qualname}-*.o"), key=lambda p: p.stat().st_mtime, reverse=True)[KEEP:]
        for obj in old:
            obj.with_suffix(".json").unlink(missing_ok=True)  # the note first: an object without one is not read
            obj.unlink(missing_ok=True)
        for tmp in folder.glob(".tmp-*"):
            if tmp.stat().st_mtime < time.time() - 3600:
                tmp.unlink(missing_ok=True)
    except OSError:
        pass  # another process pruned it first, or the folder is read-only: nothing lost either way


def _version() -> str:
    from pneumanip._version import version

    return version()


_RETURNS = {"none": "none", "float64": "float64", "int64": "int64", "bool": "bool"}


def build_call(qualname: str, dispatcher, kinds: tuple[str, ...], cache: bool) -> NativeCall | None:
    """Compile the C function that runs the function of numba's ``dispatcher`` (already compiled for ``kinds`` as
    any-layout arrays; its body inlined under its own flags where it raises nothing itself) with the arguments read
    from a row of words, its result (if a number) written to the row's last word; save its object where ``cache``.
    None where it returns something else (numba's dispatcher runs)."""
    import numba
    from numba import types

    (signature,) = dispatcher.nopython_signatures
    returns = _RETURNS.get(str(signature.return_type).replace("boolean", "bool"))
    if returns is None:
        return None
    readers = {}
    for kind in set(kinds):
        readers[kind] = _array_reader(getattr(types, kind.split("[")[0]), int(kind.split("[")[1][:-1])) \
            if "[" in kind else _number_reader(getattr(types, kind))
    args, at = [], 0
    for kind in kinds:
        args.append(f"r_{kind.replace('[', '_').replace(']', '')}(row + {8 * at})")
        at += _words(kind)
    # the function's body inlined into the C function, compiled under its own flags: a call into numba's compiled
    # version passes every array as a struct of words (0.1 us a call at a controller's eighteen arguments). Not a
    # function that raises: an exception carrying values, raised in the C function's own code, never returns to Python
    flags = {k: v for k, v in dispatcher.targetoptions.items() if k in ("error_model", "fastmath", "boundscheck")}
    raises = any(op.opname == "RAISE_VARARGS" for op in dis.get_instructions(dispatcher.py_func))
    fn = dispatcher if raises else numba.njit(inline="always", **flags)(dispatcher.py_func)
    namespace = {"fn": fn, "store": None if returns == "none" else _number_writer(signature.return_type),
                 **{f"r_{k.replace('[', '_').replace(']', '')}": r for k, r in readers.items()}}
    call = f"fn({', '.join(args)})"
    body = call if returns == "none" else f"store(row + {8 * at}, {call})"
    namespace["done"] = _number_writer(types.int64)
    # the word after the result: 1 once the function returned (NativeCall clears it before each call)
    exec(f"def native_call(row):\n    {body}\n    done(row + {8 * (at + 1)}, 1)\n", namespace)
    cfunc = numba.cfunc("void(intp)", cache=False, **({} if raises else flags))(namespace["native_call"])
    path = save(qualname, _signature(kinds), (), cfunc, returns, own_source(dispatcher.py_func)) if cache else None
    return NativeCall(dispatcher.py_func, cfunc.address, kinds, returns, path)


def _array_reader(dtype, ndim: int):
    """numba code: the any-layout array described at an address (data address, shape, strides in bytes)."""
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array

    array_type = types.Array(dtype, ndim, "A")

    @intrinsic
    def read(typingctx, address):
        def codegen(context, builder, signature, args):
            words = builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.intp)))
            word = [builder.load(cgutils.gep_inbounds(builder, words, k)) for k in range(1 + 2 * ndim)]
            array = make_array(array_type)(context, builder)
            itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(dtype)))
            populate_array(array, data=builder.inttoptr(word[0], context.get_value_type(types.CPointer(dtype))),
                           shape=cgutils.pack_array(builder, word[1:1 + ndim]),
                           strides=cgutils.pack_array(builder, word[1 + ndim:]), itemsize=itemsize, meminfo=None)
            return array._getvalue()

        return array_type(types.intp), codegen

    return read


def _number_reader(number_type):
    """numba code: the number of ``number_type`` (8 bytes) stored at an address."""
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def read(typingctx, address):
        def codegen(context, builder, signature, args):
            return builder.load(builder.inttoptr(args[0], context.get_value_type(types.CPointer(number_type))))

        return number_type(types.intp), codegen

    return read


def _number_writer(number_type):
    """numba code: store a number of ``number_type`` at an address, as 8 bytes (a boolean as 0 or 1)."""
    from numba import types
    from numba.extending import intrinsic

    stored = types.int64 if number_type == types.boolean else number_type

    @intrinsic
    def write(typingctx, address, value):
        def codegen(context, builder, signature, args):
            v = args[1] if stored is number_type else builder.zext(args[1], context.get_value_type(types.int64))
            builder.store(v, builder.inttoptr(args[0], context.get_value_type(types.CPointer(stored))))
            return context.get_dummy_value()

        return types.none(types.intp, number_type), codegen

    return write
