"""Shared helpers for the tests: small inline models and drives."""

import mujoco
import numpy as np
import pytest

from pneumanip.actuators.chamber import Thermodynamics
from pneumanip.actuators.cylinders import origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.valves import ProportionalValve

SEED_ARM = dict(
    piston_area_m2=np.pi * 0.016**2,  # a 32 mm bore
    lever_m=0.03,
    mass_kg=3.0,
    arm_length_m=0.6,
    pressure_pa=4e5,
    volume_m3=8e-5,
)
"""Plausible Tsiclon numbers for the seed's third-order model (the LQR and observer tests)."""

SLIDE_XML = """
<mujoco>
  <option timestep="{dt}"/>
  <worldbody>
    <body name="carriage">
      <joint name="x" type="slide" axis="1 0 0" range="0 {stroke}" solreflimit="0.004 1"
             solimpfriction="0.99 0.999 0.001"
             stiffness="{stiffness}" springref="{springref}"/>
      <geom type="box" size="0.05 0.05 0.02" mass="{mass}" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="x" joint="x"/></actuator>
  <keyframe><key name="home" qpos="{x0}"/></keyframe>
</mujoco>
"""


def slide_model(*, dt=1e-3, stroke=1.2, mass=46.0, x0=0.3, stiffness=0.0, springref=0.0) -> mujoco.MjModel:
    """A carriage on a slide joint with a motor: the smallest pneumatic axis."""
    return mujoco.MjModel.from_xml_string(
        SLIDE_XML.format(dt=dt, stroke=stroke, mass=mass, x0=x0, stiffness=stiffness, springref=springref)
    )


def quiet_valve(**kw) -> ProportionalValve:
    """The seed's valve without leakage, dither or hysteresis: ideal for closed forms."""
    return ProportionalValve(**{"leakage_lpm": 0.0, "dither_amplitude_ma": 0.0, "hysteresis_ma": 0.0, **kw})


@pytest.fixture
def x_drive() -> PneumaticDrive:
    """The X axis for closed forms: the seed's valve without leakage, dither or hysteresis, adiabatic chambers."""
    return PneumaticDrive("x", "x", origa_p210(), valve=quiet_valve(), thermo=Thermodynamics(model="adiabatic"))


def pneumanip_command(*args: str) -> list[str]:
    """The ``pneumanip`` command as a new user runs it: this interpreter, this environment (PYTHONPATH)."""
    import sys

    return [sys.executable, "-m", "pneumanip", *args]


def cli(*args: str, timeout: float = 300, **kw):
    """Run ``pneumanip ARGS`` in a subprocess; the CompletedProcess (text stdout and stderr)."""
    import subprocess

    return subprocess.run(pneumanip_command(*args), stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=timeout, **kw)


def one_line(stderr: str, *, warnings: bool = False) -> str:
    """The single line of ``stderr`` (asserting there is exactly one and no traceback); ``warnings``:
    besides the run's ``pneumanip: warning:`` lines (an axis that never settled, ...)."""
    lines = stderr.strip().splitlines()
    if warnings:
        lines = [line for line in lines if not line.startswith("pneumanip: warning: ")]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


@pytest.fixture(scope="session")
def two_runs(tmp_path_factory):
    """A cache of compiled kernels filled by a run of every controller (tests/native: a cold build of the loop
    takes some 25 s, so each test that needs a filled cache copies this one). The run compiled by numba into a
    cache folder that did not exist, then the same run loading what the first wrote: ``(folder, compiled, loaded)``."""
    from compiled_runs import run_in

    cache = tmp_path_factory.mktemp("native-cache") / "pneumanip"
    return cache, run_in(cache)[0], run_in(cache)[0]
