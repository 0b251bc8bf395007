"""The finite-difference linearisation of MuJoCo + layer serves any drive's axis: here a slide.

Oracles: closed forms of the carriage (``x'' = n (A_A p_A - A_B p_B) / M``) and of the
adiabatic chambers (``dp/dx_dot = -+k p n A / V``), and the flow law differenced over the same
opening step (:class:`~pneumanip.actuators.flow_inverse.FlowLaw` with gear 1).
"""

import numpy as np
import pytest
from conftest import slide_model

from pneumanip.actuators.air import K_AIR
from pneumanip.actuators.cylinders import origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.flow_inverse import FlowLaw, volumes_at_joint
from pneumanip.errors import ConfigError
from pneumanip.sim.linearisation import DELTA_S, linearise_drive

MASS_KG = 46.0
X_M = 0.6


@pytest.fixture(scope="module")
def slide():
    drive = PneumaticDrive("x", "x", origa_p210())
    model = slide_model(mass=MASS_KG, x0=X_M)
    return model, drive, linearise_drive(model, drive, "x", position=X_M)


def test_slide_linearisation_matches_the_closed_forms(slide):
    _, drive, lin = slide
    c = drive.cylinder
    va, vb = volumes_at_joint(drive, 1.0, X_M)
    pa, pb = drive.initial_pressures()
    np.testing.assert_allclose(lin.A[0, 2:], [c.count * c.area_a / MASS_KG, -c.count * c.area_b / MASS_KG], rtol=1e-3)
    np.testing.assert_allclose(lin.A[2:, 0], [-K_AIR * pa * c.count * c.area_a / va, K_AIR * pb * c.count * c.area_b / vb],
                               rtol=1e-3)
    assert lin.A[1, 0] == pytest.approx(1.0, rel=1e-4)
    np.testing.assert_array_equal(lin.x0, [0.0, X_M, pa, pb])


def test_slide_linearisation_input_matches_the_flow_law(slide):
    _, drive, lin = slide
    pa, pb = drive.initial_pressures()
    law = FlowLaw(drive, 1.0)
    hi = np.array(law.chamber_rates(np.array([DELTA_S]), pa, pb, X_M)).ravel()
    lo = np.array(law.chamber_rates(np.array([-DELTA_S]), pa, pb, X_M)).ravel()
    np.testing.assert_allclose(lin.B[2:, 0], (hi - lo) / (2 * DELTA_S), rtol=5e-3)


def test_position_and_angle_are_one_argument(slide):
    model, drive, _ = slide
    with pytest.raises(ConfigError, match=r"give the operating point as position or angle_rad \(one of them\)"):
        linearise_drive(model, drive, "x", position=X_M, angle_rad=X_M)
    with pytest.raises(ConfigError, match=r"give the operating point as position or angle_rad"):
        linearise_drive(model, drive, "x")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(joint="y"), r"joint 'y' not in the model \(joints: x\)"),
        (dict(qpos=np.zeros(3)), r"qpos must have shape \(1,\), got \(3,\)"),
        (dict(delta=(1e-3, 0.0, 20.0, 20.0)), r"delta must be 4 positive half-steps"),
    ],
)
def test_bad_arguments_raise(slide, kwargs, message):
    model, drive, _ = slide
    joint = kwargs.pop("joint", "x")
    with pytest.raises(ConfigError, match=message):
        linearise_drive(model, drive, joint, position=X_M, **kwargs)
