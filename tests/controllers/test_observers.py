"""Tests of the observers on the seed's arm model; each has an independent oracle.

Arm as in ``test_lqr.py`` (a13 = 4.47e-5 rad/(s^2 Pa), a31 = 2.41e5 Pa/rad), sampled at
100 Hz. Noise levels (assumed): per-sample process noise 1e-4 rad/s, 1e-6 rad, 100 Pa;
angle encoder 1e-3 rad, pressure sensor 200 Pa (1-sigma).
"""

import re

import control
import numpy as np
import pytest
import scipy.signal
from conftest import SEED_ARM as ARM  # noqa: E402

from pneumanip.actuators.air import K_AIR
from pneumanip.actuators.flow_inverse import FlowLaw
from pneumanip.controllers.arm.design import seed_coefficients, seed_model
from pneumanip.controllers.arm.model import arm_model
from pneumanip.controllers.arm.observers import ArmObserver, KalmanFilter, Luenberger, seed_filter, zoh
from pneumanip.controllers.arm.params import ArmObserverParams
from pneumanip.errors import ConfigError
from pneumanip.scenes.tsiclon import MOVE_RAD, Tsiclon

A, B = seed_model(*seed_coefficients(**ARM))
DT = 0.01
QN = np.diag([1e-4**2, 1e-6**2, 100.0**2])
ANGLE = (np.array([[0.0, 1.0, 0.0]]), np.diag([1e-3**2]))
ANGLE_PRESSURE = (np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), np.diag([1e-3**2, 200.0**2]))


def rel(X, Y) -> float:
    """Relative Frobenius distance of X from Y."""
    return float(np.linalg.norm(X - Y) / np.linalg.norm(Y))


def test_zoh_matches_cont2discrete():
    Ad, Bd = zoh(A, B, DT)
    Ad_ref, Bd_ref, *_ = scipy.signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 1))), DT, "zoh")
    assert rel(Ad, Ad_ref) < 1e-12 and rel(Bd, Bd_ref) < 1e-12


@pytest.mark.parametrize("C, Rn", [ANGLE, ANGLE_PRESSURE], ids=["angle", "angle+pressure"])
def test_kalman_gain_matches_dlqe(C, Rn):
    """python-control's dlqe gives the one-step predictor gain, which is ``Ad L``."""
    kf = KalmanFilter(A, B, C, dt=DT, Qn=QN, Rn=Rn)
    L_ref, P_ref, _ = control.dlqe(kf.Ad, np.eye(3), C, QN, Rn)
    assert rel(kf.Ad @ kf.L, L_ref) < 1e-9
    assert rel(kf.P_prior, P_ref) < 1e-9


@pytest.mark.parametrize("C, Rn", [ANGLE, ANGLE_PRESSURE], ids=["angle", "angle+pressure"])
def test_kalman_covariance_is_fixed_point_of_riccati_recursion(C, Rn):
    """A second solver: iterate the Riccati difference equation from P = Qn to its limit."""
    kf = KalmanFilter(A, B, C, dt=DT, Qn=QN, Rn=Rn)
    Ad, P = kf.Ad, QN.copy()
    for _ in range(3000):  # contraction ~ 0.97^2 per step: converged far below 1e-12
        M = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn)
        P = Ad @ (P - M @ C @ P) @ Ad.T + QN
        P = 0.5 * (P + P.T)
    assert rel(kf.P_prior, P) < 1e-9
    assert rel(kf.L, P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn)) < 1e-9


@pytest.mark.parametrize("C, Rn", [ANGLE, ANGLE_PRESSURE], ids=["angle", "angle+pressure"])
def test_kalman_error_statistics_match_predicted_covariance(C, Rn):
    """Simulate the exact discrete system with noise; the filtered error has covariance P+.

    4000 independent runs start from a random true state (0.1 rad/s, 0.1 rad, 1e4 Pa) with
    the estimate at zero, under a known 1e5 Pa/s, 1 Hz input. Once the transient has decayed
    (spectral radius of ``(I - L C) Ad`` to the step count < 1e-8) the error of each run is
    N(0, P+). With N = 4000 a variance estimate has relative standard deviation
    sqrt(2 / N) = 2.2 %, so each diagonal ratio must lie within 15 % (about 7 sigma) of 1;
    the mean NEES e' P+^-1 e is n = 3 with standard deviation sqrt(2 n / N) = 0.039, allowed
    0.2; the mean error is zero within 5 standard errors.
    """
    kf = KalmanFilter(A, B, C, dt=DT, Qn=QN, Rn=Rn)
    rng = np.random.default_rng(42)
    nsim, p = 4000, C.shape[0]
    radius = np.abs(np.linalg.eigvals(kf.error_matrix)).max()
    nstep = int(np.log(1e-8) / np.log(radius)) + 1
    x = rng.standard_normal((nsim, 3)) * np.array([0.1, 0.1, 1e4])
    kf.reset(nsim)
    Lq, Lr = np.linalg.cholesky(QN), np.linalg.cholesky(Rn)
    for k in range(nstep):
        u = np.full((nsim, 1), 1e5 * np.sin(2 * np.pi * k * DT))
        x = x @ kf.Ad.T + u @ kf.Bd.T + rng.standard_normal((nsim, 3)) @ Lq.T
        y = x @ C.T + rng.standard_normal((nsim, p)) @ Lr.T
        kf.update(u, y)
    e = x - kf.xhat
    sd = np.sqrt(np.diag(kf.P_post))
    np.testing.assert_allclose(np.var(e, axis=0) / sd**2, 1.0, atol=0.15)
    nees = np.einsum("ij,jk,ik->i", e, np.linalg.inv(kf.P_post), e).mean()
    assert abs(nees - 3.0) < 0.2
    assert np.all(np.abs(e.mean(axis=0)) < 5 * sd / np.sqrt(nsim))


