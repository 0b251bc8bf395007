"""Positioning accuracy of the gantry's X axis on the nonlinear plant, against the seed's figures.

The oracle is the seed's experiment (section 3.2): at most 0.3 mm steady-state
error, settled inside +-0.3 mm in under 0.5 s, on a 125 mm move. Where the
honest plant cannot meet a figure the test is a strict xfail that carries the
measured numbers: it turns red if the figure is ever met, so the record stays
true. The metrics themselves are checked against closed forms in test_metrics.
"""

import numpy as np
import pytest

from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene

SEED_BAND = 0.3e-3
SERVO_BAND = 0.05e-3
MOVES = [(0.1, 0.225), (0.2, 0.225), (0.225, 0.2), (0.05, 1.05), (1.05, 0.05), (0.6, 0.85), (0.9, 0.4), (0.3, 0.35)]
IDS = [f"{(t - s) * 1e3:+.0f}mm@{s * 1e3:.0f}" for s, t in MOVES]


def move(controller, start, target, duration=3.0, **kw):
    r = run(get_scene("gantry"), controller=controller, starts={"x": start}, targets={"x": target},
            duration_s=duration, **kw)
    assert r.error is None
    return r, r.metrics["x"][0]


@pytest.mark.xfail(strict=True, reason="measured: two-phase 125 mm move ends 8.5 mm off with 175 mm overshoot and "
                   "never settles in 3 s; the 46 kg carriage on the trapped air of a 1.2 m, 25 mm bore cylinder "
                   "is a 0.8 Hz spring with little damping, which P then PI cannot brake (see the gantry README)")
def test_two_phase_meets_the_seed_on_the_125mm_move():
    _, m = move("two-phase", 0.1, 0.225)
    assert m.steady_state_error <= SEED_BAND
    assert m.settling_time_s is not None and m.settling_time_s < 0.5


@pytest.mark.xfail(strict=True, reason="measured: steady-state errors of 3.8 to 36 mm over the eight moves")
def test_two_phase_steady_state_on_moves_of_25_to_1000mm():
    errs = [move("two-phase", s, t)[1].steady_state_error for s, t in MOVES]
    assert max(errs) <= SEED_BAND


def test_two_phase_does_switch_phase_at_80_percent_of_the_travel():
    """Oracle: the seed's rule, checked on the logged phase against the true position."""
    seen = []

    class Probe:
        def start(self, **kw):
            pass

        def log(self, sim, t, position, controllers):
            seen.append((float(position[0, 0]), float(controllers["x"].signals()["phase"][0])))

        def close(self):
            pass

    move("two-phase", 0.1, 0.225, duration=0.8, recorder=Probe())
    x, phase = np.array(seen).T
    k = int(np.argmax(phase == 2))
    assert phase[k - 1] == 1 and phase[k:].min() == 2  # latched
    covered = (x[k - 1] - 0.1) / 0.125
    assert 0.8 - 0.02 <= covered <= 0.8 + 0.02  # within one control period of the switch point


SERVO_UNMET: dict[tuple[float, float], str] = {}


@pytest.mark.parametrize("start, target", [
    pytest.param(s, t, marks=[pytest.mark.xfail(strict=True, reason=SERVO_UNMET[(s, t)])] if (s, t) in SERVO_UNMET
                 else []) for s, t in MOVES], ids=IDS)
def test_servo_steady_state_within_0_05mm(start, target):
    """Measured 0.006-0.028 mm over the eight moves."""
    _, m = move("servo", start, target)
    assert m.steady_state_error <= SERVO_BAND


@pytest.mark.parametrize("start, target", MOVES, ids=IDS)
def test_servo_within_the_seed_band_and_not_slower_than_two_phase(start, target):
    """The seed's band on every move, settled within 2.5 s (the README's figures: 1.0-2.3 s).

    The two-phase controller never settles on these moves (its own xfails), so "not slower" is
    asserted as: the servo settles and the two-phase either does not or does later.
    """
    r, m = move("servo", start, target)
    assert m.steady_state_error <= SEED_BAND
    assert m.settling_time_s is not None and m.settling_time_s <= 2.5
    _, m2 = move("two-phase", start, target)
    assert m2.settling_time_s is None or m.settling_time_s <= m2.settling_time_s


def test_servo_is_robust_to_payload_supply_and_friction():
    """Payload 23-60 kg, supply 5-7 bar, friction x0.5-1.5 (the scene's variations), six seeds, in one batch."""
    vary = {"payload_kg": np.array([23.0, 60.0, 46.0, 23.0, 60.0, 46.0]),
            "drives.x.supply_gauge_pa": np.array([5e5, 7e5, 6e5, 7e5, 5e5, 6e5]),
            "friction_scale": np.array([0.5, 1.5, 1.0, 1.5, 0.5, 1.0])}
    r = run(get_scene("gantry"), controller="servo", duration_s=3.0, nsim=6, seeds=np.arange(6) + 100, vary=vary)
    errs = np.array([m.steady_state_error for m in r.metrics["x"]])
    assert r.error is None
    assert errs.max() <= SEED_BAND, errs


def test_other_axes_hold_their_end_stops_during_the_move():
    r, _ = move("servo", 0.1, 0.225, duration=1.0)
    for axis in ("y", "z", "rot", "grip"):
        m = r.metrics[axis][0]
        assert m.steady_state_error <= get_scene("gantry").axis(axis).band, axis


@pytest.mark.xfail(strict=True, reason="measured: the two-phase controller misses 0.3 mm even at nominal payload, "
                   "supply and friction (8.5 mm on the 125 mm move)")
def test_two_phase_is_robust_to_payload_supply_and_friction():
    vary = {"payload_kg": np.array([23.0, 60.0, 46.0]), "drives.x.supply_gauge_pa": np.array([5e5, 7e5, 6e5]),
            "friction_scale": np.array([0.5, 1.5, 1.0])}
    r = run(get_scene("gantry"), controller="two-phase", duration_s=3.0, nsim=3, seeds=np.arange(3) + 100,
            vary=vary)
    assert max(m.steady_state_error for m in r.metrics["x"]) <= SEED_BAND
