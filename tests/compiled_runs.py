"""Runs in a fresh process against a given cache of compiled kernels (tests/native): the code, the cases module."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]

RUN = """
import json, sys
from pneumanip._native import objects as _native
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene
out = {}
for scene, controller in (("gantry", "two-phase"), ("gantry", "servo"), ("gantry", "trajectory"),
                          ("tsiclon", "lqr"), ("tsiclon", "lqr-observer")):
    r = run(get_scene(scene), controller=controller, duration_s=0.3, trajectory=False)
    assert r.error is None, r.error
    out[controller] = [float(v).hex() for m in r.metrics.values() for v in (m[0].final, m[0].overshoot)]
out["numba"] = "numba" in sys.modules
out["loaded"] = sorted(_native.loaded)
print(json.dumps(out))
"""
"""A run of each controller whose run path is compiled ahead; prints its end state's bits and what loaded."""


CASES = '''
import numpy as np
from pneumanip._native.jit import njit

@njit(cache=True, any_layout=True)
def checked(x, n):
    if n < 0:
        raise ValueError("negative n")
    return x[0] * n

@njit(cache=True, any_layout=True)
def checked_with_value(x, n):  # its exception carries a value: its code reads numba's run-time environment
    if n < 0:
        raise ValueError("negative n", n)
    return x[0] * n

@njit(cache=True, any_layout=True)
def total(a):
    s = 0.0
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            s += a[i, j] * (i + 1)
    return s
'''
"""A module of compiled functions outside the package, each a case of what a loaded object must not get wrong:
its cache fills in a second, where the package's takes some 25 s."""

USE_CASES = """
import json, sys
import numpy as np
import cases
from pneumanip._native import objects as _native
out = {}
for f in (cases.checked, cases.checked_with_value):
    try:
        f(np.ones(2), -1)
        out[f.__name__] = "returned"
    except RuntimeError as e:
        out[f.__name__] = "RuntimeError"
    out[f.__name__ + "_ok"] = f(np.ones(2), 3)
a = np.arange(6.0).reshape(2, 3)
out["total"] = [cases.total(a)]
a.shape = (3, 2)  # reshaped in place: the same object, other shape
out["total"].append(cases.total(a))
out["loaded"] = sorted(_native.loaded)
print(json.dumps(out))
"""
"""Calls of :data:`CASES` (imported as ``cases``): what each returned or raised, and what was loaded."""


def run_in(cache: Path, code: str = RUN, *, env: dict | None = None) -> tuple[dict, str]:
    """``code`` in a fresh interpreter with ``cache`` as its cache of compiled kernels: its last line of output
    as JSON, and its standard error."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(cache), **(env or {})}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=900)
    assert out.returncode == 0, (out.returncode, out.stderr[-3000:])
    return json.loads(out.stdout.splitlines()[-1]), out.stderr
