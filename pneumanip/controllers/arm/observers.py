"""State observers for when only part of the state is measured (seed section 1, ref. [6]).

Both observers run on the zero-order-hold discretisation of ``x' = A x + B u``,
``y = C x``, sampled every ``dt``::

    Ad = expm(A dt),   Bd = int_0^dt expm(A s) ds B,

in predictor-corrector form with a constant gain ``L`` (n x p)::

    predict:  x-[k+1] = Ad xhat[k] + Bd u[k]
    correct:  xhat[k+1] = x-[k+1] + L (y[k+1] - C x-[k+1])

so the estimation error obeys ``e[k+1] = (I - L C) Ad e[k]`` (plus noise terms). They are
vectorised over ``nsim`` simulations: estimates are (nsim x n) arrays.

:class:`ArmObserver` runs such Kalman filters (:func:`seed_filter`, on the seed's arm model)
with the corrections the pneumatic arm forces on them: the estimator of controller
``lqr-observer``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.flow_inverse import FlowLaw
from pneumanip.actuators.sensors import Encoder
from pneumanip.controllers.arm._matrices import as_matrix, check_weight, format_eigenvalue, pbh_defect
from pneumanip.controllers.arm.design import seed_model
from pneumanip.errors import ConfigError
from pneumanip.params import checks as _validate

if TYPE_CHECKING:
    from pneumanip.controllers.arm.params import ArmObserverParams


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
        A, B, C = as_matrix("A", A), as_matrix("B", B, column=True), as_matrix("C", C)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ConfigError(f"A must be square (n x n), got shape {A.shape}")
        if B.shape[0] != n:
            raise ConfigError(f"B must be (n x m) with n = {n} rows, got shape {B.shape}")
        if C.shape[1] != n:
            raise ConfigError(f"C must be (p x n) with n = {n} columns, got shape {C.shape}")
        self.dt = _validate.positive(owner, "dt", dt)
        lam = pbh_defect(A, C, rows=True)
        if lam is not None:
            raise ConfigError(f"(A, C) is not observable: mode at lambda = {format_eigenvalue(lam)} is not seen by C")
        self.Ad, self.Bd = zoh(A, B, self.dt)
        self.C = C
        lam = pbh_defect(self.Ad, C, rows=True)
        if lam is not None:
            raise ConfigError(
                f"(Ad, C) is not observable at dt = {self.dt:g} s: mode z = {format_eigenvalue(lam)} "
                "is lost by sampling"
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
        Qn, Rn = as_matrix("Qn", Qn), as_matrix("Rn", Rn)
        check_weight("Qn", Qn, n, "n x n", definite=False)
        check_weight("Rn", Rn, p, "p x p", definite=True)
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
        from scipy.signal import place_poles  # here: importing it costs seconds; listing the scenes needs none of it

        try:
            res = place_poles(Ab.T, (Cb @ Ab).T, z)
        except ValueError as exc:
            raise ConfigError(f"cannot place observer poles {poles!r}: {exc}") from None
        self.L = res.gain_matrix.T * t[:, None]


def seed_filter(a13: float, a31: float, params: ArmObserverParams, encoder: Encoder,
                dt: float) -> tuple[KalmanFilter, np.ndarray]:
    """The Kalman filter of the seed's arm model ``[phi_dot, phi, p]`` from the angle encoder.

    The model (:func:`~pneumanip.controllers.arm.design.seed_model`) has ``a31`` times
    ``params.exponent``; process noise ``diag((a dt)^2, 0, (r dt)^2)`` with ``a``, ``r`` the
    acceleration and pressure-rate noises of ``params``; measurement noise the encoder's
    quantisation ``res^2 / 12`` plus its noise squared.

    Returns:
      ``(filter, A)``: the filter and its continuous state matrix (3 x 3).
    """
    A, B = seed_model(a13, params.exponent * a31)
    C = np.array([[0.0, 1.0, 0.0]])
    Qn = np.diag([(params.acceleration_noise_rad_s2 * dt) ** 2, 0.0, (params.pressure_rate_noise_pa_s * dt) ** 2])
    res = encoder.resolution_m
    Rn = np.array([[res**2 / 12.0 + encoder.noise_m**2]])
    return KalmanFilter(A, B, C, dt=dt, Qn=Qn, Rn=Rn), A


class ArmObserver:
    """The arm's velocity and pressure difference from its angle alone (controller ``lqr-observer``).

    Kalman filters on the seed's model (:func:`seed_filter`), one per group of simulations that
    share a design, input the pressure-difference rate the valve is commanded to make. Three
    additions the plant forces on them, none of which measures anything:

    1. the filter's ``a31`` is a constant, the chambers' is not (the pressures rise 20 % with
       the valve's leakage, the volumes change with the angle): the difference, computed from
       the estimated pressures and the measured angle, is fed to the filter as a known input,
       ``u_f = u - (c(t) - a31_f) phi_dot^`` (:meth:`compression_gain`);
    2. the flow law needs both pressures, the model knows only their difference: the common
       mode is predicted open loop from the commanded flows (:meth:`_common_mode`);
    3. while the seals hold the arm the encoder says nothing about ``p``: after
       ``stuck_samples`` periods without a count the filter keeps its model's integral of the
       commanded rate, with the arm at rest where the encoder reads.

    What it cannot do: friction and pressure enter the angle only as their sum (the pair
    ``(p, p_f)`` is unobservable from the angle), so ``p^`` is the net accelerating pressure.

    Args:
      flow: the simulations' flow law (:meth:`FlowLaw.from_drives`).
      drives: ``(nsim,)`` the simulations' drives (their cylinders).
      lever_m: the actuator's gear ``l``, m.
      period_s: the sample period, s.
      stuck_samples: periods without an encoder count after which the seals hold the arm.
    """

    def __init__(self, flow: FlowLaw, drives: Sequence[PneumaticDrive], lever_m: float, period_s: float,
                 stuck_samples: int):
        self.flow, self.lever_m, self.period_s = flow, float(lever_m), float(period_s)
        self.count = np.array([d.cylinder.count for d in drives], dtype=float)
        self.area_a = np.array([d.cylinder.area_a for d in drives])
        if not isinstance(stuck_samples, (int, np.integer)) or stuck_samples < 1:
            raise ConfigError(f"ArmObserver.stuck_samples must be an integer >= 1, got {stuck_samples!r}")
        self.stuck_samples = int(stuck_samples)

    def reset(self, groups: Sequence[tuple[np.ndarray, KalmanFilter, float]], start: np.ndarray,
              common_mode_pa: np.ndarray) -> None:
        """Start at rest at ``start`` (``(nsim,)`` rad) with ``p = 0`` and the chambers' mean ``common_mode_pa``.

        Args:
          groups: ``(indices, filter, a31_f)`` per group of simulations; ``a31_f`` the filter's
            ``-A[2, 0]``, Pa/rad.
          start: ``(nsim,)`` angles, rad.
          common_mode_pa: ``(nsim,)`` ``(p_A + p_B) / 2`` at the start, Pa.
        """
        start = np.asarray(start, dtype=float)
        n = start.shape[0]
        self.groups = [(idx, kf) for idx, kf, _ in groups]
        self.a31 = np.zeros(n)
        for idx, kf, a31 in groups:
            kf.reset(idx.size, np.column_stack([np.zeros(idx.size), start[idx], np.zeros(idx.size)]))
            self.a31[idx] = a31
        self.v = np.zeros(n)
        self.p_hat = np.zeros(n)
        self.p_m = np.asarray(common_mode_pa, dtype=float).copy()
        self.p_hat_prev = np.zeros(n)
        self.phi_prev = start.copy()
        self.still = np.zeros(n, np.int64)

    def update(self, phi: np.ndarray, u: np.ndarray, s: np.ndarray):
        """One sample: the encoder's new angle after the period with rate ``u`` and opening ``s``.

        Args:
          phi: ``(nsim,)`` encoder angles, rad.
          u: ``(nsim,)`` the pressure-difference rate commanded over the last period, Pa/s.
          s: ``(nsim,)`` the opening commanded over it.

        Returns:
          ``(phi_dot, p, p_A, p_B)``, each ``(nsim,)``: rad/s and Pa (the estimate's own arrays).
        """
        phi_prev = self.phi_prev
        self.still = np.where(phi != phi_prev, 0, self.still + 1)
        stuck = self.still >= self.stuck_samples
        u_obs = u - (self.compression_gain(phi) - self.a31) * self.v
        for idx, kf in self.groups:
            xh = kf.update(u_obs[idx, None], phi[idx, None])
            st = stuck[idx]
            if st.any():
                # held by the seals: the encoder says nothing about p; keep the model's
                # integral of the rate (p' = u at rest) and the arm at rest where it reads
                xs = np.column_stack([np.zeros(idx.size), phi[idx], self.p_hat[idx] + u[idx] * self.period_s])
                xh = np.where(st[:, None], xs, xh)
                kf.reset(idx.size, xh)
            self.v[idx], self.p_hat[idx] = xh[:, 0], xh[:, 2]
        pa, pb = self._common_mode(phi, phi_prev, self.p_hat, s)
        return self.v, self.p_hat, pa, pb

    def compression_gain(self, phi: np.ndarray) -> np.ndarray:
        """``gamma count F_n l (p_A / V_A + p_B / V_B)``: the chambers' ``-dp/dphi_dot`` now, Pa/rad, ``(nsim,)``.

        The filter's model has the constant ``a31`` of its design point; the difference to this
        (pressures and volumes move, by 20 % and more over a move) is fed to it as a known input.
        """
        va, vb = self.flow.volumes(phi)
        pa, pb = self.p_m + 0.5 * self.p_hat, self.p_m - 0.5 * self.p_hat
        return self.flow.gamma * self.count * self.area_a * self.lever_m * (pa / va + pb / vb)

    def _common_mode(self, phi, phi_prev, p, s) -> tuple[np.ndarray, np.ndarray]:
        """Chamber pressures for the flow law when only the angle is measured, ``(nsim,)`` each.

        The flow law needs both pressures, the seed's model (and the angle) gives only their
        difference. The common mode ``p_m = (p_A + p_B) / 2`` is predicted open loop from the
        flows of the opening commanded over the last period and the volume change read by the
        encoder (adiabatic chambers, the flow law's temperature)::

            p_m' = (r_A + r_B) / 2 - (gamma / 2) (p_A / V_A - p_B / V_B) V_A',   V_A' = -V_B'

        It needs no correction: the valve's leakage pulls model and plant to the same level.
        """
        pa, pb = self.p_m + 0.5 * self.p_hat_prev, self.p_m - 0.5 * self.p_hat_prev
        ra, rb = self.flow.chamber_rates(s, pa, pb, phi_prev)
        va, vb = self.flow.volumes(phi_prev)
        dva = self.flow.volumes(phi)[0] - va
        gamma = self.flow.gamma
        self.p_m = self.p_m + 0.5 * (ra + rb) * self.period_s - 0.5 * gamma * (pa / va - pb / vb) * dva
        self.phi_prev, self.p_hat_prev = phi, p.copy()
        return self.p_m + 0.5 * p, self.p_m - 0.5 * p
