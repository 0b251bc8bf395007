"""The plant a slide controller designs its gains for, read from the scene at the start of a move.

One slide axis, linearised with the piston at mid-stroke, both chambers at the mean of supply and
atmosphere and the valve near null (``u`` the valve demand in mA of opening, ``q`` the joint
coordinate, ``g`` the actuator's gear, ``F`` the piston force)::

    M q''  = g F - f_bias                   M = the joint-space mass matrix' diagonal at q (mj_fullM)
    F'     = K_q u - k g q'                 f_bias = qfrc_bias at rest (gravity)
    k      = gamma p_m (A_A^2 / V_A + A_B^2 / V_B)
    K_q    = (A_A p_A' - A_B p_B') / u      (the valve's flow, with the lines, through the chambers)
    w_n    = sqrt(k g^2 / M)                (the pneumatic natural frequency)

The axis is held at rest where both chambers' flows vanish with ``A_A p_A - A_B p_B = f_bias / g +
p_atm (A_A - A_B)``: the valve's leak at null sets both chambers to one pressure, so a weight (or a rod's
area) is held only at the opening ``s_h`` that balances each chamber's flow at the pressures it needs
(:func:`holding_opening`).
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np

from pneumanip.actuators.air import P_ATM
from pneumanip.actuators.flow_inverse import _flows, plant_row, rate_at
from pneumanip.errors import ConfigError

RATE_OPENING = 0.1
"""Opening at which ``K_q`` is taken as the secant from null; assumed 0.1, a small-signal opening above the
leak (the line's conductance in series makes the flow less than linear at larger openings)."""


@dataclasses.dataclass(frozen=True)
class AxisPlant:
    """One slide axis as its controller's design sees it (module docstring).

    Attributes:
      mass_kg: ``M``, the moved inertia along the joint, kg (everything the joint carries).
      bias_n: ``f_bias``, the joint force that holds it at rest (gravity), N.
      gear: ``g``, the actuator's gear.
      area_a_m2, area_b_m2: the piston areas (every cylinder of the drive), m^2.
      stiffness_n_per_m: ``k``, the chambers' stiffness at mid-stroke, N/m.
      force_rate_n_s_per_ma: ``K_q``, N/s per mA of valve demand.
      span_ma: the demand that opens the valve fully, mA.
      supply_pa: the supply, Pa absolute.
      coulomb_n, static_n, viscous_n_s_m: the drive's friction (its scale applied).
      holding_demand_ma: ``s_h`` times ``span_ma``: the valve demand that holds the axis at rest against
        ``bias_n`` (:func:`holding_opening`), mA; 0 where ``bias_n`` is 0 (the seals hold a level axis).
    """

    mass_kg: float
    bias_n: float
    gear: float
    area_a_m2: float
    area_b_m2: float
    stiffness_n_per_m: float
    force_rate_n_s_per_ma: float
    span_ma: float
    supply_pa: float
    coulomb_n: float
    static_n: float
    viscous_n_s_m: float
    holding_demand_ma: float = 0.0

    @property
    def natural_frequency_rad_s(self) -> float:
        """``w_n = sqrt(k g^2 / M)``, rad/s."""
        return math.sqrt(self.stiffness_n_per_m * self.gear**2 / self.mass_kg)

    def as_dict(self) -> dict:
        """The plant's numbers with the natural frequency (JSON-able)."""
        return {**{f.name: getattr(self, f.name) for f in dataclasses.fields(self)},  # floats: no deep copy
                "natural_frequency_rad_s": self.natural_frequency_rad_s}


def drive_plant(drive, mass_kg: float, bias_n: float = 0.0, gear: float = 1.0) -> AxisPlant:
    """The :class:`AxisPlant` of ``drive`` moving ``mass_kg`` against ``bias_n`` through ``gear``."""
    if not (mass_kg > 0.0 and math.isfinite(mass_kg)):
        raise ConfigError(f"drive {drive.name!r}: the moved mass must be > 0 kg to design gains, got {mass_kg:g}")
    if not gear > 0.0:
        raise ConfigError(f"drive {drive.name!r}: gains are designed for a positive gear, got {gear:g}")
    c = drive.cylinder
    aa, ab = c.area_a * c.count, c.area_b * c.count
    va, vb = drive.chamber_volumes(0.5 * c.stroke_m)
    pm = 0.5 * (drive.supply_pa + P_ATM)
    gamma = drive.thermo.gamma
    k = gamma * pm * (aa**2 / va + ab**2 / vb)
    vt = drive.valve
    span = vt.zones_ma[1] - vt.zones_ma[0]
    P = plant_row(drive)
    # each chamber's rate alone: rate_at gives gamma R T (q_A / V_A - q_B / V_B), the other volume infinite
    def force_rate(s):
        return aa * rate_at(s, pm, pm, va, math.inf, P) + ab * rate_at(s, pm, pm, math.inf, vb, P)

    kq = (force_rate(RATE_OPENING) - force_rate(0.0)) / (RATE_OPENING * span)
    f = drive.friction
    # a level axis (no bias) is left to its seals at the closed centre: a rod's area alone is not fought, as
    # the valve's leak moves it far slower than a move lasts
    hold = P_ATM * (aa - ab) + bias_n / gear
    s_hold = holding_opening(drive, hold) if bias_n != 0.0 else 0.0
    return AxisPlant(mass_kg=float(mass_kg), bias_n=float(bias_n), gear=float(gear), area_a_m2=aa, area_b_m2=ab,
                     stiffness_n_per_m=k, force_rate_n_s_per_ma=float(kq), span_ma=float(span),
                     supply_pa=drive.supply_pa, coulomb_n=f.coulomb_n * f.scale, static_n=f.static_n * f.scale,
                     viscous_n_s_m=f.viscous_n_s_m, holding_demand_ma=s_hold * float(span))


def _rest_pressure(s: float, P: np.ndarray, chamber: int) -> float:
    """The pressure (Pa) at which chamber ``chamber`` (0: A, 1: B) has no net flow at opening ``s``: the flow in
    falls and the flow out rises with it, so bisection between exhaust and supply finds the one root."""
    lo, hi = float(P[1]), float(P[0])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        q = _flows(s, mid, mid, P)[chamber]
        lo, hi = (mid, hi) if q > 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def holding_opening(drive, force_n: float) -> float:
    """The valve opening ``s_h`` in [-1, 1] at which both chambers of ``drive`` are at rest (no net flow into
    either) with ``A_A p_A - A_B p_B = force_n``, N of chamber force; 0 where the null does that already, and
    the nearest end where no opening does. That force rises with the opening (more supply into A, more of B
    to exhaust): bisection."""
    c = drive.cylinder
    aa, ab = c.area_a * c.count, c.area_b * c.count
    P = plant_row(drive)

    def force(s):
        return aa * _rest_pressure(s, P, 0) - ab * _rest_pressure(s, P, 1)

    f0 = force(0.0)
    if abs(force_n - f0) <= 1e-9 * aa * float(P[0]):
        return 0.0
    lo, hi = (0.0, 1.0) if force_n > f0 else (-1.0, 0.0)
    if (force_n > force(hi)) if force_n > f0 else (force_n < force(lo)):
        return hi if force_n > f0 else lo
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if force(mid) < force_n else (lo, mid)
    return 0.5 * (lo + hi)


def model_plant(model, drive, joint: str, qpos=None) -> AxisPlant:
    """The :class:`AxisPlant` of ``drive`` on ``joint`` of ``model`` at ``qpos`` (``(nq,)``; None: the model's
    ``qpos0``): ``M`` the joint-space mass matrix' diagonal entry of the joint's dof (``mj_fullM``), ``f_bias``
    the joint's ``qfrc_bias`` at rest, after ``mj_forward``."""
    import mujoco

    data = mujoco.MjData(model)
    if qpos is not None:
        data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if jid < 0:
        raise ConfigError(f"joint {joint!r} not in the model")
    dof = int(model.jnt_dofadr[jid])
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, drive.actuator)
    gear = float(model.actuator_gear[aid, 0]) if aid >= 0 else 1.0
    return drive_plant(drive, float(M[dof, dof]), float(data.qfrc_bias[dof]), gear)


