"""Finite-difference linearisation of one step of MuJoCo with the pneumatic layer, for any drive's axis.

The axis is a drive on a one-dof (hinge or slide) joint; its state is
``x = [q_dot, q, p_A, p_B]`` (the joint's velocity and coordinate, rad/s and rad or m/s and
m, and the chambers' absolute pressures, Pa; with ``masses`` also the chambers' air masses
``m_A, m_B``, kg: the energy balance's chamber has both, its temperature ``p V / (m R)`` free), its
input the valve's spool opening ``s``. The result is ``x' = A (x - x0) + B (s - s0) + f0`` about an
operating point: the plant the MuJoCo model and the layer integrate, with nothing assumed about the
mechanism (a lever, a rack, a slide, a payload) beyond what the model holds.
"""

from __future__ import annotations

import dataclasses
import warnings

import mujoco
import numpy as np
import scipy.linalg

from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.errors import ConfigError
from pneumanip.sim.simulation import Simulation


@dataclasses.dataclass(frozen=True)
class Linearisation:
    """``x' = A (x - x0) + B (s - s0) + f0`` of the full plant at an operating point.

    State ``x = [q_dot, q, p_A, p_B]`` (rad/s, rad or m/s, m; Pa, Pa), or ``[q_dot, q, p_A, p_B, m_A, m_B]``
    (kg) with the chamber masses; input the spool opening ``s``.

    Attributes:
      A: (n x n) continuous state matrix, n = 4 or 6.
      B: (n x 1) continuous input matrix.
      Ad, Bd: the one-step (``dt``) finite-difference Jacobians they come from.
      x0: (n,) operating point; s0 its opening.
      dt: the step, s.
    """

    A: np.ndarray
    B: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    x0: np.ndarray
    s0: float
    dt: float

    @property
    def rate_gain_pa_s(self) -> float:
        """``d(p_A - p_B)'/ds``: the pressure-difference rate per unit opening, Pa/s."""
        return float(self.B[2, 0] - self.B[3, 0])


# perturbations of the central differences: small against the operating point, large against
# round-off (the pressures are ~4e5 Pa, the coordinate ~1 rad or m)
DELTA = (1e-3, 1e-5, 20.0, 20.0)
"""Default half-steps of ``[q_dot, q, p_A, p_B]``: rad/s (m/s), rad (m), Pa, Pa."""
DELTA_S = 2e-3
"""Default half-step of the opening."""
LOGM_TOLERANCE = 1e-8
"""Largest relative residual ``|expm(L) - M|_1 / |M|_1`` of the logarithm accepted; assumed, because the
gantry's and the arm's one-step maps give 1e-13 and round-off alone stays far below 1e-8."""


def _one_dof_joint(model: mujoco.MjModel, joint: str) -> tuple[int, int]:
    """``(qpos address, dof address)`` of the hinge or slide ``joint``."""
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if jid < 0:
        names = [model.joint(i).name for i in range(model.njnt)]
        raise ConfigError(f"joint {joint!r} not in the model (joints: {', '.join(names)})")
    kind = int(model.jnt_type[jid])
    if kind not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
        raise ConfigError(f"joint {joint!r} is a {mujoco.mjtJoint(kind).name}; linearise needs a hinge or slide joint")
    return int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])


