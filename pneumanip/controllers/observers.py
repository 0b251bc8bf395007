"""State observers for when only part of the state is measured (seed section 1, ref. [6]).

Both observers run on the zero-order-hold discretisation of ``x' = A x + B u``,
``y = C x``, sampled every ``dt``::

    Ad = expm(A dt),   Bd = int_0^dt expm(A s) ds B,

in predictor-corrector form with a constant gain ``L`` (n x p)::

    predict:  x-[k+1] = Ad xhat[k] + Bd u[k]
    correct:  xhat[k+1] = x-[k+1] + L (y[k+1] - C x-[k+1])

so the estimation error obeys ``e[k+1] = (I - L C) Ad e[k]`` (plus noise terms). They are
vectorised over ``nsim`` simulations: estimates are (nsim x n) arrays.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal

from pneumanip import _validate
from pneumanip.controllers.lqr import _check_weight, _fmt, _matrix, _pbh_defect
from pneumanip.errors import ConfigError


def zoh(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``.

    Args:
      A: state matrix (n x n).
      B: input matrix (n x m).
      dt: sample time (s), positive.

    Returns:
      ``(Ad, Bd)``: (n x n), (n x m).
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


class _Observer:
    """Constant-gain predictor-corrector observer on the ZOH model (see the module docstring).

    Attributes:
      Ad: discrete state matrix (n x n).
      Bd: discrete input matrix (n x m).
      C: output matrix (p x n).
      L: corrector gain (n x p).
      dt: sample time (s).
    """

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    L: np.ndarray

    def __init__(self, owner: str, A, B, C, dt: float):
        A, B, C = _matrix("A", A), _matrix("B", B, column=True), _matrix("C", C)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ConfigError(f"A must be square (n x n), got shape {A.shape}")
        if B.shape[0] != n:
            raise ConfigError(f"B must be (n x m) with n = {n} rows, got shape {B.shape}")
        if C.shape[1] != n:
            raise ConfigError(f"C must be (p x n) with n = {n} columns, got shape {C.shape}")
        self.dt = _validate.positive(owner, "dt", dt)
        lam = _pbh_defect(A, C, rows=True)
        if lam is not None:
            raise ConfigError(f"(A, C) is not observable: mode at lambda = {_fmt(lam)} is not seen by C")
        self.Ad, self.Bd = zoh(A, B, self.dt)
        self.C = C
        lam = _pbh_defect(self.Ad, C, rows=True)
        if lam is not None:
            raise ConfigError(
                f"(Ad, C) is not observable at dt = {self.dt:g} s: mode z = {_fmt(lam)} is lost by sampling"
            )
        self._xhat: np.ndarray | None = None

    @property
    def error_matrix(self) -> np.ndarray:
        """``(I - L C) Ad`` (n x n): the estimation error's transition matrix."""
        return (np.eye(self.Ad.shape[0]) - self.L @ self.C) @ self.Ad

    def reset(self, nsim: int, x0=None) -> None:
        """Start ``nsim`` estimates at ``x0`` (n,) or (nsim x n); zero if None."""
        if not isinstance(nsim, (int, np.integer)) or nsim < 1:
            raise ConfigError(f"nsim must be a positive integer, got {nsim!r}")
        n = self.Ad.shape[0]
        xhat = np.zeros((nsim, n))
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float)
            if x0.shape not in ((n,), (nsim, n)):
                raise ConfigError(f"x0 must be (n,) or (nsim x n) = ({nsim} x {n}), got shape {x0.shape}")
            xhat[:] = x0
        self._xhat = xhat

    def update(self, u, y) -> np.ndarray:
        """Advance one sample: input ``u[k]`` held over the step, then measurement ``y[k+1]``.

        Args:
          u: input applied since the last update (nsim x m).
          y: measurement at the new sample (nsim x p).

        Returns:
          The new estimate ``xhat[k+1]`` (nsim x n), also kept as :attr:`xhat`.
        """
        if self._xhat is None:
            raise ConfigError("call reset(nsim) before update()")
        nsim = self._xhat.shape[0]
        u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
        for name, arr, k in (("u", u, self.Bd.shape[1]), ("y", y, self.C.shape[0])):
            if arr.shape != (nsim, k):
                raise ConfigError(f"{name} must be (nsim x {k}) = ({nsim} x {k}), got shape {arr.shape}")
        xpred = self._xhat @ self.Ad.T + u @ self.Bd.T
        self._xhat = xpred + (y - xpred @ self.C.T) @ self.L.T
        return self._xhat

    @property
    def xhat(self) -> np.ndarray:
        """Current estimates (nsim x n)."""
        if self._xhat is None:
            raise ConfigError("call reset(nsim) before reading xhat")
        return self._xhat


