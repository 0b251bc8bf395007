"""What each command imports: listing scenes loads no kernel, numba, MuJoCo, numpy or scene; a gantry run no python-control.

The oracle is the interpreter's own ``sys.modules`` in a fresh process after the command's work.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]


def _modules_after(code: str, **environ) -> set[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), **environ}
    out = subprocess.run([sys.executable, "-c", code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, env=env, check=True, timeout=300)
    return set(json.loads(out.stdout.splitlines()[-1]))


def _prefixed(modules: set[str], *prefixes: str) -> list[str]:
    return sorted(m for m in modules if any(m == p or m.startswith(p + ".") for p in prefixes))


def test_listing_scenes_imports_no_kernel_numba_mujoco_numpy_or_scene(tmp_path):
    """The first listing looks the scenes up and keeps what they give in the user cache; later ones read it."""
    code = ("from pneumanip.cli import main\n"
            "import contextlib, io\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n"
            "    code = main(['scenes', '--json'])\n"
            "assert code == 0, code\n"
            "print(out.getvalue())")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(tmp_path)}
    runs = []
    for k in range(3):
        if k == 2:  # a damaged kept listing: looked up again (and kept anew beside older sources' listings)
            (kept,) = tmp_path.glob("listing-*.json")
            kept.write_text('{"scenes": [')
            for n in range(6):
                old = tmp_path / f"listing-old{n}.json"
                old.write_text("[]")
                os.utime(old, (1e9 + n, 1e9 + n))
        lines = subprocess.run([sys.executable, "-c", code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"],
                               capture_output=True, text=True, env=env, check=True, timeout=300).stdout.splitlines()
        runs.append((json.loads(lines[0]), set(json.loads(lines[-1]))))
    assert "pneumanip.scenes.gantry" in runs[0][1]  # the first looked them up
    assert _prefixed(runs[1][1], "numba", "mujoco", "numpy", "scipy", "control", "pneumanip.actuators",
                     "pneumanip.controllers", "pneumanip.scenes.base", "pneumanip.sim.simulation") == []
    # both listed them as the scenes themselves give them (looked up here, in this process)
    from pneumanip import registry
    from pneumanip.scenes import get_scene, listing, scene_names

    registry.reload_plugins()
    assert not registry._from_plugins
    want = [listing(get_scene(n)) for n in scene_names()]
    assert runs[0][0] == runs[1][0] == runs[2][0] == {"scenes": want}
    # the third run wrote its listing again and kept the four newest: its own and the three newest older ones
    assert sorted(p.name for p in tmp_path.glob("listing-*.json") if "old" in p.name) == [
        "listing-old3.json", "listing-old4.json", "listing-old5.json"]
    assert "pneumanip.scenes.gantry" in runs[2][1]


def test_the_package_and_the_command_line_import_no_metadata_or_numpy_until_asked_for_the_version():
    mods = _modules_after("import pneumanip, pneumanip.cli\n"
                          "assert 'importlib.metadata' not in __import__('sys').modules\n"
                          "import tomllib\n"
                          "want = tomllib.load(open(r'%s', 'rb'))['project']['version']\n"
                          "assert pneumanip.__version__ == want, (pneumanip.__version__, want)" % (ROOT / "pyproject.toml"))
    assert _prefixed(mods, "numpy", "numba", "mujoco", "pneumanip.registry", "pneumanip.scenes") == []
    assert "importlib.metadata" in mods  # asked for the version, it looked it up


def test_a_gantry_run_imports_no_python_control_or_scipy_signal():
    mods = _modules_after("from pneumanip.episode.loop import run\n"
                          "from pneumanip.scenes import get_scene\n"
                          "for c in ('two-phase', 'servo', 'trajectory'):\n"
                          "    r = run(get_scene('gantry'), controller=c, duration_s=0.01, trajectory=False)\n"
                          "    assert r.error is None and r.steps > 0, r.error")
    assert _prefixed(mods, "control", "scipy.signal", "pneumanip.controllers.arm.observers", "pneumanip.linearise") == []
    assert "pneumanip.actuators._kernel" in mods  # it did run


def test_a_tsiclon_run_imports_no_python_control_or_matplotlib():
    mods = _modules_after("from pneumanip.episode.loop import run\n"
                          "from pneumanip.scenes import get_scene\n"
                          "r = run(get_scene('tsiclon'), duration_s=0.01, trajectory=False)\n"
                          "assert r.error is None and r.steps > 0, r.error")
    assert _prefixed(mods, "control", "matplotlib", "scipy.signal") == []
    assert "pneumanip.controllers.arm.regulator" in mods  # it did run


def test_a_lazy_kernel_is_numbas_own_after_its_first_call():
    """pneumanip._native.jit: the dispatcher that runs is numba's, with its py_func, and gives the Python function's result."""
    import numba

    from pneumanip._native import jit as _jit
    from pneumanip.actuators import sensors

    assert sensors.quantise.py_func(0.123456, 0.01) == _jit.compiled(sensors.quantise)(0.123456, 0.01)
    assert isinstance(sensors.quantise, numba.core.registry.CPUDispatcher)  # the module's name was rebound


def test_the_compiled_mujoco_loop_works_when_numba_started_before_the_kernel_was_imported():
    # a test module (or user code) that touches a lazy kernel first starts numba; the single-simulation loop
    # that calls MuJoCo's C mj_step must still bind MuJoCo before numba compiles or loads it
    code = ("import pneumanip._native.jit as J; J.ready()\n"
            "from pneumanip.episode.loop import run; from pneumanip.scenes.gantry import Gantry\n"
            "r = run(Gantry(), controller='servo', duration_s=0.05)\n"
            "print(r.metrics['x'][0].final)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert abs(float(out.stdout.split()[-1]) - 0.1) < 0.01  # started at 100 mm, 50 ms of a move


def test_the_command_loads_no_opengl_binding_unless_the_user_asks_for_one():
    """``import mujoco`` loads glfw for its offscreen renderer, which no command uses; MUJOCO_GL set is kept."""
    code = ("import os, sys\n"
            "os.environ.pop('MUJOCO_GL', None) if os.environ.get('KEEP') != '1' else None\n"
            "sys.argv = ['pneumanip', 'run', 'gantry', '--duration', '0.01', '--no-progress']\n"
            "from pneumanip.cli import main\n"
            "assert main() == 0")
    mods = _modules_after(code)
    assert "glfw" not in mods and "mujoco" in mods
    assert "glfw" in _modules_after(code, KEEP="1", MUJOCO_GL="glfw")  # the user's choice


def test_a_mujoco_gl_mujoco_refuses_is_one_line_and_exit_2():
    """The oracle: importing mujoco itself refuses the value (with a traceback); the command says so in one line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "bogus"}
    assert subprocess.run([sys.executable, "-c", "import mujoco"], env=env, capture_output=True).returncode != 0
    out = subprocess.run([sys.executable, "-m", "pneumanip", "run", "gantry", "--duration", "0.01", "--no-progress"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "MUJOCO_GL='bogus'" in out.stderr
    env["MUJOCO_GL"] = "EGL"  # any case, as mujoco reads it
    assert subprocess.run([sys.executable, "-m", "pneumanip", "scenes"], env=env, capture_output=True).returncode == 0


@pytest.mark.parametrize("kept", ["{}", "[]", '[{"name": 5}]', '[{"name": "gantry"}]', '"gantry"'],
                         ids=["object", "empty", "wrong-type", "missing-keys", "string"])
def test_a_kept_listing_of_the_wrong_shape_is_listed_again(tmp_path, kept):
    """Valid JSON that is not a listing this package wrote: ignored, the scenes listed from themselves."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PNEUMANIP_CACHE_DIR": str(tmp_path)}
    code = "from pneumanip.cli import main\nraise SystemExit(main(['scenes', '--json']))\n"
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert first.returncode == 0, first.stderr
    (listing,) = tmp_path.glob("listing-*.json")
    listing.write_text(kept)
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert again.returncode == 0 and again.stdout == first.stdout, again.stderr[-2000:]
