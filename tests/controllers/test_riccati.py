"""Accuracy of :func:`riccati_eigenvector` on Riccati problems with known exact solutions.

Construction (exact in binary floating point): choose ``P = P' > 0``, a Hurwitz closed loop
``Ac`` with ``Ac' P + P Ac < 0``, ``B`` and ``R`` (all dyadic rationals with few bits); set
``S = B R^-1 B'``, ``A = Ac + S P`` and ``Q = -(Ac' P + P Ac) - P S P``, which must come out
PSD. Then ``A' P + P A - P S P + Q = 0`` and ``A - S P = Ac``, so ``P`` is the stabilising
solution. Every entry of ``A`` and ``Q`` is checked against the same arithmetic in
:class:`fractions.Fraction`, so the float problem's exact solution *is* ``P``. Orthogonal
changes of coordinates are Householder reflections ``I - 2 v v' / v'v`` with ``v'v`` a power
of two (exact). Two closed-form CAREX examples (Abels and Benner 1999) complete the set.
"""

from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg

from pneumanip.controllers.arm.design import riccati_eigenvector, riccati_seed_delta, seed_gain
from pneumanip.errors import ConfigError


def rel(X, Y) -> float:
    return float(np.linalg.norm(X - Y) / np.linalg.norm(Y))


def scipy_care(A, B, Q, R):
    return scipy.linalg.solve_continuous_are(A, B, Q, R)


def _fractions(M):
    return [[Fraction(float(x)) for x in row] for row in np.atleast_2d(M)]


def _mul(X, Y):
    return [[sum(X[i][k] * Y[k][j] for k in range(len(Y))) for j in range(len(Y[0]))] for i in range(len(X))]


def _t(X):
    return [list(r) for r in zip(*X, strict=True)]


def exact_problem(P, Ac, B, rinv):
    """``(A, B, Q, R)`` whose stabilising Riccati solution is exactly ``P`` (see the module doc)."""
    P, Ac, B, rinv = (np.asarray(x, dtype=float) for x in (P, Ac, B, rinv))
    n = P.shape[0]
    S = B @ np.diag(rinv) @ B.T
    A = Ac + S @ P
    Q = -(Ac.T @ P + P @ Ac) - P @ S @ P
    Pf, Af, Bf = _fractions(P), _fractions(Ac), _fractions(B)
    Rf = [[Fraction(float(rinv[i])) if i == j else Fraction(0) for j in range(len(rinv))] for i in range(len(rinv))]
    SPf = _mul(_mul(_mul(Bf, Rf), _t(Bf)), Pf)
    AtP, PA, PSP = _mul(_t(Af), Pf), _mul(Pf, Af), _mul(Pf, SPf)
    for i in range(n):
        for j in range(n):
            assert Fraction(float(A[i, j])) == Af[i][j] + SPf[i][j]
            assert Fraction(float(Q[i, j])) == -(AtP[i][j] + PA[i][j]) - PSP[i][j]
    assert np.linalg.eigvalsh(Q).min() >= 0.0
    assert np.all(np.linalg.eigvals(Ac).real < 0)
    return A, B, Q, np.diag(1.0 / rinv)


