"""Bad input a fault pass found: each is refused with one line naming the field, the value and what is allowed."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from bad_input import ROOT, cli, scene_file

from pneumanip.cli import main


@pytest.mark.parametrize("command", [["scenes", "--describe"], ["run"]])
def test_without_the_world_body_is_refused_before_mujoco_is_touched(tmp_path, command):
    path = scene_file(tmp_path, 'without = ["world"]')
    r = cli(*command, path)
    assert r.returncode == 2, r.stderr
    assert "without cannot leave out the world body 'world'" in r.stderr
    assert "MuJoCo" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_without_a_name_twice_is_refused(tmp_path, capsys):
    path = scene_file(tmp_path, 'without = ["column", "column"]')
    assert main(["scenes", "--describe", str(path)]) == 2
    assert "without names 'column' more than once" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "message"), [
    (["--set", "drives.x.cylinder.stroke_m=1mm"], r"start x=0.1 m puts drive 'x''s piston at 0.1 m, outside "
                                                  r"drives.x.cylinder.stroke_m = 0.001 m"),
    (["--set", "drives.x.cylinder.stroke_m=0.5", "--target", "x=1000mm"],
     r"target x=1 m puts drive 'x''s piston at 1 m, outside drives.x.cylinder.stroke_m = 0.5 m"),
])
def test_a_stroke_set_shorter_than_the_travel_is_refused(capsys, args, message):
    assert main(["run", "gantry", "--no-progress", "--duration", "0.01", *args]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and len(err.strip().splitlines()) == 1, err


def test_a_stroke_set_that_holds_the_move_runs(capsys):
    assert main(["run", "gantry", "--no-progress", "--duration", "0.01", "--set", "drives.x.cylinder.stroke_m=0.5",
                 "--target", "x=400mm"]) == 0


@pytest.mark.parametrize(("old", "new", "message"), [
    ('band = "0.3mm"', "band = nan", r"axes.slide.band must be a finite number \(a length: .*\), got nan"),
    ('band = "0.3mm"', "band = inf", r"axes.slide.band must be a finite number \(a length: .*\), got inf"),
    ('band = "0.3mm"', "band = true", r"axes.slide.band must be a number \(a length: .*\), got true"),
    ('band = "0.3mm"', 'band = "0.1deg"', r"axes.slide.band is a length, but 'deg' measures an angle; give it in m, "
                                          r"mm, .*got '0.1deg'"),
    ('duration_s = "2s"', 'duration_s = "2mm"', r"task.duration_s is a time, but 'mm' measures a length; give it in "
                                                r"s, ms .*got '2mm'"),
    ('range = ["10mm", "290mm"]', 'range = ["10mm", nan]', r"axes.slide.range must be a finite number"),
    ('range = ["10mm", "290mm"]', 'range = "10mm"', r"range must be \[low, high\], got '10mm'"),
    ('target = { slide = "200mm" }', 'target = { slide = "20deg" }', r"task.target.slide is a length, but 'deg'"),
    ('target = { slide = "200mm" }', "target = { slide = false }", r"task.target.slide must be a number .*got false"),
    ('stroke_m = "300mm"', 'stroke_m = "300ms"', r"drives.slide.cylinder.stroke_m is a length, but 'ms' measures"),
    ('resolution_m = "20um"', "resolution_m = inf", r"axes.slide.encoder.resolution_m must be a finite number"),
    ('supply_gauge_pa = "6bar"', "supply_gauge_pa = nan", r"drives.slide.supply_gauge_pa must be finite"),
])
def test_every_number_of_a_scene_file_is_checked_as_set_checks_it(tmp_path, capsys, old, new, message):
    path = scene_file(tmp_path, replace=(old, new))
    assert main(["run", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and len(err.strip().splitlines()) == 1, err


def _with_model_timestep(folder, timestep: str, text: str = "") -> Path:
    """:func:`_scene` in ``folder``, its MJCF stepping at ``timestep`` (s)."""
    folder.mkdir(exist_ok=True)
    path = scene_file(folder, text)
    xml = path.parent / "transfer.xml"
    assert '<option timestep="0.001"/>' in xml.read_text()
    xml.write_text(xml.read_text().replace('<option timestep="0.001"/>', f'<option timestep="{timestep}"/>'))
    return path


def test_a_model_stepping_at_10_ms_is_warned_and_stepped_at_the_control_period(tmp_path):
    """A published model's 10 ms step: one warning, and the run the same, bit for bit, as the file setting
    timestep_s = "1ms" on it."""
    import json

    coarse = _with_model_timestep(tmp_path / "a", "0.01")
    stated = _with_model_timestep(tmp_path / "b", "0.01", 'timestep_s = "1ms"')
    r = cli("run", coarse, "--duration", "0.2", "--no-progress", "--json")
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if "steps MuJoCo" in line]
    assert warnings == ["pneumanip: warning: transfer.xml steps MuJoCo at 10 ms, too coarse for chamber dynamics and "
                        "the 1 ms control period: stepped at 1 ms (timestep_s in scene.toml sets another)"], r.stderr
    s = cli("run", stated, "--duration", "0.2", "--no-progress", "--json")
    assert s.returncode == 0 and "steps MuJoCo" not in s.stderr, s.stderr
    assert json.loads(r.stdout)["axes"] == json.loads(s.stdout)["axes"]


@pytest.mark.parametrize(("timestep", "text", "message"), [
    ("0.001", 'timestep_s = "10ms"', r"scene.toml: timestep_s must divide the control period \(0.001 s\) into whole "
                                     r"steps, .* got 0.01$"),
    ("0.0003", "", r"scene.toml: the model's timestep \(MJCF <option timestep>; timestep_s replaces it\) must "
                   r"divide the control period \(0.001 s\) into whole steps, .* got 0.0003$"),
])
def test_a_timestep_that_cannot_run_is_one_line_naming_where_it_was_set(tmp_path, capsys, timestep, text, message):
    path = _with_model_timestep(tmp_path, timestep, text)
    assert main(["run", str(path), "--no-progress"]) == 2
    lines = [line for line in capsys.readouterr().err.strip().splitlines() if "note: actuator" not in line]
    assert len(lines) == 1 and re.search(message, lines[0]), lines


def test_a_set_path_the_scene_does_not_have_names_the_files_set_table(tmp_path, capsys):
    """The transfer file's servo gains under ``[set]``, its valve made on/off: the servo does not fit, so none takes them."""
    path = scene_file(tmp_path, replace=('valve = { kind = "proportional" }', 'valve = { kind = "on-off" }'))
    assert main(["run", str(path), "--controller", "replay", "--commands", "c.csv", "--no-progress"]) == 2
    lines = [line for line in capsys.readouterr().err.strip().splitlines() if "note: actuator" not in line]
    assert lines == [f"pneumanip: error: {path} [set]: unknown parameter 'servo.kp_ma_per_m'; closest: "
                     "on-off-servo.rest_speed_m_s, on-off-servo.braking_margin"], lines


