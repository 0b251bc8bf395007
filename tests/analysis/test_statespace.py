"""``pneumanip.linearise``: a scene's axis as a named ``control.StateSpace``, and ``pneumanip linearise``.

Oracles: the pneumatic spring's closed form ``w^2 = n^2 k (p_A A_A^2 / V_A + p_B A_B^2 / V_B) / M`` with
``M`` MuJoCo's own mass matrix at the joint (``mj_fullM``: the payload the scene put on the carriage),
for adiabatic (``k = 1.4``) and isothermal (``k = 1``) chambers; the valve-plus-line flow law
(:class:`~pneumanip.actuators.flow_inverse.FlowLaw`) differenced over the opening for ``B``; and the
nonlinear simulation itself (MuJoCo + layer, dry friction off as in the linearisation) for a small
opening step, against the linear model's response.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import pneumanip
from pneumanip.actuators.air import K_AIR, R_AIR
from pneumanip.actuators.flow_inverse import FlowLaw, volumes_at_joint
from pneumanip.actuators.friction import Friction
from pneumanip.analysis.statespace import as_json, assignments, linearise_axis, operating_point
from pneumanip.cli import main
from pneumanip.errors import ArgumentTypeError, ConfigError
from pneumanip.scenes import get_scene
from pneumanip.sim.linearisation import DELTA, DELTA_S, linearise_drive
from pneumanip.sim.simulation import Simulation

X_M = 0.3
IDEAL = {"drives.x.friction.viscous_n_s_m": 0, "drives.x.valve.leakage_lpm": 0}
"""No viscous friction and no leakage: the closed valve's chambers are a lossless spring."""


@pytest.fixture(scope="module")
def gantry():
    return get_scene("gantry")


def _spring(scene, overrides, x, kappa, axis="x"):
    """``(sqrt(k / M), M)``: the closed form, with ``M`` from MuJoCo's mass matrix of the built scene."""
    ax = scene.axis(axis)
    cfg = scene.configure(overrides)
    sim = scene.build([cfg], seeds=np.zeros(1, np.int64), nthread=1)
    model, data = sim.model, mujoco.MjData(sim.model)
    data.qpos[:] = sim.qpos[0]
    data.qpos[sim.qpos_index(ax.joint)] = x
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    dof = model.jnt_dofadr[model.joint(ax.joint).id]
    mass = M[dof, dof]
    drive = cfg["drives"][ax.drive]
    c, gear = drive.cylinder, float(model.actuator(drive.actuator).gear[0])
    va, vb = volumes_at_joint(drive, gear, x)
    pa, pb = drive.initial_pressures()
    k = kappa * (c.count * gear) ** 2 * (pa * c.area_a**2 / va + pb * c.area_b**2 / vb)
    return float(np.sqrt(k / mass)), mass


@pytest.mark.parametrize("thermo, kappa", [("adiabatic", K_AIR), ("isothermal", 1.0)])
def test_closed_valve_poles_are_the_pneumatic_spring(gantry, thermo, kappa):
    overrides = {**IDEAL, "drives.x.thermo.model": thermo, "payload_kg": "60kg"}
    sys_ = pneumanip.linearise("gantry", "x", at=f"x={X_M * 1e3:g}mm", set=overrides)
    w, mass = _spring(gantry, overrides, X_M, kappa)
    assert mass == pytest.approx(60.0, rel=1e-9)  # the payload reached the model
    poles = sys_.poles()
    pair = poles[np.abs(poles.imag) > 0]
    assert len(pair) == 2
    assert len(poles) == (6 if thermo == "adiabatic" else 4)  # the energy balance's masses are states
    # measured: 1e-6 of the closed form; the other poles are the integrators of a closed, lossless valve
    np.testing.assert_allclose(np.abs(pair), w, rtol=1e-5)
    assert np.all(np.abs(poles.real) < 1e-6 * w)


def test_a_scene_file_axis_with_a_rod_is_the_pneumatic_spring_too():
    """examples/transfer: a 12 kg slide on a 25 mm cylinder with a 10 mm rod (A_B < A_A), from its TOML file."""
    path = Path(__file__).parents[2] / "examples" / "transfer" / "transfer.toml"
    scene = get_scene(str(path))
    overrides = {"drives.slide.friction.viscous_n_s_m": 0, "drives.slide.valve.leakage_lpm": 0,
                 "drives.slide.thermo.model": "adiabatic"}
    sys_ = pneumanip.linearise(path, "slide", at={"slide": "100mm"}, set=overrides)
    w, _ = _spring(scene, overrides, 0.1, K_AIR, axis="slide")
    poles = sys_.poles()
    fast = poles[np.abs(poles) > 1e-2 * w]  # the spring; the rest are the near-integrators of a closed valve
    # (among the rest a slow pair, 0.013 rad/s: at equal pressures the rod's unequal areas push with 24 N, so the
    # point is no equilibrium and the one-step map's drift leaks into the Jacobian at that level)
    assert len(fast) == 2
    np.testing.assert_allclose(np.abs(fast), w, rtol=1e-5)  # measured 6e-6
    assert sys_.state_labels[:2] == ["velocity_m_s", "position_m"]


