"""Stabilising solutions of the continuous algebraic Riccati equation, by the seed's method.

``A' P + P A - P B R^-1 B' P + Q = 0`` with ``A - B R^-1 B' P`` Hurwitz, from the invariant
subspace of the seed's matrix (9) (seed section 2, eqs. (9)-(17)):
:func:`riccati_eigenvector` spans it with ordered Schur vectors (Laub 1979), the solver the
LQR designs use (:mod:`pneumanip.controllers.arm.design` re-exports it);
:func:`riccati_seed_delta` is the seed's polynomial construction as printed, kept to document
and check the seed. Tests with exact solutions: ``tests/controllers/test_riccati.py``.
"""

from __future__ import annotations

import numpy as np

from pneumanip.controllers.arm._matrices import RANK_TOL, as_matrix, check_weight, format_eigenvalue, pbh_defect
from pneumanip.errors import ConfigError

# Relative tolerance of the test for eigenvalues on the imaginary axis (scaled by the norm of the
# balanced matrix); the rank and symmetry tests' are in :mod:`._matrices`.
_AXIS_TOL = 1e-8


def _validated(A, B, Q, R) -> tuple[np.ndarray, ...]:
    """Check shapes, finiteness, weights and stabilisability; return float arrays."""
    A, B = as_matrix("A", A), as_matrix("B", B, column=True)
    Q, R = as_matrix("Q", Q), as_matrix("R", R)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError(f"A must be square (n x n), got shape {A.shape}")
    if B.shape[0] != n:
        raise ConfigError(f"B must be (n x m) with n = {n} rows, got shape {B.shape}")
    check_weight("Q", Q, n, "n x n", definite=False)
    check_weight("R", R, B.shape[1], "m x m", definite=True)
    lam = pbh_defect(A, B, rows=False, keep=lambda z: z.real >= -RANK_TOL)
    if lam is not None:
        raise ConfigError(f"(A, B) is not stabilisable: mode at lambda = {format_eigenvalue(lam)} is uncontrollable")
    return A, B, Q, R


def _state_powers_of_two(H: np.ndarray, n: int) -> np.ndarray:
    """Powers of two ``t`` (n,) with which ``diag(t^-1, t) H diag(t, t^-1)`` is balanced (``H`` 2n x 2n)."""
    import scipy.linalg  # here, not at import: the gantry's controllers never need it
    _, (s, _) = scipy.linalg.matrix_balance(H, permute=False, separate=True)
    return 2.0 ** np.round(0.5 * np.log2(s[:n] / s[n:]))


