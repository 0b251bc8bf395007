"""The seed's third-order model of the Tsiclon arm (section 2) with this package's numbers, and its LQR.

State ``x = [phi_dot, e, p]`` with ``e = phi - phi_target`` the angle error (the regulator
drives the error, not the angle, to zero) and ``p = p_A - p_B`` the chambers' pressure
difference; control ``u = (R T / V) g``, the pressure-difference rate the valve's gas flow
makes (Pa/s); seed eqs. (2)-(3)::

    phi_dot' = a13 p,   e' = phi_dot,   p' = -a31 phi_dot + u,
    a13 = 2 F_n l / I,  a31 = 2 P F_n l / V,   V = (1/V_A + 1/V_B)^-1.

``I`` is the inertia about the hinge that MuJoCo computes (``mj_fullM``), the seed's
``m L^2``; ``2 F_n`` is the piston area of both cylinders; ``P`` the chambers' pressure at
the operating point (both at half the supply, the closed-centre valve's rest state);
``V_A``, ``V_B`` the A and B sides' volumes at the target angle, the drive's
:meth:`~pneumanip.actuators.drive.PneumaticDrive.chamber_volumes` (all cylinders' chambers,
their dead volumes and the line). With this ``V`` the seed's isothermal ``a31`` is exactly
``P (1/V_A + 1/V_B) 2 F_n l``, the linearised chamber balance; for the two-cylinder drive at
mid-stroke it is the volume of one chamber of one cylinder with its dead volume and half
its line (the seed calls ``V`` "the full volume of the pneumatic cylinder"; taking it
literally, both chambers of a cylinder, would halve ``a31``).

**Design** (:func:`seed_design`). ``u = -K x`` minimises ``int (r2 e^2 + r3 p^2 + rho u^2) dt``
(seed eq. (4), ``Q = diag(0, r2, r3)``, ``R = rho``), ``K = rho^-1 B' P`` with ``P`` from the
seed's eigenvector method (:func:`~pneumanip.controllers.arm.design.riccati_eigenvector`), checked
against scipy's Schur-vector solver, the one python-control calls (on the balanced problem,
:func:`~pneumanip.controllers.arm.design.scaled_lqr`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.flow_inverse import volumes_at_joint
from pneumanip.controllers.arm.design import (
    LQRDesign,
    _rel,
    riccati_eigenvector,
    scaled_lqr,
    seed_coefficients,
    seed_gain,
    seed_model,
)
from pneumanip.errors import ConfigError
from pneumanip.params import checks as v

if TYPE_CHECKING:  # mujoco loads when an arm controller is built, not with the registry
    import mujoco

    from pneumanip.controllers.arm.params import ArmLQRParams


@dataclasses.dataclass(frozen=True)
class ArmModel:
    """The numbers of the seed's third-order arm model, eqs. (2)-(3), at one operating point.

    Attributes:
      inertia_kg_m2: ``I``, inertia about the hinge (``mj_fullM``), the seed's ``m L^2``.
      arm_length_m: ``L``, hinge axis to gripper; only names the effective mass ``I / L^2``.
      lever_m: ``l``, the actuator's gear (pinion radius).
      piston_area_m2: ``F_n``, one cylinder's piston area.
      count: cylinders acting together (the seed's 2).
      pressure_pa: ``P``, chamber pressure at the operating point (absolute).
      volume_a_m3, volume_b_m3: ``V_A``, ``V_B``, the sides' volumes at the operating point
        (all cylinders, dead volumes and line).
      angle_rad: the operating point.
    """

    inertia_kg_m2: float
    arm_length_m: float
    lever_m: float
    piston_area_m2: float
    count: int
    pressure_pa: float
    volume_a_m3: float
    volume_b_m3: float
    angle_rad: float = 0.0

    def __post_init__(self):
        n = type(self).__name__
        for f in ("inertia_kg_m2", "arm_length_m", "lever_m", "piston_area_m2", "pressure_pa",
                  "volume_a_m3", "volume_b_m3"):
            v.positive(n, f, getattr(self, f))
        v.finite(n, "angle_rad", self.angle_rad)
        if not isinstance(self.count, int) or self.count < 1:
            raise ConfigError(f"{n}.count must be an integer >= 1, got {self.count!r}")

    @property
    def volume_m3(self) -> float:
        """The seed's ``V``: ``(1/V_A + 1/V_B)^-1``, m^3 (see the module docstring)."""
        return 1.0 / (1.0 / self.volume_a_m3 + 1.0 / self.volume_b_m3)

    @property
    def coefficients(self) -> tuple[float, float]:
        """``(a13, a31)`` of seed eq. (3), via :func:`~pneumanip.controllers.arm.design.seed_coefficients`.

        The seed's ``2 F_n`` is ``count F_n`` here, its ``m L^2`` is ``I`` (passed as the
        effective mass ``I / L^2`` at ``L``).
        """
        return seed_coefficients(
            piston_area_m2=0.5 * self.count * self.piston_area_m2,
            lever_m=self.lever_m,
            mass_kg=self.inertia_kg_m2 / self.arm_length_m**2,
            arm_length_m=self.arm_length_m,
            pressure_pa=self.pressure_pa,
            volume_m3=self.volume_m3,
        )

    @property
    def pneumatic_frequency_rad_s(self) -> float:
        """The seed model's open-loop (isothermal) pneumatic-spring frequency ``sqrt(a13 a31)``."""
        a13, a31 = self.coefficients
        return math.sqrt(a13 * a31)


def inertia_about(model: mujoco.MjModel, joint: str) -> float:
    """``M[dof, dof]`` of ``joint`` from ``mj_fullM`` at the model's ``qpos0``, kg m^2."""
    import mujoco

    jid = _joint_id(model, joint)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    dof = int(model.jnt_dofadr[jid])
    return float(M[dof, dof])


def _joint_id(model: mujoco.MjModel, joint: str) -> int:
    import mujoco

    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if jid < 0:
        names = [model.joint(i).name for i in range(model.njnt)]
        raise ConfigError(f"joint {joint!r} not in the model (joints: {', '.join(names)})")
    return jid


def actuator_gear(model: mujoco.MjModel, drive: PneumaticDrive) -> float:
    """The gear of ``drive``'s actuator (the arm's lever ``l``, m).

    Raises:
      ConfigError: the actuator is not in the model.
    """
    import mujoco

    aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, drive.actuator)
    if aid < 0:
        raise ConfigError(f"actuator {drive.actuator!r} not in the model")
    return float(model.actuator_gear[aid, 0])