def test_default_physics_moves_the_spring_by_about_one_percent_and_converges(gantry):
    """Heat exchange, leakage and viscous friction damp the spring and stiffen it a little: the pair is within
    2 % of the closed form (measured 0.99 %), and every pole is the same to 1e-5 (measured 2e-6, the slowest) with half-steps ten times
    smaller or larger (central differences converge; before the logarithm was taken in units of the
    half-steps, its round-off made the two thermal modes a pair that moved with them)."""
    cfg = gantry.configure()
    sim = gantry.build([cfg], seeds=np.zeros(1, np.int64), nthread=1)
    q = sim.qpos[0].copy()
    q[sim.qpos_index("x")] = 0.6
    w, _ = _spring(gantry, {}, 0.6, K_AIR)
    poles = []
    for f in (1.0, 0.1, 10.0):
        lin = linearise_drive(sim.model, cfg["drives"]["x"], "x", position=0.6, qpos=q, masses=True,
                              delta=tuple(f * np.array(DELTA)), delta_s=f * DELTA_S)
        poles.append(np.sort_complex(np.linalg.eigvals(lin.A)))
    pair = poles[0][np.abs(poles[0].imag) > 0]
    assert len(pair) == 2 and np.all(pair.real < 0) and np.all(poles[0].real < 0)
    np.testing.assert_allclose(np.abs(pair), w, rtol=2e-2)
    np.testing.assert_allclose(poles[1], poles[0], rtol=1e-5)
    np.testing.assert_allclose(poles[2], poles[0], rtol=1e-5)


@pytest.fixture(scope="module")
def model_x(gantry):
    return linearise_axis(gantry, "x", at="x=600mm")


def test_signals_are_named_and_the_input_is_in_ma(model_x, gantry):
    s = model_x.statespace()
    # the default chambers' energy balance leaves the temperature free: the masses are states too
    assert s.state_labels == ["velocity_m_s", "position_m", "p_a_pa", "p_b_pa", "m_a_kg", "m_b_kg"]
    assert s.input_labels == ["valve_ma"] and s.output_labels == ["position_m"]
    np.testing.assert_array_equal(s.C, [[0, 1, 0, 0, 0, 0]])
    np.testing.assert_array_equal(s.D, [[0]])
    # B per mA: the flow law differenced over the opening, over the seed's 200 mA of each linear zone
    drive = gantry.configure()["drives"]["x"]
    pa, pb = drive.initial_pressures()
    law = FlowLaw(drive, 1.0)
    hi = np.array(law.chamber_rates(np.array([DELTA_S]), pa, pb, 0.6)).ravel()
    lo = np.array(law.chamber_rates(np.array([-DELTA_S]), pa, pb, 0.6)).ravel()
    z1, z2, _, _ = drive.valve.zones_ma
    np.testing.assert_allclose(s.B[2:4, 0], (hi - lo) / (2 * DELTA_S) / (z2 - z1), rtol=5e-3)
    # and the masses': air at the supply temperature raises the pressure by k R T / V per kilogram
    va, vb = volumes_at_joint(drive, 1.0, 0.6)
    rt = K_AIR * R_AIR * drive.supply_temperature_k
    np.testing.assert_allclose(s.B[4:, 0], s.B[2:4, 0] * np.array([va, vb]).ravel() / rt, rtol=1e-3)


