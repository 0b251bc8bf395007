"""Checks of the matrices the LQR designs and the observers take: shapes, weights, PBH rank tests."""

from __future__ import annotations

import numpy as np

from pneumanip.errors import ConfigError

# Relative tolerances of the rank and symmetry tests (scaled by the norm of the balanced matrix).
RANK_TOL = 1e-8
SYM_TOL = 1e-10


def as_matrix(name: str, value, *, column: bool = False) -> np.ndarray:
    """``value`` as a finite 2-D float array (scalars become (1 x 1); 1-D a column if asked)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a real matrix, got {value!r}") from None
    if a.ndim == 1 and column:
        a = a[:, None]
    a = np.atleast_2d(a)
    if a.ndim != 2:
        raise ConfigError(f"{name} must be a 2-D matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise ConfigError(f"{name} must be finite, got {a[bad]} at index {bad}")
    return a


def check_weight(name: str, W: np.ndarray, k: int, dims: str, *, definite: bool) -> None:
    """Raise unless ``W`` is (k x k), symmetric and PSD (PD if ``definite``)."""
    if W.shape != (k, k):
        raise ConfigError(f"{name} must be ({dims}) = ({k} x {k}), got shape {W.shape}")
    scale = max(np.abs(W).max(), np.finfo(float).tiny)
    asym = np.abs(W - W.T).max()
    if asym > SYM_TOL * scale:
        raise ConfigError(f"{name} must be symmetric, got max |{name} - {name}'| = {asym:.3g}")
    lo = np.linalg.eigvalsh(W).min()
    if definite and lo <= 0.0:
        raise ConfigError(f"{name} must be positive definite, got smallest eigenvalue {lo:.3g}")
    if not definite and lo < -1e-12 * scale:
        raise ConfigError(f"{name} must be positive semidefinite, got smallest eigenvalue {lo:.3g}")


def format_eigenvalue(z: complex) -> str:
    """An eigenvalue for a message: real if its imaginary part is roundoff."""
    z = complex(z)
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return f"{z.real + 0.0:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def pbh_defect(A: np.ndarray, X: np.ndarray, *, rows: bool, keep=lambda lam: True):
    """First eigenvalue of ``A`` at which the PBH matrix loses rank, or None.

    ``[A - lam I, X]`` (``rows=False``, controllability) or ``[A - lam I; X]`` (``rows=True``,
    observability), after a diagonal balancing of ``A`` so the test is unit-independent.
    """
    n = A.shape[0]
    import scipy.linalg  # here, not at import: the gantry's controllers never need it
    _, (t, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ab = A * t[None, :] / t[:, None]
    Xb = X * t[None, :] if rows else X / t[:, None]
    Xb = Xb / np.maximum(np.linalg.norm(Xb, axis=1 if rows else 0, keepdims=True), 1e-300)
    scale = max(np.linalg.norm(Ab, 2), 1.0)
    for lam in np.linalg.eigvals(Ab):
        if not keep(lam):
            continue
        M = Ab - lam * np.eye(n)
        M = np.vstack([M, Xb]) if rows else np.hstack([M, Xb])
        if np.linalg.svd(M, compute_uv=False)[-1] <= RANK_TOL * scale:
            return lam
    return None
