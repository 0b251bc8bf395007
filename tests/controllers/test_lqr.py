"""Tests of the LQR design for the seed's angle manipulator; each has an independent oracle.

The arm: a 32 mm bore cylinder (``F_n = pi 0.016^2 m^2``), lever 0.03 m, 3 kg at the end of a
0.6 m arm, ``P = 4e5 Pa``, ``V = 8e-5 m^3`` (assumed Tsiclon-like figures). Then
``a13 = 4.47e-5 rad/(s^2 Pa)``, ``a31 = 2.41e5 Pa/rad``, open-loop frequency 3.28 rad/s.
Weights (Bryson-style: 1 rad of angle ~ 3.2e5 Pa of pressure ~ 3.2e6 Pa/s of control):
``Q = diag(0, 1 rad^-2, 1e-11 Pa^-2)``, ``R = rho = 1e-13 (Pa/s)^-2``. Closed-loop poles
-8.95 and -2.73 +- 2.88j 1/s: a response of about 1 s, as the seed reports.
"""

import re

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from conftest import SEED_ARM as ARM  # noqa: E402

from pneumanip.controllers.arm.design import (
    LQRDesign,
    dominant_pole,
    integral_poles,
    lqr,
    riccati_eigenvector,
    riccati_seed_delta,
    scaled_lqr,
    seed_coefficients,
    seed_gain,
    seed_model,
    state_scaling,
)
from pneumanip.errors import ConfigError

Q_ARM = np.diag([0.0, 1.0, 1e-11])
RHO = 1e-13


def rel(X, Y) -> float:
    """Relative Frobenius distance of X from Y."""
    return float(np.linalg.norm(X - Y) / np.linalg.norm(Y))


@pytest.fixture(scope="module")
def arm():
    return seed_model(*seed_coefficients(**ARM))


def test_seed_coefficients_hand_computed():
    a13, a31 = seed_coefficients(
        piston_area_m2=1e-3, lever_m=0.05, mass_kg=2.0, arm_length_m=0.5, pressure_pa=4e5, volume_m3=1e-4
    )
    assert a13 == pytest.approx(2e-4, rel=1e-14)  # 2 * 1e-3 * 0.05 / (2 * 0.25)
    assert a31 == pytest.approx(4e5, rel=1e-14)  # 2 * 4e5 * 1e-3 * 0.05 / 1e-4


def test_seed_model_open_loop_poles_are_integrator_and_pneumatic_spring(arm):
    A, B = arm
    a13, a31 = seed_coefficients(**ARM)
    w = np.sqrt(a13 * a31)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), [-1j * w, 0, 1j * w], atol=1e-9)
    assert B.shape == (3, 1)


def test_seed_matrix_spectrum_solves_seed_eq12(arm):
    """Eigenvalues of the seed's (9), squared, are the roots of the seed's cubic (12) in alpha."""
    A, B = arm
    a13, a31 = seed_coefficients(**ARM)
    Rm = np.block([[-A, B @ B.T / RHO], [Q_ARM, A.T]])
    w, r2, r3 = a13 * a31, Q_ARM[1, 1], Q_ARM[2, 2]
    alpha = np.roots([1.0, 2 * w - r3 / RHO, w**2, -(a13**2) * r2 / RHO])
    lam2 = np.linalg.eigvals(Rm) ** 2
    for a in alpha:
        assert np.min(np.abs(lam2 - a)) < 1e-9 * abs(a)


def test_arm_both_methods_match_scipy_care(arm):
    A, B = arm
    P_ref = scipy.linalg.solve_continuous_are(A, B, Q_ARM, np.array([[RHO]]))
    assert rel(riccati_eigenvector(A, B, Q_ARM, RHO), P_ref) < 1e-9
    assert rel(riccati_seed_delta(A, B, Q_ARM, RHO), P_ref) < 1e-9  # the seed's construction as printed
    for method in ("schur", "control", "eigenvector"):
        design = lqr(A, B, Q_ARM, RHO, method=method)
        assert isinstance(design, LQRDesign) and design.method == method
        assert rel(design.P, P_ref) < 1e-9
        assert rel(design.K, B.T @ P_ref / RHO) < 1e-9


