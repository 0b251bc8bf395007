"""Identification: data made by the simulator with hidden parameters, fitted back from the defaults.

The oracle is the hidden plant: the excitation (``pneumanip excite``) replayed on the gantry's
X axis with its parameters moved off their defaults, recorded through the sensors (the 20 um
encoder's counts, the pressure sensors' noise and steps), must give back those parameters.
"""

import csv
import json

import numpy as np
import pytest

from pneumanip.cli import main
from pneumanip.controllers.replay import read_header
from pneumanip.episode.loop import run
from pneumanip.episode.trace import TraceWriter
from pneumanip.errors import ConfigError
from pneumanip.identification.fit import SETTLED, identify
from pneumanip.identification.record import read_data
from pneumanip.scenes import get_scene

SCENE = get_scene("gantry")
F_S, F_C = 3.5 * 9.80665, 0.7 * 3.5 * 9.80665
HIDDEN = {  # friction x1.4, valve capacity x0.8, moved mass 60 kg, heat coefficient x2
    "drives.x.friction.static_n": 1.4 * F_S, "drives.x.friction.coulomb_n": 1.4 * F_C,
    "drives.x.valve.nominal_flow_lpm": 0.8 * 350.0, "payload_kg": 60.0,
    "drives.x.thermo.heat_transfer_w_m2_k": 2 * 25.0,
}
DETERMINISTIC = {"drives.x.friction.run_scale_sigma": 0.0, "drives.x.friction.map_amplitude": 0.0}


def record(tmp_path, name, *, hidden=HIDDEN, seed=5, **run_kw) -> str:
    """A run on the hidden plant, written as a rig would log it: encoder counts, noisy pressure readings."""
    raw, out = tmp_path / f"{name}.raw.csv", tmp_path / f"{name}.csv"
    run(SCENE, seed=seed, overrides={**hidden, **DETERMINISTIC, **run_kw.pop("overrides", {})},
        recorder=TraceWriter(str(raw)), **run_kw)
    rows = [r for r in csv.reader(open(raw)) if not r[0].startswith("#")]
    head, a = rows[0], np.array(rows[1:], dtype=float)
    rng = np.random.default_rng(seed)
    enc, ps = 20e-6, 1e6 / 4096  # the scene's Encoder and PressureSensor defaults
    a[:, head.index("x")] = np.floor(a[:, head.index("x")] / enc + 0.5) * enc
    for c in ("x_p_a_pa", "x_p_b_pa"):
        a[:, head.index(c)] = np.floor((a[:, head.index(c)] + rng.normal(0.0, 500.0, len(a))) / ps + 0.5) * ps
    with open(out, "w") as f:
        f.write(",".join(head) + "\n")
        for row in a:
            f.write(",".join(str(int(v)) if h.endswith("_cmd") else repr(float(v)) for h, v in zip(head, row, strict=True)) + "\n")
    return str(out)