class KalmanFilter(_Observer):
    """Steady-state discrete Kalman filter on the ZOH model of ``(A, B, C)``.

    Model and filter::

        x[k+1] = Ad x[k] + Bd u[k] + w[k],   w ~ N(0, Qn)
        y[k]   = C x[k] + v[k],              v ~ N(0, Rn)

        P- = Ad P- Ad' - Ad P- C' (C P- C' + Rn)^-1 C P- Ad' + Qn     (DARE)
        L  = P- C' (C P- C' + Rn)^-1,        P+ = (I - L C) P-

        x-[k+1] = Ad xhat[k] + Bd u[k],   xhat[k+1] = x-[k+1] + L (y[k+1] - C x-[k+1])

    ``P-`` and ``P+`` are the steady-state covariances of the prediction and of the filtered
    error ``x - xhat``. The one-step predictor gain of python-control's ``dlqe`` is ``Ad L``.

    Attributes:
      P_prior: ``P-`` (n x n).
      P_post: ``P+`` (n x n).
      (and those of the predictor-corrector base: ``Ad``, ``Bd``, ``C``, ``L``, ``dt``)
    """

    def __init__(self, A, B, C, *, dt: float, Qn, Rn):
        """Design the filter.

        Args:
          A: continuous state matrix (n x n).
          B: continuous input matrix (n x m).
          C: output matrix (p x n); ``(A, C)`` must be observable.
          dt: sample time (s).
          Qn: covariance of the discrete process noise ``w[k]`` (n x n), symmetric PSD.
          Rn: covariance of the measurement noise ``v[k]`` (p x p), symmetric PD.

        Raises:
          ConfigError: bad shapes or values, ``(A, C)`` not observable, or no stabilising
            DARE solution (a mode on the unit circle not driven by ``Qn``).
        """
        super().__init__("KalmanFilter", A, B, C, dt)
        n, p = self.Ad.shape[0], self.C.shape[0]
        Qn, Rn = _matrix("Qn", Qn), _matrix("Rn", Rn)
        _check_weight("Qn", Qn, n, "n x n", definite=False)
        _check_weight("Rn", Rn, p, "p x p", definite=True)
        try:
            Pm = scipy.linalg.solve_discrete_are(self.Ad.T, self.C.T, Qn, Rn)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ConfigError(f"no stabilising Kalman filter: {exc}") from None
        Pm = 0.5 * (Pm + Pm.T)
        self.L = np.linalg.solve(self.C @ Pm @ self.C.T + Rn, self.C @ Pm).T
        self.P_prior = Pm
        Pp = (np.eye(n) - self.L @ self.C) @ Pm
        self.P_post = 0.5 * (Pp + Pp.T)
        radius = np.abs(np.linalg.eigvals(self.error_matrix)).max()
        if radius >= 1.0 - 1e-9:  # scipy returns a non-stabilising solution in this case
            raise ConfigError(
                f"no stabilising Kalman filter: the error dynamics have spectral radius {radius:.12g}; "
                f"Qn must drive every mode of Ad on the unit circle"
            )


class Luenberger(_Observer):
    """Luenberger observer with continuous-time error poles, realised on the ZOH model.

    The requested poles ``p_i`` (continuous, Re < 0) map to discrete ``z_i = exp(p_i dt)``
    (the exact sampled equivalent), placed as the eigenvalues of the error matrix::

        e[k+1] = (I - L C) Ad e[k],   eig((I - L C) Ad) = {exp(p_i dt)},

    by ``scipy.signal.place_poles`` on ``(Ad', (C Ad)')`` (``Ad`` is invertible, so this pair is
    controllable exactly when ``(Ad, C)`` is observable), in diagonally balanced coordinates.
    Update equations: module docstring.
    """

    def __init__(self, A, B, C, *, dt: float, poles):
        """Design the observer.

        Args:
          A: continuous state matrix (n x n).
          B: continuous input matrix (n x m).
          C: output matrix (p x n); ``(A, C)`` must be observable.
          dt: sample time (s).
          poles: continuous error poles (n,), Re < 0, complex ones in conjugate pairs, none
            repeated more than p times.

        Raises:
          ConfigError: bad shapes or poles, or ``(A, C)`` not observable.
        """
        super().__init__("Luenberger", A, B, C, dt)
        n = self.Ad.shape[0]
        p = np.atleast_1d(np.asarray(poles, dtype=complex))
        if p.shape != (n,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"poles must be {n} finite values (n,), got {poles!r}")
        if np.any(p.real >= 0):
            raise ConfigError(f"poles must have Re < 0 for a converging observer, got {poles!r}")
        if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), rtol=1e-12, atol=0.0):
            raise ConfigError(f"complex poles must come in conjugate pairs, got {poles!r}")
        self.poles = p
        z = np.exp(p * self.dt)
        # Place in balanced coordinates x = T xb (states in rad and Pa differ by decades): L = T Lb.
        _, (t, _) = scipy.linalg.matrix_balance(self.Ad, permute=False, separate=True)
        Ab, Cb = self.Ad * t[None, :] / t[:, None], self.C * t[None, :]
        try:
            res = scipy.signal.place_poles(Ab.T, (Cb @ Ab).T, z)
        except ValueError as exc:
            raise ConfigError(f"cannot place observer poles {poles!r}: {exc}") from None
        self.L = res.gain_matrix.T * t[:, None]
