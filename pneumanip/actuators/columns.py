"""The kernel's columns, each tied to the dataclass field it holds: one table, one packing function.

A drive's parameters reach the compiled kernel (:mod:`._kernel`) only through :func:`pack`,
which reads :data:`COLUMNS` and nothing else; the layer packs one row per drive and
simulation, so per-simulation values take the same route as a single run's. The kernel's
states are read by name through :data:`STATE_COLUMNS` (:meth:`PneumaticLayer.state`).
"""

import math
from collections.abc import Callable
from typing import NamedTuple

import mujoco
import numpy as np

from pneumanip.actuators import _kernel as kernel
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.orifice import T_ISO6358
from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.errors import ConfigError
from pneumanip.params.checks import did_you_mean

# The kernel's parameter columns, each with the dataclass field (or derived value) it holds:
# ``(name, column, value(drive, binding))``. :func:`pack` reads this table and nothing else, so a
# drive's parameters reach the kernel by one route, per simulation. ``binding`` holds what the
# MJCF decides (timestep, gear).
COLUMNS: tuple[tuple[str, int, Callable], ...] = (
    ("area_a_m2", kernel.AREA_A, lambda d, b: d.cylinder.area_a),
    ("area_b_m2", kernel.AREA_B, lambda d, b: d.cylinder.area_b),
    ("stroke_m", kernel.STROKE, lambda d, b: d.cylinder.stroke_m),
    ("count", kernel.COUNT, lambda d, b: d.cylinder.count),
    ("length_at_zero_m", kernel.X0, lambda d, b: d.length_at_zero_m),
    ("dead_volume_a_m3", kernel.VDEAD_A, lambda d, b: d.dead_volumes()[0]),
    ("dead_volume_b_m3", kernel.VDEAD_B, lambda d, b: d.dead_volumes()[1]),
    ("supply_pa", kernel.P_SUP, lambda d, b: d.supply_pa),
    ("supply_temperature_k", kernel.T_SUP, lambda d, b: d.supply_temperature_k),
    ("exhaust_pa", kernel.P_EXH, lambda d, b: d.exhaust_pa),
    ("exhaust_temperature_k", kernel.T_EXH, lambda d, b: d.thermo.wall_temperature_k),
    ("valve_kind", kernel.VKIND, lambda d, b: d.valve.kind),
    ("conductance_m3_s_pa", kernel.C_MAX, lambda d, b: d.valve.conductance),
    ("leak_conductance_m3_s_pa", kernel.C_LEAK, lambda d, b: d.valve.leak_conductance),
    ("critical_ratio", kernel.B_CRIT, lambda d, b: d.valve.critical_ratio),
    ("subsonic_index", kernel.M_SUB, lambda d, b: d.valve.subsonic_index),
    ("laminar_ratio", kernel.R_LAM, lambda d, b: d.valve.laminar_ratio),
    ("spool_time_constant_s", kernel.TAU_SPOOL, lambda d, b: d.valve.spool_time_constant_s),
    ("hysteresis_ma", kernel.HYST, lambda d, b: _prop(d, "hysteresis_ma")),
    ("full_scale_ma", kernel.FS_MA, lambda d, b: _prop(d, "full_scale_ma")),
    ("levels", kernel.LEVELS, lambda d, b: _prop(d, "levels")),
    ("dither_amplitude_ma", kernel.DITHER_A, lambda d, b: _prop(d, "dither_amplitude_ma")),
    ("dither_hz", kernel.DITHER_HZ, lambda d, b: _prop(d, "dither_hz")),
    ("zone_1_ma", kernel.Z1, lambda d, b: _zone(d, 0)),
    ("zone_2_ma", kernel.Z2, lambda d, b: _zone(d, 1)),
    ("zone_3_ma", kernel.Z3, lambda d, b: _zone(d, 2)),
    ("zone_4_ma", kernel.Z4, lambda d, b: _zone(d, 3)),
    ("positions", kernel.POSITIONS, lambda d, b: _onoff(d, "positions")),
    ("switching_delay_s", kernel.SW_DELAY, lambda d, b: _onoff(d, "switching_delay_s")),
    ("line_a_inverse_conductance2", kernel.INV_C2_TA, lambda d, b: _inv2(d.tube_a.conductance)),
    ("line_b_inverse_conductance2", kernel.INV_C2_TB, lambda d, b: _inv2(d.tube_b.conductance)),
    ("line_a_delay_steps", kernel.DELAY_STEPS, lambda d, b: d.tube_a.delay_s / b.dt),  # fractional
    ("line_b_delay_steps", kernel.DELAY_B, lambda d, b: d.tube_b.delay_s / b.dt),
    ("thermo", kernel.THERMO, lambda d, b: d.thermo.code),
    ("polytropic_exponent", kernel.NPOLY, lambda d, b: d.thermo.exponent),
    ("wall_heat_w_k", kernel.HA_WALL, lambda d, b: d.thermo.wall_heat_w_k),
    ("heat_transfer_w_m2_k", kernel.H_CONV, lambda d, b: d.thermo.convective_coefficient),
    ("wall_area_a_m2", kernel.AWALL_A, lambda d, b: d.fixed_wall_areas()[0]),
    ("wall_area_b_m2", kernel.AWALL_B, lambda d, b: d.fixed_wall_areas()[1]),
    ("barrel_perimeter_m", kernel.PERIM, lambda d, b: d.cylinder.count * math.pi * d.cylinder.bore_m),
    ("wall_temperature_k", kernel.T_WALL, lambda d, b: d.thermo.wall_temperature_k),
    ("static_n", kernel.F_STATIC, lambda d, b: d.friction.static_n),
    ("coulomb_n", kernel.F_COULOMB, lambda d, b: d.friction.coulomb_n),
    ("stribeck_velocity_m_s", kernel.V_STRIBECK, lambda d, b: d.friction.stribeck_velocity_m_s),
    ("viscous_n_s_m", kernel.B_VISC, lambda d, b: d.friction.viscous_n_s_m),
    ("friction_scale", kernel.F_SCALE, lambda d, b: d.friction.scale),  # times the run's draw (reseed)
    ("friction_gear", kernel.F_GEAR, lambda d, b: abs(b.gear)),
    ("gear", kernel.GEAR, lambda d, b: b.gear if b.joint_mode else 1.0),
    ("lugre_stiffness_n_m", kernel.SIGMA0, lambda d, b: d.friction.lugre_stiffness_n_m),
    ("lugre_damping_n_s_m", kernel.SIGMA1, lambda d, b: d.friction.lugre_damping_n_s_m),
    # derived (what every step would compute alike; math's exp and sqrt, the kernel's own):
    ("spool_decay_per_step", kernel.SPOOL_DECAY, lambda d, b: math.exp(-b.dt / d.valve.spool_time_constant_s)),
    ("spool_decay_step_s", kernel.DECAY_DT, lambda d, b: b.dt),
    ("supply_temperature_root", kernel.ROOT_SUP, lambda d, b: math.sqrt(T_ISO6358 / d.supply_temperature_k)),
    ("exhaust_temperature_root", kernel.ROOT_EXH, lambda d, b: math.sqrt(T_ISO6358 / d.thermo.wall_temperature_k)),
    ("window_decay_a", kernel.WINDOW_DECAY_A, lambda d, b: _window_decay(d.tube_a.delay_s, d, b)),
    ("window_decay_b", kernel.WINDOW_DECAY_B, lambda d, b: _window_decay(d.tube_b.delay_s, d, b)),
    ("substep_decay", kernel.SUB_DECAY,
     lambda d, b: math.exp(-1.0 / (b.nsub * (d.valve.spool_time_constant_s / b.dt)))),
    ("substep_count", kernel.SUB_N, lambda d, b: b.nsub),
    # the plumbing (:mod:`.plumbing`), each 0 where the drive has none
    ("flow_control_a_in_inverse_conductance2", kernel.FCV_A_IN, lambda d, b: d.flow_control_a.inverse_squares()[0]),
    ("flow_control_a_out_inverse_conductance2", kernel.FCV_A_OUT, lambda d, b: d.flow_control_a.inverse_squares()[1]),
    ("flow_control_b_in_inverse_conductance2", kernel.FCV_B_IN, lambda d, b: d.flow_control_b.inverse_squares()[0]),
    ("flow_control_b_out_inverse_conductance2", kernel.FCV_B_OUT, lambda d, b: d.flow_control_b.inverse_squares()[1]),
    ("cushion_a_length_m", kernel.CUSH_A_LEN, lambda d, b: d.cushion_a.packed()[0]),
    ("cushion_a_inverse_conductance2", kernel.CUSH_A_INV2, lambda d, b: d.cushion_a.packed()[1]),
    ("cushion_b_length_m", kernel.CUSH_B_LEN, lambda d, b: d.cushion_b.packed()[0]),
    ("cushion_b_inverse_conductance2", kernel.CUSH_B_INV2, lambda d, b: d.cushion_b.packed()[1]),
    ("damper_lower_start_m", kernel.DAMP_LO_X, lambda d, b: d.damper_lower.start_m),
    ("damper_lower_n_s_m", kernel.DAMP_LO_C, lambda d, b: d.damper_lower.damping_n_s_m * d.damper_lower.enabled),
    ("damper_upper_start_m", kernel.DAMP_HI_X, lambda d, b: d.damper_upper.start_m),
    ("damper_upper_n_s_m", kernel.DAMP_HI_C, lambda d, b: d.damper_upper.damping_n_s_m * d.damper_upper.enabled),
    ("damper_lower_return_force_n", kernel.DAMP_LO_F,
     lambda d, b: d.damper_lower.return_force_n * d.damper_lower.enabled),
    ("damper_lower_return_rate_n_m", kernel.DAMP_LO_K,
     lambda d, b: d.damper_lower.return_rate_n_m * d.damper_lower.enabled),
    ("damper_upper_return_force_n", kernel.DAMP_HI_F,
     lambda d, b: d.damper_upper.return_force_n * d.damper_upper.enabled),
    ("damper_upper_return_rate_n_m", kernel.DAMP_HI_K,
     lambda d, b: d.damper_upper.return_rate_n_m * d.damper_upper.enabled),
    ("reservoir_volume_m3", kernel.RES_V, lambda d, b: d.reservoir.volume_m3 * d.reservoir.enabled),
    ("reservoir_conductance_m3_s_pa", kernel.RES_C, lambda d, b: d.reservoir.conductance),
)
PARAM_COLUMNS = {name: col for name, col, _ in COLUMNS}
STRUCTURAL = ("valve_kind", "positions", "thermo", "line_a_delay_steps", "line_b_delay_steps")
"""Columns that shape the layer (buffers, branches): equal in every simulation of a batch."""

