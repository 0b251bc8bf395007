"""The figures the pages quote are the ones the runs give.

Each claim is found on its page by a pattern that captures its numbers; the oracle is the page itself: the run
it describes, made here, must round to the digits the page prints (one unit of the last digit either way). A
failure names the page, the sentence and the figure the run gives, so the page can be corrected.
"""

import re
from pathlib import Path

import numpy as np
import pytest

from pneumanip.episode import run
from pneumanip.scenes import get_scene
from pneumanip.testing import RequirementFailed, assert_settles
from pneumanip.testing.plugin import run_scene

ROOT = Path(__file__).resolve().parents[1]
NUMBER = r"([0-9]+(?:\.[0-9]+)?)"


def page(name: str) -> str:
    return " ".join((ROOT / name).read_text().split())  # sentences run across lines


def shown(text: str, pattern: str, name: str) -> list[str]:
    """The numbers ``pattern`` (``{}`` for each) captures in ``text``: the claim must be on the page."""
    m = re.search(re.escape(pattern).replace(r"\{\}", NUMBER), text)
    assert m, f"{name}: no sentence matching {pattern!r}"
    return list(m.groups())


def agrees(printed: str, measured: float) -> bool:
    """``measured`` rounds to ``printed`` within one unit of its last digit."""
    digits = len(printed.split(".")[1]) if "." in printed else 0
    return abs(float(printed) - measured) <= 1.0001 * 10.0**-digits


@pytest.fixture(scope="module")
def gantry_3s():
    """The gantry's 125 mm move for 3 s under the servo and the seed's two-phase controller (the pictures' runs)."""
    scene = get_scene("gantry")
    out = {}
    for controller in ("servo", "two-phase"):
        r = run(scene, controller=controller, seed=0, duration_s=3.0, trajectory=True)
        x = np.asarray(r.position)[:, 0, 0]
        out[controller] = (r.metrics["x"][0], np.asarray(r.t), x)
    return out


@pytest.mark.parametrize("name", ["README.md", "docs/scenes.md"])
def test_the_servo_and_two_phase_figures_beside_the_recording_are_the_runs(name, gantry_3s):
    text = page(name)
    servo, _, _ = gantry_3s["servo"]
    two_phase, _, _ = gantry_3s["two-phase"]
    settle, hold = shown(text, "settles into the {} mm band in {} s and holds {} µm", name)[1:] if name == "README.md" \
        else shown(text, "settles into the band in {} s and holds {} µm", name)
    (over,) = shown(text, "overshoots by {} mm", name)
    for printed, value, what in ((settle, servo.settling_time_s, "servo settling, s"),
                                 (hold, servo.steady_state_error * 1e6, "servo hold, um"),
                                 (over, two_phase.overshoot * 1e3, "two-phase overshoot, mm")):
        assert agrees(printed, value), f"{name}: {what} printed {printed}, the run gives {value:.4g}"


def test_the_scenes_page_tells_the_two_phase_run_as_it_goes(gantry_3s):
    """Where the seed's controller switches to PI, where the carriage stops and how far off it ends."""
    name = "docs/scenes.md"
    text = page(name)
    metrics, t, x = gantry_3s["two-phase"]
    switch = int(np.argmax(x >= 0.1 + 0.8 * 0.125))  # 80 % of the travel from 100 mm
    speed = np.gradient(x, t)[switch]
    at, moving = shown(text, "at 80 % of the travel ({} mm, moving at {} m/s)", name)
    later, peak = shown(text, "which stops it only {} mm later, at {} mm", name)
    (off,) = shown(text, "in stick-slip jumps, {} mm off the target after 3 s", name)
    for printed, value, what in ((at, x[switch] * 1e3, "switch position, mm"), (moving, speed, "speed there, m/s"),
                                 (later, (x.max() - x[switch]) * 1e3, "run-out after the switch, mm"),
                                 (peak, x.max() * 1e3, "where it stops, mm"),
                                 (off, metrics.steady_state_error * 1e3, "error after 3 s, mm")):
        assert agrees(printed, value), f"{name}: {what} printed {printed}, the run gives {value:.4g}"


def test_the_testing_page_shows_the_trajectory_figure_and_the_failure_as_they_come():
    name = "docs/testing.md"
    raw = (ROOT / name).read_text()
    settle, error = shown(page(name), "`trajectory` passes: it settles in {} s to {} mm", name)
    passing = run_scene("gantry", controller="trajectory", duration_s="1s")
    m = passing.metrics["x"][0]
    assert agrees(settle, m.settling_time_s), f"{name}: settling printed {settle}, the run gives {m.settling_time_s}"
    assert agrees(error, m.steady_state_error * 1e3), f"{name}: error printed {error}, the run gives {m.steady_state_error}"

    failing = run_scene("gantry", controller="two-phase", duration_s="1s")
    with pytest.raises(RequirementFailed) as info:
        assert_settles(failing, "x", band="0.3mm", within="0.5s", overshoot="0.3mm")
    block = [line[len("E") :].strip() for line in raw.splitlines() if line.startswith("E   ")]
    want = [line.strip() for line in str(info.value).splitlines()]
    head = "pneumanip.testing.assertions.RequirementFailed: "
    assert block[0].startswith(head)
    got = [block[0][len(head) :], *block[1:]]
    assert len(got) == len(want), f"{name}: the failure shown has {len(got)} lines, the assertion gives {len(want)}"
    for printed, message in zip(got, want, strict=True):
        words, numbers = re.split(NUMBER, printed)[::2], re.findall(NUMBER, printed)
        assert words == re.split(NUMBER, message)[::2], f"{name}: shown {printed!r}, the assertion says {message!r}"
        assert all(agrees(a, float(b)) for a, b in zip(numbers, re.findall(NUMBER, message), strict=True)), \
            f"{name}: shown {printed!r}, the assertion says {message!r}"


@pytest.mark.parametrize("name, claim", [
    ("README.md", "lift.rrd # settles in {} s to {} mm"),
    ("docs/scenes.md", "lift.rrd # settles in {} s to {} mm"),
    ("examples/lift/README.md", "Measured (`pneumanip run examples/lift/lift.toml`): settles in {} s to {} mm"),
])
def test_the_shipped_examples_settle_as_the_pages_say(name, claim):
    text = page(name)
    settle, error = shown(text, claim, name)
    lift = run_scene(ROOT / "examples" / "lift" / "lift.toml").metrics["lift"][0]
    assert agrees(settle, lift.settling_time_s), f"{name}: lift settling printed {settle}, the run gives {lift.settling_time_s}"
    assert agrees(error, lift.steady_state_error * 1e3), f"{name}: lift error printed {error}, the run gives {lift.steady_state_error}"
    if name == "docs/scenes.md":
        band, by = shown(text, "both joints inside {} deg by {} s", name)
        arm = run_scene(ROOT / "examples" / "arm" / "arm.toml")
        for joint in ("shoulder", "elbow"):
            m = arm.metrics[joint][0]
            assert m.steady_state_error <= np.radians(float(band)), f"{name}: {joint} ends {np.degrees(m.steady_state_error):.3f} deg off"
            assert m.settling_time_s is not None and m.settling_time_s <= float(by) + 0.05, \
                f"{name}: {joint} settles in {m.settling_time_s} s, the page says by {by} s"
