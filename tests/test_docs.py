"""The docs say what the code does: the actuators README's parameter tables are the code's defaults, the
README's quickstart runs as written, its links lead to pages that exist, and the site builds without warnings."""

import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.plumbing import Cushion, EndDamper, FlowControlValve, Reservoir
from pneumanip.actuators.sensors import Encoder, FlowSensor, PressureSensor
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve, ProportionalValve

ROOT = Path(__file__).parents[1]
README = (ROOT / "pneumanip" / "actuators" / "README.md").read_text()


@pytest.mark.parametrize("cls", [PneumaticDrive, Cylinder, ProportionalValve, OnOffValve, Tube, Friction,
                                 Thermodynamics, Encoder, PressureSensor, FlowControlValve, Cushion, EndDamper,
                                 Reservoir, FlowSensor], ids=lambda c: c.__name__)
def test_every_default_in_the_readme_is_the_codes(cls):
    section = README.split(f"### `{cls.__name__}`")[1].split("### ")[0]
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            assert f"| `{f.name}` | {f.default!r} |" in section, f.name
        else:
            assert f"| `{f.name}` |" in section, f.name


MAIN_README = (ROOT / "README.md").read_text()


def test_the_readme_is_a_page_with_the_two_commands():
    assert len(MAIN_README.splitlines()) <= 250
    assert "make demo" in MAIN_README and "make test" in MAIN_README


def test_the_readme_links_lead_to_files():
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", MAIN_README)
    assert links
    missing = [link for link in links if not link.startswith("http") and not (ROOT / link).exists()]
    assert not missing


def test_the_readme_quickstart_runs_as_written():
    """The README's Python quickstart: the servo settles the gantry's X axis on 300 mm."""
    code = MAIN_README.split("## Quickstart")[1].split("```python")[1].split("```")[0]
    space: dict = {}
    exec(code, space)
    m = space["m"]
    assert m.settling_time_s is not None and m.steady_state_error < 0.3e-3


def test_the_site_builds_without_warnings(tmp_path):
    """``mkdocs build --strict`` (what ``make docs`` runs): every nav page exists, every link and anchor
    resolves, and the API pages' docstrings parse."""
    pytest.importorskip("mkdocs", reason="mkdocs is not installed: pip install -e '.[docs]'")
    pytest.importorskip("material", reason="mkdocs-material is not installed: pip install -e '.[docs]'")
    pytest.importorskip("mkdocstrings_handlers.python",
                        reason="mkdocstrings-python is not installed: pip install -e '.[docs]'")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "site" / "api" / "episode" / "index.html").read_text().count("RunResult") > 0