def side_volumes(drive: PneumaticDrive, lever_m: float, angle_rad) -> tuple[np.ndarray, np.ndarray]:
    """``(V_A, V_B)`` of ``drive`` at hinge angle ``angle_rad`` (m^3), as the layer counts them.

    :meth:`PneumaticDrive.chamber_volumes` at ``x = l phi - length_at_zero`` (clipped to the
    stroke): :func:`~pneumanip.actuators.flow_inverse.volumes_at_joint`.
    """
    return volumes_at_joint(drive, lever_m, angle_rad)


def arm_model(model: mujoco.MjModel, drive: PneumaticDrive, joint: str, *, angle_rad: float = 0.0,
              site: str | None = "gripper") -> ArmModel:
    """The seed model's numbers for ``drive`` on ``joint`` of ``model`` at ``angle_rad``.

    Args:
      model: the compiled model (with the payload it carries).
      drive: the arm's drive (a symmetric cylinder: ``rod_m = 0``).
      joint: the hinge.
      angle_rad: operating point (the target): the volumes are taken there.
      site: a site at the arm's end, for ``L``; None for ``L = 1 m``.

    Raises:
      ConfigError: unknown names, or a cylinder with a rod (the seed's model needs equal areas).
    """
    import mujoco

    jid = _joint_id(model, joint)
    if drive.cylinder.rod_m != 0.0:
        raise ConfigError(f"drive {drive.name!r}: the seed's model needs equal piston areas (rod_m = 0), "
                          f"got rod_m = {drive.cylinder.rod_m:g}")
    L = 1.0
    if site is not None:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if sid >= 0:
            data = mujoco.MjData(model)
            mujoco.mj_forward(model, data)
            anchor = data.xanchor[jid]
            axis = data.xaxis[jid]
            r = data.site_xpos[sid] - anchor
            L = float(np.linalg.norm(r - (r @ axis) * axis))
    lever = actuator_gear(model, drive)
    va, vb = side_volumes(drive, lever, angle_rad)
    pa, pb = drive.initial_pressures()
    return ArmModel(
        inertia_kg_m2=inertia_about(model, joint), arm_length_m=L, lever_m=lever,
        piston_area_m2=drive.cylinder.area_a, count=drive.cylinder.count, pressure_pa=0.5 * (pa + pb),
        volume_a_m3=float(va), volume_b_m3=float(vb), angle_rad=float(angle_rad),
    )


def seed_design(model: ArmModel, params: ArmLQRParams) -> LQRDesign:
    """The seed's LQR on its third-order model.

    ``x = [phi_dot, e, p]``, ``Q = diag(0, r2, r3)``, ``R = rho``; ``P`` by the seed's
    eigenvector method, ``K = rho^-1 B' P`` (seed eq. (8), with the signs of (8), not (18):
    see :func:`~pneumanip.controllers.arm.design.riccati_seed_delta`). The integral action of
    :class:`~pneumanip.controllers.arm.params.ArmLQRParams` is not part of this design
    (:func:`~pneumanip.controllers.arm.design.integral_poles` gives its poles).

    Raises:
      ConfigError: the weights or model admit no stabilising design, or the seed-method gains
        differ from the Schur-vector solver's by more than ``params.check_rtol``.
    """
    A, B = seed_model(*model.coefficients)
    Q, R = np.diag([0.0, params.r2, params.r3]), np.array([[params.rho]])
    P = riccati_eigenvector(A, B, Q, R)
    Kg = seed_gain(P, B, R)
    check = scaled_lqr(A, B, Q, R)
    diff = _rel(Kg, check.K)
    if diff > params.check_rtol:
        raise ConfigError(
            f"seed-method gains {Kg.ravel()} differ from the Schur-vector solver's {check.K.ravel()} by "
            f"{diff:.3g} (relative), more than check_rtol = {params.check_rtol:g}"
        )
    return LQRDesign(K=Kg, P=P, poles=np.linalg.eigvals(A - B @ Kg), method="eigenvector")
