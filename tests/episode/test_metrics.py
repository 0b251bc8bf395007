"""Metrics against closed forms of sampled analytic responses, and block by block against the whole record."""

import math

import numpy as np
import pytest

from pneumanip.episode.metrics import BlockMetrics, move_metrics, settling_time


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


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_metrics_folded_block_by_block_are_those_of_the_whole_record_nan_and_layout_alike(seed):
    """:class:`BlockMetrics` over blocks cut at random (each starting with the last sample of the one before), on
    samples laid out as a batch logs them (each simulation's together), against :func:`move_metrics` of every whole
    record and numpy's reductions, a NaN sample among them."""
    rng = np.random.default_rng(seed)
    n, nsim, naxis = 400, 6, 3
    t = np.arange(n) * 1e-3
    target = rng.uniform(-1, 1, (nsim, naxis))
    start = rng.uniform(-1, 1, (nsim, naxis))
    start[0, 0] = target[0, 0]  # no move: its direction is up
    x = np.zeros((nsim, n, naxis)).transpose(1, 0, 2)
    w = np.exp(-t / 0.05)[:, None, None]
    x[:] = target + (start - target) * w + rng.normal(0, 2e-3, (n, nsim, naxis))
    x[:, 1, 1] = np.round(x[:, 1, 1], 1)  # ties and exact hits of the band
    x[200, 2, 0] = np.nan
    x[-1, 3, 2] = target[3, 2] + 1.0  # ends outside the band: not settled
    x[:, 4, 1] = target[4, 1]  # always inside: settled at once
    band = np.array([5e-3, 1e-2, 0.1])
    acc = BlockMetrics(x[0], target, start, band, t[0])
    cuts = np.sort(rng.choice(np.arange(1, n - 1), 5, replace=False))
    for a, b in zip([0, *cuts], [*cuts, n - 1], strict=True):
        acc.fold(t[a:b + 1], x[a:b + 1])
    for i in range(nsim):
        for k in range(naxis):
            assert acc.metrics(i, k) == move_metrics(t, x[:, i, k], target[i, k], band[k]), (i, k)
    assert np.array_equal(acc.moved, np.max(np.abs(x - start), axis=0), equal_nan=True)
    assert np.isnan(acc.moved[2, 0]) and np.isnan(acc.over[2, 0])
    table = acc.every_metric()
    assert table[2][3].settling_time_s is None and table[1][4].settling_time_s == 0.0
    assert table == [[acc.metrics(i, k) for i in range(nsim)] for k in range(naxis)]