def test_pressure_sensor_lowers_error_covariance():
    """Adding a measurement cannot increase the optimal error covariance (Loewner order)."""
    P1 = KalmanFilter(A, B, ANGLE[0], dt=DT, Qn=QN, Rn=ANGLE[1]).P_post
    P2 = KalmanFilter(A, B, ANGLE_PRESSURE[0], dt=DT, Qn=QN, Rn=ANGLE_PRESSURE[1]).P_post
    scale = np.sqrt(np.outer(np.diag(P1), np.diag(P1)))
    assert np.linalg.eigvalsh((P1 - P2) / scale).min() > -1e-9
    assert P2[2, 2] < 0.1 * P1[2, 2]


POLES = [-20.0, -25.0 + 5.0j, -25.0 - 5.0j]


@pytest.mark.parametrize("C", [ANGLE[0], ANGLE_PRESSURE[0]], ids=["angle", "angle+pressure"])
def test_luenberger_error_eigenvalues_are_sampled_poles(C):
    obs = Luenberger(A, B, C, dt=DT, poles=POLES)
    got = np.sort_complex(np.linalg.eigvals(obs.error_matrix))
    want = np.sort_complex(np.exp(np.array(POLES) * DT))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_luenberger_noise_free_error_decays():
    """Exact measurements: the error is e_k = ((I - L C) Ad)^k e_0, so it vanishes."""
    C = ANGLE[0]
    obs = Luenberger(A, B, C, dt=DT, poles=POLES)
    x = np.array([[0.0, 0.0, 0.0], [0.5, -0.2, 3e4], [-1.0, 0.3, -5e4]])
    obs.reset(3, x0=np.zeros(3))
    e0 = np.linalg.norm(x - obs.xhat, axis=1).max()
    for k in range(200):  # 2 s: |exp(-20 t)| = 4e-18
        u = np.full((3, 1), 1e5 * np.sin(2 * np.pi * k * DT))
        x = x @ obs.Ad.T + u @ obs.Bd.T
        obs.update(u, x @ C.T)
    assert np.linalg.norm(x - obs.xhat, axis=1).max() < 1e-9 * e0


def _kf(**kw):
    args = dict(A=A, B=B, C=ANGLE[0], dt=DT, Qn=QN, Rn=ANGLE[1])
    args.update(kw)
    return KalmanFilter(args.pop("A"), args.pop("B"), args.pop("C"), **args)


def _lu(**kw):
    args = dict(A=A, B=B, C=ANGLE[0], dt=DT, poles=POLES)
    args.update(kw)
    return Luenberger(args.pop("A"), args.pop("B"), args.pop("C"), **args)


