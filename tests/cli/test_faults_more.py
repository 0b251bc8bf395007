"""Bad input a second fault pass found: each is refused before the run with one line naming the parameter,
the value and what is allowed, exit 2."""

import pytest
from bad_input import cli, one_line, scene_file

from pneumanip.cli import main

# --- 1. a commands or data file is read as a bounded stream ---------------------------------------------

@pytest.mark.parametrize("command", [["run", "gantry", "--commands", "/dev/zero"],
                                     ["identify", "gantry", "--data", "/dev/zero"]])
def test_an_endless_file_is_refused_at_the_size_limit_within_the_memory_limit(command):
    r = cli(*command, "--no-progress" if command[0] == "run" else "--json", timeout=60, memory_gib=2)
    assert r.returncode == 2, r.stderr
    one_line(r.stderr, r"/dev/zero: larger than 16 MiB")


def test_a_large_commands_file_is_refused_without_reading_it_whole(tmp_path, capsys):
    path = tmp_path / "c.csv"
    with open(path, "w") as f:
        f.write("t_s,x\n")
        f.write("".join(f"{i * 1e-6:.6f},2048\n" for i in range(1_600_000)))  # 1.6 s of rows, 24 MB
    assert main(["run", "gantry", "--commands", str(path), "--no-progress"]) == 2
    one_line(capsys.readouterr().err, r"--commands .*: larger than 16 MiB")


def test_a_run_reads_a_commands_file_no_further_than_its_duration(tmp_path, capsys):
    path = tmp_path / "c.csv"
    with open(path, "w") as f:
        f.write("t_s,x\n0,2048\n0.02,2100\n1,2048\n")
        f.write("x" * (20 << 20))  # what follows the row past the run's end is never read
    assert main(["run", "gantry", "--commands", str(path), "--duration", "0.05", "--no-progress", "--json"]) == 0
    capsys.readouterr()
    assert main(["run", "gantry", "--commands", str(path), "--duration", "2", "--no-progress"]) == 2
    one_line(capsys.readouterr().err, r"--commands .*: larger than 16 MiB")


@pytest.mark.parametrize("command", [["sweep", "gantry", "--n", "2"], ["sensitivity", "gantry"]])
def test_a_sweep_and_a_sensitivity_analysis_read_a_commands_file_no_further_than_their_runs(tmp_path, capsys,
                                                                                           command):
    path = tmp_path / "c.csv"
    path.write_text("t_s,x\n0,2048\n0.02,2100\n1,2048\n1.5,not a number\n")  # the last row is past the runs' end
    argv = [*command, "--controller", "replay", "--set", f"replay.commands={path}", "--no-progress", "--json"]
    assert main([*argv, "--duration", "0.05"]) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert main([*argv, "--duration", "2"]) == 2  # a run that long reads the row
    one_line(capsys.readouterr().err, r"line 5, column 'x': 'not a number' is not a number")


# --- 2. a message quotes at most the offending field, and a long one by its length ---------------------------

SECRET = "root:$6$abcdefghijklmnopqrstuvwxyz0123456789ABCDEFGHIJKLMNOP:19000:0:99999:7:::"


@pytest.mark.parametrize("command", [["run", "gantry", "--no-progress", "--commands"],
                                     ["run", "gantry", "--no-progress", "--controller", "replay", "--set",
                                      "replay.commands="],
                                     ["identify", "gantry", "--data"]])