def test_arm_response_about_one_second(arm):
    """Design check of the chosen weights against the seed's "about 1 second" (5 % at 3/|Re|)."""
    pole = dominant_pole(lqr(*arm, Q_ARM, RHO).poles)
    assert 0.5 < 3.0 / -pole.real < 2.0


def test_seed_eq18_as_printed_is_unstable(arm):
    """(8) gives u = -(P31 x1 + P32 x2 + P33 x3)/rho; (18)'s minus signs flip the loop unstable."""
    A, B = arm
    P = riccati_eigenvector(A, B, Q_ARM, RHO)
    assert np.all(P[2] > 0)
    K8 = seed_gain(P, B, RHO)
    K18 = K8 * np.array([1.0, -1.0, -1.0])
    assert np.all(np.linalg.eigvals(A - B @ K8).real < 0)
    assert np.all(np.linalg.eigvals(A - B @ K18).real > 0)


def _random_problem(rng):
    n, m = int(rng.integers(2, 7)), int(rng.integers(1, 3))
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    G = rng.standard_normal((n, int(rng.integers(1, n + 1))))
    W = rng.standard_normal((m, m))
    return A, B, G @ G.T, W @ W.T + 0.1 * np.eye(m)


def _weight_spread(A, B, Q, R) -> float:
    """A-priori conditioning of the seed's method: spread of the weights Delta gives the modes.

    ``Delta(Rm)`` multiplies the right-half-plane eigenvector ``mu_j`` by ``prod_i |mu_j -
    lambda_i|``; the slowest modes are resolved to about ``eps`` times max/min of these weights.
    Computed from the textbook Hamiltonian's eigenvalues, independently of the code under test.
    """
    S = B @ np.linalg.solve(R, B.T)
    lam = np.linalg.eigvals(np.block([[A, -S], [-Q, -A.T]]))
    left, right = lam[lam.real < 0], lam[lam.real > 0]
    w = np.array([np.prod(np.abs(mu - left)) for mu in right])
    return float(w.max() / w.min())


def test_random_systems_match_scipy_care():
    """20 seeded random systems (n = 2..6, m = 1..2, rank-deficient Q allowed).

    Gaussian (A, B) are controllable with probability one. ``lqr`` and ``riccati_eigenvector``
    (Schur basis) meet 1e-9 on all 20. The seed's polynomial construction
    (``riccati_seed_delta``) is checked at 1e-9 only where ``_weight_spread < 1e5``: 19 of the
    20 cases; the excluded one (n = 6, m = 1, spread 2e6) agrees to 2e-7 only, as the
    ``eps * spread`` estimate predicts. Worst kept case: about 5e-11.
    """
    rng = np.random.default_rng(20240607)
    kept = 0
    for _ in range(20):
        A, B, Q, R = _random_problem(rng)
        P_ref = scipy.linalg.solve_continuous_are(A, B, Q, R)
        assert rel(lqr(A, B, Q, R).P, P_ref) < 1e-9
        assert rel(riccati_eigenvector(A, B, Q, R), P_ref) < 1e-9
        if _weight_spread(A, B, Q, R) < 1e5:
            kept += 1
            assert rel(riccati_seed_delta(A, B, Q, R), P_ref) < 1e-9
    assert kept >= 19


@pytest.mark.parametrize("q, r", [(1.0, 1.0), (4.0, 0.25), (1e-6, 3.0)])
@pytest.mark.parametrize("method", ["schur", "control", "eigenvector"])
def test_scalar_integrator_closed_form(q, r, method):
    design = lqr([[0.0]], [[1.0]], [[q]], [[r]], method=method)
    assert design.P[0, 0] == pytest.approx(np.sqrt(q * r), rel=1e-12)
    assert design.K[0, 0] == pytest.approx(np.sqrt(q / r), rel=1e-12)
    assert design.poles[0] == pytest.approx(-np.sqrt(q / r), rel=1e-12)


@pytest.mark.parametrize("a", [-2.0, 0.5, 3.0])
def test_scalar_first_order_closed_form(a):
    q, r = 2.0, 0.5
    P = riccati_eigenvector([[a]], [[1.0]], [[q]], r)
    assert P[0, 0] == pytest.approx(r * (a + np.sqrt(a**2 + q / r)), rel=1e-12)