@pytest.fixture(scope="module")
def excitation_data(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ident")
    cmd = tmp / "commands.csv"
    assert main(["excite", "gantry", "--out", str(cmd)]) == 0
    header = read_header(str(cmd))
    path = record(tmp, "excitation", controller="replay", starts=header.starts, duration_s=header.duration_s,
                  overrides={"replay.commands": str(cmd)})
    return tmp, path


@pytest.fixture(scope="module")
def fitted(excitation_data):
    tmp, path = excitation_data
    return identify(SCENE, read_data(path, SCENE, "x"))


def _truth(fit):
    return {p: HIDDEN.get(p, i) for p, i in zip(fit.paths, fit.initial, strict=True)}


@pytest.mark.slow
def test_every_default_parameter_is_recovered_from_the_defaults(fitted):
    truth = _truth(fitted)
    for p, v, s in zip(fitted.paths, fitted.value, fitted.std, strict=True):
        assert abs(v - truth[p]) <= max(0.05 * abs(truth[p]), 2 * s), f"{p}: fitted {v:g} +- {s:g}, truth {truth[p]:g}"
    assert fitted.rms_position_m < 20e-6  # about the encoder's quantisation (5.8 um RMS)
    assert fitted.rms_pressure_pa < 700.0  # about the sensors' noise (500 Pa) and steps
    assert fitted.rms_position_initial_m > 5e-3  # the default model was centimetres off


@pytest.mark.slow
def test_the_fit_predicts_a_move_it_did_not_see(fitted):
    """A closed-loop 125 mm servo move on the hidden plant, predicted by the same experiment on the fitted
    and on the default model (the controller's sensor noise drawn anew: a rig's is unknown).

    Replaying the servo's commands open loop instead would not test the model: near the target the
    carriage sticks or slips on a hair, and without the loop a 0.2 % friction difference drifts by
    millimetres.
    """
    hidden = run(SCENE, controller="servo", starts={"x": 0.1}, targets={"x": 0.225}, duration_s=2.0, seed=5,
                 overrides={**HIDDEN, **DETERMINISTIC})
    rms = {}
    for label, params in (("fitted", dict(zip(fitted.paths, fitted.value, strict=True))), ("default", {})):
        r = run(SCENE, controller="servo", starts={"x": 0.1}, targets={"x": 0.225}, duration_s=2.0, seed=0,
                overrides={**params, **DETERMINISTIC})
        rms[label] = float(np.sqrt(np.mean((r.position[:, 0, 0] - hidden.position[:, 0, 0]) ** 2)))
    assert rms["fitted"] < 0.5e-3, rms
    assert rms["default"] > 0.5e-3 and rms["default"] > 20 * rms["fitted"], rms


@pytest.mark.slow
def test_a_fit_from_position_alone_recovers_what_position_tells_and_names_the_rest(excitation_data):
    tmp, path = excitation_data
    fit = identify(SCENE, read_data(path, SCENE, "x"), use_pressures=False)
    truth = _truth(fit)
    named = set(fit.undetermined) | {p for pair in fit.unidentifiable for p in pair}
    for p, v, s in zip(fit.paths, fit.value, fit.std, strict=True):
        ok = abs(v - truth[p]) <= max(0.05 * abs(truth[p]), 2 * s)
        assert ok or p in named, f"{p}: fitted {v:g} +- {s:g}, truth {truth[p]:g}, and not named"
    assert fit.rms_position_m < 20e-6  # the position is reproduced to the encoder's quantisation


def test_identify_writes_parameters_that_run_takes(tmp_path, capsys):
    """A one-parameter fit (the moved mass) from a short record; its file feeds --params."""
    cmd = tmp_path / "c.csv"
    v = SCENE.tree()["drives"]["x"].valve
    cmd.write_text(f"t_s,x\n0,{int(v.code(200.0))}\n0.15,{int(v.code(v.null_ma))}\n")
    path = record(tmp_path, "short", hidden={"payload_kg": 52.0}, controller="replay", starts={"x": 0.5},
                  duration_s=0.8, overrides={"replay.commands": str(cmd)})
    out = tmp_path / "fit.json"
    assert main(["identify", "gantry", "--data", path, "--fit", "payload_kg", "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert set(rep) >= {"scene", "axis", "n_samples", "params", "rms", "unidentifiable", "wall_s"}
    assert rep["params"]["payload_kg"]["value"] == pytest.approx(52.0, rel=0.02)
    assert rep["params"]["payload_kg"]["initial"] == 46.0
    assert main(["run", "gantry", "--params", str(out), "--duration", "0.1", "--json"]) == 0
    capsys.readouterr()


def test_a_coarse_log_fits_as_a_fine_one_given_the_commands_the_rig_was_sent(tmp_path, capsys):
    """The hidden mass from a log at 50 Hz: with the commands file the replay switches the valve when the rig
    did; without it, at the sample instants only, which the command line warns of."""
    cmd = tmp_path / "c.csv"
    v = SCENE.tree()["drives"]["x"].valve
    cmd.write_text(f"t_s,x\n0,{int(v.code(200.0))}\n0.1512,{int(v.code(v.null_ma))}\n")
    path = record(tmp_path, "fine", hidden={"payload_kg": 50.0}, controller="replay", starts={"x": 0.5},
                  duration_s=0.8, overrides={"replay.commands": str(cmd)})
    lines = open(path).read().splitlines()
    coarse = tmp_path / "coarse.csv"
    coarse.write_text("\n".join([lines[0], *lines[1::20]]) + "\n")  # every 20th sample: 50 Hz
    got = {}
    for label, extra in (("commands", ["--commands", str(cmd)]), ("sampled", [])):
        assert main(["identify", "gantry", "--data", str(coarse), "--fit", "payload_kg", "--json", *extra]) == 0
        out = capsys.readouterr()
        got[label] = json.loads(out.out)["params"]["payload_kg"]["value"]
        assert ("coarser than the 1 ms control period" in out.err) == (label == "sampled"), out.err
    assert got["commands"] == pytest.approx(50.0, rel=0.01), got


def test_a_record_whose_clock_starts_late_is_fitted_from_its_first_sample(tmp_path, capsys):
    """A rig's log whose clock reads 3000 s at its first sample fits as the same log from 0, and as quickly."""
    cmd = tmp_path / "c.csv"
    v = SCENE.tree()["drives"]["x"].valve
    cmd.write_text(f"t_s,x\n0,{int(v.code(200.0))}\n0.15,{int(v.code(v.null_ma))}\n")
    path = record(tmp_path, "log", hidden={"payload_kg": 50.0}, controller="replay", starts={"x": 0.5},
                  duration_s=0.4, overrides={"replay.commands": str(cmd)})
    lines = open(path).read().splitlines()
    late = tmp_path / "late.csv"
    late.write_text("\n".join([lines[0]] + [",".join([repr(float(r.split(",")[0]) + 3000.0), *r.split(",")[1:]])
                                             for r in lines[1:]]) + "\n")
    got = []
    for f in (path, late):
        assert main(["identify", "gantry", "--data", str(f), "--fit", "payload_kg", "--json"]) == 0
        got.append(json.loads(capsys.readouterr().out))
    # each search stops within SETTLED of the standard error of the optimum; the clock's rounding moves its path
    fitted = [g["params"]["payload_kg"] for g in got]
    assert abs(fitted[1]["value"] - fitted[0]["value"]) < 2 * SETTLED * fitted[0]["std"], fitted
    assert got[1]["params"]["payload_kg"]["value"] == pytest.approx(50.0, rel=0.01)
    assert got[1]["wall_s"] < 5 * got[0]["wall_s"] + 5


def test_a_record_of_the_axis_at_rest_determines_no_friction_and_says_so(tmp_path, capsys):
    """Held closed at rest for 50 ms, the record cannot tell the seals' friction or the moved mass: the
    Jacobian is blind to them (a stuck carriage moves for no friction), so their error is no number and
    the fit file leaves them to the scene."""
    cmd = tmp_path / "c.csv"
    v = SCENE.tree()["drives"]["x"].valve
    cmd.write_text(f"t_s,x\n0,{int(v.code(v.null_ma))}\n")
    path = record(tmp_path, "rest", hidden={}, controller="replay", starts={"x": 0.5}, duration_s=0.05,
                  overrides={"replay.commands": str(cmd)})
    out = tmp_path / "fit.json"
    fit = ["--fit", "drives.x.friction.static_n", "--fit", "drives.x.friction.coulomb_n", "--fit", "payload_kg"]
    assert main(["identify", "gantry", "--data", path, *fit, "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    for p in ("drives.x.friction.static_n", "drives.x.friction.coulomb_n", "payload_kg"):
        assert p in rep["undetermined"], (p, rep["params"][p])
        std = rep["params"][p]["std"]
        assert std is None or std > 0.1 * abs(rep["params"][p]["value"]), (p, rep["params"][p])
    assert json.load(open(out))["parameters"] == {}


def test_an_output_naming_the_record_is_refused_and_the_record_kept(tmp_path, capsys):
    path = _bad(tmp_path, "t_s,x,x_cmd\n0,0.1,2048\n0.001,0.1,2048\n")
    before = open(path).read()
    assert main(["identify", "gantry", "--data", path, "--fit", "payload_kg", "--out", path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--data" in err[0] and "--out" in err[0] and "name one file" in err[0], err
    assert open(path).read() == before


def _bad(tmp_path, text):
    p = tmp_path / "d.csv"
    p.write_text(text)
    return str(p)


BAD = [
    ("t_s,x,x_cmd\n0,0.1,2048\n0.001,0.1\n", r"data row 2 has 2 values; the header names 3"),
    ("t_s,x,x_cmd,x_p_a_pa,x_p_b_pa\n0,0.1,2048,2e5,-3\n0.001,0.1,2048,2e5,2e5\n",
     r"data row 1, column 'x_p_b_pa' is -3 Pa: pressures are absolute, in Pa"),
    ("t_s,x,x_cmd\n", r"no samples"),
    ("t_s,y,y_cmd\n0,0.1,0\n0.001,0.1,0\n", r"no column 'x' for axis 'x' \(the file has axes: y\)"),
    ("t_s,x\n0,0.1\n0.001,0.1\n", r"no column 'x_cmd' for axis 'x'"),
    ("t_s,x,x_cmd\n0,0.1,2048\n0,0.1,2048\n", r"time must increase; line 3 has t_s = 0 after 0"),
    ("t_s,x,x_cmd\n0,nan,2048\n0.001,0.1,2048\n", r"line 2, column 'x' is not finite"),
    ("t_s,x,x_cmd\n0,0.1,2048\n0.001,0.1,9999\n", r"command 9999 .* is not one of DAC codes 0..4095"),
    ("t_s,x,x_cmd\n0,0.1,2048\n", r"1 samples cannot fit 9 parameters"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_data_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    import re

    assert main(["identify", "gantry", "--data", _bad(tmp_path, text)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err


@pytest.mark.slow
def test_a_throttle_is_fitted_back_from_position_and_flow_alone(tmp_path, capsys):
    """The DSNU stand's extend stroke made with a hidden meter-in setting of 3 on A (35 l/min) and its flow sensor's
    lag 30 ms, recorded as a trace (position, flows, supply; no chamber pressure): fitted from 2 and 20 ms, both
    come back within 2 %."""
    from pathlib import Path

    stand = Path(__file__).parents[2] / "examples" / "dsnu-stand"
    common = ["--set", "drives.x.flow_control_a.direction=meter-in", "--set", "drives.x.flow_control_b.direction=meter-in"]
    trace = tmp_path / "made.csv"
    assert main(["run", str(stand / "stand.toml"), "--controller", "replay", "--commands", str(stand / "commands.csv"),
                 "--duration", "2", "--trace", str(trace), "--no-progress", *common,
                 "--set", "drives.x.flow_control_a.setting=3", "--set", "drives.x.flow_sensor_a.time_constant_s=0.03"]) == 0
    capsys.readouterr()
    assert main(["identify", str(stand / "stand.toml"), "--data", str(trace), "--commands", str(stand / "commands.csv"),
                 *common, "--set", "drives.x.flow_sensor_a.time_constant_s=0.02", "--fit",
                 "drives.x.flow_control_a.setting", "--fit", "drives.x.flow_sensor_a.time_constant_s", "--json",
                 "--no-progress"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["params"]["drives.x.flow_control_a.setting"]["value"] == pytest.approx(3.0, rel=0.02)
    assert rep["params"]["drives.x.flow_sensor_a.time_constant_s"]["value"] == pytest.approx(0.03, rel=0.02)
    assert rep["rms"]["flow_lpm"] is not None and rep["rms"]["supply_pa"] is not None


def _late_by_one_row(path, out, columns):
    """``path`` with ``columns`` one row late: each row holds the previous row's value."""
    rows = [r for r in csv.reader(open(path)) if not r[0].startswith("#")]
    head, body = rows[0], rows[1:]
    ks = [head.index(c) for c in columns]
    late = [[*r] for r in body]
    for n in range(1, len(body)):
        for k in ks:
            late[n][k] = body[n - 1][k]
    with open(out, "w") as f:
        f.write("\n".join(",".join(r) for r in [head, *late]) + "\n")


def test_the_pressures_are_fitted_at_their_rows_time(tmp_path, capsys):
    """A trace of ``run --trace`` (every column at its row's time) on a hidden valve capacity and mass, fitted with
    both pressure channels: the hidden values come back within 1e-4 and the pressures within 50 Pa. The same
    record with its pressures one 1 ms row late comes back 0.2 % off the valve's capacity with 780 Pa RMS: a pairing
    one step out fails these tolerances."""
    cmd = tmp_path / "c.csv"
    v = SCENE.tree()["drives"]["x"].valve
    cmd.write_text(f"t_s,x\n0,{int(v.code(200.0))}\n0.15,{int(v.code(v.null_ma))}\n")
    hidden = {"drives.x.valve.nominal_flow_lpm": 280.0, "payload_kg": 52.0}
    trace = tmp_path / "made.csv"
    sets = [a for p, val in {**hidden, **DETERMINISTIC}.items() for a in ("--set", f"{p}={val}")]
    assert main(["run", "gantry", "--controller", "replay", "--commands", str(cmd), "--start", "x=0.5",
                 "--duration", "0.8", "--trace", str(trace), "--no-progress", *sets]) == 0
    capsys.readouterr()
    late = tmp_path / "late.csv"
    _late_by_one_row(trace, late, ["x_p_a_pa", "x_p_b_pa"])
    got = {}
    for name, path in (("trace", trace), ("late", late)):
        fit = identify(SCENE, read_data(str(path), SCENE, "x"), list(hidden), commands=str(cmd))
        got[name] = dict(zip(fit.paths, fit.value, strict=True)), fit.rms_pressure_pa
    values, rms_p = got["trace"]
    for p, truth in hidden.items():
        assert values[p] == pytest.approx(truth, rel=1e-4), (p, values[p])
    assert rms_p < 50.0
    values, rms_p = got["late"]
    assert abs(values["drives.x.valve.nominal_flow_lpm"] / 280.0 - 1.0) > 1e-3 and rms_p > 500.0, got["late"]


@pytest.mark.parametrize("preload", ["0", "15"], ids=["rate-only springs", "preloaded springs"])
def test_a_switching_delay_between_steps_is_fitted_back(tmp_path, capsys, preload):
    """The DSNU stand's extend stroke made with a hidden 23.4 ms switching delay (not a whole number of its 1 ms
    steps), recorded as a trace (position, flows, supply): fitted from the valve's 10 ms, it comes back within
    0.1 ms, the delay's error bar is finite and the position is reproduced to 10 um. The dampers' return springs
    at the stand's 640 N/m, their preload at 0 or the stand's 15 N."""
    from pathlib import Path

    stand = Path(__file__).parents[2] / "examples" / "dsnu-stand"
    common = ["--set", "drives.x.flow_control_a.direction=meter-in", "--set", "drives.x.flow_control_b.direction=meter-in",
              "--set", f"drives.x.damper_lower.return_force_n={preload}",
              "--set", f"drives.x.damper_upper.return_force_n={preload}"]
    trace = tmp_path / "made.csv"
    assert main(["run", str(stand / "stand.toml"), "--controller", "replay", "--commands", str(stand / "commands.csv"),
                 "--duration", "1.6", "--trace", str(trace), "--no-progress", *common,
                 "--set", "drives.x.valve.switching_delay_s=0.0234"]) == 0
    capsys.readouterr()
    assert main(["identify", str(stand / "stand.toml"), "--data", str(trace), "--commands", str(stand / "commands.csv"),
                 *common, "--fit", "drives.x.valve.switching_delay_s", "--json", "--no-progress"]) == 0
    rep = json.loads(capsys.readouterr().out)
    delay = rep["params"]["drives.x.valve.switching_delay_s"]
    assert delay["initial"] == 0.01
    assert delay["value"] == pytest.approx(0.0234, abs=1e-4) and delay["std"] is not None
    assert rep["rms"]["position_m"] < 10e-6


def test_a_warm_start_reaches_the_same_optimum_in_fewer_simulations(tmp_path):
    """Two records of one hidden plant (valve capacity, mass), their sensors' noise drawn apart. Started from its own
    fit (values and Jacobian), the fit of the second stops at once, on one simulation, with the values and errors of
    the search from the defaults (20 simulations). Started from the fit of the other record (its values, its Jacobian
    for the first step), it reaches that optimum too, within twice the settling fraction of the standard errors (each
    search stops within it of the optimum); near the optimum it takes as many steps as from the defaults (21
    simulations against 20), so no saving is claimed there."""
    cmd = tmp_path / "c.csv"
    v = SCENE.tree()["drives"]["x"].valve
    cmd.write_text(f"t_s,x\n0,{int(v.code(200.0))}\n0.15,{int(v.code(v.null_ma))}\n")
    hidden = {"drives.x.valve.nominal_flow_lpm": 280.0, "payload_kg": 52.0}
    fits = {}
    for seed in (5, 6):
        path = record(tmp_path, f"r{seed}", hidden=hidden, seed=seed, controller="replay", starts={"x": 0.5},
                      duration_s=0.8, overrides={"replay.commands": str(cmd)})
        fits[seed] = identify(SCENE, read_data(path, SCENE, "x"), list(hidden))
    data, cold = read_data(path, SCENE, "x"), fits[6]
    warm = identify(SCENE, data, list(hidden), start=fits[5])
    assert np.all(np.abs(warm.value - cold.value) < 2 * SETTLED * cold.std), (warm.value, cold.value, cold.std)
    assert warm.value == pytest.approx(list(hidden.values()), rel=0.01)
    again = identify(SCENE, data, list(hidden), start=cold)
    assert again.evaluations == 1 < cold.evaluations
    assert np.array_equal(again.value, cold.value) and np.allclose(again.std, cold.std, rtol=1e-9), (again.std, cold.std)


def test_a_warm_start_from_a_fit_of_other_parameters_is_refused(tmp_path):
    cmd = tmp_path / "c.csv"
    v = SCENE.tree()["drives"]["x"].valve
    cmd.write_text(f"t_s,x\n0,{int(v.code(200.0))}\n0.15,{int(v.code(v.null_ma))}\n")
    path = record(tmp_path, "short", hidden={"payload_kg": 52.0}, controller="replay", starts={"x": 0.5},
                  duration_s=0.3, overrides={"replay.commands": str(cmd)})
    data = read_data(path, SCENE, "x")
    fit = identify(SCENE, data, ["payload_kg"])
    with pytest.raises(ConfigError, match=r"start: a fit of \['payload_kg'\]; this fit is of "
                                          r"\['drives.x.valve.nominal_flow_lpm'\] \(allowed: a fit of the same"):
        identify(SCENE, data, ["drives.x.valve.nominal_flow_lpm"], start=fit)


def test_balanced_names_the_allowed_values():
    with pytest.raises(ConfigError, match=r"balanced: 'sometimes' \(allowed: auto, always, off\)"):
        identify(SCENE, None, ["payload_kg"], balanced="sometimes")


@pytest.mark.slow
def test_a_fit_at_the_sensors_noise_is_one_search(fitted):
    """The record's noise is the sensors' (the encoder's counts, 500 Pa and the pressure sensors' steps): a fit that
    ends there is at the global minimum, and no second search follows."""
    assert fitted.rms_sigmas < 1.5  # the residuals' RMS in the sensors' standard deviations: about 1
    assert fitted.searches == 1 and not fitted.balanced


@pytest.mark.slow
def test_at_the_sensors_weights_alone_the_search_ends_in_a_neighbouring_minimum(tmp_path):
    """A 25 mm rodless axis moving 8 kg whose friction is 1.6 times its file's (viscous 2 times), valve capacity 0.75
    times and leakage 1.5 times: the first 1.66 s of its excitation, recorded. Oracle: the hidden values. At the
    sensors' weights alone the search ends in a neighbouring minimum (Coulomb 12.6 N for 16.5, viscous 69 for 40 N s/m,
    0.32 mm off), the case the balanced search is for: from the same record it comes back to the hidden values
    within 5 % (tests/controllers/test_commissioning.py, the default fit)."""
    from oracles.generated_plants import Plant, write

    plant = Plant(bore_m=0.025, rod_m=0.0, stroke_m=0.3, supply_gauge_pa=6e5, mass_kg=8.0, vertical=False,
                  start_m=0.06, target_m=0.22)
    scene_file = str(write(plant, tmp_path))
    scene = get_scene(scene_file)
    d = scene.tree()["drives"]["axis"]
    hidden = {"drives.axis.friction.static_n": 1.6 * d.friction.static_n,
              "drives.axis.friction.coulomb_n": 1.6 * d.friction.coulomb_n,
              "drives.axis.friction.viscous_n_s_m": 2.0 * d.friction.viscous_n_s_m,
              "drives.axis.valve.nominal_flow_lpm": 0.75 * d.valve.nominal_flow_lpm,
              "drives.axis.valve.leakage_lpm": 1.5 * d.valve.leakage_lpm}
    still = {"drives.axis.friction.run_scale_sigma": 0.0, "drives.axis.friction.map_amplitude": 0.0}
    cmd, rig = tmp_path / "commands.csv", tmp_path / "rig.csv"
    assert main(["excite", scene_file, "--out", str(cmd)]) == 0
    argv = [a for p, v in {**hidden, **still}.items() for a in ("--set", f"{p}={v!r}")]
    assert main(["run", scene_file, "--commands", str(cmd), "--start", f"axis={plant.start_m!r}", "--duration", "1.66",
                 "--trace", str(rig), "--no-progress", *argv]) == 0
    data = read_data(str(rig), scene, "axis")
    one = identify(scene, data, overrides=still, commands=str(cmd), balanced="off")
    assert one.searches == 1 and one.rms_position_m > 0.1e-3, one.as_dict()  # a neighbouring minimum
    assert abs(one.value[one.paths.index("drives.axis.friction.coulomb_n")] / hidden["drives.axis.friction.coulomb_n"]
               - 1) > 0.1
    assert one.rms_sigmas > 3.0  # above the noise: where the default fit searches again, balanced