def test_a_password_file_given_as_a_csv_shows_none_of_its_hash(tmp_path, capsys, command):
    path = tmp_path / "shadow"
    path.write_text(SECRET + "\ndaemon:*:19000:0:99999:7:::\n")
    argv = [*command[:-1], command[-1] + str(path)] if command[-1].endswith("=") else [*command, str(path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    one_line(err, rf"got <{len(SECRET)} characters>|no column 't_s' for axis 'x'$")
    assert "$6$" not in err and "abcdef" not in err and "daemon" not in err, err


def test_a_long_value_is_described_by_its_length(tmp_path, capsys):
    path = tmp_path / "c.csv"
    path.write_text(f"t_s,x\n0,{'9' * 30}{SECRET}\n")
    assert main(["run", "gantry", "--commands", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    one_line(err, rf"line 2, column .x.: <{30 + len(SECRET)} characters> is not a number")
    assert "abcdef" not in err


def test_a_long_key_of_a_scene_or_parameter_file_is_described_by_its_length(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(f'"{SECRET}" = 1\n')
    assert main(["scenes", "--describe", str(scene)]) == 2
    err = capsys.readouterr().err
    one_line(err, rf"s.toml: unknown key <{len(SECRET)} characters> \(allowed: name")
    params = tmp_path / "p.json"
    params.write_text(f'{{"{SECRET}": 1}}')
    assert main(["run", "gantry", "--params", str(params), "--no-progress"]) == 2
    err = capsys.readouterr().err
    one_line(err, rf"unknown parameter <{len(SECRET)} characters>$")
    assert "abcdef" not in err


# --- 4. encodings -------------------------------------------------------------------------------------

def test_a_commands_file_saved_by_excel_with_a_bom_runs(tmp_path, capsys):
    path = tmp_path / "c.csv"
    path.write_bytes(b"\xef\xbb\xbft_s,x\r\n0,2048\r\n0.01,2000\r\n")
    assert main(["run", "gantry", "--commands", str(path), "--duration", "0.02", "--no-progress", "--json"]) == 0


@pytest.mark.parametrize("flag", ["--commands", "--data"])
def test_a_file_that_is_not_utf8_is_one_line(tmp_path, capsys, flag):
    path = tmp_path / "c.csv"
    path.write_bytes(b"t_s,x,x_cmd\n0,0.1,2048\n# \xff\xfe latin-1 \xe9\n")
    command = ["run", "gantry", "--no-progress"] if flag == "--commands" else ["identify", "gantry"]
    assert main([*command, flag, str(path)]) == 2
    one_line(capsys.readouterr().err, rf"{flag} .*: not UTF-8 text \(byte 25 is 0xff\); save it as UTF-8 CSV")


# --- 6. commands files ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("text", "message"), [
    ("t_s,x\n", r"no commands, only a header"),
    ("t_s,x\n# a comment\n\n", r"no commands, only a header"),
    ("t_s,x,x\n0,2048,2000\n", r"column 'x' is given twice; give each column once"),
    ("t_s,x,x_cmd\n0,0.1,2048\n", None),
    ("t_s,x\n0,1_000\n", r"line 2, column 'x': '1_000' is not a number \(ASCII digits"),
    ("t_s,x\n0,\u0662\u0660\u0664\u0668\n", r"line 2, column 'x': '\u0662\u0660\u0664\u0668' is not a number"),
    ("t_s,x\n\u0660,2048\n", r"line 2, column 't_s': '\u0660' is not a number"),
])
def test_bad_commands_files(tmp_path, capsys, text, message):
    path = tmp_path / "c.csv"
    path.write_text(text, encoding="utf-8")
    rc = main(["run", "gantry", "--commands", str(path), "--duration", "0.01", "--no-progress", "--json"])
    err = capsys.readouterr().err
    if message is None:  # a trace's position column beside its command column is not a second column
        assert rc == 0, err
        return
    assert rc == 2
    one_line(err, message)


# --- 3. a model MuJoCo cannot read ----------------------------------------------------------------------

NESTED = ("<mujoco><worldbody>" + "".join(f'<body name="b{i}">' for i in range(20000)) + '<geom size="0.1"/>'
          + "</body>" * 20000 + "</worldbody></mujoco>")


@pytest.mark.parametrize(("xml", "message"), [
    ("hello, not MJCF\n", r"bad.xml: MuJoCo cannot read it as MJCF: XML parse error"),
    ('<mujoco><include file="bad.xml"/><worldbody/></mujoco>', r"MuJoCo cannot read it as MJCF: .*already included"),
    ('<mujoco><asset><mesh name="m" file="../../../x.stl"/></asset><worldbody/></mujoco>',
     r"MuJoCo cannot read it as MJCF: .*x\.stl"),
    (NESTED, r"MuJoCo cannot read it as MJCF: .*nesting is too deep"),
])
@pytest.mark.parametrize("command", [["scenes", "--describe"], ["run", "--duration", "0.01", "--no-progress"]])
def test_a_model_that_mujoco_cannot_read_is_one_line(tmp_path, capsys, xml, message, command):
    path = scene_file(tmp_path, replace=('model = "transfer.xml"', 'model = "bad.xml"'))
    (tmp_path / "bad.xml").write_text(xml)
    assert main([command[0], *command[1:], str(path)]) == 2
    one_line(capsys.readouterr().err, message)


# --- 4. wrong types in a scene file ---------------------------------------------------------------------

@pytest.mark.parametrize(("old", "new", "message"), [
    ('model = "transfer.xml"', "model = 5", r"model must be the path of an MJCF file .*got 5"),
    ("[drives.slide]", "[set.dummy]", r"drives must be a table \(\[drives.<name>\] .*got 5"),
    ("[axes.slide]", "[set.dummy]", r"axes must be a table .*got 5"),
    ("[task]", "[set.dummy]", r"task must be a table .*got 5"),
    ('range = ["10mm", "290mm"]', 'range = ["10mm", "200mm", "290mm"]', r"range must be \[low, high\], got"),
    ('encoder = { resolution_m = "20um" }', 'encoder = "20um"', r"encoder must be a table .*got '20um'"),
    ('start = { slide = "50mm" }', 'start = "50mm"', r"task.start must be a table .*got '50mm'"),
    ('valve = { kind = "proportional" }', 'valve = "proportional"', r"valve must be a table .*got 'proportional'"),
    ('valve = { kind = "proportional" }', "valve = { kind = 3 }", r"valve kind 3 is not one of proportional"),
    ('joint = "slide"', "joint = 7", r"joint must be the name of an MJCF joint, got 7"),
    ('actuator = "slide"', "actuator = 7", r"actuator must be the name of an MJCF actuator, got 7"),
])
def test_a_wrong_type_in_a_scene_file_is_one_line(tmp_path, capsys, old, new, message):
    """A table replaced by a number: its header moved under [set], the number given at the top."""
    top = f"{old[1:].split('.')[0].rstrip(']')} = 5" if old.startswith("[") else ""
    path = scene_file(tmp_path, top, replace=(old, new))
    assert main(["scenes", "--describe", str(path)]) == 2
    one_line(capsys.readouterr().err, message)


def test_a_scene_file_that_is_not_utf8_is_one_line_and_one_with_a_bom_reads(tmp_path, capsys):
    path = scene_file(tmp_path)
    path.write_bytes(path.read_bytes().replace(b"a horizontal", b"a horizont\xe4l"))
    assert main(["scenes", "--describe", str(path)]) == 2
    one_line(capsys.readouterr().err, r"scene.toml: not UTF-8 text \(byte \d+ is 0xe4\); save it as UTF-8")
    path.write_bytes(b"\xef\xbb\xbf" + scene_file(tmp_path).read_bytes())
    assert main(["scenes", "--describe", str(path)]) == 0


# --- 5. scene files: gear, drives, axes, ranges, controllers --------------------------------------------

@pytest.mark.parametrize(("old", "new", "message"), [
    ('actuator = "slide" ', 'actuator = "slide"\ngear = nan ', r"drives.slide.gear must be a finite number .*got nan"),
    ('actuator = "slide" ', 'actuator = "slide"\ngear = 0 ', r"drives.slide.gear must be a finite non-zero number"),
    ('range = ["10mm", "290mm"]', 'range = ["10mm", "310mm"]',
     r"\[axes.slide\]: range 0.01..0.31 m goes beyond joint 'slide''s limits in transfer.xml \(allowed: within "
     r"0..0.3 m\)"),
])
def test_scene_file_values_that_cannot_work_are_refused(tmp_path, capsys, old, new, message):
    path = scene_file(tmp_path, replace=(old, new))
    assert main(["scenes", "--describe", str(path)]) == 2
    one_line(capsys.readouterr().err, message)


def test_two_drives_on_one_actuator_and_two_axes_on_one_joint_are_refused(tmp_path, capsys):
    drive = ('\n[drives.second]\nactuator = "slide"\ncylinder = { bore_m = "25mm", stroke_m = "300mm" }\n')
    path = scene_file(tmp_path, replace=("\n[axes.slide]", drive + "\n[axes.slide]"))
    assert main(["scenes", "--describe", str(path)]) == 2
    one_line(capsys.readouterr().err, r"\[drives.second\]: actuator 'slide' is already drive 'slide''s "
                                       r"\(allowed: one drive per actuator\)")
    axis = '\n[axes.again]\njoint = "slide"\ndrive = "slide"\n'
    path = scene_file(tmp_path, replace=("\n[task]", axis + "\n[task]"))
    assert main(["scenes", "--describe", str(path)]) == 2
    one_line(capsys.readouterr().err, r"\[axes.again\]: joint 'slide' is already axis 'slide''s "
                                       r"\(allowed: one axis per joint\)")


def test_a_closed_loop_controller_on_an_on_off_main_axis_says_why(tmp_path, capsys):
    path = scene_file(tmp_path, replace=('kind = "proportional"', 'kind = "on-off"'))
    path.write_text(path.read_text().split("[set]")[0])  # the servo's gains are not parameters of this scene
    assert main(["run", str(path), "--duration", "0.01", "--no-progress"]) == 2
    one_line(capsys.readouterr().err, r"controller 'servo' does not fit scene 'transfer': the main axis 'slide' has "
                                       r"an on/off valve, and 'servo' drives a proportional one "
                                       r"\(controllers that fit: on-off-servo, replay\)$")
    assert main(["run", "gantry", "--controller", "lqr", "--duration", "0.01", "--no-progress"]) == 2
    one_line(capsys.readouterr().err, r"controller 'lqr' does not fit scene 'gantry': the main axis 'x' is a linear "
                                       r"axis \(m\), and 'lqr' drives a rotary axis \(rad\)")


# --- 7. outputs -----------------------------------------------------------------------------------------

def test_a_results_file_of_an_unknown_format_is_refused_by_plot_and_resume(tmp_path, capsys):
    out = tmp_path / "runs.jsonl"
    args = ["sweep", "gantry", "--n", "2", "--seed", "1", "--duration", "0.05", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    lines = out.read_text().splitlines(keepends=True)
    out.write_text(lines[0].replace('"pneumanip_results": 1', '"pneumanip_results": 99', 1) + "".join(lines[1:]))
    capsys.readouterr()
    assert main([*args, "--resume"]) == 2
    one_line(capsys.readouterr().err, r"--resume .*runs.jsonl: results format 99 is not one this pneumanip reads "
                                       r"\(formats: 1\)")
    pytest.importorskip("matplotlib")
    assert main(["plot", str(out), "-o", str(tmp_path / "p.png")]) == 2
    one_line(capsys.readouterr().err, r"runs.jsonl: results format 99 is not one this pneumanip reads")
    assert not (tmp_path / "p.png").exists()


def test_an_output_that_is_a_symbolic_link_is_refused(tmp_path, capsys):
    kept = tmp_path / "kept.txt"
    kept.write_text("precious\n")
    link = tmp_path / "trace.csv"
    link.symlink_to(kept)
    assert main(["run", "gantry", "--duration", "0.01", "--no-progress", "--trace", str(link)]) == 2
    one_line(capsys.readouterr().err, r"--trace .*trace.csv: is a symbolic link \(to .*kept.txt\); an output is not "
                                       r"written through a link")
    assert kept.read_text() == "precious\n"
    deep = tmp_path / ("a-long-folder-name-" * 6) / "kept.txt"  # a target over 80 characters: shown by its end
    deep.parent.mkdir()
    deep.write_text("precious\n")
    link.unlink()
    link.symlink_to(deep)
    assert main(["run", "gantry", "--duration", "0.01", "--no-progress", "--trace", str(link)]) == 2
    one_line(capsys.readouterr().err, r"is a symbolic link \(to \.\.\.[^ ]*-name-/kept.txt\); an output")
    assert deep.read_text() == "precious\n"


# --- 8. warnings and announcements ----------------------------------------------------------------------

def test_a_short_run_that_moved_is_not_told_it_did_not_move(capsys):
    import json

    assert main(["run", "gantry", "--duration", "0.05", "--no-progress", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert not any("did not move" in w for w in out["warnings"]), out["warnings"]
    assert any(w.startswith("axis x never settled") for w in out["warnings"]), out["warnings"]


def test_a_long_sensitivity_analysis_is_announced(capsys, monkeypatch):
    import pneumanip.analysis.sensitivity as sensitivity

    monkeypatch.setattr(sensitivity, "sensitivity", lambda *a, **k: {"stopped": "after the announcement"})
    assert main(["sensitivity", "gantry", "--duration", "3600", "--json"]) == 0
    err = capsys.readouterr().err
    one_line(err, r"^pneumanip: this analysis of \d+ runs of 3600 s will take about .* here \(measured on a first "
                   r"run\); Ctrl-C stops it")
