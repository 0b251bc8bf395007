"""``pneumanip sensitivity``: each assumption's ends, run as ``--set`` would run them."""

import json
import math

import pytest

from pneumanip.actuators import _kernel as kernel
from pneumanip.analysis.sensitivity import ASSUMPTIONS, sensitivity
from pneumanip.cli import main
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene


def test_each_end_is_the_run_with_that_value_set():
    """Second route: the table's cells equal runs with the assumption's value set by hand."""
    sc = get_scene("gantry")
    res = sensitivity(sc, controller="two-phase", duration_s=0.8, assumptions=ASSUMPTIONS[:1])
    a = res["assumptions"][0]
    r = run(sc, controller="two-phase", duration_s=0.8, overrides={"drives.x.thermo.heat_transfer_w_m2_k": 100.0})
    assert a["at_high"]["steady_state_error"] == r.metrics["x"][0].steady_state_error
    assert a["at_high"]["air_consumption_nl"] == float(r.air_nl[0])
    nominal = run(sc, controller="two-phase", duration_s=0.8).metrics["x"][0]
    assert res["nominal"]["steady_state_error"] == nominal.steady_state_error
    # heat exchange matters on the seed's controller's move: the ends differ from each other
    assert a["at_low"]["steady_state_error"] != a["at_high"]["steady_state_error"]


def test_the_cli_prints_one_json_object_with_every_assumption(capsys):
    assert main(["sensitivity", "tsiclon", "--duration", "0.3", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert [a["label"] for a in res["assumptions"]] == [a.label for a in ASSUMPTIONS]
    assert all("skipped" in a or {"at_low", "at_high"} <= set(a) for a in res["assumptions"])
    assert res["axis"] == "arm" and res["unit"] == "rad"


@pytest.mark.parametrize("C", [1e-8, 3e-10, 1e-30, 1e-200])
def test_an_edge_in_series_with_a_line_never_overflows(C):
    """``(C^-2 + C_line^-2)^-1/2``: exact for normal C, and -> C (no division by zero) for vanishing C."""
    inv2 = 1.0 / 8.5e-9**2
    got = kernel._series(C, inv2)
    want = C / math.sqrt(1.0 + inv2 * C * C)
    assert got == pytest.approx(want, rel=1e-15) and math.isfinite(got)
    if C > 1e-100:
        assert got == pytest.approx((C**-2 + inv2) ** -0.5, rel=1e-12)
