"""Metrics against closed forms of sampled analytic responses."""

import math

import numpy as np
import pytest

from pneumanip.episode.metrics import move_metrics, settling_time


def test_settling_of_an_exponential_is_tau_ln_of_move_over_band():
    tau, move, band = 0.2, 0.125, 0.3e-3
    t = np.linspace(0, 3, 300001)
    x = move * (1 - np.exp(-t / tau))
    m = move_metrics(t, x, move, band)
    assert m.settling_time_s == pytest.approx(tau * math.log(move / band), abs=1e-6)
    assert m.overshoot == 0.0
    assert m.steady_state_error == pytest.approx(move * math.exp(-3 / tau), abs=1e-15)


def test_overshoot_of_an_underdamped_second_order_step():
    zeta, wn = 0.3, 10.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0, 5, 200001)
    x = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    m = move_metrics(t, x, 1.0, 0.02)
    assert m.overshoot == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-6)
    # a downward move mirrors it
    md = move_metrics(t, -x, -1.0, 0.02)
    assert md.overshoot == pytest.approx(m.overshoot, rel=1e-12)


def test_never_settled_is_none_and_always_inside_is_zero():
    t = np.linspace(0, 1, 11)
    assert settling_time(t, np.full(11, 1.0), 0.5) is None
    assert settling_time(t, np.full(11, 0.1), 0.5) == 0.0