def test_a_small_opening_step_follows_the_linear_model(gantry):
    """The nonlinear plant (MuJoCo + layer, dry friction off) under a 0.25 % opening for 0.3 s, less the same
    plant at null, against the linear model's step response: within 0.5 % of the travel (measured 0.13 %,
    growing with the opening as a nonlinearity does: 0.25 % at 0.5 %, 1.0 % at 2 %; without the chamber
    masses as states, 3.1 % whatever the opening)."""
    import control

    overrides = {"drives.x.friction.static_n": 0, "drives.x.friction.coulomb_n": 0}
    m = linearise_axis(gantry, "x", at="x=600mm", set=overrides)
    cfg = gantry.configure(overrides)
    base = gantry.build([cfg], seeds=np.zeros(1, np.int64), nthread=1)
    drive = cfg["drives"]["x"]
    smooth = drive.replace(friction=Friction(viscous_n_s_m=drive.friction.viscous_n_s_m))
    sim = Simulation(base.model, [smooth], nsim=2, nthread=1, seeds=np.zeros(2, np.int64), keyframe=None)
    q = np.tile(base.qpos[0], (2, 1))
    ix = sim.qpos_index("x")
    q[:, ix] = 0.6
    sim.reset(q)
    s = np.array([0.0, 0.0025])
    nstep = 300
    xs = np.empty((nstep, 2))
    for k in range(nstep):
        sim.layer.set_state("spool_seen_a", s, "x")  # the input the linearisation perturbs
        sim.layer.set_state("spool_seen_b", s, "x")
        sim.step(1)
        xs[k] = sim.qpos[:, ix]
    nonlinear = xs[:, 1] - xs[:, 0]
    t = np.arange(1, nstep + 1) * sim.dt
    u = np.full_like(t, s[1] / m.opening_per_input)
    linear = control.forced_response(m.statespace(), np.r_[0.0, t], np.r_[u[0], u]).outputs[1:]
    travel = np.abs(nonlinear).max()
    assert travel > 5e-4  # it moved: 0.69 mm
    np.testing.assert_allclose(linear, nonlinear, atol=5e-3 * travel)


def test_import_pneumanip_imports_neither_control_nor_mujoco():
    code = "import sys, pneumanip; print(sorted({'control', 'mujoco', 'matplotlib'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_at_takes_text_with_units_mappings_and_numbers_alike(gantry):
    want = {"x": 0.6, "z": 0.1}
    for at in ("x=600mm", {"x": "0.6m"}, {"x": 0.6}, ["x=60cm"]):
        assert operating_point(gantry, assignments("linearise", "at", at)) == {"x": pytest.approx(0.6)}
    assert operating_point(gantry, assignments("linearise", "at", ["x=600mm", "z=100mm"])) == pytest.approx(want)


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(axis="xx"), ConfigError, r"unknown axis 'xx' for scene 'gantry' \(axes: x, y, z, rot, grip\)"),
    (dict(at="x=1.5m"), ConfigError, r"at x=1\.5 m is outside the axis range \[0, 1\.2\] m"),
    (dict(at="x=3bar"), ConfigError, r"at x is a length, but 'bar' measures a pressure"),
    (dict(at=3), ArgumentTypeError, r"at must be a mapping, a 'NAME=VALUE' text or a list of them, got int"),
    (dict(set={"payload_kgg": 3}), ConfigError, r"unknown parameter 'payload_kgg'"),
    (dict(scene=3), ArgumentTypeError, r"scene must be a scene name, a \.toml scene file or a Scene, got int"),
])
def test_bad_arguments_raise(kwargs, error, message):
    args = {"scene": "gantry", "axis": "x", **kwargs}
    with pytest.raises(error, match=message):
        pneumanip.linearise(args.pop("scene"), args.pop("axis"), **args)


def test_cli_prints_one_json_object_with_the_api_matrices(model_x, capsys):
    assert main(["linearise", "gantry", "--axis", "x", "--at", "x=600mm", "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    got = json.loads(out)
    want = json.loads(json.dumps(as_json(model_x)))
    assert got == want
    poles = np.array(got["poles"]) @ [1, 1j]
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(np.linalg.eigvals(np.array(got["A"]))),
                               rtol=1e-12)


def test_cli_table_names_the_matrices_and_poles(capsys):
    assert main(["linearise", "gantry", "--at", "x=600mm", "--set", "payload_kg=60kg"]) == 0
    out = capsys.readouterr().out
    for word in ("A =", "B =", "C =", "D =", "poles (1/s):", "Hz, damping", "valve_ma", "x=600.000 mm"):
        assert word in out


@pytest.mark.parametrize("argv, message", [
    (["--axis", "xx"], r"unknown axis 'xx' for scene 'gantry' \(axes: x, y, z, rot, grip\); did you mean 'x'\?"),
    (["--at", "x=1.5m"], r"--at x=1\.5 m is outside the axis range \[0, 1\.2\] m$"),
    (["--at", "x=3bar"], r"--at x is a length, but 'bar' measures a pressure"),
    (["--at", "q=3mm"], r"unknown axis 'q' for scene 'gantry'"),
    (["--at", "x=1mm", "--at", "x=2mm"], r"--at x is given twice; give it once"),
    (["--set", "payload_kgg=3kg"], r"unknown parameter 'payload_kgg'; closest: payload_kg"),
    (["--axis", "grip"], r"axis grip: the one-step Jacobian has no real logarithm.*--set timestep_s=0\.1ms$"),
])
def test_cli_bad_input_one_line_exit_2(argv, message, capsys):
    assert main(["linearise", "gantry", *argv]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.count("\n") == 1
    assert cap.err.startswith("pneumanip: error: ")
    assert re.search(message, cap.err.strip()), cap.err
