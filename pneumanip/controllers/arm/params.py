"""The arm controllers' parameters: the LQR's weights and integral action, the encoder-only Kalman filter."""

import dataclasses
import math

from pneumanip.actuators.air import K_AIR
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class ArmLQRParams:
    """Weights of the arm's LQR and its integral action.

    The seed gives the form of the cost, not its weights. Bryson-style scaling: 1 rad of angle
    error weighs like 1.8 MPa of pressure difference and like 58 MPa/s of control. For the
    nominal arm this puts the seed model's closed-loop poles at ``-6.1 +- 6.3j`` and ``-31``
    1/s: the error decays as ``exp(-6.1 t)``, into a 2 % band in about 0.6 s, within the seed's
    "response time about 1 second". The softer ``r3 = 1e-12, rho = 3e-15`` (pair at
    ``-4.5 +- 4.8j``, the seed's 1 s) leaves a friction dead zone ``K3 p_f / K2`` of 2.5 degrees,
    which the integral then needs over 1 s to cross: the stiffest design of the seed's family
    that keeps the move a "1 second" one was taken.

    The integral action (module docstring; not in the seed): with it always on, the loop
    ``eig([[A - B K, -B K2], [e'/T_i, 0]])`` is stable only for ``T_i`` above about 0.2 s; it
    runs only while the seals hold the arm (speed below ``v_i``), where the loop is open, so a
    faster ``T_i`` is safe and crosses the dead zone sooner.

    Attributes:
      r2: weight of the angle error, rad^-2 (the seed's r2).
      r3: weight of the pressure difference, Pa^-2 (the seed's r3).
      rho: weight of the control ``u``, (Pa/s)^-2 (the seed's rho).
      integral_time_s: ``T_i``; 0 for none (the seed's law). Assumed 0.1 s: from 0.2 degrees
        short, the integral builds the breakaway pressure in about half a second.
      integral_window_rad: integrate only within this error; 3 degrees, above the dead zone's
        half width (1.3 degrees at nominal friction, 1.8 at 1.4 times it).
      integral_limit_rad: clamp of ``w``; 5 degrees, a pressure difference of 1.2 bar, four
        times the breakaway.
      integral_speed_rad_s: integrate only below this speed (estimated); 0.05 rad/s, a sixth of
        the Stribeck velocity at the hinge: "stuck or creeping", never the move itself.
      hold_band_rad: inside this error the integral is cleared; 0.05 degree, two encoder counts,
        half the specification.
      velocity_filter_hz: cut-off of the first-order low-pass on the encoder's difference
        quotient (``lqr``, ``lqr-nonlinear``): assumed 40 Hz, 40 times the closed loop's
        bandwidth; one count per ms is 0.38 rad/s, so the quotient needs filtering.
      check_rtol: largest relative difference allowed between the seed-method gains and
        the Schur-vector solver's (scipy's, which python-control calls); a larger one raises.
    """

    r2: float = 1.0
    r3: float = 3e-13
    rho: float = 3e-16
    integral_time_s: float = 0.1
    integral_window_rad: float = math.radians(3.0)
    integral_limit_rad: float = math.radians(5.0)
    integral_speed_rad_s: float = 0.05
    hold_band_rad: float = math.radians(0.05)
    velocity_filter_hz: float = 40.0
    check_rtol: float = 1e-6

    def __post_init__(self):
        n = type(self).__name__
        v.positive(n, "r2", self.r2)
        v.nonnegative(n, "r3", self.r3)
        v.positive(n, "rho", self.rho)
        v.nonnegative(n, "integral_time_s", self.integral_time_s)
        v.positive(n, "integral_window_rad", self.integral_window_rad)
        v.positive(n, "integral_limit_rad", self.integral_limit_rad)
        v.positive(n, "integral_speed_rad_s", self.integral_speed_rad_s)
        v.nonnegative(n, "hold_band_rad", self.hold_band_rad)
        v.positive(n, "velocity_filter_hz", self.velocity_filter_hz)
        v.in_range(n, "check_rtol", self.check_rtol, 0.0, 1.0, lo_open=True)

    @property
    def integral(self) -> bool:
        """Whether the law has integral action."""
        return self.integral_time_s > 0.0


@dataclasses.dataclass(frozen=True)
class ArmObserverParams:
    """The Kalman filter of controller ``lqr-observer`` (angle encoder only).

    The filter runs on the seed's model sampled every control period, with ``a31`` times
    ``exponent`` (the chambers are adiabatic: the seed's isothermal ``a31`` integrated open
    loop between corrections leaves a pressure error of ``0.4 a31 delta phi``, 0.9 bar over
    the 30 degree move). Its process noise stands for what the model leaves out; all assumed,
    chosen on the nominal arm for the steadiest end of the move (larger noises track faster
    and hunt more at the target):

    Attributes:
      acceleration_noise_rad_s2: 1-sigma of unmodelled angular acceleration (friction: its
        Coulomb part is 0.9 rad/s^2 at the nominal inertia), rad/s^2, white over a sample.
      pressure_rate_noise_pa_s: 1-sigma of the error of the achieved pressure-difference rate
        (flow law, chamber temperatures), Pa/s.
      stuck_time_s: the encoder has not moved for this long: the seals hold the arm, and the
        angle says nothing about the pressure; the filter then keeps its model's integral of
        the commanded rate. 30 ms: at the slowest creep seen (0.01 rad/s) the 14-bit encoder
        ticks every 38 ms.
      exponent: the chambers' exponent on the filter's ``a31``; 1.4 (adiabatic), 1.0 for the
        seed's isothermal model.
    """

    acceleration_noise_rad_s2: float = 3.0
    pressure_rate_noise_pa_s: float = 3e5
    stuck_time_s: float = 0.03
    exponent: float = K_AIR

    def __post_init__(self):
        n = type(self).__name__
        v.positive(n, "acceleration_noise_rad_s2", self.acceleration_noise_rad_s2)
        v.positive(n, "pressure_rate_noise_pa_s", self.pressure_rate_noise_pa_s)
        v.positive(n, "stuck_time_s", self.stuck_time_s)
        v.in_range(n, "exponent", self.exponent, 1.0, K_AIR)


