"""Standard errors of a fit whose residuals are correlated, as a model error makes them.

Oracles: the spread of the least-squares estimates over many records of a linear model with AR(1)
noise (a Monte Carlo, against which the white-noise formula is several times too narrow), the
white-noise formula itself where the noise is white, and for the delete-a-block jackknife a model error
whose effect on the estimate is known in closed form.
"""

import numpy as np
import pytest

from pneumanip.identification.uncertainty import block_jackknife, covariance


def _fit(t, y, sigma):
    """Weighted least squares of ``y = a + b t``: (theta, J, r) at the optimum, the position channel alone."""
    J = np.stack([np.ones_like(t), t], axis=1) / sigma
    theta, *_ = np.linalg.lstsq(J, y / sigma, rcond=None)
    return theta, J, J @ theta - y / sigma


def _ar1(rng, n, phi, scale):
    e = rng.normal(0.0, scale * np.sqrt(1 - phi**2), n)
    out = np.empty(n)
    out[0] = rng.normal(0.0, scale)
    for k in range(1, n):
        out[k] = phi * out[k - 1] + e[k]
    return out


def test_correlated_residuals_widen_the_errors_to_the_estimates_true_spread():
    rng = np.random.default_rng(7)
    n, phi = 2000, 0.98  # a correlation time of about 50 samples
    t = np.linspace(0.0, 1.0, n)
    slopes, reported, white = [], [], []
    for _ in range(300):
        y = 1.0 + 2.0 * t + _ar1(rng, n, phi, 0.1)
        theta, J, r = _fit(t, y, 0.1)
        cov, unseen, lag = covariance(J, r, n)
        slopes.append(theta[1])
        reported.append(np.sqrt(cov[1, 1]))
        s2 = r @ r / (n - 2)
        white.append(np.sqrt(s2 * np.linalg.inv(J.T @ J)[1, 1]))
        assert unseen.shape == (0, 2) and lag > 10
    spread = np.std(slopes)
    assert np.median(white) < spread / 4  # the white-noise error bar is far too narrow
    assert np.median(reported) == pytest.approx(spread, rel=0.35)  # the sandwich's is about the truth


def test_white_residuals_give_the_white_noise_formula():
    rng = np.random.default_rng(3)
    n = 5000
    t = np.linspace(0.0, 1.0, n)
    y = 1.0 + 2.0 * t + rng.normal(0.0, 0.1, n)
    theta, J, r = _fit(t, y, 0.1)
    cov, _, lag = covariance(J, r, n)
    s2 = r @ r / (n - 2)
    assert lag <= 3
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), np.sqrt(np.diag(s2 * np.linalg.inv(J.T @ J))), rtol=0.1)


def test_a_direction_the_record_does_not_see_is_returned_not_given_a_zero_error():
    rng = np.random.default_rng(1)
    n = 500
    t = np.linspace(0.0, 1.0, n)
    J = np.stack([np.ones(n), t, np.zeros(n)], axis=1)  # the third parameter moves nothing
    r = rng.normal(0.0, 1.0, n)
    cov, unseen, _ = covariance(J, r, n)
    assert unseen.shape == (1, 3) and abs(unseen[0, 2]) == pytest.approx(1.0)
    assert cov[2, 2] == 0.0  # left out of the inverse: the caller reports it as unseen (std inf)


def test_pressure_channels_interleaved_by_sample_count_once_per_sample():
    """A record of position and two pressures: the scores are summed per sample across the channels."""
    rng = np.random.default_rng(2)
    n = 3000
    t = np.linspace(0.0, 1.0, n)
    Jx = np.stack([np.ones(n), t], axis=1)
    Jp = np.repeat(Jx, 2, axis=0)  # (2n, 2): rows (t0, c0), (t0, c1), (t1, c0), ...
    J = np.concatenate([Jx, Jp])
    r = rng.normal(0.0, 1.0, 3 * n)
    cov, _, lag = covariance(J, r, n)
    white = (r @ r / (3 * n - 2)) * np.linalg.inv(J.T @ J)
    assert lag <= 3
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), np.sqrt(np.diag(white)), rtol=0.15)