def first_model(sim):
    """The model with the body masses of ``sim``'s first simulation: one simulation's own model, a batch's where its
    first masses are the model's, else a copy with them (the caller only reads it)."""
    first = sim.expand("body_mass")[0] if sim.batch is not None else None
    if first is None or np.array_equal(first, sim.model.body_mass):
        return sim.model
    model = copy.copy(sim.model)
    model.body_mass[:] = first
    return model


def axis_plant(io) -> AxisPlant:
    """The :class:`AxisPlant` of the axis behind ``io`` (an AxisIO) as its first simulation stands now (a batch
    whose drives or masses differ gets the gains of its first simulation): :func:`model_plant` at its
    ``qpos`` with its body masses."""
    return model_plant(first_model(io.sim), io.drives[0], io.joint, io.sim.qpos[0])


def scene_plant(scene, config: dict, axis: str | None = None) -> AxisPlant:
    """The :class:`AxisPlant` of ``scene``'s axis ``axis`` (default: its main axis) at the start of its task,
    for ``config``: the compiled model at its keyframe, the axis' joint at its start."""
    import mujoco

    a = scene.axis(axis or scene.main_axis)
    model = scene.model(config)
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, scene.keyframe) if scene.keyframe else -1
    if key >= 0:
        mujoco.mj_resetDataKeyframe(model, data, key)
    qpos = data.qpos.copy()
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, a.joint)
    qpos[model.jnt_qposadr[jid]] = scene.default_task()[0][a.name]
    drive = next(d for d in scene.drives(config) if d.name == a.drive)
    return model_plant(model, drive, a.joint, qpos)


__all__ = ["AxisPlant", "axis_plant", "drive_plant", "first_model", "holding_opening", "model_plant", "scene_plant"]