W = 2 * np.pi  # a 1 Hz oscillator, to lose observability by sampling at dt = 0.5 s
OSC = np.array([[0.0, W], [-W, 0.0]])


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: _kf(C=[[1.0, 0.0, 0.0]]), "(A, C) is not observable: mode at lambda = 0 is not seen by C"),
        (lambda: _lu(C=[[0.0, 0.0, 1.0]]), "(A, C) is not observable: mode at lambda = 0 is not seen by C"),
        (
            lambda: _kf(A=OSC, B=[[0.0], [1.0]], C=[[1.0, 0.0]], dt=0.5, Qn=np.eye(2), Rn=1.0),
            "(Ad, C) is not observable at dt = 0.5 s: mode z = -1 is lost by sampling",
        ),
        (lambda: _kf(C=[[0.0, 1.0]]), "C must be (p x n) with n = 3 columns, got shape (1, 2)"),
        (lambda: _kf(A=np.ones((3, 2))), "A must be square (n x n), got shape (3, 2)"),
        (lambda: _kf(B=np.ones((2, 1))), "B must be (n x m) with n = 3 rows, got shape (2, 1)"),
        (lambda: _kf(dt=0.0), "KalmanFilter.dt must be in (0, inf], got 0"),
        (lambda: _kf(Qn=np.eye(2)), "Qn must be (n x n) = (3 x 3), got shape (2, 2)"),
        (lambda: _kf(Rn=-1.0), "Rn must be positive definite, got smallest eigenvalue -1"),
        (lambda: _kf(Qn=np.diag([1.0, -1.0, 1.0])), "Qn must be positive semidefinite"),
        (lambda: _kf(Qn=np.zeros((3, 3))), "no stabilising Kalman filter"),
        (lambda: _lu(dt=np.nan), "Luenberger.dt must be finite, got nan"),
        (lambda: _lu(poles=[-1.0, -2.0]), "poles must be 3 finite values (n,)"),
        (lambda: _lu(poles=[-1.0, -2.0, 0.5]), "poles must have Re < 0"),
        (lambda: _lu(poles=[-1.0, -2.0 + 1j, -2.0 + 2j]), "complex poles must come in conjugate pairs"),
        (lambda: _lu(poles=[-1.0, -1.0, -2.0]), "cannot place observer poles"),
    ],
)
def test_bad_design_raises(make, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        make()


def test_bad_use_raises():
    kf = _kf()
    with pytest.raises(ConfigError, match=re.escape("call reset(nsim) before update()")):
        kf.update(np.zeros((1, 1)), np.zeros((1, 1)))
    with pytest.raises(ConfigError, match=re.escape("nsim must be a positive integer, got 0")):
        kf.reset(0)
    message = "x0 must be (n,) or (nsim x n) = (2 x 3), got shape (2,)"
    with pytest.raises(ConfigError, match=re.escape(message)):
        kf.reset(2, x0=np.zeros(2))
    kf.reset(2)
    with pytest.raises(ConfigError, match=re.escape("u must be (nsim x 1) = (2 x 1), got shape (1, 1)")):
        kf.update(np.zeros((1, 1)), np.zeros((2, 1)))
    with pytest.raises(ConfigError, match=re.escape("y must be (nsim x 1) = (2 x 1), got shape (2, 2)")):
        kf.update(np.zeros((2, 1)), np.zeros((2, 2)))


# --- the arm's encoder-only observer ---------------------------------------------------------

ARM_DT = 1e-3


@pytest.fixture(scope="module")
def tsiclon_observer():
    """An :class:`ArmObserver` of three Tsiclon arms at the 30 degree design point, and its model."""
    scene = Tsiclon()
    cfg = scene.default_config()
    drive = cfg["drives"]["arm"]
    model = arm_model(scene.model(cfg), drive, "arm", angle_rad=MOVE_RAD)
    n = 3
    flow = FlowLaw.from_drives([drive] * n, model.lever_m)
    kf, A = seed_filter(*model.coefficients, ArmObserverParams(), cfg["encoder"], ARM_DT)
    obs = ArmObserver(flow, [drive] * n, model.lever_m, ARM_DT, stuck_samples=30)

    def reset():
        obs.reset([(np.arange(n), kf, -A[2, 0])], np.full(n, MOVE_RAD), np.full(n, model.pressure_pa))
        return obs

    return reset, model, A


def test_arm_observer_compression_is_the_adiabatic_a31_at_the_design_point(tsiclon_observer):
    # oracle: the seed's a31 = P count F_n l (1/V_A + 1/V_B) times k (adiabatic chambers)
    reset, model, A = tsiclon_observer
    obs = reset()
    a31 = model.coefficients[1]
    assert -A[2, 0] == pytest.approx(K_AIR * a31, rel=1e-14)
    np.testing.assert_allclose(obs.compression_gain(np.full(3, MOVE_RAD)), K_AIR * a31, rtol=1e-12)


def test_arm_observer_held_by_the_seals_integrates_the_rate(tsiclon_observer):
    # oracle: p' = u with the arm at rest, once the encoder has not moved for stuck_samples periods
    reset, _, _ = tsiclon_observer
    obs = reset()
    phi, u, s = np.full(3, MOVE_RAD), np.array([1e5, -2e5, 0.0]), np.zeros(3)
    p = []
    for _ in range(40):
        v, ph, pa, pb = obs.update(phi, u, s)
        p.append(ph.copy())
        np.testing.assert_allclose(pa - pb, ph, rtol=0, atol=1e-9)
    p = np.array(p)
    assert np.all(v == 0.0)
    np.testing.assert_allclose(np.diff(p[29:], axis=0), np.tile(u * ARM_DT, (10, 1)), rtol=1e-9, atol=1e-9)
    assert not np.allclose(np.diff(p[:28], axis=0), u * ARM_DT, rtol=1e-3)  # the filter's own, before


def test_arm_observer_needs_a_positive_stuck_count(tsiclon_observer):
    _, model, _ = tsiclon_observer
    drive = Tsiclon().default_config()["drives"]["arm"]
    with pytest.raises(ConfigError, match=re.escape("ArmObserver.stuck_samples must be an integer >= 1, got 0")):
        ArmObserver(FlowLaw(drive, model.lever_m), [drive], model.lever_m, ARM_DT, stuck_samples=0)