STATE_COLUMNS = {
    "p_a_pa": kernel.PA, "p_b_pa": kernel.PB, "m_a_kg": kernel.MA, "m_b_kg": kernel.MB, "x_m": kernel.XPREV,
    "spool": kernel.SPOOL, "spool_seen_a": kernel.S_EFF, "spool_seen_b": kernel.S_EFF_B, "current_ma": kernel.CURRENT,
    "force_n": kernel.FORCE, "supply_mass_kg": kernel.SUPPLY_MASS, "exhaust_mass_kg": kernel.EXHAUST_MASS,
    "inflow_a_kg": kernel.CUM_A, "inflow_b_kg": kernel.CUM_B, "lugre_z_m": kernel.Z_LUGRE, "reservoir_pa": kernel.P_RES,
    "asleep": kernel.ASLEEP,
}
"""Named views of the layer's state (:meth:`PneumaticLayer.state`)."""


class Binding(NamedTuple):
    """What the MJCF decides of a drive's kernel row: the timestep (s), the actuator's gear, and
    whether pistons are read from joints (then the gear scales qpos); and the layer's substeps per step."""

    dt: float
    gear: float
    joint_mode: bool
    nsub: int = 2


def _prop(d: PneumaticDrive, field: str) -> float:
    return float(getattr(d.valve, field)) if d.valve.kind == PROPORTIONAL else 0.0


