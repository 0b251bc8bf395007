"""Compiled ahead (pneumanip._native.objects): what a later process loads without numba is what numba compiled.

Oracles: the same run in a process that compiles with numba and in one that loads the objects (bit for bit,
and the loading one never imports numba); numba's own dispatcher against the loaded function on the same
inputs (bit for bit); the cache directory's files (a damaged object is replaced, a read-only one is not
needed).
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from compiled_runs import CASES, ROOT, USE_CASES, run_in


def _run(cache: Path) -> dict:
    return run_in(cache)[0]


def test_a_loaded_run_equals_the_compiled_one_bit_for_bit_and_imports_no_numba(two_runs):
    cache, compiled, loaded = two_runs
    assert compiled["numba"] and compiled["loaded"] == []  # the first compiled everything
    assert not loaded["numba"]  # the second loaded everything, numba never imported
    assert {"pneumanip.actuators._kernel.steps_with_mujoco", "pneumanip.controllers.twophase._update",
            "pneumanip.controllers.servo._update", "pneumanip.controllers.base._sample",
            "pneumanip.sim.periods.control_periods",
            "pneumanip.controllers.trajectory._update", "pneumanip.actuators.flow_inverse.rate_at",
            "pneumanip.controllers.arm.law.lqr_update", "pneumanip.controllers.arm.law.lqr_law_rows",
            "pneumanip.actuators.flow_inverse._over", "pneumanip.controllers.base._read_encoder"
            } <= set(loaded["loaded"])
    for controller in ("two-phase", "servo", "trajectory", "lqr", "lqr-observer"):
        assert compiled[controller] == loaded[controller]


def test_every_object_says_how_it_was_made(two_runs):
    cache = two_runs[0]
    objects = sorted((cache / "native").glob("*.o"))
    assert objects
    for obj in objects:
        note = json.loads(obj.with_suffix(".json").read_text())
        assert note["function"] == obj.name.rsplit("-", 1)[0]
        assert note["made_by"].startswith("pneumanip ") and "numba" in note["made_by"] and note["cpu"]
        assert note["symbol"].startswith("cfunc.")
    assert not list((cache / "native").glob(".tmp-*"))  # nothing half-written left behind


def test_a_damaged_object_is_compiled_again_and_replaced(two_runs, tmp_path):
    """The servo's object overwritten with bytes that are no object (its note kept): it is compiled again and
    written again whole, the objects the run needs before it load, the runs' bits are the same."""
    import hashlib

    cache, compiled, _ = two_runs
    damaged = tmp_path / "cache"
    shutil.copytree(cache, damaged)  # with its modes: the stamps' key stays private, so the sound objects load
    broken = ("pneumanip.controllers.servo._update",)
    for f in (damaged / "native").glob("*.o"):
        if f.name.rsplit("-", 1)[0] in broken:
            f.write_bytes(b"not an object")
    again = _run(damaged)
    for controller in ("two-phase", "servo", "trajectory", "lqr", "lqr-observer"):
        assert again[controller] == compiled[controller]
    assert not set(broken) & set(again["loaded"])  # the damaged one was not used
    assert "pneumanip.actuators._kernel.steps_with_mujoco" in again["loaded"]  # the sound ones were
    for name in broken:  # each written again, whole
        (f,) = (damaged / "native").glob(f"{name}-*.o")
        note = json.loads(f.with_suffix(".json").read_text())
        assert f.read_bytes()[:4] == b"\x7fELF" and hashlib.sha256(f.read_bytes()).hexdigest() == note["sha256"]