def linearise_drive(model: mujoco.MjModel, drive: PneumaticDrive, joint: str, *, position: float | None = None,
              angle_rad: float | None = None, pressures_pa: tuple[float, float] | None = None,
              opening: float = 0.0, qpos: np.ndarray | None = None, delta=DELTA,
              delta_s: float = DELTA_S, masses: bool = False) -> Linearisation:
    """Finite-difference linearisation of one step of ``model`` with ``drive`` on ``joint``.

    A :class:`~pneumanip.sim.simulation.Simulation` of ``model`` and ``drive`` alone (dry friction removed:
    it is a constraint, not differentiable at rest; the viscous part stays; other actuators
    exert nothing) runs ``1 + 2 (4 + 1)`` copies, each started at the operating point
    ``x0 = [0, q, p_A, p_B]`` with one state or the opening perturbed by ``+-delta``. The layer
    couples explicitly: the force over a step is that of the pressures at its start, and the
    chambers are integrated over the step as the piston moves. So the one-step map is read in
    two layer calls: the mechanism's state after the first (the chambers' masses are set from
    the pressures at the supply temperature, or with ``masses`` kept at the operating point's and
    perturbed on their own; the force written, MuJoCo steps), then the opening is set and the second
    call integrates the chambers over that same step. Central differences give ``Ad``, ``Bd``;
    the continuous ``A``, ``B`` are the matrix logarithm ``logm([[Ad, Bd], [0, 1]]) / dt``
    (the exact inverse of a zero-order hold).

    Args:
      model: the compiled model (payload included).
      drive: the axis' drive.
      joint: its hinge or slide joint.
      position: operating coordinate ``q`` of ``joint``, rad or m.
      angle_rad: the same for a hinge, by its name (give one of the two).
      pressures_pa: chamber pressures (A, B) there, absolute; default the drive's initial ones.
      opening: operating opening.
      qpos: ``(nq,)`` configuration of the other joints; default the model's ``qpos0``.
      delta: half-steps of ``[q_dot, q, p_A, p_B]`` (:data:`DELTA`).
      delta_s: half-step of the opening (:data:`DELTA_S`).
      masses: add the chambers' masses to the state (their half-steps: the pressures' at the
        chamber's temperature): exact for the energy balance, whose temperatures relax by heat
        exchange on their own; without them a pressure moves at the supply temperature.

    Returns:
      The :class:`Linearisation`.

    Raises:
      ConfigError: not exactly one of ``position``, ``angle_rad``; an unknown or multi-dof
        joint; a ``qpos`` of the wrong shape; or a one-step Jacobian with no real (or no accurate) logarithm.
    """
    if (position is None) == (angle_rad is None):
        raise ConfigError(f"linearise: give the operating point as position or angle_rad (one of them), "
                          f"got position={position!r}, angle_rad={angle_rad!r}")
    q0 = float(position if angle_rad is None else angle_rad)
    qadr, dof = _one_dof_joint(model, joint)
    step = np.asarray(delta, dtype=float)
    if step.shape != (4,) or not np.all(step > 0) or not np.all(np.isfinite(step)) or not delta_s > 0:
        raise ConfigError(f"linearise: delta must be 4 positive half-steps and delta_s positive, "
                          f"got delta={delta!r}, delta_s={delta_s!r}")
    base = np.array(model.qpos0 if qpos is None else qpos, dtype=float)
    if base.shape != (model.nq,):
        raise ConfigError(f"linearise: qpos must have shape ({model.nq},), got {base.shape}")
    smooth = drive.replace(friction=Friction(viscous_n_s_m=drive.friction.viscous_n_s_m))
    pa0, pb0 = drive.initial_pressures() if pressures_pa is None else pressures_pa
    x0 = np.array([0.0, q0, float(pa0), float(pb0)])
    n, m = (6, 1) if masses else (4, 1)
    nsim = 1 + 2 * (n + m)
    # at an end stop the model's soft limit, a spring: the rigid stop has no linear map
    sim = Simulation(model, [smooth], nsim=nsim, nthread=1, seeds=np.zeros(nsim, np.int64), keyframe=None,
                     rigid_stops=False)
    layer, name = sim.layer, drive.name
    Q = np.tile(base, (nsim, 1))
    if masses:  # the operating point's masses, from its pressures (as a run's first step sets them)
        Q[:, qadr] = q0
        sim.reset(Q)
        layer.set_state("p_a_pa", x0[2], name)
        layer.set_state("p_b_pa", x0[3], name)
        layer.set_masses_from_pressures(sim.qpos if layer.joint_mode else sim.alen)
        ma0, mb0 = float(layer.state("m_a_kg", name)[0]), float(layer.state("m_b_kg", name)[0])
        x0 = np.r_[x0, ma0, mb0]
        step = np.r_[step, ma0 * step[2] / x0[2], mb0 * step[3] / x0[3]]
    X = np.tile(x0, (nsim, 1))
    S = np.full(nsim, float(opening))
    for k in range(n):
        X[1 + 2 * k, k] += step[k]
        X[2 + 2 * k, k] -= step[k]
    S[1 + 2 * n] += delta_s
    S[2 + 2 * n] -= delta_s
    Q[:, qadr] = X[:, 1]
    if masses:
        sim.qpos[:] = Q  # no reset: it would set the masses from the pressures again
    else:
        sim.reset(Q)
    sim.qvel[:, dof] = X[:, 0]
    sim.batch.forward()
    layer.set_state("p_a_pa", X[:, 2], name)
    layer.set_state("p_b_pa", X[:, 3], name)
    if masses:
        layer.set_state("m_a_kg", X[:, 4], name)
        layer.set_state("m_b_kg", X[:, 5], name)
    layer.resume()  # the map of a step within a run, not of a run's first (its half kick)
    sim.step(1)
    mech = np.column_stack([sim.qvel[:, dof], sim.qpos[:, qadr]])
    layer.set_state("spool_seen_a", S, name)  # the opening both ports see
    layer.set_state("spool_seen_b", S, name)
    sim.step(1)
    chambers = ("p_a_pa", "p_b_pa", "m_a_kg", "m_b_kg") if masses else ("p_a_pa", "p_b_pa")
    X1 = np.column_stack([mech, *(layer.state(c, name) for c in chambers)])
    dt = sim.dt
    Ad = np.column_stack([(X1[1 + 2 * k] - X1[2 + 2 * k]) / (2 * step[k]) for k in range(n)])
    Bd = ((X1[1 + 2 * n] - X1[2 + 2 * n]) / (2 * delta_s))[:, None]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:], M[n:, n:] = Ad, Bd, np.eye(m)
    # in units of the half-steps: the entries span 1e-15 to 1e6 otherwise (kg against Pa), and the
    # logarithm's round-off, relative to the largest, swamps the small ones (the chamber masses' modes
    # moved with the half-steps); logm(D^-1 M D) = D^-1 logm(M) D
    scale = np.r_[step, np.full(m, delta_s)]
    M = M * scale[None, :] / scale[:, None]
    with warnings.catch_warnings():  # scipy warns of its own error estimate (~1e-13 here): checked below instead
        warnings.simplefilter("ignore", RuntimeWarning)
        L = scipy.linalg.logm(M)
    if np.abs(np.imag(L)).max() > 1e-9 * np.abs(L).max():
        raise ConfigError("the one-step Jacobian has no real logarithm: the step is too long for the dynamics")
    residual = np.linalg.norm(scipy.linalg.expm(np.real(L)) - M, 1) / np.linalg.norm(M, 1)
    if not residual < LOGM_TOLERANCE:
        raise ConfigError(f"the one-step Jacobian's logarithm is inaccurate (relative residual {residual:.1e}, "
                          f"allowed {LOGM_TOLERANCE:g}): the step is too long for the dynamics")
    L = np.real(L) * scale[:, None] / scale[None, :] / dt
    return Linearisation(A=L[:n, :n], B=L[:n, n:], Ad=Ad, Bd=Bd, x0=x0, s0=float(opening), dt=dt)
