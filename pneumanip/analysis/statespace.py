"""An axis of any scene as a ``control.StateSpace``: MuJoCo and the layer, linearised by finite differences.

:func:`linearise` (also ``pneumanip.linearise``) takes a scene (a name, a ``.toml`` scene file or a
:class:`~pneumanip.scenes.base.Scene`), its overrides (``--set`` paths) and an operating point given
as the command line gives it (``{"x": "600mm"}`` or ``"x=600mm"``), builds the scene's plant for one
simulation (payload, timestep, every override) and linearises the axis' drive there with
:func:`pneumanip.sim.linearisation.linearise_drive`::

    x' = A (x - x0) + B (u - u0)        y = C (x - x0) + D (u - u0)

    x = [velocity, position, p_A, p_B, m_A, m_B]  (m/s, m or rad/s, rad; absolute chamber pressures, Pa;
        the chambers' air masses, kg, where the chamber model has them free: the energy balance,
        "heat-exchange" or "adiabatic"; for "isothermal" and "polytropic" the mass follows the pressure
        and x has the first four)
    u = the valve demand, mA of opening towards A with the dead band compensated (a proportional
        valve: the unit of the controllers' gains, opening s = u / (z2 - z1) towards A and
        u / (z4 - z3) towards B), or the spool opening s in [-1, 1] (an on/off valve)
    y = the position

Without the masses, the heat exchange's relaxation of the temperatures a compression leaves is
missing: on the gantry's X axis the travel of a 0.3 s step to a 0.25 % opening then comes out 3.1 %
off the nonlinear plant's, with them 0.13 % (tests/analysis/test_statespace.py). What the model leaves out (module
:mod:`pneumanip.sim.linearisation`): dry friction (a constraint, not differentiable at rest; the
viscous part stays), the spool's lag, the lines' transport delay and the other drives' forces.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.errors import ArgumentTypeError, ConfigError
from pneumanip.scenes.base import Axis, Scene
from pneumanip.sim.linearisation import Linearisation, linearise_drive

ENERGY_BALANCE = ("heat-exchange", "adiabatic")
"""The chamber models whose temperature is free (:class:`~pneumanip.actuators.chamber.Thermodynamics`): their
chambers' masses are states beside the pressures; in the others the mass follows the pressure."""


@dataclasses.dataclass(frozen=True)
class AxisModel:
    """One axis linearised at an operating point, with the names and units of its signals.

    Attributes:
      scene: the scene's name.
      axis: the axis.
      at: the operating point by axis name (SI), every axis that was placed; units: their units.
      lin: the drive's :class:`~pneumanip.sim.linearisation.Linearisation` (input: the opening).
      states, inputs, outputs: the signals' names (their units in the names).
      input_text: what the input is, for people.
      opening_per_input: ``ds/du``, the opening per unit of the input.
    """

    scene: str
    axis: Axis
    at: dict[str, float]
    units: dict[str, str]
    lin: Linearisation
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    input_text: str
    opening_per_input: float

    @property
    def placed(self) -> list[tuple[str, float, str]]:
        """``(axis, value, unit)`` of each placed axis."""
        return [(n, v, self.units[n]) for n, v in self.at.items()]

    @property
    def A(self) -> np.ndarray:
        """(n x n) state matrix, n = 4 or 6 (module docstring)."""
        return self.lin.A

    @property
    def B(self) -> np.ndarray:
        """(n x 1) input matrix, per unit of the input."""
        return self.lin.B * self.opening_per_input

    @property
    def C(self) -> np.ndarray:
        """(1 x n) output matrix: the position."""
        c = np.zeros((1, len(self.states)))
        c[0, 1] = 1.0
        return c

    @property
    def D(self) -> np.ndarray:
        """(1 x 1) feedthrough: none."""
        return np.zeros((1, 1))

    @property
    def x0(self) -> np.ndarray:
        """(n,) the operating point's state."""
        return self.lin.x0

    @property
    def u0(self) -> float:
        """The operating point's input (0: the valve at null)."""
        return self.lin.s0 / self.opening_per_input

    def poles(self) -> np.ndarray:
        """The eigenvalues of ``A``, 1/s, by increasing real part then imaginary part."""
        p = np.linalg.eigvals(self.A)
        return p[np.lexsort((p.imag, p.real))]

    def statespace(self):
        """The ``control.StateSpace`` (continuous time) with named states, input and output."""
        import control  # python-control imports matplotlib when it is installed: only when asked for

        return control.ss(self.A, self.B, self.C, self.D, states=list(self.states), inputs=list(self.inputs),
                          outputs=list(self.outputs), name=f"{self.scene}-{self.axis.name}".replace(".", "_"))


