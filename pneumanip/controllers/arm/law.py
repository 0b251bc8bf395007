"""The arm controllers' laws per control period, compiled: integral action, the LQR through the flow law, the DAC.

One simulation a row, for :class:`~pneumanip.controllers.arm.regulator.ArmLQR` and
:class:`~pneumanip.controllers.arm.regulator.ArmNonlinearLQR` (their docstrings give the laws). The sensed
controllers' whole update is one call (``lqr_update``, ``nonlinear_update``), which the control
periods can make from C (:meth:`~pneumanip.controllers.base.Controller.native_calls`); the
encoder-only one estimates in Python (its Kalman filter) and then calls :func:`lqr_law_rows`.

``g``, the numbers a law reads (:func:`law_numbers`): the velocity filter's ``alpha``, the period,
the integral time (0: no integral action), window, clamp, speed limit and hold band, the lever.
``geo`` (nsim x 6), each simulation's chamber geometry (:func:`geometry_row`), and ``vt``
(nsim x 7), its valve's zones and DAC (:func:`~pneumanip.controllers.base.valve_table`).
"""

import math

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.flow_inverse import opening_at, rate_at
from pneumanip.actuators.sensors import quantise

ALPHA, DT, TI, WINDOW, LIMIT, SPEED, HOLD, LEVER = range(8)


def law_numbers(params, period_s: float, lever_m: float) -> np.ndarray:
    """``g`` of an :class:`~pneumanip.controllers.arm.params.ArmLQRParams` at ``period_s``, lever ``lever_m``."""
    alpha = 1.0 - math.exp(-2 * math.pi * params.velocity_filter_hz * period_s)
    return np.array([alpha, period_s, params.integral_time_s, params.integral_window_rad, params.integral_limit_rad,
                     params.integral_speed_rad_s, params.hold_band_rad, lever_m])


def geometry_row(drive: PneumaticDrive) -> np.ndarray:
    """``[V_A0, V_B0, k_A, k_B, stroke, length at zero]``: ``V_A = V_A0 + k_A x``, ``V_B = V_B0 + k_B (stroke - x)``
    (:meth:`~pneumanip.actuators.drive.PneumaticDrive.chamber_volumes`)."""
    c = drive.cylinder
    va0, vb0 = drive.dead_volumes()
    return np.array([va0, vb0, c.count * c.area_a, c.count * c.area_b, c.stroke_m, drive.length_at_zero_m])


@njit(cache=True)
def _volumes(phi, lever, geo):
    """``(V_A, V_B)`` at angle ``phi`` (flow_inverse.volumes_at_joint: the piston clipped to the stroke)."""
    x = lever * phi - geo[5]
    if x < 0.0:
        x = 0.0
    elif x > geo[4]:
        x = geo[4]
    return geo[0] + geo[2] * x, geo[1] + geo[3] * (geo[4] - x)


@njit(cache=True)
def _integrate(e, v, w, s_prev, saturated, g):
    """``w`` advanced by ``e dt / T_i`` inside the window, unless that pushes into saturation; 0 inside the hold band.

    ``w`` enters as ``e`` does: its push on the demand is ``-K_e dw`` (``K_e > 0``); it is frozen while
    the valve is saturated and the push would drive it further. Inside the hold band it is cleared: it
    has done its work (broken the arm free), the pressure it holds is let go and the seals stop the arm.
    """
    if g[TI] > 0.0:
        dw = e * g[DT] / g[TI]
        push = -dw * np.sign(s_prev)
        if (abs(e) <= g[WINDOW] and abs(e) > g[HOLD] and abs(v) <= g[SPEED]
                and not (saturated != 0.0 and push > 0.0)):
            w = min(max(w + dw, -g[LIMIT]), g[LIMIT])
        if abs(e) <= g[HOLD]:
            w = 0.0
    return w


@njit(cache=True)
def dac_code(s, vt):
    """DAC code of opening ``s``: the current inside the valve's linear zones (the closed zone jumped), rounded.

    ``vt`` is :func:`~pneumanip.controllers.base.valve_table`'s ``[z1, z2, z3, z4, null, full scale, levels]``
    (ProportionalValve.current_for_opening and .code).
    """
    s = min(max(s, -1.0), 1.0)
    if s > 0.0:
        i = vt[1] - s * (vt[1] - vt[0])
    elif s < 0.0:
        i = vt[2] - s * (vt[3] - vt[2])
    else:
        i = vt[4]
    return min(max(np.rint(i / vt[5] * vt[6]), 0.0), vt[6])