def _rolled_out_cost(A, B, K, Q, R, x0, horizon, scale):
    """Cost int (x'Qx + u'Ru) dt of u = -K x from x0, by tight-tolerance integration."""
    n = A.shape[0]
    Acl = A - B @ K
    W = Q + K.T @ R @ K

    def rhs(_, z):
        x = z[:n]
        return np.append(Acl @ x, x @ W @ x)

    atol = 1e-14 * np.append(scale, x0 @ W @ x0 * horizon)
    sol = scipy.integrate.solve_ivp(
        rhs, (0.0, horizon), np.append(x0, 0.0), method="DOP853", rtol=1e-12, atol=atol
    )
    assert sol.success
    assert np.all(np.abs(sol.y[:n, -1]) < 1e-12 * scale)  # decayed: the tail cost is negligible
    return sol.y[n, -1]


def test_arm_closed_loop_cost_equals_x0_P_x0(arm):
    A, B = arm
    design = lqr(A, B, Q_ARM, RHO, method="eigenvector")
    assert np.all(design.poles.real < 0)
    x0 = np.array([0.2, 0.1, 2e4])  # rad/s, rad, Pa
    cost = _rolled_out_cost(A, B, design.K, Q_ARM, np.array([[RHO]]), x0, 30.0, np.array([1, 1, 1e5]))
    assert cost == pytest.approx(x0 @ design.P @ x0, rel=1e-6)


def test_random_closed_loop_cost_equals_x0_P_x0():
    rng = np.random.default_rng(7)
    for _ in range(3):
        A, B, Q, R = _random_problem(rng)
        design = lqr(A, B, Q, R, method="eigenvector")
        assert np.all(design.poles.real < 0)
        x0 = rng.standard_normal(A.shape[0])
        horizon = 40.0 / -dominant_pole(design.poles).real
        cost = _rolled_out_cost(A, B, design.K, Q, R, x0, horizon, np.ones(A.shape[0]))
        assert cost == pytest.approx(x0 @ design.P @ x0, rel=1e-6)


def test_scaled_lqr_matches_the_seed_method_where_the_raw_solver_does_not():
    # oracle: the seed's eigenvector method (balanced internally); the Tsiclon arm's nominal
    # problem (the scene's a13, a31 and weights), whose states span ten decades
    A, B = seed_model(4.115e-5, 4.549e5)
    Q, R = np.diag([0.0, 1.0, 3e-13]), np.array([[3e-16]])
    t = state_scaling(A, B, Q, R)
    np.testing.assert_array_equal(t, 2.0 ** np.round(np.log2(t)))  # exact: powers of two
    seed = lqr(A, B, Q, R, method="eigenvector")
    design = scaled_lqr(A, B, Q, R)
    assert rel(design.K, seed.K) < 1e-9 and rel(design.P, seed.P) < 1e-9
    np.testing.assert_allclose(np.sort_complex(design.poles), np.sort_complex(seed.poles), rtol=1e-9)
    assert rel(lqr(A, B, Q, R, method="control").K, seed.K) > 1e-6  # why the scaling is there


def test_the_schur_method_is_python_controls_lqr_bit_for_bit_without_slycot():
    """The design the arm uses calls scipy directly, as python-control does without slycot (its import costs 1-2 s)."""
    pytest.importorskip("control")
    try:
        import slycot  # noqa: F401
        pytest.skip("slycot is installed: python-control solves with sb02md, another method")
    except ImportError:
        pass
    rng = np.random.default_rng(3)
    problems = [(*seed_model(4.115e-5, 4.549e5), np.diag([0.0, 1.0, 3e-13]), np.array([[3e-16]]))]
    for _ in range(12):
        A, B, M = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), rng.normal(size=(3, 3))
        problems.append((A, B, M @ M.T, np.diag(rng.uniform(0.5, 2.0, 2))))
    for problem in problems:
        ours, theirs = lqr(*problem, method="schur"), lqr(*problem, method="control")
        for name in ("K", "P", "poles"):
            np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name), err_msg=name)


@pytest.mark.parametrize("k, T", [(4.0, 0.5), (1.0, 2.0)])
def test_integral_poles_of_a_scalar_integrator(k, T):
    # x' = u, u = -k (x + w), w' = x / T: s^2 + k s + k / T = 0
    poles = integral_poles(np.array([[0.0]]), np.array([[1.0]]), np.array([[k]]), T, error_index=0)
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(np.roots([1.0, k, k / T])), rtol=1e-12)