def as_scene(func: str, value) -> Scene:
    """``value`` as a Scene: a Scene, a registered scene's name or a ``.toml`` scene file's path."""
    from pneumanip.scenes import get_scene

    if isinstance(value, Scene):
        return value
    if isinstance(value, (str, os.PathLike)):
        return get_scene(os.fspath(value))
    raise ArgumentTypeError(f"{func}(): scene must be a scene name, a .toml scene file or a Scene, got "
                            f"{type(value).__name__}")


def assignments(func: str, name: str, value) -> dict[str, object]:
    """``{NAME: VALUE}`` from a mapping, one ``"NAME=VALUE"`` text or a list of them (values stay as given)."""
    from pneumanip.params.units import parse_assignment

    if value is None:
        return {}
    if isinstance(value, dict):
        return dict(value)
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not all(isinstance(t, str) for t in items):
        raise ArgumentTypeError(f"{func}(): {name} must be a mapping, a 'NAME=VALUE' text or a list of them, got "
                                f"{type(value).__name__}")
    out: dict[str, object] = {}
    for text in items:
        key, val = parse_assignment(text, what=name)
        if key in out:
            raise ConfigError(f"{name} {key} is given twice; give it once")
        out[key] = val
    return out


def operating_point(scene: Scene, values: dict[str, object], *, what: str = "at") -> dict[str, float]:
    """Each axis' value of ``values`` in SI (text with units, or a number: SI), checked against its range."""
    from pneumanip.params.units import axis_dimension, parse_value

    out = {}
    for name, val in values.items():
        axis = scene.axis(str(name))  # unknown axes: the scene's axes and the closest
        if isinstance(val, (int, float, np.floating, np.integer)) and not isinstance(val, bool):
            out[axis.name] = float(val)
        else:
            out[axis.name] = parse_value(str(val), what=f"{what} {axis.name}", dimension=axis_dimension(axis.unit))
    scene.check_positions(out, what)
    return out


def _input(drive, unit: str) -> tuple[str, str, float]:
    """``(name, text, ds/du)`` of the drive's valve input."""
    if drive.valve.kind != PROPORTIONAL:
        return "opening", "spool opening s in [-1, 1] (an on/off valve's command is -1, 0 or 1)", 1.0
    z1, z2, z3, z4 = drive.valve.zones_ma
    # the opening is piecewise linear in the demand, kinked at null: central differences straddle it and
    # give the mean of the two sides' slopes (equal for the seed's zones: 1/200 per mA)
    per = 0.5 * (1.0 / (z2 - z1) + 1.0 / (z4 - z3))
    return "valve_ma", "valve demand, mA of opening towards A (dead band compensated)", per


def linearise_axis(scene, axis: str, *, at=None, set=None, what: str = "at") -> AxisModel:
    """The :class:`AxisModel` of ``axis`` of ``scene`` at ``at``, with overrides ``set``; see :func:`linearise`.

    Args:
      what: the option named in messages about ``at`` (``--at`` on the command line).
    """
    from pneumanip.params.config import get_path

    scene = as_scene("linearise", scene)
    if not isinstance(axis, str):
        raise ArgumentTypeError(f"linearise(): axis must be an axis name, got {type(axis).__name__}")
    ax = scene.axis(axis)
    overrides = assignments("linearise", "set", set)
    tree = scene.tree()
    for path in overrides:
        get_path(tree, path)  # unknown paths: the closest names
    cfg = scene.configure(overrides)
    place = operating_point(scene, assignments("linearise", what, at), what=what)
    starts, _ = scene.default_task()
    place.setdefault(ax.name, float(starts[ax.name]))
    sim = scene.build([cfg], seeds=np.zeros(1, dtype=np.int64), nthread=1, rigid_stops=False)  # the soft limits
    qpos = sim.qpos[0].copy()
    for name, value in place.items():
        qpos[sim.qpos_index(scene.axis(name).joint)] = value
    drive = {d.name: d for d in scene.drives(cfg)}[ax.drive]
    masses = drive.thermo.model in ENERGY_BALANCE  # temperature free: the masses are states of their own
    try:
        lin = linearise_drive(sim.model, drive, ax.joint, position=place[ax.name], qpos=qpos, masses=masses)
    except ConfigError as exc:
        if "one-step Jacobian" not in str(exc):
            raise
        raise ConfigError(f"linearise {scene.name} axis {ax.name}: {exc} (MuJoCo's step is {sim.dt * 1e3:g} ms); a "
                          "shorter one resolves it: --set timestep_s=0.1ms") from None
    q, v = ("position_m", "velocity_m_s") if ax.unit == "m" else ("position_rad", "velocity_rad_s")
    name, text, per = _input(drive, ax.unit)
    return AxisModel(scene=scene.name, axis=ax, at=place, units={n: scene.axis(n).unit for n in place}, lin=lin,
                     states=(v, q, "p_a_pa", "p_b_pa", *(("m_a_kg", "m_b_kg") if masses else ())),
                     inputs=(name,), outputs=(q,), input_text=text,
                     opening_per_input=per)