def _balanced_hamiltonian(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """The seed's matrix (9) in balanced coordinates, and the state scaling used.

    With ``x = T z``, ``T = diag(t)`` (powers of two, so exact) the problem becomes
    ``(T^-1 A T, T^-1 B, T Q T, R)`` whose matrix (9) is ``diag(T^-1, T) Rm diag(T, T^-1)``,
    and the solutions are related by ``P = T^-1 P_z T^-1``.

    Raises:
      ConfigError: the matrix has eigenvalues on the imaginary axis, so no stabilising
        solution exists (a mode of ``A`` on the axis that ``Q`` does not observe).
    """
    n = A.shape[0]
    S = B @ np.linalg.solve(R, B.T)
    Rm = np.block([[-A, S], [Q, A.T]])
    t = _state_powers_of_two(Rm, n)
    d = np.concatenate([t, 1.0 / t])
    Rb = Rm * d[None, :] / d[:, None]
    lam = np.linalg.eigvals(Rb)
    on_axis = np.abs(lam.real) <= _AXIS_TOL * max(np.linalg.norm(Rb, 2), 1.0)
    if on_axis.any():
        raise ConfigError(
            f"the Hamiltonian matrix has an eigenvalue on the imaginary axis, lambda = "
            f"{format_eigenvalue(lam[on_axis][0])}: (Q, A) has an unobservable mode there, so no stabilising "
            f"solution exists"
        )
    return Rb, t


def riccati_eigenvector(A, B, Q, R) -> np.ndarray:
    """Stabilising Riccati solution by the seed's eigenvector method, eqs. (9)-(17), in its stable form.

    Solves ``A' P + P A - P B R^-1 B' P + Q = 0`` with ``A - B R^-1 B' P`` Hurwitz.

    The seed's method (after its ref. [9]): form eq. (9) ``Rm = [[-A, S], [Q, A']]`` with
    ``S = B R^-1 B'``; the columns of ``[I; P]`` span an n-dimensional invariant subspace of
    ``Rm``, and ``P`` is read off a basis of it. The seed builds that basis as the columns of
    the polynomial ``Delta(Rm)`` of eqs. (14)-(17) (:func:`riccati_seed_delta`, which documents
    the derivation and the seed's sign slips: the subspace is that of the n eigenvalues of
    ``Rm`` *right* of the imaginary axis, those of ``-(A - B K)``). That basis is accurate only
    to ``eps`` times the spread of the weights ``Delta`` gives the modes, and it collapses when
    closed-loop eigenvalues repeat.

    Here the same subspace is spanned by ordered Schur vectors (Laub, "A Schur method for
    solving algebraic Riccati equations", IEEE TAC 24(6), 1979): ``Rm = U T U'`` (real Schur
    form, ``U`` orthogonal) reordered so that the n eigenvalues right of the axis lead; the
    first n columns ``[U11; U21]`` span the subspace, so ``P = U21 U11^-1`` (with ``||U11^-1||^2
    = 1 + ||P||^2`` for the orthonormal basis). No eigenvector is formed, so repeated and
    defective eigenvalues are no harder than distinct ones.

    Numerics (not in the seed): exact power-of-two state scalings ``x = diag(t) z``. The first
    balances the Hamiltonian (rad and Pa span many decades, :func:`state_scaling`); the Schur
    step is then repeated in the scaling that gives ``P`` a unit diagonal, and the basis whose
    ``U11`` is better conditioned is kept (this bounds ``||P_z||`` by n, and is what makes
    nearly unstabilisable problems such as CAREX example 2.1 accurate). Newton (Kleinman) steps
    in correction form, Lyapunov solves on the closed loop with the residual formed in extended
    precision, then refine ``P`` (:func:`_newton_step`); each is kept only if it lowers the
    Riccati residual. The result is symmetrised.

    Args:
      A: state matrix (n x n).
      B: input matrix (n x m); a 1-D array of length n is read as one column.
      Q: state weight (n x n), symmetric positive semidefinite.
      R: input weight (m x m), symmetric positive definite; a scalar when m = 1.

    Returns:
      P (n x n), symmetric positive semidefinite.

    Raises:
      ConfigError: bad shapes, non-finite entries, ``Q`` not symmetric PSD, ``R`` not
        symmetric PD, ``(A, B)`` not stabilisable, or no stabilising solution (an eigenvalue
        of ``Rm`` on the imaginary axis to within ``1e-8`` of its norm, or a subspace that is
        not a graph over the states).
    """
    A, B, Q, R = _validated(A, B, Q, R)
    S = B @ np.linalg.solve(R, B.T)
    _, t = _balanced_hamiltonian(A, B, Q, R)  # raises if no stabilising solution exists
    Pz, cond = _schur_solution(*_scaled(A, S, Q, t))
    d = np.diag(Pz)
    if np.all(d > 0):
        t2 = t * 2.0 ** np.round(-0.5 * np.log2(d))
        if not np.array_equal(t2, t):
            Pz2, cond2 = _schur_solution(*_scaled(A, S, Q, t2))
            if cond2 < cond:
                Pz, cond, t = Pz2, cond2, t2
    if cond > _GRAPH_COND:
        raise ConfigError(
            f"the stable invariant subspace is not a graph over the states (cond U11 = {cond:.3g}): "
            f"no stabilising solution to working precision"
        )
    Pz = _newton_step(*_scaled(A, S, Q, t), Pz)
    return Pz / np.outer(t, t)


# Largest condition number of U11 accepted (``||P_z|| ~ cond``: the solution would be lost).
_GRAPH_COND = 1e12


def _scaled(A, S, Q, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(T^-1 A T, T^-1 S T^-1, T Q T)`` for ``x = T z``, ``T = diag(t)``."""
    return A * t[None, :] / t[:, None], S / np.outer(t, t), Q * np.outer(t, t)


def _schur_solution(A, S, Q) -> tuple[np.ndarray, float]:
    """``P = U21 U11^-1`` from the ordered real Schur form of the seed's (9), and ``cond(U11)``.

    Raises:
      ConfigError: the reordering does not put n eigenvalues right of the axis first.
    """
    n = A.shape[0]
    Rm = np.block([[-A, S], [Q, A.T]])
    try:
        import scipy.linalg  # here, not at import: the gantry's controllers never need it
        _, U, sdim = scipy.linalg.schur(Rm, output="real", sort="rhp")
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"ordering the Schur form of the Hamiltonian failed: {exc}") from exc
    if sdim != n:  # cannot happen after the axis check; guards the selection
        raise ConfigError(f"expected {n} eigenvalues right of the imaginary axis, got {sdim}")
    U11, U21 = U[:n, :n], U[n:, :n]
    cond = float(np.linalg.cond(U11))
    if not np.isfinite(cond):
        return np.full((n, n), np.nan), np.inf
    P = np.linalg.solve(U11.T, U21.T).T  # P U11 = U21
    return 0.5 * (P + P.T), cond


def _residual_matrix(A, S, Q, P) -> np.ndarray:
    """``A' P + P A - P S P + Q`` in extended precision (``np.longdouble``: 64-bit mantissa on x86)."""
    A, S, Q, P = (np.asarray(x, np.longdouble) for x in (A, S, Q, P))
    AP = A.T @ P
    return AP + AP.T - P @ S @ P + Q


def _residual(A, S, Q, P) -> float:
    """Riccati residual relative to the size of its terms (Frobenius norms)."""
    AP = A.T @ P
    scale = np.linalg.norm(Q) + 2.0 * np.linalg.norm(AP) + np.linalg.norm(P @ S @ P)
    return float(np.linalg.norm(_residual_matrix(A, S, Q, P)) / max(scale, 1e-300))


def _newton_step(A, S, Q, P, steps: int = 3) -> np.ndarray:
    """Newton (Kleinman) steps from ``P`` in correction form: ``Ac' E + E Ac = -Res(P)``, ``Ac = A - S P``,
    ``P + E``, with the residual ``Res`` formed in extended precision.

    Iterative refinement with an accurate residual: each step solves for the (small) correction, so its
    error is relative to the correction, and ``P`` converges to the solution of the stored ``A, S, Q``
    to about double precision where plain double arithmetic stops at ``eps`` times the condition
    number (the near-axis family of tests/controllers/test_riccati.py: 1e-9 -> below 1e-20). A step is kept only if
    the result is finite and lowers :func:`_residual`; where ``np.longdouble`` is double (some
    platforms) it is the plain Newton correction.
    """
    import scipy.linalg  # here, not at import: the gantry's controllers never need it

    best = _residual(A, S, Q, P)
    for _ in range(steps):
        try:
            E = scipy.linalg.solve_continuous_lyapunov((A - S @ P).T, -np.asarray(_residual_matrix(A, S, Q, P), float))
        except (np.linalg.LinAlgError, ValueError):
            break
        X = np.asarray(np.asarray(P, np.longdouble) + 0.5 * (E + E.T), float)
        X = 0.5 * (X + X.T)
        r = _residual(A, S, Q, X) if np.all(np.isfinite(X)) else np.inf
        if not r < best:
            break
        P, best = X, r
    return P


def riccati_seed_delta(A, B, Q, R) -> np.ndarray:
    """The seed's polynomial construction of the Riccati solution, eqs. (9)-(17), as printed.

    Kept to document and check the seed; :func:`riccati_eigenvector` spans the same subspace
    with Schur vectors and is the solver to use.

    Method (seed, after its ref. [9]). Form eq. (9) ``Rm = [[-A, S], [Q, A']]`` with
    ``S = B R^-1 B'``; take the n eigenvalues ``lambda_i`` of ``Rm`` left of the imaginary axis
    (the spectrum is symmetric about the axis, eq. (13)); form ``Delta(lambda) =
    prod_i (lambda - lambda_i)`` (eq. (14)) and the matrix ``Delta(Rm) = [[R1, R2], [R3, R4]]``
    (eq. (15), n x n blocks); read ``P`` off the blocks (eq. (17), see below).

    Derivation, and the seed's signs. The textbook Hamiltonian is ``H = [[A, -S], [-Q, -A']]``
    and the Riccati equation is equivalent to ``H [I; P] = [I; P] (A - S P)``. The seed's (9)
    is ``Rm = -H``, so ``Rm [I; P] = [I; P] (S P - A)``: for the stabilising ``P`` the columns of
    ``[I; P]`` span the invariant subspace of ``Rm`` of the eigenvalues of ``-(A - B K)``, the n
    eigenvalues *right* of the axis. ``Delta(Rm)`` annihilates the invariant subspace of the
    chosen (left) eigenvalues and maps onto the complementary one (``Rm = V J V^-1`` gives
    ``Delta(Rm) = V Delta(J) V^-1``, Cayley-Hamilton on each block), so every column of
    ``Delta(Rm)`` is ``[z; P z]``: ``R3 = P R1`` and ``R4 = P R2``. The seed's "left of the
    imaginary axis" is thus right *for its sign of (9)*; the same recipe on the textbook ``H``
    returns the anti-stabilising solution. Its (17) ``P = R4 R2^-1`` is half of these
    equations and fails when ``R2`` is singular (e.g. with a decoupled stable uncontrollable
    mode); here ``P`` solves all of them, ``P [R1 R2] = [R3 R4]``, by least squares (``[R1 R2]``
    has rank n because the subspace is a graph over the first n coordinates). Two misprints:
    the (1, 3) entry of (16) is ``-a13`` (from ``-A``), not ``-a31``; and (18) contradicts (8):
    the law is ``u = -rho^-1 (P31 phi_dot + P32 phi + P33 p)``, all plus signs (P31, P32,
    P33 > 0 for the arm; with (18)'s minus signs the closed loop is unstable).

    Numerics (not in the seed): the problem is balanced by an exact power-of-two state scaling;
    each factor ``Rm - lambda_i I`` is divided by its norm (this only rescales ``Delta``); the
    product over conjugate pairs is real in exact arithmetic, so the real part is kept after
    checking the imaginary part is negligible; the result is symmetrised. ``Delta(Rm)``
    weights the right-half-plane mode ``mu_j`` by ``prod_i |mu_j - lambda_i|``, so accuracy
    falls to roughly ``eps`` times the spread of these weights (1e-6 on a well-conditioned
    9-state problem whose closed-loop poles span 1/8-32 1/s, ``tests/controllers/test_riccati.py``),
    and with repeated closed-loop eigenvalues ``[R1 R2]`` loses rank.

    Args, Returns: as :func:`riccati_eigenvector`.

    Raises:
      ConfigError: as :func:`riccati_eigenvector`, or ``Delta(Rm)`` numerically
        rank-deficient or not real to working precision.
    """
    A, B, Q, R = _validated(A, B, Q, R)
    n = A.shape[0]
    Rm, t = _balanced_hamiltonian(A, B, Q, R)
    lam = np.linalg.eigvals(Rm)
    left = lam[lam.real < 0]
    if left.size != n:  # cannot happen after the axis check; guards the selection
        raise ConfigError(f"expected {n} eigenvalues left of the imaginary axis, got {left.size}")
    eye = np.eye(2 * n)
    delta = eye.astype(complex)
    for li in left:
        F = Rm - li * eye
        delta = delta @ (F / np.linalg.norm(F))
    if np.abs(delta.imag).max() > 1e-8 * np.abs(delta).max():
        raise ConfigError("Delta(Rm) is not real to working precision: eigenvalues are ill-conditioned")
    delta = delta.real
    top, bottom = delta[:n], delta[n:]  # [R1 R2] and [R3 R4], each (n x 2n)
    cond = np.linalg.cond(top)
    if cond > 1e13:
        raise ConfigError(f"[R1 R2] of Delta(Rm) is rank-deficient (cond = {cond:.3g}); use riccati_eigenvector()")
    Pz = np.linalg.lstsq(top.T, bottom.T, rcond=None)[0].T  # P [R1 R2] = [R3 R4]
    P = Pz / np.outer(t, t)
    return 0.5 * (P + P.T)
