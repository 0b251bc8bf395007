"""The gantry's X axis meets the seed's figure: the 125 mm move settles into 0.3 mm within 0.5 s.

Run with ``pytest examples/pytest``; ``CONTROLLER=two-phase pytest examples/pytest`` tests the seed's own
controller instead, which fails with the figures and a picture of its step response in ``.pneumanip-artifacts/``.
"""

import os

import pytest

from pneumanip.testing import assert_settles, assert_sweep

CONTROLLER = os.environ.get("CONTROLLER", "trajectory")
"""The controller under test (assumed: the gantry's best, ``trajectory``)."""


def test_the_125mm_move_settles_into_0_3mm_within_half_a_second(pneumanip_run):
    result = pneumanip_run("gantry", controller=CONTROLLER, duration_s="1s")  # x from 100 mm to 225 mm
    assert_settles(result, "x", band="0.3mm", within="0.5s", overshoot="0.3mm")


@pytest.mark.pneumanip_seeds(2)  # pytest --pneumanip-seeds 8: over eight seeds of the encoder and valve noise
def test_a_longer_move_settles_whatever_the_noise(pneumanip_run):
    result = pneumanip_run("gantry", controller=CONTROLLER, duration_s="1.5s", targets={"x": "500mm"})
    assert_settles(result, "x", band="0.3mm", within="1s")


def test_95_percent_of_payloads_and_supplies_end_within_0_05mm(pneumanip_sweep):
    runs = pneumanip_sweep("gantry", controller=CONTROLLER, n=16, duration_s="1.5s", seed=1,
                           vary={"payload_kg": "uniform:23kg:60kg", "drives.x.supply_gauge_pa": "uniform:5bar:7bar"})
    assert_sweep(runs, "x.steady_state_error", percentile=95, below="0.05mm")
    assert_sweep(runs, "x.settling_time_s", percentile=95, below="1s")
