"""Linear-quadratic regulator for the seed's Tsiclon angle manipulator (seed section 2).

The arm's linearised drive, seed eqs. (2)-(3), with state ``x = [phi_dot, phi, p]``
(angular velocity in rad/s, angle in rad, pressure difference in Pa) and control
``u = (R T / V) g`` (Pa/s)::

    x1' = a13 x3,   x2' = x1,   x3' = -a31 x1 + u,
    a13 = 2 F_n l / (m L^2),   a31 = 2 P F_n l / V.

The regulator minimises ``I = int_0^inf (x' Q x + u' R u) dt`` (seed eq. (4), with
``Q = diag(0, r2, r3)`` and ``R = rho``) with ``u = -K x``, ``K = R^-1 B' P`` (eq. (8)) and
``P`` the stabilising solution of the algebraic Riccati equation (eq. (5))::

    A' P + P A - P B R^-1 B' P + Q = 0.

Two solvers: :func:`riccati_eigenvector` (the seed's eigenvector method, eqs. (9)-(17), with
the invariant subspace spanned by ordered Schur vectors; :func:`riccati_seed_delta` is the
seed's polynomial construction as printed; both in :mod:`pneumanip.controllers.arm.riccati` and
re-exported here) and :func:`lqr` (scipy's Schur-vector solver, or python-control's ``lqr``),
which :func:`scaled_lqr` calls on the balanced problem; and :func:`integral_poles`, the closed loop
with an integral of one state added.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from pneumanip.controllers.arm._matrices import as_matrix, check_weight
from pneumanip.controllers.arm.riccati import (
    _balanced_hamiltonian,
    _state_powers_of_two,
    _validated,
    riccati_eigenvector,
    riccati_seed_delta,
)
from pneumanip.errors import ConfigError
from pneumanip.params import checks as _validate

__all__ = [
    "LQRDesign",
    "dominant_pole",
    "integral_poles",
    "lqr",
    "riccati_eigenvector",
    "riccati_seed_delta",
    "scaled_lqr",
    "seed_coefficients",
    "seed_gain",
    "seed_model",
    "state_scaling",
]


def seed_coefficients(
    *,
    piston_area_m2: float,
    lever_m: float,
    mass_kg: float,
    arm_length_m: float,
    pressure_pa: float,
    volume_m3: float,
) -> tuple[float, float]:
    """Coefficients of the seed's linear arm model, eqs. (3).

    ``a13 = 2 F_n l / (m L^2)`` and ``a31 = 2 P F_n l / V``.

    Args:
      piston_area_m2: piston cross-section ``F_n`` (m^2).
      lever_m: lever ``l`` of the cylinder force about the joint (m).
      mass_kg: mass ``m`` of gripper and object at the arm's end (kg).
      arm_length_m: arm length ``L`` (m).
      pressure_pa: chamber pressure ``P`` at the equilibrium piston position (Pa).
      volume_m3: full cylinder volume ``V`` (m^3).

    Returns:
      ``(a13, a31)``: ``a13`` in rad/(s^2 Pa), ``a31`` in Pa s/(rad s) = Pa/rad.

    Raises:
      ConfigError: an argument is not a positive finite number.
    """
    args = dict(
        piston_area_m2=piston_area_m2,
        lever_m=lever_m,
        mass_kg=mass_kg,
        arm_length_m=arm_length_m,
        pressure_pa=pressure_pa,
        volume_m3=volume_m3,
    )
    v = {k: _validate.positive("seed_coefficients", k, x) for k, x in args.items()}
    a13 = 2.0 * v["piston_area_m2"] * v["lever_m"] / (v["mass_kg"] * v["arm_length_m"] ** 2)
    a31 = 2.0 * v["pressure_pa"] * v["piston_area_m2"] * v["lever_m"] / v["volume_m3"]
    return a13, a31


def seed_model(a13: float, a31: float) -> tuple[np.ndarray, np.ndarray]:
    """State-space matrices of the seed's arm model, eq. (2).

    ``x' = A x + B u`` with ``x = [phi_dot, phi, p]``::

        A = [[0, 0, a13], [1, 0, 0], [-a31, 0, 0]],   B = [[0], [0], [1]].

    Args:
      a13: pressure-to-acceleration gain (rad/(s^2 Pa)), from :func:`seed_coefficients`.
      a31: velocity-to-pressure-rate gain (Pa/rad), from :func:`seed_coefficients`.

    Returns:
      ``(A, B)``: ``A`` (3 x 3), ``B`` (3 x 1).

    Raises:
      ConfigError: ``a13`` or ``a31`` is not a positive finite number.
    """
    a13 = _validate.positive("seed_model", "a13", a13)
    a31 = _validate.positive("seed_model", "a31", a31)
    A = np.array([[0.0, 0.0, a13], [1.0, 0.0, 0.0], [-a31, 0.0, 0.0]])
    B = np.array([[0.0], [0.0], [1.0]])
    return A, B


@dataclasses.dataclass(frozen=True, eq=False)
class LQRDesign:
    """A state-feedback design ``u = -K x`` with ``K = R^-1 B' P``.

    Attributes:
      K: feedback gain (m x n).
      P: stabilising solution of the Riccati equation (n x n); the optimal cost from
        ``x0`` is ``x0' P x0``.
      poles: eigenvalues of ``A - B K`` (n,), complex.
      method: the solver used, ``"schur"``, ``"control"`` or ``"eigenvector"``.
    """

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    method: str

    def __post_init__(self):
        for name in ("K", "P", "poles"):
            getattr(self, name).setflags(write=False)


def seed_gain(P, B, R) -> np.ndarray:
    """Optimal feedback gain of seed eq. (8): ``K = R^-1 B' P``, so ``u = -K x``.

    Args:
      P: Riccati solution (n x n).
      B: input matrix (n x m); a 1-D array of length n is one column.
      R: input weight (m x m), symmetric positive definite; a scalar when m = 1.

    Returns:
      K (m x n).

    Raises:
      ConfigError: shapes do not match or ``R`` is not symmetric positive definite.
    """
    P, B, R = as_matrix("P", P), as_matrix("B", B, column=True), as_matrix("R", R)
    n, m = B.shape
    if P.shape != (n, n):
        raise ConfigError(f"P must be (n x n) = ({n} x {n}) to match B, got shape {P.shape}")
    check_weight("R", R, m, "m x m", definite=True)
    return np.linalg.solve(R, B.T @ P)


def lqr(A, B, Q, R, *, method: Literal["schur", "control", "eigenvector"] = "schur") -> LQRDesign:
    """Continuous-time LQR design ``u = -K x``.

    Minimises ``int_0^inf (x' Q x + u' R u) dt`` subject to ``x' = A x + B u``;
    ``K = R^-1 B' P`` with ``A' P + P A - P B R^-1 B' P + Q = 0``.

    Args:
      A: state matrix (n x n).
      B: input matrix (n x m); a 1-D array of length n is one column.
      Q: state weight (n x n), symmetric positive semidefinite.
      R: input weight (m x m), symmetric positive definite; a scalar when m = 1.
      method: ``"schur"`` (``scipy.linalg.solve_continuous_are``: the ordered Schur vectors of
        the extended pencil, Arnold and Laub), ``"control"`` (python-control's ``lqr``: the same
        calls without slycot, slycot's ``sb02md`` with it; importing python-control takes 1-2 s,
        matplotlib with it) or ``"eigenvector"`` (:func:`riccati_eigenvector`, the seed's method).

    Returns:
      The design: ``K`` (m x n), ``P`` (n x n), closed-loop ``poles`` (n,).

    Raises:
      ConfigError: as :func:`riccati_eigenvector`, or an unknown ``method``.
    """
    _validate.one_of("lqr", "method", method, ("schur", "control", "eigenvector"))
    A, B, Q, R = _validated(A, B, Q, R)
    if method == "eigenvector":
        P = riccati_eigenvector(A, B, Q, R)
        K = seed_gain(P, B, R)
        poles = np.linalg.eigvals(A - B @ K)
    else:
        _balanced_hamiltonian(A, B, Q, R)  # raises if no stabilising solution exists
        if method == "schur":
            import scipy.linalg  # here, not at import: the gantry's controllers never need it

            P = scipy.linalg.solve_continuous_are(A, B, Q, R)
            K = np.linalg.solve(R, B.T @ P)
            poles = np.linalg.eig(A - B @ K)[0]  # as python-control: eig, not eigvals (LAPACK's other path)
        else:
            import control  # python-control imports matplotlib when it is installed: only when asked for

            K, P, poles = control.lqr(A, B, Q, R)
        K, P = np.asarray(K, dtype=float), 0.5 * (np.asarray(P) + np.asarray(P).T)
    return LQRDesign(K=K, P=P, poles=np.asarray(poles, dtype=complex), method=method)


def dominant_pole(poles) -> complex:
    """The pole with the largest real part (slowest decay); of a conjugate pair, ``Im >= 0``.

    Args:
      poles: closed-loop poles (n,), real or complex.

    Returns:
      The dominant pole; its time constant is ``-1 / Re``.

    Raises:
      ConfigError: ``poles`` is empty or not finite.
    """
    p = np.atleast_1d(np.asarray(poles, dtype=complex)).ravel()
    if p.size == 0 or not np.all(np.isfinite(p)):
        raise ConfigError(f"poles must be a non-empty finite array, got {poles!r}")
    return complex(max(p, key=lambda z: (z.real, z.imag)))


def state_scaling(A, B, Q, R) -> np.ndarray:
    """Powers of two ``t`` (n,) that balance the Hamiltonian of ``(A, B, Q, R)`` in ``x = diag(t) z``.

    The arm's states span ten decades (rad and Pa): scipy's Schur-based Riccati solver, which
    python-control calls too, is not invariant to the states' units; on the raw nominal arm problem
    its gains are off by 2e-4 (its Riccati residual is 1e-2 of the equation's terms, the seed
    method's 3e-14); on the balanced problem they agree with the seed method's to 1e-9 or
    better. Powers of two keep the scaling exact.
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R))
    S = B @ np.linalg.solve(R, B.T)
    return _state_powers_of_two(np.block([[A, -S], [-Q, -A.T]]), A.shape[0])