def _zone(d: PneumaticDrive, k: int) -> float:
    return d.valve.zones_ma[k] if d.valve.kind == PROPORTIONAL else 0.0


def _onoff(d: PneumaticDrive, field: str) -> float:
    return 0.0 if d.valve.kind == PROPORTIONAL else float(getattr(d.valve, field))


def _window_decay(delay_s: float, d: PneumaticDrive, b: Binding) -> float:
    """``exp(-v0 / rho)`` of a port's spool window (``_kernel._window``), as the kernel computes it."""
    start = -(delay_s / b.dt)
    v0 = start - math.floor(start)
    return math.exp(-v0 / (d.valve.spool_time_constant_s / b.dt)) if v0 > 0.0 else 1.0


def _inv2(c: float) -> float:
    return 0.0 if np.isinf(c) else 1.0 / c**2


def pack(drive: PneumaticDrive, binding: Binding) -> np.ndarray:
    """The kernel's ``(NPAR,)`` parameter row of ``drive``, from :data:`COLUMNS`."""
    row = np.zeros(kernel.NPAR)
    for _, col, value in COLUMNS:
        row[col] = value(drive, binding)
    return row


def actuator_of(model, d: PneumaticDrive) -> int:
    """The id of the MJCF actuator ``d`` binds to, checked to be a plain motor on a transmission a cylinder can
    drive (ConfigError naming the drive, the actuator and what is allowed)."""
    act_names = [model.actuator(i).name for i in range(model.nu)]
    aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, d.actuator)
    if aid < 0:
        raise ConfigError(
            f"drive {d.name!r}: actuator {d.actuator!r} not in the model "
            f"(actuators: {', '.join(act_names) or 'none'}){did_you_mean(d.actuator, act_names)}"
        )
    if model.actuator_dyntype[aid] != mujoco.mjtDyn.mjDYN_NONE or (
        model.actuator_gaintype[aid] != mujoco.mjtGain.mjGAIN_FIXED
        or model.actuator_biastype[aid] != mujoco.mjtBias.mjBIAS_NONE
        or model.actuator_gainprm[aid, 0] != 1.0
    ):
        raise ConfigError(
            f"drive {d.name!r}: actuator {d.actuator!r} must be a motor "
            "(no dynamics, gain 1, no bias) so that ctrl is the piston force"
        )
    if model.actuator_ctrllimited[aid]:
        raise ConfigError(
            f"drive {d.name!r}: actuator {d.actuator!r} must not be ctrllimited; "
            "the pneumatic force is limited by the pressures"
        )
    free_or_ball = (int(mujoco.mjtJoint.mjJNT_BALL), int(mujoco.mjtJoint.mjJNT_FREE))
    on_joint = int(model.actuator_trntype[aid]) in (int(mujoco.mjtTrn.mjTRN_JOINT),
                                                    int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
    if on_joint and int(model.jnt_type[model.actuator_trnid[aid, 0]]) in free_or_ball:
        raise ConfigError(f"drive {d.name!r}: actuator {d.actuator!r} drives a ball or free joint; a "
                          "cylinder needs a hinge or slide joint, a tendon or a slider-crank")
    return aid