def test_a_cache_that_cannot_be_written_costs_a_compile_not_the_run(tmp_path):
    """The cache's folder would be inside a file: no folder can be made there (by root either). The functions
    are compiled in the process, give numba's results, and nothing is loaded."""
    (tmp_path / "cases.py").write_text(CASES)
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    env = {"PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    got, _ = run_in(blocked / "pneumanip", USE_CASES, env=env)
    a = np.arange(6.0).reshape(2, 3)
    assert got["total"][0] == sum(a[i, j] * (i + 1) for i in range(2) for j in range(3))
    assert got["checked"] == "RuntimeError" and got["checked_ok"] == 3.0 and got["loaded"] == []
    assert not blocked.is_dir()


def test_a_loaded_python_call_equals_numbas_dispatcher_bit_for_bit():
    """The servo's update through its native call and through numba's own dispatcher, on equal inputs."""
    import numba

    from pneumanip._native import jit as _jit
    from pneumanip._native import objects as _native
    from pneumanip.actuators import sensors

    rng = np.random.default_rng(7)
    seeds = rng.integers(0, 2**63, 5).astype(np.uint64)
    outs = []
    for call in (sensors.gaussian, numba.njit(sensors.gaussian.py_func)):
        out = np.zeros((5, 3))
        call(seeds, 12, 2, out)
        outs.append(out)
    assert isinstance(_jit.compiled(sensors.gaussian), (_native.NativeCall, numba.core.registry.CPUDispatcher))
    np.testing.assert_array_equal(outs[0], outs[1])
    # the same arrays again (their words kept) and a new array in the same place (its words rewritten)
    again = np.zeros((5, 3))
    sensors.gaussian(seeds, 13, 2, outs[0])
    sensors.gaussian(seeds, 13, 2, again)
    np.testing.assert_array_equal(outs[0], again)
    assert not np.array_equal(again, outs[1])  # another counter, other samples


def test_a_native_call_of_many_arrays_equals_numbas_dispatcher_bit_for_bit_mid_move():
    """The trajectory's update (eighteen arguments, its body inlined into the C function) through its native call
    and through numba's own dispatcher of its Python function, on copies of one state 0.3 s into the gantry's X
    move (the flow inversion running): every array it writes equal bit for bit."""
    import copy

    import numba

    from pneumanip._native import jit as _jit
    from pneumanip._native import objects as _native
    from pneumanip.controllers import trajectory as tr
    from pneumanip.episode.loop import run, start_episode
    from pneumanip.scenes import get_scene

    scene = get_scene("gantry")
    run(scene, controller="trajectory", duration_s=0.01, trajectory=False)  # its update compiled (or loaded)
    cfg = scene.tree()
    starts, targets = scene.default_task()
    ep = start_episode(scene, scene.per_sim_configs(cfg, None, 1), cfg, "trajectory", starts, targets, np.arange(1))
    ep.sim.step(300)  # 0.3 s of the move with the valve as the reset left it: the carriage at rest mid-stroke
    ctl = ep.controllers["x"]
    ctl.st[0, tr.STILL] = 0.0  # not holding: the force loop and the flow inversion run
    assert isinstance(_jit.compiled(tr._update), _native.NativeCall)
    native_args, reference_args = copy.deepcopy(ctl._args()), copy.deepcopy(ctl._args())
    tr._update(*native_args)
    numba.njit(tr._update.py_func)(*reference_args)
    for a, b in zip(native_args, reference_args, strict=True):
        np.testing.assert_array_equal(a, b)
    assert native_args[-1][0, 0] != 0.0  # a demand was written (the test saw the inversion's result)


def test_a_loaded_function_returns_what_numbas_dispatcher_does_and_compiled_code_still_calls_it():
    """The flow law's rate (the trajectory's planning calls it): a number back through the row; a numba function
    calling it."""
    import numba

    from pneumanip.actuators import flow_inverse as fi

    rng = np.random.default_rng(3)
    P = np.abs(rng.normal(size=fi.NPLANT)) + 0.1
    P[fi.P_S], P[fi.P_E], P[fi.T_S] = 7e5, 1e5, 293.15
    args = (1.0, 3e5, 2.5e5, 1e-4, 2e-4, P)
    native, reference = fi.rate_at(*args), numba.njit(fi.rate_at.py_func)(*args)
    assert type(native) is float and native == reference and native != 0.0

    @numba.njit
    def twice(P):  # compiled code calling the (possibly native) function: numba's own dispatcher of it
        return 2.0 * fi.rate_at(1.0, 3e5, 2.5e5, 1e-4, 2e-4, P)

    assert twice(P) == 2.0 * reference


def test_a_native_call_passes_strided_transposed_and_empty_arrays_as_numba_does():
    """An array's address comes through its buffer where it is C-contiguous, else from numpy; oracle: numba's
    own dispatcher of the same function on the same arrays."""
    import numba

    from pneumanip._native import jit as _jit
    from pneumanip.actuators import sensors

    seeds = np.arange(6, dtype=np.uint64)
    sensors.gaussian(seeds, 1, 0, np.zeros((6, 3)))  # compiled (or loaded) for these kinds
    if not isinstance(_jit.compiled(sensors.gaussian), _jit_native_call()):
        pytest.skip("gaussian runs through numba here (not compiled ahead)")
    reference = numba.njit(sensors.gaussian.py_func)
    for make in (lambda: np.zeros((6, 3)), lambda: np.zeros((12, 3))[::2], lambda: np.zeros((3, 6)).T,
                 lambda: np.zeros((6, 6))[:, 1:4], lambda: np.zeros((0, 3))):
        ours, theirs = make(), make()
        n = ours.shape[0]
        sensors.gaussian(seeds[:n], 5, 1, ours)
        reference(seeds[:n], 5, 1, theirs)
        np.testing.assert_array_equal(ours, theirs)
        assert n == 0 or np.all(ours != 0.0)
    frozen = np.zeros((6, 3))
    frozen.flags.writeable = False
    with pytest.raises(TypeError, match="writeable float64\\[2\\]"):
        sensors.gaussian(seeds, 5, 1, frozen)


def _jit_native_call():
    from pneumanip._native.objects import NativeCall

    return NativeCall


def test_a_native_call_refuses_other_kinds_of_arguments():
    from pneumanip._native import objects as _native

    kinds = _native.call_types((np.zeros((2, 3)), 1, 0.5, np.zeros(4, np.uint64)))
    assert kinds == ("float64[2]", "int64", "float64", "uint64[1]")
    assert _native.call_types((np.zeros(3, np.float32),)) is None  # numba runs those itself
    assert _native.call_types((True,)) is None
    assert _native.call_types((np.zeros(3)[::-1].copy(order="C"), np.zeros((3, 3)).T)) == ("float64[1]",
                                                                                            "float64[2]")

    from pneumanip.actuators import sensors

    out = np.zeros((2, 3))
    sensors.gaussian(np.arange(2, dtype=np.uint64), 1, 0, out)  # compiled (or loaded) for these kinds
    call = sensors.gaussian
    if isinstance(call, _native.NativeCall):
        with pytest.raises(TypeError, match="argument 3 is float64\\[1\\]"):
            call(np.arange(2, dtype=np.uint64), 1, 0, np.zeros(3))
        with pytest.raises(TypeError):
            call(np.arange(2, dtype=np.uint64), 1.5, 0, out)  # a float where an integer goes


def test_the_digest_changes_with_the_package_sources_and_the_signature(monkeypatch):
    from pneumanip._native import objects as _native

    base = _native.digest("f", "void(intp)")
    assert _native.digest("f", "void(int64)") != base
    assert _native.digest("g", "void(intp)") != base
    monkeypatch.setattr(_native, "_sources", b"another package")
    assert _native.digest("f", "void(intp)") != base


def test_a_function_keeps_its_newest_objects_only(tmp_path):
    """Objects of older sources are removed as new ones are written, and a killed writer's temporary file once
    it is old; other functions' objects are not touched."""
    import time

    from pneumanip._native import build as _native_build

    folder = tmp_path / "native"
    folder.mkdir()
    for k in range(_native_build.KEEP + 3):
        for name in ("pkg.f", "pkg.g"):
            (folder / f"{name}-{k:024d}.json").write_text("{}")
            (folder / f"{name}-{k:024d}.o").write_bytes(b"\x7fELF")
        time.sleep(0.01)  # distinct modification times
    stale, fresh = folder / ".tmp-killed", folder / ".tmp-writing"
    stale.write_bytes(b"half"), fresh.write_bytes(b"half")
    os.utime(stale, (time.time() - 7200, time.time() - 7200))  # a process killed two hours ago
    _native_build._prune(folder, "pkg.f")
    assert not stale.exists() and fresh.exists()  # another process may still be writing the fresh one
    kept = sorted(p.stem for p in folder.glob("pkg.f-*.o"))
    assert kept == [f"pkg.f-{k:024d}" for k in range(3, _native_build.KEEP + 3)]  # the newest
    assert sorted(p.stem for p in folder.glob("pkg.f-*.json")) == kept
    assert len(list(folder.glob("pkg.g-*.o"))) == _native_build.KEEP + 3


def test_pneumanip_compile_runs_every_scene_under_each_controller_and_keeps_the_objects(two_runs):
    cache = two_runs[0]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-m", "pneumanip", "compile", "--json"], capture_output=True, text=True,
                         env=env, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    info = json.loads(out.stdout)
    from pneumanip.scenes import get_scene, scene_names

    want = [f"{n}/{c}" for n in scene_names() for c in get_scene(n).controllers if c != "replay"]
    assert info["runs"] == want
    assert "pneumanip.controllers.twophase._update" in info["loaded"]  # the module's first run wrote it
    assert info["objects"] == len(list((cache / "native").glob("*.o"))) >= 7


def test_compiling_ahead_reads_nothing_from_numbas_own_cache(tmp_path):
    """numba's cache keys on a function's own file, so a callee edited in another file would load stale: while
    objects are built, no numba function may load from it (numba's cache is warm here, ours empty)."""
    code = ("import json, numba.core.caching as caching\n"
            "from pneumanip._native import dispatchers\n"
            "loads = []\n"
            "real = caching.Cache.load_overload\n"
            "def load(self, sig, target):\n"
            "    got = real(self, sig, target)\n"
            "    loads.append((self._name, dispatchers._fresh, got is not None))\n"
            "    return got\n"
            "caching.Cache.load_overload = load\n"
            "from pneumanip.episode.loop import run\nfrom pneumanip.scenes import get_scene\n"
            "for c in ('servo', 'trajectory'):\n"
            "    assert run(get_scene('gantry'), controller=c, duration_s=0.01).error is None\n"
            "print(json.dumps(loads))")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(tmp_path)}
    for _ in range(2):  # the first fills numba's cache where it is empty (its functions outside the objects)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=900)
        assert out.returncode == 0, out.stderr[-2000:]
        env["PNEUMANIP_CACHE_DIR"] = str(tmp_path / "again")  # the second builds every object afresh again
    loads = json.loads(out.stdout.splitlines()[-1])
    assert list((tmp_path / "again" / "native").glob("*steps_with_mujoco*.o"))
    assert [name for name, fresh, _ in loads if fresh] == []