def householder(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.eye(v.size) - 2.0 * np.outer(v, v) / (v @ v)


def nine_state_problem():
    """9 states, 3 inputs; closed-loop poles 1/8 .. 32 1/s (eight octaves), P eigenvalues 1/2, 1, 2.

    ``Ac = H (-diag(d) + N) H'`` with ``d = 2^(-3..5)`` and ``N`` strictly upper triangular,
    scaled by ``sqrt(d_i d_j)``; ``P = H diag(p) H'``; ``B = H B0`` with rows scaled by
    ``sqrt(d_i)``; ``R = diag(1, 2, 4)``.
    """
    rng = np.random.default_rng(0)
    k = np.arange(-3, 6)
    n, m = k.size, 3
    d = 2.0**k
    p = 2.0 ** rng.integers(-1, 2, n)
    g = 2.0 ** np.floor((k[:, None] + k[None, :]) / 2)
    N = np.triu(rng.integers(-2, 3, (n, n)), 1) / 8 * g
    B0 = rng.integers(-2, 3, (n, m)) / 4 * (2.0 ** np.floor(k / 2))[:, None]
    H = householder([1, 1, 1, 1, 1, 1, 1, 1, 0]) @ householder([0, 1, 1, 1, 1, 1, 1, 1, 1])
    P = H @ np.diag(p) @ H.T
    problem = exact_problem(P, H @ (-np.diag(d) + N) @ H.T, H @ B0, [1.0, 0.5, 0.25])
    return problem, P


def test_nine_state_three_input_well_conditioned():
    (A, B, Q, R), P = nine_state_problem()
    assert A.shape == (9, 9) and B.shape == (9, 3)
    poles = np.linalg.eigvals(A - B @ np.linalg.solve(R, B.T) @ P)
    np.testing.assert_allclose(np.sort(-poles.real), 2.0 ** np.arange(-3, 6), rtol=1e-12)
    assert rel(scipy_care(A, B, Q, R), P) < 1e-13  # well conditioned: scipy 4e-15
    assert rel(riccati_eigenvector(A, B, Q, R), P) < 1e-10  # measured 8e-15
    # the seed's polynomial basis weights the modes over many decades: 1e-6 only
    assert rel(riccati_seed_delta(A, B, Q, R), P) > 1e-8


BLOCK_P = np.array([[4.0, 1, 0, 1], [1, 4, 1, 0], [0, 1, 4, 1], [1, 0, 1, 4]]) / 4
BLOCK_B = np.array([[0.0], [0], [1], [1]])


@pytest.mark.parametrize(
    "Ac, label",
    [
        (np.array([[-1.0, 1, 0, 0], [-1, -1, 1, 0], [0, 0, -2, 1], [0, 0, 0, -4]]), "-1 +- 1j, -2, -4"),
        (np.array([[-1.0, 1, 0, 0], [0, -1, 1, 0], [0, 0, -2, 1], [0, 0, 0, -4]]), "Jordan block at -1"),
    ],
)
def test_64_states_repeated_closed_loop_eigenvalues(Ac, label):
    """16 identical 4-state subsystems: every closed-loop eigenvalue repeated 16 times (64 states)."""
    A1, B1, Q1, R1 = exact_problem(BLOCK_P, Ac, BLOCK_B, [1.0])
    eye = np.eye(16)
    A, B, Q, R, P = (np.kron(eye, M) for M in (A1, B1, Q1, R1, BLOCK_P))
    assert A.shape == (64, 64) and B.shape == (64, 16)
    assert rel(riccati_eigenvector(A, B, Q, R), P) < 1e-10  # measured 2e-15 and 3e-15
    assert rel(scipy_care(A, B, Q, R), P) < 1e-13
    with pytest.raises(ConfigError, match=r"\[R1 R2\] of Delta\(Rm\) is rank-deficient"):
        riccati_seed_delta(A, B, Q, R)


@pytest.mark.parametrize("q, r", [(1.0, 1.0), (4.0, 0.25), (1e-6, 3.0), (1e8, 1e-8), (2.0, 1e12)])
def test_scalar_integrator_gain(q, r):
    """x' = u: P = sqrt(q r), K = sqrt(q / r)."""
    P = riccati_eigenvector([[0.0]], [[1.0]], [[q]], r)
    assert P[0, 0] == pytest.approx(np.sqrt(q * r), rel=1e-14)
    assert seed_gain(P, [[1.0]], r)[0, 0] == pytest.approx(np.sqrt(q / r), rel=1e-14)


def _oscillators(k: int, rotated: bool):
    """Lightly damped closed loop, ``Ac`` with real parts ``-d``, ``d = 4^-k``; input ``2^-k``.

    ``Q + P S P = 2 d P``-like, so the Hamiltonian's eigenvalues approach the axis as ``d -> 0``
    and the condition number grows like ``1 / d``: at ``d = 6e-8`` about 2e7.
    """
    d, b = 2.0 ** (-2 * k), 2.0**-k
    if not rotated:
        return exact_problem(np.eye(2), [[-d, 1.0], [-1.0, -d]], [[0.0], [b]], [1.0]), np.eye(2)
    H = householder([1, 1, 1, 1])
    Ac0 = np.array([[-d, 1, 0, 0], [-1, -d, 0, 0], [0, 0, -2 * d, 2], [0, 0, -2, -2 * d]])
    B0 = np.array([[0.0, 0], [b, 0], [0, 0], [0, b]])
    P = H @ np.diag([1.0, 1, 0.5, 0.5]) @ H
    return exact_problem(P, H @ Ac0 @ H, H @ B0, [1.0, 2.0]), P


@pytest.mark.parametrize("rotated", [False, True])
def test_ill_conditioned_no_worse_than_scipy(rotated):
    """Near-axis closed loops, condition 1e3 .. 2e7: scipy loses accuracy as ``eps / d``.

    Double-precision Schur solutions alone lose it too (measured: ours 1.5e-9 against scipy's
    9.2e-10 at worst, 4 states, scipy 1.17.1), so the ratio of the two was a coin toss of
    round-off; the Newton refinement with an extended-precision residual takes ours below
    1e-20 over the family (measured at most 9e-24), where scipy's worst is 3.1e-9 (2 states)
    and 9.2e-10 (4 states).
    """
    ours, theirs = [], []
    for k in range(6, 13):
        (A, B, Q, R), P = _oscillators(k, rotated)
        ours.append(rel(riccati_eigenvector(A, B, Q, R), P))
        theirs.append(rel(scipy_care(A, B, Q, R), P))
        assert ours[-1] < 3.0 * theirs[-1]
        assert ours[-1] < 1e-16 * 4.0**k * 100  # about eps times the condition number
    assert max(ours) <= max(theirs)
    if np.finfo(np.longdouble).eps < np.finfo(float).eps:  # the refinement's residual is extended
        assert max(ours) < 1e-18
    assert theirs[-1] > 1e-10  # the family really is ill-conditioned


def test_carex_2_1_nearly_unstabilisable():
    """CAREX example 2.1: A = diag(1, -2), B = [eps; 0], Q = ones, R = 1; closed form.

    x11 = (1 + sqrt(1 + eps^2)) / eps^2, x12 = 1 / (2 + sqrt(1 + eps^2)),
    x22 = (1 - eps^2 x12^2) / 4. The solution's norm grows as 2 / eps^2; the Schur basis in
    the Hamiltonian-balanced scaling alone loses 1e-5 at eps = 1e-6 (``cond(U11) ~ |P|``), the
    second pass in the unit-diagonal scaling is exact.
    """
    for eps in 2.0 ** np.array([0, -5, -10, -15, -20, -25]):
        A, B, Q, R = np.diag([1.0, -2.0]), np.array([[eps], [0.0]]), np.ones((2, 2)), np.eye(1)
        x11 = (1 + np.sqrt(1 + eps**2)) / eps**2
        x12 = 1 / (2 + np.sqrt(1 + eps**2))
        P = np.array([[x11, x12], [x12, (1 - eps**2 * x12**2) / 4]])
        ours = rel(riccati_eigenvector(A, B, Q, R), P)
        assert ours < 1e-14 and ours <= rel(scipy_care(A, B, Q, R), P)


@pytest.mark.parametrize("r", [1.0, 1e-4, 1e-8, 1e-12, 1e-16])
def test_double_integrator_cheap_control(r):
    """x'' = u, Q = diag(1, 0), R = r: P = [[sqrt2 r^(1/4), r^(1/2)], [r^(1/2), sqrt2 r^(3/4)]].

    Entries spanning up to 12 decades; scipy's error grows to 1 at r = 1e-16, ours stays at
    round-off.
    """
    A, B, Q, R = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.diag([1.0, 0.0]), np.array([[r]])
    P = np.array([[np.sqrt(2) * r**0.25, np.sqrt(r)], [np.sqrt(r), np.sqrt(2) * r**0.75]])
    ours = rel(riccati_eigenvector(A, B, Q, R), P)
    assert ours < 1e-14 and ours <= max(rel(scipy_care(A, B, Q, R), P), 1e-15)
