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


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("hatchling") is None,
                    reason="hatchling is not installed (the test extra has it); the test builds without downloading")
def test_the_wheel_holds_py_typed_the_license_and_every_mjcf_file(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(ROOT),
                    "-w", str(tmp_path)], check=True, capture_output=True)
    (wheel,) = tmp_path.glob("pneumanip-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    version = PYPROJECT["project"]["version"]
    assert "pneumanip/py.typed" in names and f"pneumanip-{version}.dist-info/licenses/LICENSE" in names
    mjcf = {str(p.relative_to(ROOT)) for p in (ROOT / "pneumanip" / "mjcf").rglob("*")
            if p.is_file() and p.suffix in (".xml", ".md")}
    assert mjcf and mjcf <= names, mjcf - names
    meta = zipfile.ZipFile(wheel).read(f"pneumanip-{version}.dist-info/METADATA").decode()
    assert "License-Expression: Apache-2.0" in meta and "Classifier: Typing :: Typed" in meta