def linearise(scene, axis: str, *, at=None, set=None):
    """``axis`` of ``scene`` linearised at ``at``: a ``control.StateSpace`` (continuous, named signals).

    Args:
      scene: a scene name (``"gantry"``), a ``.toml`` scene file or a Scene.
      axis: the axis' name (``"x"``).
      at: the operating point: ``{"x": "600mm"}``, ``"x=600mm"`` or a list of such texts (a bare number
        is SI); any axis may be placed; the linearised one defaults to the scene's start.
      set: parameter overrides by ``--set`` path: ``{"payload_kg": "60kg"}`` or ``["payload_kg=60kg"]``.

    Returns:
      ``control.StateSpace`` with states ``velocity_m_s, position_m, p_a_pa, p_b_pa[, m_a_kg, m_b_kg]`` (``_rad_s``,
      on a hinge), input ``valve_ma`` (``opening`` for an on/off valve), output ``position_m``: deviations
      from the operating point (module docstring).

    Raises:
      ConfigError: an unknown scene, axis or path, a value outside its range or in the wrong unit.
    """
    return linearise_axis(scene, axis, at=at, set=set).statespace()


def _show(value: float, unit: str) -> str:
    return f"{value * 1e3:.3f} mm" if unit == "m" else f"{np.degrees(value):.3f} deg"


def _fmt(value: float) -> str:
    return f"{value: .5g}"


def describe(m: AxisModel) -> str:
    """A human-readable table of ``A, B, C, D`` and the poles."""
    ax = m.axis
    where = ", ".join(f"{n}={_show(v, u)}" for n, v, u in m.placed)
    lines = [f"{m.scene} axis {ax.name} linearised at {where} (p_A {m.x0[2] / 1e5:.3f} bar, p_B {m.x0[3] / 1e5:.3f} "
             f"bar absolute, valve at null), MuJoCo step {m.lin.dt * 1e3:g} ms",
             f"x' = A (x - x0) + B (u - u0), y = C (x - x0) + D (u - u0); u: {m.inputs[0]}, {m.input_text}"]
    width = max(len(s) for s in (*m.states, *m.outputs)) + 2
    for label, mat, rows, cols in (("A", m.A, m.states, m.states), ("B", m.B, m.states, m.inputs),
                                   ("C", m.C, m.outputs, m.states), ("D", m.D, m.outputs, m.inputs)):
        lines.append(f"{label} =".ljust(width + 2) + "".join(f"{c:>14s}" for c in cols))
        for name, row in zip(rows, mat, strict=True):
            lines.append(f"  {name:<{width}s}" + "".join(f"{_fmt(x):>14s}" for x in row))
    lines.append("poles (1/s):")
    for p in m.poles():
        if p.imag < 0:
            continue
        w = abs(p)
        if p.imag > 0:
            lines.append(f"  {p.real: .5g} +- {p.imag:.5g}j   {w / (2 * np.pi):.4g} Hz, damping {-p.real / w:.4g}")
        else:
            tau = f"time constant {-1 / p.real:.4g} s" if p.real < 0 else ("integrator" if p.real == 0 else
                                                                             "unstable")
            lines.append(f"  {p.real: .5g}   {tau}")
    return "\n".join(lines)


def as_json(m: AxisModel) -> dict:
    """The model as one JSON object: matrices, names, the operating point and the poles ``[re, im]``."""
    return {"scene": m.scene, "axis": m.axis.name, "unit": m.axis.unit, "at": m.at, "timestep_s": m.lin.dt,
            "states": list(m.states), "inputs": list(m.inputs), "outputs": list(m.outputs), "input": m.input_text,
            "x0": m.x0.tolist(), "u0": m.u0, "A": m.A.tolist(), "B": m.B.tolist(), "C": m.C.tolist(),
            "D": m.D.tolist(), "poles": [[float(p.real), float(p.imag)] for p in m.poles()]}


__all__ = ["AxisModel", "as_json", "describe", "linearise", "linearise_axis"]