def test_threads_that_load_the_objects_at_once_get_the_same_runs(two_runs):
    """Four threads start gantry runs at once in a fresh process (its objects in the cache): one loads them
    (LLVM's linker is not thread-safe), every run equals the others, bit for bit."""
    code = ("import json, sys, threading\nfrom pneumanip.episode.loop import run\nfrom pneumanip.scenes import get_scene\n"
            "out = {}\nscene = get_scene('gantry')\n"
            "def one(k):\n"
            "    r = run(scene, controller='servo', duration_s=0.2)\n"
            "    out[k] = [float(m[0].final).hex() for m in r.metrics.values()]\n"
            "ts = [threading.Thread(target=one, args=(k,)) for k in range(4)]\n"
            "[t.start() for t in ts]; [t.join() for t in ts]\n"
            "print(json.dumps({'runs': out, 'numba': 'numba' in sys.modules}))")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(two_runs[0])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.splitlines()[-1])
    runs = list(got["runs"].values())
    assert len(runs) == 4 and all(r == runs[0] for r in runs) and not got["numba"]


def test_loaded_functions_raise_refuse_what_they_cannot_hold_and_see_arrays_reshaped(tmp_path):
    """Review findings, each against numba's own behaviour: an exception inside compiled code is raised, not
    swallowed with the last result left in place; code that needs numba's run-time environment is not kept
    as an object (loading one crashed); an array reshaped in place is read with its new shape. Twice: the
    process that compiles and the one that loads."""
    (tmp_path / "cases.py").write_text(CASES)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)]),
           "PNEUMANIP_CACHE_DIR": str(tmp_path / "cache")}
    runs = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", USE_CASES], capture_output=True, text=True, env=env,
                             timeout=600, cwd=tmp_path)
        assert out.returncode == 0, out.stderr[-2000:]
        runs.append(json.loads(out.stdout.splitlines()[-1]))
    a = np.arange(6.0).reshape(2, 3)
    want = [sum(a[i, j] * (i + 1) for i in range(2) for j in range(3))]
    a.shape = (3, 2)
    want.append(sum(a[i, j] * (i + 1) for i in range(3) for j in range(2)))
    for r in runs:
        assert r["checked"] == r["checked_with_value"] == "RuntimeError"
        assert r["checked_ok"] == r["checked_with_value_ok"] == 3.0
        assert r["total"] == want and want[0] != want[1]
    assert "cases.checked" in runs[1]["loaded"] and "cases.total" in runs[1]["loaded"]
    assert "cases.checked_with_value" not in runs[1]["loaded"]  # never written: compiled in every process
    assert not list((tmp_path / "cache" / "native").glob("cases.checked_with_value-*"))