@njit(cache=True)
def _lqr_law(k, phi, e, p, pa, pb, v, w, s, saturated, u, K, g, P, geo, vt, cmd, j):
    """Row ``k``: the integral, ``u = -(K1 v + K2 (e + w) + K3 p)``, the opening that makes ``u``, its code."""
    w[k] = _integrate(e, v[k], w[k], s[k], saturated[k], g)
    demand = -(K[k, 0] * v[k] + K[k, 1] * (e + w[k]) + K[k, 2] * p)
    va, vb = _volumes(phi, g[LEVER], geo[k])
    s[k], sat = opening_at(demand, pa, pb, va, vb, P[k])
    saturated[k] = 1.0 if sat else 0.0
    # the observer is told the rate the valve can make, not an unreachable demand
    u[k] = rate_at(s[k], pa, pb, va, vb, P[k]) if sat else demand
    cmd[k, j] = dac_code(s[k], vt[k])


@njit(cache=True, any_layout=True)  # one version for one simulation's qpos and a batch's
def lqr_update(qpos, qi, res, noise, sigma, p_a, p_b, p_res, p_sigma, target, x_prev, v, w, s, saturated, u,
               K, g, P, geo, vt, cmd, j):
    """ArmLQR, sensed: encoder and two pressure sensors, the encoder's difference quotient low-passed."""
    for k in range(qpos.shape[0]):
        phi = quantise(qpos[k, qi] + sigma * noise[k, 0], res)
        pa = quantise(p_a[k] + p_sigma * noise[k, 1], p_res)
        pb = quantise(p_b[k] + p_sigma * noise[k, 2], p_res)
        v[k] += g[ALPHA] * ((phi - x_prev[k]) / g[DT] - v[k])
        x_prev[k] = phi
        _lqr_law(k, phi, phi - target[k], pa - pb, pa, pb, v, w, s, saturated, u, K, g, P, geo, vt, cmd, j)


@njit(cache=True, any_layout=True)
def lqr_law_rows(phi, target, p, pa, pb, v, w, s, saturated, u, K, g, P, geo, vt, cmd, j, still):
    """ArmLQR on estimates (the encoder-only controller's filter gives ``v``, ``p``, ``pa``, ``pb``).

    ``still``: ``(nsim,)`` 1.0 where the seals hold the arm (the encoder has not counted for the filter's
    stuck time), else 0.0. Held inside the hold band, the valve closes: the air is trapped and the seals keep the
    arm where it stopped, where the law's pressure, estimated open loop while the angle says nothing
    about it, would otherwise slide it on.
    """
    for k in range(phi.shape[0]):
        e = phi[k] - target[k]
        if still[k] != 0.0 and abs(e) <= g[HOLD]:
            w[k] = 0.0
            va, vb = _volumes(phi[k], g[LEVER], geo[k])
            s[k], saturated[k] = 0.0, 0.0
            u[k] = rate_at(0.0, pa[k], pb[k], va, vb, P[k])
            cmd[k, j] = dac_code(0.0, vt[k])
            continue
        _lqr_law(k, phi[k], e, p[k], pa[k], pb[k], v, w, s, saturated, u, K, g, P, geo, vt, cmd, j)


@njit(cache=True, any_layout=True)  # one version for one simulation's qpos and a batch's
def nonlinear_update(qpos, qi, res, noise, sigma, p_a, p_b, p_res, p_sigma, p0, target, x_prev, v, w, s, saturated,
                     K, g, vt, cmd, j):
    """ArmNonlinearLQR: ``s = -(K1 v + K2 (e + w) + K3 (p_A - p_A0) + K4 (p_B - p_B0))`` clipped, its code."""
    for k in range(qpos.shape[0]):
        phi = quantise(qpos[k, qi] + sigma * noise[k, 0], res)
        e = phi - target[k]
        da = quantise(p_a[k] + p_sigma * noise[k, 1], p_res) - p0[k, 0]
        db = quantise(p_b[k] + p_sigma * noise[k, 2], p_res) - p0[k, 1]
        v[k] += g[ALPHA] * ((phi - x_prev[k]) / g[DT] - v[k])
        x_prev[k] = phi
        w[k] = _integrate(e, v[k], w[k], s[k], saturated[k], g)
        opening = -(((K[k, 0] * v[k] + K[k, 1] * (e + w[k])) + K[k, 2] * da) + K[k, 3] * db)
        saturated[k] = 1.0 if abs(opening) >= 1.0 else 0.0
        s[k] = min(max(opening, -1.0), 1.0)
        cmd[k, j] = dac_code(s[k], vt[k])
