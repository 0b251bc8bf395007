"""The package as it is installed: its version, ``python -m pneumanip``, and what its wheel holds.

Oracles: pyproject.toml (the one source of the version), the installed distribution's metadata, the
source tree's files (every MJCF folder's files must be in the wheel).
"""

import importlib.util
import subprocess
import sys
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

import pneumanip
from pneumanip.cli import main

ROOT = Path(__file__).parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_version_prints_the_metadata_version_which_is_pyprojects(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"pneumanip {metadata.version('pneumanip')}\n"
    assert metadata.version("pneumanip") == PYPROJECT["project"]["version"] == pneumanip.__version__


def test_python_m_pneumanip_is_the_command():
    out = subprocess.run([sys.executable, "-m", "pneumanip", "--version"], capture_output=True, text=True,
                         cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": ""})
    assert out.returncode == 0 and out.stdout == f"pneumanip {PYPROJECT['project']['version']}\n", out.stderr


def test_the_license_is_apache_2_in_full_and_pyproject_says_so():
    text = (ROOT / "LICENSE").read_text()
    assert text.lstrip().startswith("Apache License\n") and "END OF TERMS AND CONDITIONS" in text
    assert PYPROJECT["project"]["license"] == "Apache-2.0" and PYPROJECT["project"]["license-files"] == ["LICENSE"]
    assert "urls" not in PYPROJECT["project"]  # no public address: none invented


_needs_hatchling = pytest.mark.skipif(importlib.util.find_spec("hatchling") is None,
                                     reason="hatchling is not installed (the test extra has it); the test builds "
                                            "without downloading")
_wheels: dict = {}


def _wheel(tmp_path_factory_dir: Path) -> Path:
    """The wheel built from the source tree in this environment (once per test session)."""
    if "wheel" not in _wheels:
        subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(ROOT),
                        "-w", str(tmp_path_factory_dir)], check=True, capture_output=True)
        (_wheels["wheel"],) = tmp_path_factory_dir.glob("pneumanip-*.whl")
    return _wheels["wheel"]


@pytest.mark.slow
@_needs_hatchling
def test_the_wheel_holds_py_typed_the_license_and_every_mjcf_file(tmp_path):
    wheel = _wheel(tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    version = PYPROJECT["project"]["version"]
    assert "pneumanip/py.typed" in names and f"pneumanip-{version}.dist-info/licenses/LICENSE" in names
    mjcf = {str(p.relative_to(ROOT)) for p in (ROOT / "pneumanip" / "mjcf").rglob("*")
            if p.is_file() and p.suffix in (".xml", ".md")}
    assert mjcf and mjcf <= names, mjcf - names
    meta = zipfile.ZipFile(wheel).read(f"pneumanip-{version}.dist-info/METADATA").decode()
    assert "License-Expression: Apache-2.0" in meta and "Classifier: Typing :: Typed" in meta


@pytest.mark.slow
@_needs_hatchling
def test_the_wheel_ships_the_kernels_compiled_ahead_and_a_fresh_install_runs_them_without_numba(tmp_path):
    """hatch_build.py: the objects for the generic CPU inside, the wheel tagged for this Python and platform; a
    venv with the wheel (its dependencies from this environment) runs the gantry from them, numba never imported,
    bit for bit as the source tree's run here (compiled, or loaded from this user's cache)."""
    import json
    import os

    wheel = _wheel(tmp_path)
    assert wheel.name.endswith(f"-cp{sys.version_info[0]}{sys.version_info[1]}-"
                               f"cp{sys.version_info[0]}{sys.version_info[1]}-linux_x86_64.whl") or \
        "linux" not in sys.platform
    z = zipfile.ZipFile(wheel)
    notes = [json.loads(z.read(n)) for n in z.namelist() if n.startswith("pneumanip/_ahead/") and n.endswith(".json")]
    assert {"pneumanip.actuators._kernel.steps_with_mujoco", "pneumanip.controllers.twophase._update"} <= \
        {n["function"] for n in notes}
    assert {n["cpu"] for n in notes} == {"generic"}
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp_path / "venv")], check=True)
    venv_python = tmp_path / "venv" / "bin" / "python"
    site = subprocess.run([str(venv_python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)  # what pip does with a wheel's files
    import sysconfig

    Path(site, "zz_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")  # this environment's packages
    code = ("import json, sys\nfrom pneumanip._native import objects as _native\nfrom pneumanip.episode.loop import run\n"
            "from pneumanip.scenes import get_scene\n"
            "r = run(get_scene('gantry'), duration_s=0.5)\n"
            "print(json.dumps({'x': float(r.metrics['x'][0].final).hex(), 'numba': 'numba' in sys.modules,"
            " 'from': sorted({p.parent.name for p in _native.loaded.values()}), 'at': _native.__file__}))")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PNEUMANIP_CACHE_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "empty-cache")
    out = subprocess.run([str(venv_python), "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    installed = json.loads(out.stdout.splitlines()[-1])
    assert installed["at"].startswith(site) and installed["from"] == ["_ahead"] and not installed["numba"]
    from pneumanip.episode.loop import run
    from pneumanip.scenes import get_scene

    assert installed["x"] == float(run(get_scene("gantry"), duration_s=0.5).metrics["x"][0].final).hex()