def test_an_object_is_not_kept_when_a_callee_came_from_numbas_cache(two_runs, tmp_path):
    """A callee loaded from numba's cache before the build may be stale (numba keys it on its own file): the
    loop built then runs, but is not kept; it computes what the kept loop of a process that loaded nothing
    first does (the shared cache's, built so)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(tmp_path / "cache"),
           "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    first = ("from pneumanip._native import jit as _jit\nfrom pneumanip.actuators import _kernel as kernel\n"
             "_jit.compiled(kernel.step)\n")  # numba's cache now holds the layer's step
    run = ("from pneumanip.episode.loop import run\nfrom pneumanip.scenes import get_scene\n"
           "print(run(get_scene('gantry'), controller='servo', duration_s=0.05).metrics['x'][0].final.hex())\n")
    outs = []
    for code, cache in ((first, tmp_path / "cache"), (first + run, tmp_path / "cache"), (run, two_runs[0])):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**env, "PNEUMANIP_CACHE_DIR": str(cache)}, timeout=900)
        assert out.returncode == 0, out.stderr[-2000:]
        outs.append(out.stdout.split())
    assert list((tmp_path / "cache" / "native").glob("*steps_with_mujoco*.o")) == []  # built, not kept
    assert list((two_runs[0] / "native").glob("*steps_with_mujoco*.o")) and outs[1] == outs[2]


def test_the_digest_follows_numbas_settings_and_a_functions_own_file(monkeypatch, tmp_path):
    from pneumanip._native import objects as _native

    base = _native.digest("f", "void(intp)")
    monkeypatch.setenv("NUMBA_BOUNDSCHECK", "1")
    assert _native.digest("f", "void(intp)") != base  # bounds checks compiled in or not
    monkeypatch.delenv("NUMBA_BOUNDSCHECK")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert _native.digest("f", "void(intp)") == base  # where caches go changes no code
    assert _native.digest("f", "void(intp)", source="def f(): pass") != base
    from pneumanip.actuators import sensors

    assert _native.own_source(sensors.gaussian.py_func) == ""  # the package's files are in every digest
    assert "def test_the_digest_follows" in _native.own_source(test_the_digest_follows_numbas_settings_and_a_functions_own_file)
    assert _native.call_types((np.zeros(3, ">f8"),)) is None  # big-endian: numba itself refuses it


def test_a_stop_signal_while_numba_compiles_stops_the_command(tmp_path):
    """numba compiles through llvmlite's C callbacks, where a signal handler's exception is only printed:
    SIGTERM then stopped nothing (measured: the compile ran on and exited 0). It is raised again in Python
    code, so the command stops at once with 143, as at any other moment."""
    import signal
    import time

    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(tmp_path / "cache"),
           "NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # both empty: the command compiles for seconds
    p = subprocess.Popen([sys.executable, "-m", "pneumanip", "compile"], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    time.sleep(4)
    assert p.poll() is None  # still compiling
    p.send_signal(signal.SIGTERM)
    t = time.perf_counter()
    out, err = p.communicate(timeout=120)
    assert p.returncode == 143 and "stopped by SIGTERM" in err, (p.returncode, err[-1500:])
    assert time.perf_counter() - t < 10 and out == ""