def scaled_lqr(A, B, Q, R) -> LQRDesign:
    """The Schur-vector LQR (:func:`lqr`, ``method="schur"``) on the balanced problem.

    With ``x = T z`` (``T = diag(t)``, :func:`state_scaling`): ``(T^-1 A T, T^-1 B, T Q T, R)``
    is solved, and ``K = K_z T^-1``, ``P = T^-1 P_z T^-1``; the poles are the same.

    Raises:
      ConfigError: as :func:`lqr`.
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R))
    t = state_scaling(A, B, Q, R)
    d = lqr(A * t[None, :] / t[:, None], B / t[:, None], Q * np.outer(t, t), R, method="schur")
    return LQRDesign(K=d.K / t[None, :], P=d.P / np.outer(t, t), poles=d.poles.copy(), method="schur")


def integral_poles(A: np.ndarray, B: np.ndarray, K: np.ndarray, integral_time_s: float,
                   *, error_index: int = 1) -> np.ndarray:
    """Closed-loop poles with the integral engaged: ``u = -K x - K_e w``, ``w' = x_e / T_i``.

    ``eig([[A - B K, -B K_e], [e_e' / T_i, 0]])`` with ``K_e = K[:, error_index]``.

    Args:
      A: state matrix (n x n).
      B: input matrix (n x m).
      K: feedback gain (m x n).
      integral_time_s: ``T_i``, s.
      error_index: the state ``x_e`` that is integrated.

    Returns:
      The (n + 1,) poles, complex.
    """
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A - B @ K
    M[:n, n] = -(B @ K[:, error_index])
    M[n, error_index] = 1.0 / integral_time_s
    return np.linalg.eigvals(M)


def _rel(X, Y) -> float:
    """``|X - Y| / |Y|`` in the Frobenius norm (``|Y|`` floored at 1e-300)."""
    return float(np.linalg.norm(np.asarray(X) - np.asarray(Y)) / max(np.linalg.norm(Y), 1e-300))