@pytest.mark.parametrize("name", ["a,b", "a=b", "a.b", "a\\tb", ""])
def test_an_axis_name_a_trace_or_a_path_cannot_carry_is_refused_at_load(tmp_path, capsys, name):
    path = scene_file(tmp_path, replace=("[axes.slide]\njoint", f'[axes."{name}"]\njoint'))
    assert main(["run", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "axis name" in err and "is not allowed (allowed: a non-empty name without ',', '=', '.' or control" in err


def test_a_drive_name_with_a_dot_gets_the_name_check_not_an_unknown_parameter(tmp_path, capsys):
    path = scene_file(tmp_path, replace=("[drives.slide]", '[drives."d.x"]'))
    assert main(["scenes", "--describe", str(path)]) == 2
    err = capsys.readouterr().err
    assert "[drives.d.x]: drive name 'd.x' is not allowed" in err and "unknown parameter" not in err, err


def test_plot_refuses_a_trace_whose_header_and_rows_differ_in_width(tmp_path, capsys):
    trace = tmp_path / "trace.csv"
    trace.write_text("t_s,a,b,a,b_cmd\n0,0.1,0.2,1\n0.001,0.1,0.2,1\n")
    assert main(["plot", str(trace), "-o", str(tmp_path / "t.png")]) == 2
    assert "its header names 5 columns but data row 1 has 4" in capsys.readouterr().err
    assert not (tmp_path / "t.png").exists()


@pytest.mark.parametrize(("trace", "rrd"), [("X", "X"), ("./X", "X"), ("X", "sub/../X")])
def test_two_outputs_naming_one_file_are_refused_before_the_run(tmp_path, trace, rrd):
    (tmp_path / "sub").mkdir()
    r = cli("run", "gantry", "--duration", "0.01", "--no-progress", "--trace", trace, "--rrd", rrd, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert f"--rrd {rrd} and --trace {trace} name one file" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "X").exists()


@pytest.mark.parametrize("trace", ["/dev/stdout", "out.txt"])
@pytest.mark.parametrize("flag", ["--json", "--no-progress"])
def test_an_output_onto_the_standard_output_is_refused_before_the_run(tmp_path, trace, flag):
    """``--trace /dev/stdout --json > out.txt``: the trace and the results would mix in one file."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with open(tmp_path / "out.txt", "w") as out:
        r = subprocess.run([sys.executable, "-m", "pneumanip", "run", "gantry", "--duration", "0.01", flag,
                            "--trace", trace], stdout=out, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
                           timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr == (f"pneumanip: error: --trace {trace} is the standard output, where the command prints its "
                        "results: the two would mix (allowed: a file of its own)\n")
    assert (tmp_path / "out.txt").read_text() == ""


@pytest.mark.parametrize("argv", [["run", "gantry", "--rrd", "a.rrd", "--rrd", "b.rrd"],
                                  ["run", "gantry", "--trace", "a.csv", "--trace", "b.csv"],
                                  ["plot", "t.csv", "-o", "a.png", "--out", "b.png"]])
def test_an_output_option_given_twice_is_refused(capsys, argv):
    assert main(argv) == 2
    flag = argv[-2]
    first, second = argv[-3], argv[-1]
    assert f"{flag} is given twice ({first}, {second}); give one file" in capsys.readouterr().err
