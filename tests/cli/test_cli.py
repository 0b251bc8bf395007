"""The command line: the JSON contract, exit codes, and one clear line for every bad input."""

import json
import os
import subprocess
import sys

import pytest

from pneumanip.cli import main
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene
from pneumanip.sweep.runner import read_results


def test_json_equals_the_python_api(capsys):
    assert main(["run", "gantry", "--duration", "300ms", "--controller", "servo", "--target", "x=150mm",
                 "--set", "payload_kg=40kg", "--json", "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    api = run(get_scene("gantry"), duration_s=0.3, controller="servo", targets={"x": 0.15},
              overrides={"payload_kg": 40.0}).summary()
    for key in ("scene", "seed", "duration_s", "steps", "air_consumption_nl"):
        assert out[key] == api[key]
    assert out["axes"] == api["axes"]
    assert set(out) >= {"scene", "seed", "duration_s", "steps", "wall_s", "realtime_factor",
                        "air_consumption_nl", "axes"}
    assert set(out["axes"]["x"]) == {"unit", "target", "final", "steady_state_error", "settling_time_s",
                                     "settling_band", "overshoot"}


def test_smoke_scenes_lists_axes_and_controllers(capsys):
    assert main(["scenes"]) == 0
    text = capsys.readouterr().out
    assert "gantry" in text and "two-phase" in text and "x [m]" in text


BAD = [
    (["run", "gantri"], r"unknown scene 'gantri' .*did you mean 'gantry'"),
    (["run", "gantry", "--controller", "pid"], r"unknown controller 'pid' for scene 'gantry' \(controllers: "),
    (["run", "gantry", "--controller", "servoo"], r"did you mean 'servo'"),
    (["run", "gantry", "--target", "q=1"], r"unknown axis 'q' for scene 'gantry' \(axes: x, y, z, rot, grip\)"),
    (["run", "gantry", "--target", "xx=1"], r"did you mean 'x'"),
    (["run", "gantry", "--target", "x=2000mm"], r"target x=2 m is outside the axis range \[0, 1.2\] m"),
    (["run", "gantry", "--start", "x=-5mm"], r"start x=-0.005 m is outside the axis range"),
    (["run", "gantry", "--target", "x=125furlongs"], r"unknown unit 'furlongs'"),
    (["run", "gantry", "--target", "x=abc"], r"cannot read 'abc' as a number with a unit"),
    (["run", "gantry", "--target", "x"], r"--target must look like NAME=VALUE"),
    (["run", "gantry", "--target", "x=nan"], r"is not a finite number"),
    (["run", "gantry", "--duration", "0"], r"--duration must be positive"),
    (["run", "gantry", "--duration", "-2"], r"--duration must be positive"),
    (["run", "gantry", "--duration", "inf"], r"is not a finite number"),
    (["run", "gantry", "--duration", "5h"], r"unknown unit 'h'"),
    (["run", "gantry", "--set", "drives.x.friction.statc_n=3"], r"unknown parameter .*closest: drives.x.friction.static_n"),
    (["run", "gantry", "--set", "drives.x.cylinder.bore_m=-25mm"], r"Cylinder.bore_m must be in \(0, 1\], got -0.025"),
    (["run", "gantry", "--set", "drives.x.supply_gauge_pa=nan"], r"is not a finite number"),
    (["run", "gantry", "--set", "drives.x.supply_gauge_pa=inf"], r"is not a finite number"),
    (["run", "gantry", "--set", "drives.x.valve.critical_ratio=1.5"], r"critical_ratio must be in \(0, 1\), got 1.5"),
    (["run", "gantry", "--set", "drives.x=3"], r"drives.x is a group, not a value"),
    (["run", "gantry", "--set", "payload_kg=5kg"], r"payload_kg must be in \("),
    (["run", "gantry", "--set", "payload_kg"], r"--set must look like NAME=VALUE"),
    (["run", "gantry", "--set", "two-phase.deadband_compensation=maybe"], r"must be true or false"),
    (["run", "gantry", "--set", "drives.x.valve.dac_bits=12.5"], r"must be an integer"),
    (["run", "gantry", "--rrd", "/nonexistent-dir/run.rrd"], r"--rrd /nonexistent-dir/run.rrd: directory /nonexistent-dir"),
    (["run", "gantry", "--params", "/nonexistent.json"], r"--params /nonexistent.json: cannot read a JSON object"),
    (["run", "gantry", "--seed", "abc"], r"argument --seed: invalid int value"),
    (["run"], r"the following arguments are required: scene"),
    (["fly"], r"invalid choice: 'fly'"),
    (["sweep", "gantry"], r"the following arguments are required: --n"),
    (["sweep", "gantry", "--n", "0"], r"--n must be at least 1, got 0"),
    (["sweep", "gantry", "--n", "4", "--vary", "payload_kg=uniform:60:23"], r"uniform low 60 is above high 23"),
    (["sweep", "gantry", "--n", "4", "--vary", "payload_kg=gauss:1:2"], r"unknown distribution 'gauss'"),
    (["sweep", "gantry", "--n", "4", "--vary", "drives.x.friction.statik_n=uniform:1:2"], r"unknown parameter"),
    (["sweep", "gantry", "--n", "4", "--resume"], r"--resume needs --out"),
    (["sweep", "gantry", "--n", "4", "--vary", "drives.x.friction.static_n=normal:0:100"], r"Friction\.(static_n|coulomb_n) must be in"),
    (["sweep", "gantry", "--n", "4", "--vary", "drives.x.valve.nominal_flow_lpm=uniform:-10:0"], r"ProportionalValve.nominal_flow_lpm must be in \(0, 100000\]"),
    (["sweep", "gantry", "--n", "4", "--vary", "friction_scale=uniform:-2:-1"], r"friction_scale must be >= 0, got -1.9"),
    (["sweep", "gantry", "--n", "4", "--vary", "payload_kg=uniform:1:2"], r"payload_kg must be in \(7.2, 200\] kg"),
    (["sweep", "gantry", "--n", "4", "--vary", "encoder.resolution_m=uniform:1um:20um", "--out", "o.jsonl"], r"'encoder.resolution_m' cannot vary per simulation in scene 'gantry' \(controllers and sensors are built once per batch; use --set\); vary one of: drives.<drive>.<field>, friction_scale, payload_kg"),
    (["sweep", "gantry", "--n", "4", "--vary", "drives.x.tube_a.length_m=uniform:1:8", "--out", "o.jsonl"], r"drive 'x': line_a_delay_steps differs between simulations; it shapes the layer"),
    (["sweep", "gantry", "--n", "4", "--controller", "servo", "--vary", "drives.x.cylinder.bore_m=uniform:20mm:32mm", "--out", "o.jsonl"], r"drive 'x': cylinder differs between simulations; the controller is designed for one value"),
    (["sweep", "gantry", "--n", "3000000"], r"--n must be at most 2,000,000 per sweep"),
    (["sweep", "gantry", "--n", "20", "--vary", "drives.x.friction.coulomb_n=uniform:10:34", "--vary", "drives.x.friction.static_n=uniform:25:40", "--out", "o.jsonl"], r"drive 'x': the varied friction gives coulomb_n above static_n in \d+ of 20 runs"),
    (["sweep", "tsiclon", "--n", "2", "--vary", "payload_kg=uniform:1:2"], r"payload_kg cannot vary per simulation in scene 'tsiclon'"),
    (["run", "gantry", "--seed", "-1"], r"argument --seed: must be an integer in \[0, 2\^63\), got -1"),
    (["sweep", "gantry", "--n", "2", "--seed", "-3"], r"argument --seed: must be an integer in \[0, 2\^63\)"),
    (["run", "gantry", "--set", "friction_scale=-1"], r"friction_scale must be >= 0, got -1"),
    (["sweep", "gantry", "--n", "4", "--out", "/nonexistent-dir/x.jsonl"], r"directory /nonexistent-dir does not exist"),
    (["sweep", "gantry", "--n", "4", "--chunk", "0"], r"--chunk must be at least 1"),
    (["tune", "gantry", "--controller", "two-phase", "--budget", "3"], r"--budget must be at least 10"),
    (["tune", "gantry", "--controller", "magic"], r"unknown controller 'magic' for scene 'gantry' \(controllers: trajectory, servo, two-phase, replay\)"),
    (["tune", "tsiclon", "--controller", "lqr-observer"], r"no search space for controller 'lqr-observer' on scene 'tsiclon'; tunable here: lqr"),
    (["tune", "gantry"], r"the following arguments are required: --controller"),
    (["tune", "gantry", "--controller", "servo", "--robust", "0"], r"--robust must be at least 1"),
    (["scenes", "extra"], r"unrecognized arguments: extra"),
]


@pytest.mark.parametrize("argv, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_gives_one_line_and_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    import re

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert re.search(message, lines[0]), lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert os.listdir(tmp_path) == []  # nothing written


def test_sweep_refuses_to_overwrite_results(tmp_path, capsys):
    out = tmp_path / "runs.jsonl"
    out.write_text("")
    assert main(["sweep", "gantry", "--n", "2", "--out", str(out)]) == 2
    assert "exists; pass --resume" in capsys.readouterr().err


def test_the_installed_command_exits_2_without_a_traceback():
    exe = os.path.join(os.path.dirname(sys.executable), "pneumanip")
    p = subprocess.run([exe, "run", "gantry", "--target", "x=5m"], stdin=subprocess.DEVNULL,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "outside the axis range" in p.stderr
    assert "Traceback" not in p.stderr


def test_sweep_json_and_resume_through_the_cli(tmp_path, capsys):
    out = tmp_path / "runs.jsonl"
    args = ["sweep", "gantry", "--n", "4", "--duration", "0.2", "--chunk", "2", "--seed", "5", "--out", str(out),
            "--json", "--no-progress"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["n"] == 4 and set(first["axes"]["x"]) == {"steady_state_error", "settling_time_s", "overshoot"}
    assert set(first["axes"]["x"]["overshoot"]) == {"p50", "p95", "p99", "max"}
    lines = out.read_text().splitlines()
    out.write_text("\n".join(lines[:2]) + "\n" + lines[2][: len(lines[2]) // 2])  # killed mid-write
    assert main(args + ["--resume"]) == 0
    again = json.loads(capsys.readouterr().out)
    header, records = read_results(str(out))
    assert header["n"] == 4 and sorted(r["index"] for r in records) == [0, 1, 2, 3]
    assert again["axes"] == first["axes"]  # same seed, same results


def test_smoke_tune_writes_parameters_that_run_accepts(tmp_path, capsys):
    best = tmp_path / "best.json"
    assert main(["tune", "gantry", "--controller", "servo", "--budget", "10", "--robust", "1", "--duration", "0.2",
                 "--out", str(best), "--no-progress"]) == 0
    assert "--set servo.kp_ma_per_m=" in capsys.readouterr().out
    saved = json.loads(best.read_text())
    assert saved["evaluations"] == 10  # within the budget
    assert set(saved["best"]["steady_state_error"]) == {"p50", "p95", "p99", "max"} and "defaults" in saved
    params = saved["parameters"]
    assert set(params) == {"servo.kp_ma_per_m", "servo.kv_ma_s_per_m", "servo.kf_ma_per_n", "servo.ki_ma_per_m_s",
                           "servo.integral_window_m"}
    assert main(["run", "gantry", "--controller", "servo", "--params", str(best), "--duration", "0.1", "--json"]) == 0


@pytest.mark.parametrize("content, message", [
    ('{"drives.x.friction.static_n": "abc"}', r"drives.x.friction.static_n: cannot read 'abc' as a number"),
    ('{"drives.x.friction.static_n": null}', r"drives.x.friction.static_n must be a number, got None"),
    ('{"drives.x.valve.dac_bits": 1e400}', r"drives.x.valve.dac_bits must be finite"),
    ('{"parameters": [1]}', r"expected a JSON object of PATH: VALUE, got a list"),
    ('[1, 2]', r"expected a JSON object of PATH: VALUE, got a list"),
    ('{"payload_kg": "heavy"}', r"payload_kg: cannot read 'heavy'"),
    ('{"drives.x.frictio.static_n": 3}', r"unknown parameter 'drives.x.frictio.static_n'"),
    ('{"drives.z.initial_gauge_pa": [0, 1e5, 2e5]}', r"drives.z.initial_gauge_pa takes 2 values, got 3"),
    ("{not json", r"cannot read a JSON object"),
])
def test_bad_parameter_files_give_one_line_and_exit_2(content, message, tmp_path, capsys):
    import re

    f = tmp_path / "p.json"
    f.write_text(content)
    assert main(["run", "gantry", "--params", str(f), "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err


def test_coupled_parameters_can_change_together(capsys):
    """Coulomb must not exceed breakaway: lowering both at once is accepted, in either order."""
    assert main(["run", "gantry", "--duration", "0.05", "--json", "--set", "drives.x.friction.static_n=10",
                 "--set", "drives.x.friction.coulomb_n=8"]) == 0


def test_resume_refuses_a_file_planned_otherwise(tmp_path, capsys):
    out = tmp_path / "runs.jsonl"
    assert main(["sweep", "gantry", "--n", "2", "--seed", "1", "--duration", "0.05", "--out", str(out),
                 "--no-progress"]) == 0
    assert main(["sweep", "gantry", "--n", "3", "--seed", "2", "--duration", "0.05", "--out", str(out), "--resume",
                 "--no-progress"]) == 2
    assert ("the file was made by another sweep: --seed 1 in the file, 2 now; --n 2 in the file, 3 now"
            in capsys.readouterr().err)


def test_resume_reruns_a_last_run_whose_line_lost_only_its_newline(tmp_path, capsys):
    out = tmp_path / "runs.jsonl"
    args = ["sweep", "gantry", "--n", "3", "--duration", "0.05", "--out", str(out), "--no-progress", "--json"]
    assert main(args) == 0
    capsys.readouterr()
    out.write_text(out.read_text().rstrip("\n"))
    assert main(args + ["--resume"]) == 0
    assert sorted(r["index"] for r in read_results(str(out))[1]) == [0, 1, 2]


def test_a_closed_stdout_is_one_line_and_exit_1():
    """``pneumanip scenes >&-``: the process starts without a stdout; it says so, no traceback."""
    import subprocess
    import sys

    out = subprocess.run(f"{sys.executable} -m pneumanip scenes >&-", shell=True, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 1 and out.stderr.strip() == "pneumanip: cannot write to stdout (it is closed)", out.stderr