def test_dominant_pole_picks_slowest():
    assert dominant_pole([-5.0, -1 - 2j, -1 + 2j, -3.0]) == -1 + 2j
    assert dominant_pole(np.array([-0.5])) == -0.5


def test_design_is_read_only(arm):
    design = lqr(*arm, Q_ARM, RHO)
    with pytest.raises(ValueError, match="read-only"):
        design.K[0, 0] = 0.0


A2 = np.array([[0.0, 1.0], [-1.0, -1.0]])
B2 = np.array([[0.0], [1.0]])


@pytest.mark.parametrize(
    "A, B, Q, R, message",
    [
        (np.ones((2, 3)), B2, np.eye(2), 1.0, "A must be square (n x n), got shape (2, 3)"),
        (A2, np.ones((3, 1)), np.eye(2), 1.0, "B must be (n x m) with n = 2 rows, got shape (3, 1)"),
        (A2, B2, np.eye(3), 1.0, "Q must be (n x n) = (2 x 2), got shape (3, 3)"),
        (A2, B2, np.eye(2), np.eye(2), "R must be (m x m) = (1 x 1), got shape (2, 2)"),
        ([[0.0, np.nan], [0, 0]], B2, np.eye(2), 1.0, "A must be finite, got nan at index (0, 1)"),
        (A2, B2, [[1.0, 0], [0, np.inf]], 1.0, "Q must be finite, got inf at index (1, 1)"),
        (A2, B2, [[1.0, 0.5], [0, 1]], 1.0, "Q must be symmetric, got max |Q - Q'| = 0.5"),
        (A2, B2, np.diag([1.0, -0.1]), 1.0, "Q must be positive semidefinite, got smallest eigenvalue -0.1"),
        (A2, B2, np.eye(2), 0.0, "R must be positive definite, got smallest eigenvalue 0"),
        (
            A2,
            np.ones((2, 2)),
            np.eye(2),
            [[1.0, 2.0], [2.0, 1.0]],
            "R must be positive definite, got smallest eigenvalue -1",
        ),
        (
            np.diag([1.0, -1.0]),
            B2,
            np.eye(2),
            1.0,
            "(A, B) is not stabilisable: mode at lambda = 1 is uncontrollable",
        ),
        ([[0.0]], [[1.0]], [[0.0]], 1.0, "the Hamiltonian matrix has an eigenvalue on the imaginary axis"),
    ],
)
@pytest.mark.parametrize("solver", ["eigenvector", "seed_delta", "lqr"])
def test_bad_input_raises(A, B, Q, R, message, solver):
    call = {"eigenvector": riccati_eigenvector, "seed_delta": riccati_seed_delta, "lqr": lqr}[solver]
    with pytest.raises(ConfigError, match=re.escape(message)):
        call(A, B, Q, R)


def test_stable_uncontrollable_mode_is_fine():
    """A stable uncontrollable mode is allowed (stabilisable); its P block solves a Lyapunov eq."""
    A, B, Q = np.diag([-1.0, 2.0]), np.array([[0.0], [1.0]]), np.eye(2)
    P = riccati_eigenvector(A, B, Q, 1.0)
    assert P[0, 0] == pytest.approx(0.5, rel=1e-12)  # -2 p11 + 1 = 0
    assert P[1, 1] == pytest.approx(2 + np.sqrt(5), rel=1e-12)  # r (a + sqrt(a^2 + q/r))


@pytest.mark.parametrize(
    "call, message",
    [
        (
            lambda: lqr(A2, B2, np.eye(2), 1.0, method="newton"),
            "lqr.method must be one of 'schur', 'control', 'eigenvector', got 'newton'",
        ),
        (
            lambda: seed_coefficients(**{**ARM, "mass_kg": -3.0}),
            "seed_coefficients.mass_kg must be in (0, inf], got -3",
        ),
        (lambda: seed_model(0.0, 1.0), "seed_model.a13 must be in (0, inf], got 0"),
        (lambda: seed_gain(np.eye(3), B2, 1.0), "P must be (n x n) = (2 x 2) to match B, got shape (3, 3)"),
        (lambda: dominant_pole([]), "poles must be a non-empty finite array"),
    ],
)
def test_other_bad_input_raises(call, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        call()