def test_the_lagged_sums_by_fft_are_the_direct_sums():
    """The sandwich's middle, ``S``, summed lag by lag (the definition, a second method) for correlated
    residuals of three channels: the same covariance to rounding."""
    rng = np.random.default_rng(5)
    n = 800
    t = np.linspace(0.0, 1.0, n)
    Jx = np.stack([np.ones(n), t, t**2], axis=1)
    J = np.concatenate([Jx, np.repeat(Jx * 0.3, 2, axis=0)])
    r = np.concatenate([_ar1(rng, n, 0.95, 1.0), _ar1(rng, 2 * n, 0.9, 1.0)])
    cov, _, lag = covariance(J, r, n)
    chans = [np.arange(n)] + [n + np.arange(n) * 2 + c for c in range(2)]
    g = sum(J[idx] * r[idx, None] for idx in chans)
    S = g.T @ g
    for k in range(1, lag + 1):
        G = g[k:].T @ g[:-k]
        S += (1.0 - k / (lag + 1)) * (G + G.T)
    inv = np.linalg.inv(J.T @ J)
    assert lag > 5
    np.testing.assert_allclose(cov, inv @ S @ inv, rtol=1e-9, atol=1e-12 * np.abs(cov).max())


def test_a_model_error_that_differs_along_the_record_is_covered_by_the_blocks_spread():
    """Ten moves, each seen through a gain the model lacks, ``1 + eps_k`` (``eps_k`` normal, 0.1: a friction that
    varies along the stroke), fitted by one gain ``theta`` (true 1). Least squares gives ``theta - 1 = sum_k a_k eps_k``
    plus the noise's share, ``a_k = s_k'x / x'x``: its spread is known in closed form. The delete-a-block jackknife's
    error is that spread; the sandwich's, whose residuals are white between the moves, is narrower."""
    rng = np.random.default_rng(11)
    n, nmove, w, sigma, sd_eps = 3000, 10, 120, 0.01, 0.1
    s = np.zeros((nmove, n))  # each move's response: a bump each way in turn, of three sizes
    for k in range(nmove):
        i = int((k + 0.5) * n / nmove) - w // 2 + np.arange(w)
        s[k, i] = (-1) ** k * (1 + k % 3) * np.sin(np.pi * np.arange(w) / w) ** 2
    x = s.sum(axis=0)
    a = s @ x / (x @ x)
    spread = np.sqrt(sd_eps**2 * (a @ a) + sigma**2 / (x @ x))
    theta, sandwich, jackknife = [], [], []
    for _ in range(200):
        y = (1.0 + rng.normal(0.0, sd_eps, nmove)) @ s + rng.normal(0.0, sigma, n)
        th, J, r = _fit_gain(x, y, sigma)
        theta.append(th)
        sandwich.append(np.sqrt(covariance(J, r, n)[0][0, 0]))
        jackknife.append(np.sqrt(block_jackknife(J, r, n, 10)[0, 0]))
    assert np.std(theta) == pytest.approx(spread, rel=0.15)  # the closed form holds
    assert np.median(jackknife) == pytest.approx(spread, rel=0.15)
    assert np.median(sandwich) < 0.8 * spread
    covered = np.abs(np.array(theta) - 1.0) < 3 * np.maximum(sandwich, jackknife)
    assert covered.mean() > 0.95


def _fit_gain(x, y, sigma):
    """Weighted least squares of ``y = theta x``: (theta, J, r) at the optimum, the position channel alone."""
    J = (x / sigma)[:, None]
    theta = float(J[:, 0] @ (y / sigma) / (J[:, 0] @ J[:, 0]))
    return theta, J, J[:, 0] * theta - y / sigma


def test_the_jackknife_refuses_a_block_count_it_cannot_split():
    J, r = np.ones((10, 1)), np.zeros(10)
    with pytest.raises(ValueError, match=r"nblock: 1 \(allowed: 2 \.\. nt = 10\)"):
        block_jackknife(J, r, 10, 1)
