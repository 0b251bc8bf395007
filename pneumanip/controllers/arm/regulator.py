"""The seed's LQR for the Tsiclon angle manipulator (section 2) on the pneumatic plant.

The pieces: the seed's third-order model with this package's numbers and its LQR
(:mod:`pneumanip.controllers.arm.model`: ``x = [phi_dot, e, p]``, ``e = phi - phi_target``,
``p = p_A - p_B``, control ``u`` the pressure-difference rate); the valve's flow law inverted
(:mod:`pneumanip.actuators.flow_inverse`), which turns the demanded rate into an opening at
the measured pressures; the encoder-only estimator (:class:`~pneumanip.controllers.arm.observers.ArmObserver`);
the finite-difference linearisation of the full plant (:mod:`pneumanip.sim.linearisation`). Here:
the parameters, the controllers and their registration (:data:`SPECS`).

**Friction, and the integral action the seed does not have.** At rest the seed's law
settles its pressure difference at ``p = -(K2/K3) e``; the seals hold the arm while
``|p| < p_f`` (breakaway 0.30 bar for the assumed friction), so it stops anywhere within
``|e| < K3 p_f / K2`` of the target: 1.3 degrees for the default weights, thirteen times the
0.1 degree specification. So (:class:`ArmLQRParams`) the regulated error is shifted by an
integral ``w`` that runs only while the arm is stuck near the target (within a window, at
low speed) and is cleared once the arm is inside a hold band (the pressure it built is let
go and the seals stop the arm there)::

    u = -(K1 phi_dot + K2 (e + w) + K3 p),
    w' = e / T_i    while |e| <= window, |phi_dot| <= v_i, |e| > hold,
    w  = 0          while |e| <= hold.

**Valve.** ``u`` becomes an opening by :meth:`~pneumanip.actuators.flow_inverse.FlowLaw.opening`,
the opening a current inside the valve's linear zones
(:meth:`~pneumanip.actuators.valves.ProportionalValve.current_for_opening`, which also jumps
the closed zone) and a DAC code. At full opening the demand saturates; the integral is then
frozen (anti-windup).

**Encoder only** (``lqr-observer``): a Kalman filter on the seed's model estimates
``phi_dot`` and ``p`` from the angle (:class:`ArmLQR` and
:class:`~pneumanip.controllers.arm.observers.ArmObserver` explain what it needs beyond the seed).

**Beyond the seed** (:func:`~pneumanip.sim.linearisation.linearise_drive`, :func:`nonlinear_design`,
:class:`ArmNonlinearLQR`): a design on the finite-difference linearisation of the whole
nonlinear plant, MuJoCo arm and pneumatic layer, with states ``[phi_dot, phi, p_A, p_B]`` and
the spool opening as input.

**Per-simulation drives** (``io.drives``, e.g. a sweep of the supply pressure): one design per
target and drive (:class:`~pneumanip.controllers.arm.base.ArmController`); a simulation runs as
it would in a batch of its drive alone.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.controllers.arm.base import ArmController
from pneumanip.controllers.arm.design import LQRDesign, scaled_lqr
from pneumanip.controllers.arm.law import lqr_law_rows, lqr_update, nonlinear_update
from pneumanip.controllers.arm.model import ArmModel, arm_model, seed_design
from pneumanip.controllers.arm.params import ArmLQRParams, ArmObserverParams
from pneumanip.controllers.base import AxisIO, ControllerSpec, bind, chain
from pneumanip.errors import ConfigError
from pneumanip.params import checks as v

if TYPE_CHECKING:  # scipy.signal and the linearisation load when an arm controller is built, not with the registry
    from pneumanip.controllers.arm.observers import KalmanFilter
    from pneumanip.sim.linearisation import Linearisation

# ----------------------------------------------------------------------------------------------
# the controllers


class ArmLQR(ArmController):
    """The seed's LQR (eqs. (2)-(8)) with integral action on the pneumatic arm, vectorised over nsim.

    Control law, every period (state and integral ``w`` as in the module docstring)::

        u = -(K1 phi_dot^ + K2 (e + w) + K3 p^)
        s = FlowLaw.opening(u; p_A, p_B, phi),        code = DAC(current_for_opening(s))

    ``K`` is designed per target and drive (the volumes, so ``a31``, depend on the angle;
    :func:`~pneumanip.controllers.arm.model.seed_design`). Estimates, by ``estimator``:

    - ``"measured"`` (controller ``lqr``): ``e`` from the encoder, ``p`` from the two pressure
      sensors, ``phi_dot`` the encoder's difference quotient through a first-order low-pass.
    - ``"observer"`` (controller ``lqr-observer``): the encoder alone.
      :class:`~pneumanip.controllers.arm.observers.ArmObserver` (steady-state Kalman filters on the
      seed's model with ``a31`` times the adiabatic exponent, :class:`ArmObserverParams`, and
      the corrections the plant forces on them), input the rate the valve is commanded to
      make, estimates ``phi_dot`` and ``p``, and the chamber pressures the flow law needs;
      ``e`` and ``w`` use the encoder. Friction and pressure enter the angle only as their
      sum, so near the target the pressure estimate is the model's open-loop integral and the law
      would slide the arm on by stick-slip; inside the hold band, once the encoder shows the seals
      hold the arm, the valve closes instead (:func:`~pneumanip.controllers.arm.law.lqr_law_rows`).

    Args:
      params: weights and implementation.
      io: the arm's sensors and valve.
      period_s: control period.
      joint: the hinge.
      estimator: ``"measured"`` or ``"observer"``.
      observer: the Kalman filter's noise model (``estimator="observer"``).
    """

    def __init__(self, params: ArmLQRParams, io: AxisIO, period_s: float, *, joint: str = "arm",
                 estimator: str = "measured", observer: ArmObserverParams | None = None):
        super().__init__(params, io, period_s, joint=joint)
        v.one_of("ArmLQR", "estimator", estimator, ("measured", "observer"))
        self.estimator = estimator
        self.observer_params = observer or ArmObserverParams()
        if estimator == "measured" and io.pressure is None:
            raise ConfigError("ArmLQR(estimator='measured') needs the pressure sensors (io.pressure)")
        self.nk = 3
        stuck = max(1, int(round(self.observer_params.stuck_time_s / self.period_s)))
        from pneumanip.controllers.arm.observers import ArmObserver

        self.observer = ArmObserver(self.flow, self.drives, self.lever_m, self.period_s, stuck)

    def design_at(self, angle_rad: float, drive: PneumaticDrive):
        model = arm_model(self.sim.model, drive, self.joint, angle_rad=angle_rad)
        design = seed_design(model, self.params)
        if self.estimator == "observer":
            from pneumanip.controllers.arm.observers import seed_filter

            kf, A = seed_filter(*model.coefficients, self.observer_params, self.io.encoder, self.period_s)
            return _SeedDesign(model=model, design=design, K=design.K, observer=kf, observer_a=A)
        return _SeedDesign(model=model, design=design, K=design.K, observer=None)

    def reset(self, start, target) -> None:
        super().reset(start, target)
        if self.estimator == "observer":
            # one filter per design, so per group
            groups = [(idx, self._designs[key].observer, -self._designs[key].observer_a[2, 0])
                      for idx, key in self.groups]
            mean = np.array([0.5 * (pa + pb) for pa, pb in (d.initial_pressures() for d in self.drives)])
            self.observer.reset(groups, self.start, mean)

    def update(self, t: float) -> None:
        """One control period: read the sensors, write the DAC code (:mod:`~pneumanip.controllers.arm.law`)."""
        io = self.io
        io.sample()
        if self.estimator == "measured":
            lqr_update(*self._args())
            return
        phi = io.position()
        self.v, p, pa, pb = self.observer.update(phi, self.u, self.s)
        lqr_law_rows(phi, self.target, p, pa, pb, self.v, self.w, self.s, self.saturated, self.u, self.K, self.g,
                     self.flow.P, self.geo, self.vt, io.sim.layer.cmd, io.j,
                     (self.observer.still >= self.observer.stuck_samples).astype(float))

    def _args(self) -> tuple:
        io = self.io
        return (io.sim.qpos, io.qi, io.encoder.resolution_m, io.noise, io.encoder.noise_m, io.p_a, io.p_b,
                io.pressure.resolution_pa, io.pressure.noise_pa, self.target, self.x_prev, self.v, self.w, self.s,
                self.saturated, self.u, self.K, self.g, self.flow.P, self.geo, self.vt, io.sim.layer.cmd, io.j)

    def native_calls(self) -> list | None:
        if self.estimator != "measured":
            return None  # the Kalman filter runs in Python
        return chain(self.io.native_calls(), bind(lqr_update, *self._args()))

    def signals(self):
        """Per-simulation signals for logging (with the velocity estimate)."""
        return {**super().signals(), "velocity_rad_s": self.v}


@dataclasses.dataclass(frozen=True)
class _SeedDesign:
    model: ArmModel
    design: LQRDesign
    K: np.ndarray
    observer: KalmanFilter | None
    observer_a: np.ndarray | None = None


# ----------------------------------------------------------------------------------------------
# beyond the seed: the linearised full model


def nonlinear_design(lin: Linearisation, params: ArmLQRParams) -> LQRDesign:
    """LQR on the linearised full model with the seed's weights carried over.

    State ``[phi_dot, e, p_A, p_B]``; ``Q`` weighs ``e`` by ``r2`` and the difference
    ``p_A - p_B`` by ``r3`` (``r3 [[1, -1], [-1, 1]]`` on the pressures);
    the input is the opening, whose weight ``rho b^2`` (``b`` = :attr:`Linearisation.rate_gain_pa_s`)
    prices the rate it makes as the seed prices ``u``. The pressures' common mode is not weighed:
    the valve's leakage makes it stable. Solved by scipy's Schur-vector solver on the balanced problem
    (:func:`~pneumanip.controllers.arm.design.scaled_lqr`).

    Raises:
      ConfigError: the opening does not move the pressure difference, or ``(A, B)`` is not
        stabilisable (e.g. pressures that do not act on the arm).
    """
    A, B = lin.A, lin.B
    b = lin.rate_gain_pa_s
    if not abs(b) > 1e-6 * max(abs(B[2, 0]), abs(B[3, 0]), 1e-300):
        raise ConfigError(
            f"the opening does not change the pressure difference (d(p_A - p_B)'/ds = {b:.3g} Pa/s, "
            f"dp_A'/ds = {B[2, 0]:.3g}, dp_B'/ds = {B[3, 0]:.3g}): is the valve plumbed to both ports alike?"
        )
    Q = np.zeros((4, 4))
    Q[1, 1] = params.r2
    Q[2:, 2:] = params.r3 * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return scaled_lqr(A, B, Q, np.array([[params.rho * b * b]]))


class ArmNonlinearLQR(ArmController):
    """LQR designed on the finite-difference linearisation of the full plant (beyond the seed).

    Control law (state of :func:`nonlinear_design`, about the operating point ``x0``)::

        s = -(K1 phi_dot^ + K2 (e + w) + K3 (p_A - p_A0) + K4 (p_B - p_B0))

    clipped to [-1, 1], with the integral ``w`` of :class:`ArmLQRParams` frozen while saturated;
    the opening becomes a current and a DAC code directly (the design's input is the opening,
    so there is no flow-law inversion: the design's linear flow gain is all it knows).
    Sensing as the ``"measured"`` :class:`ArmLQR`: encoder, filtered difference, two pressures.
    One linearisation per target and drive.
    """

    def __init__(self, params: ArmLQRParams, io: AxisIO, period_s: float, *, joint: str = "arm"):
        super().__init__(params, io, period_s, joint=joint)
        if io.pressure is None:
            raise ConfigError("ArmNonlinearLQR needs the pressure sensors (io.pressure)")
        self.nk = 4

    def design_at(self, angle_rad: float, drive: PneumaticDrive):
        from pneumanip.sim.linearisation import linearise_drive

        lin = linearise_drive(self.sim.model, drive, self.joint, angle_rad=angle_rad)
        design = nonlinear_design(lin, self.params)
        return _NonlinearDesign(lin=lin, design=design, K=design.K)

    def reset(self, start, target) -> None:
        super().reset(start, target)
        self.p0 = np.zeros((self.target.shape[0], 2))
        for idx, key in self.groups:
            self.p0[idx] = self._designs[key].lin.x0[2:]

    def update(self, t: float) -> None:
        """One control period: read the sensors, write the DAC code (:mod:`~pneumanip.controllers.arm.law`)."""
        self.io.sample()
        nonlinear_update(*self._args())

    def _args(self) -> tuple:
        io = self.io
        return (io.sim.qpos, io.qi, io.encoder.resolution_m, io.noise, io.encoder.noise_m, io.p_a, io.p_b,
                io.pressure.resolution_pa, io.pressure.noise_pa, self.p0, self.target, self.x_prev, self.v, self.w,
                self.s, self.saturated, self.K, self.g, self.vt, io.sim.layer.cmd, io.j)

    def native_calls(self) -> list | None:
        return chain(self.io.native_calls(), bind(nonlinear_update, *self._args()))

    def signals(self):
        """Per-simulation signals for logging."""
        return {"opening": self.s, "integral_rad": self.w, "saturated": self.saturated.copy(),
                "velocity_rad_s": self.v}


@dataclasses.dataclass(frozen=True)
class _NonlinearDesign:
    lin: Linearisation
    design: LQRDesign
    K: np.ndarray


SPECS = (
    ControllerSpec("lqr", "the seed's LQR (eigenvector method) with integral action, encoder and two pressure sensors",
                   lambda io, config, period_s: ArmLQR(config["lqr"], io, period_s, joint=io.joint),
                   params=ArmLQRParams, valve="proportional", unit="rad", pressure=True),
    ControllerSpec("lqr-observer", "the seed's LQR from the angle encoder alone, through a Kalman filter",
                   lambda io, config, period_s: ArmLQR(config["lqr"], io, period_s, joint=io.joint,
                                                       estimator="observer",
                                                       # a scene without the branch (a scene file): the defaults
                                                       observer=config.get("observer", ArmObserverParams())),
                   valve="proportional", unit="rad", pressure=False),
    ControllerSpec("lqr-nonlinear", "LQR on the finite-difference linearisation of the full MuJoCo + layer step",
                   lambda io, config, period_s: ArmNonlinearLQR(config["lqr"], io, period_s, joint=io.joint),
                   valve="proportional", unit="rad", pressure=True),
)
