"""Command replay and trajectory export: a run's trace replayed open loop is the same run.

Oracle: the closed-loop run itself. Its trace records every command as it was applied; replayed
with the same seed (dither, sensor noise and friction draws alike) the layer and MuJoCo see
the same inputs, so the trajectory must repeat bit for bit.
"""

import csv
import json

import numpy as np
import pytest

from pneumanip.cli import main
from pneumanip.scenes import get_scene


def _read(path):
    with open(path) as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    head = rows[0]
    return head, np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("scene, controller, ncol", [("gantry", "servo", 5), ("tsiclon", "lqr", 1)])
def test_a_trace_replayed_repeats_the_run_bit_for_bit(tmp_path, capsys, scene, controller, ncol):
    first, again = tmp_path / "first.csv", tmp_path / "again.csv"
    base = ["run", scene, "--duration", "0.5", "--seed", "3", "--json", "--no-progress"]
    assert main(base + ["--controller", controller, "--trace", str(first)]) == 0
    closed = json.loads(capsys.readouterr().out)
    assert main(base + ["--commands", str(first), "--trace", str(again)]) == 0
    replayed = json.loads(capsys.readouterr().out)
    h1, a = _read(first)
    h2, b = _read(again)
    assert h1 == h2 and a.shape == b.shape == (501, len(h1))
    np.testing.assert_array_equal(a, b)
    assert replayed["controller"] == "replay"
    assert replayed["axes"][get_scene(scene).main_axis]["final"] == closed["axes"][get_scene(scene).main_axis]["final"]
    assert sum(c.endswith("_cmd") for c in h1) == ncol


def test_a_trace_has_its_columns_its_units_and_says_how_it_was_made(tmp_path, capsys):
    path = tmp_path / "t.csv"
    assert main(["run", "gantry", "--duration", "0.2", "--trace", str(path), "--no-progress"]) == 0
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# made by: pneumanip run gantry") and "MuJoCo" in lines[1]
    head, a = _read(path)
    assert head[:3] == ["t_s", "x", "x_cmd"] and "x_p_a_pa" in head and "x_current_ma" in head
    assert "y_current_ma" not in head  # on/off valves have no current
    t = a[:, 0]
    np.testing.assert_allclose(np.diff(t), 1e-3, atol=1e-12)
    assert np.all(a[:, head.index("x_p_a_pa")] > 1e5)  # Pa, absolute


def test_a_commands_file_with_one_row_per_change(tmp_path, capsys):
    """Full towards A for 0.1 s, then closed: X moves, every axis not named holds its rest command."""
    v = get_scene("gantry").tree()["drives"]["x"].valve
    path = tmp_path / "cmd.csv"
    path.write_text(f"t_s,x\n0,{int(v.code(0.0))}\n0.1,{int(v.code(v.null_ma))}\n")
    trace = tmp_path / "t.csv"
    assert main(["run", "gantry", "--commands", str(path), "--duration", "0.4", "--trace", str(trace),
                 "--no-progress"]) == 0
    head, a = _read(trace)
    t, x, xc = a[:, 0], a[:, head.index("x")], a[:, head.index("x_cmd")]
    assert np.all(xc[t < 0.1 - 1e-9] == v.code(0.0)) and np.all(xc[t >= 0.1 - 1e-9] == v.code(v.null_ma))
    assert x[-1] - x[0] > 0.01  # it moved (towards A is +x)
    assert np.all(a[:, head.index("y_cmd")] == 0.0)


BAD = [
    ("t,x\n0,2048\n", r"the first column must be t_s, got 't'"),
    ("t_s,q\n0,2048\n", r"column 'q' names no axis \(axes: x, y, z, rot, grip\)"),
    ("t_s,x\n0,2048\n0,2000\n", r"t_s must start at >= 0 and increase"),
    ("t_s,x\n0,abc\n", r"line 2, column 'x': 'abc' is not a number"),
    ("t_s,x\n0,5000\n", r"axis 'x' command 5000 \(row 1\) is not one of DAC codes 0..4095"),
    ("t_s,y\n0,2\n", r"axis 'y' command 2 \(row 1\) is not one of -1, 0, 1"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_a_bad_commands_file_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, text, message):
    import re

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.csv").write_text(text)
    assert main(["run", "gantry", "--commands", "c.csv", "--trace", "t.csv"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv"]  # nothing written


def test_the_timestep_is_a_parameter_and_the_control_period_stays(capsys):
    out = {}
    for dt in ("1ms", "0.25ms"):
        assert main(["run", "gantry", "--controller", "servo", "--duration", "0.5", "--set", f"timestep_s={dt}",
                     "--json", "--no-progress"]) == 0
        out[dt] = json.loads(capsys.readouterr().out)
    assert out["0.25ms"]["steps"] == 4 * out["1ms"]["steps"] == 2000
    # the same move to within a fraction of a millimetre (a converging step, not another plant)
    assert abs(out["0.25ms"]["axes"]["x"]["final"] - out["1ms"]["axes"]["x"]["final"]) < 1e-3
    assert main(["run", "gantry", "--set", "timestep_s=0.3ms"]) == 2
    assert "timestep_s must divide the control period (0.001 s) into whole steps" in capsys.readouterr().err


@pytest.mark.slow
def test_a_traces_pressures_are_at_its_rows_time(tmp_path, capsys):
    """A reversing move (full towards A, closed, 700 mA towards B, closed) traced at the 1 ms step and at 0.1 ms
    (the oracle: the converged run, sampled at the same instants): each row's pressures agree to 0.2 kPa
    (measured 0.04 kPa), where the pressures of a step earlier beside the same positions, as a row read
    at the step's start would have them, are kPa off (measured 5.9 kPa); the currents agree to the dither's
    rounding."""
    v = get_scene("gantry").tree()["drives"]["x"].valve
    cmd = tmp_path / "cmd.csv"
    cmd.write_text(f"t_s,x\n0,{int(v.code(0.0))}\n0.3,{int(v.code(v.null_ma))}\n0.5,{int(v.code(700.0))}\n"
                   f"0.9,{int(v.code(v.null_ma))}\n")
    traces = {}
    for dt in (1e-3, 1e-4):
        path = tmp_path / f"{dt:g}.csv"
        assert main(["run", "gantry", "--commands", str(cmd), "--duration", "1.0", "--trace", str(path),
                     "--no-progress", "--set", f"timestep_s={dt}", "--start", "x=0.6"]) == 0
        traces[dt] = _read(path)
    capsys.readouterr()
    head, a = traces[1e-3]
    _, b = traces[1e-4]
    assert a.shape == b.shape and np.ptp(b[:, head.index("x")]) > 0.3  # a real move
    np.testing.assert_allclose(a[:, 0], b[:, 0], atol=1e-9)
    p = [head.index(c) for c in ("x_p_a_pa", "x_p_b_pa")]
    assert np.max(np.abs(a[:, p] - b[:, p])) < 200.0
    assert np.max(np.abs(a[:-1, p] - b[1:, p])) > 2000.0  # what a step's misalignment costs
    i = head.index("x_current_ma")
    np.testing.assert_allclose(a[:, i], b[:, i], atol=1e-6)


@pytest.mark.slow
def test_an_impact_on_the_end_stop_ends_the_same_at_any_step(tmp_path, capsys):
    """From x = 0.3 m fully open towards 0 for 0.3 s, closed, half open the other way (400 mA), closed: the
    carriage reaches the stop at about 0.9 m/s and the compressed chamber pushes it off again. Against the same
    replay at 0.02 ms (the oracle: the converged run), the 1 ms step stays within 0.05 mm after the impact
    (measured 0.033 mm; 0.003 mm at 0.5 ms; with the soft MJCF limit it was 3.9 mm), as it is before it
    (0.005 mm), and neither passes the stop."""
    v = get_scene("gantry").tree()["drives"]["x"].valve
    cmd = tmp_path / "cmd.csv"
    cmd.write_text(f"t_s,x\n0,{int(v.code(1000.0))}\n0.3,{int(v.code(v.null_ma))}\n0.5,{int(v.code(400.0))}\n"
                   f"0.9,{int(v.code(v.null_ma))}\n")
    x = {}
    for dt in (1e-3, 2e-5):
        path = tmp_path / f"{dt:g}.csv"
        assert main(["run", "gantry", "--commands", str(cmd), "--duration", "1.2", "--trace", str(path),
                     "--no-progress", "--set", f"timestep_s={dt}", "--start", "x=0.3"]) == 0
        head, a = _read(path)
        x[dt] = a[:, head.index("x")]
    capsys.readouterr()
    ref = x[2e-5]
    hit = int(np.argmax(ref < 1e-5))  # the first row within 10 um of the stop
    assert 0 < hit and (ref[hit - 11] - ref[hit - 1]) / 0.01 > 0.5  # reached fast
    assert ref.max() > 0.2  # and off it again
    assert x[1e-3].min() >= 0.0 and ref.min() >= 0.0
    err = np.abs(x[1e-3] - ref)
    assert err[:hit - 1].max() < 0.01e-3 and err[hit - 1:].max() < 0.05e-3


def test_an_excitation_file_replays_from_the_start_and_for_the_time_its_header_says(tmp_path, capsys):
    """The lift (a vertical axis whose rest command holds its load): ``run --commands FILE`` alone against the same
    replay run with the header's start, duration and chamber pressures given, bit for bit."""
    from pneumanip.controllers.replay import read_header
    from pneumanip.episode.loop import run
    from pneumanip.episode.trace import TraceWriter

    scene = str(__import__("pathlib").Path(__file__).parents[2] / "examples" / "lift" / "lift.toml")
    cmd, alone, told = tmp_path / "c.csv", tmp_path / "alone.csv", tmp_path / "told.csv"
    assert main(["excite", scene, "--out", str(cmd)]) == 0
    header = read_header(str(cmd))
    (axis, start), = header.starts.items()
    pa, pb = header.initial_gauge_pa[axis]
    capsys.readouterr()
    assert main(["run", scene, "--commands", str(cmd), "--trace", str(alone), "--json", "--no-progress"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["duration_s"] == pytest.approx(header.duration_s)
    assert f"from {axis} = {start:g} for {header.duration_s:g} s, as its header says" in out.err
    sc = get_scene(scene)
    run(sc, controller="replay", starts={axis: start}, duration_s=header.duration_s, recorder=TraceWriter(str(told)),
        overrides={"replay.commands": str(cmd), f"drives.{sc.axis(axis).drive}.initial_gauge_pa": (pa, pb)})
    (h1, a), (h2, b) = _read(alone), _read(told)
    assert h1 == h2 and a.shape == b.shape and a[-1, 0] == pytest.approx(header.duration_s, abs=1e-9)
    np.testing.assert_array_equal(a, b)
    assert a[0, h1.index(axis)] == pytest.approx(start, abs=1e-6)


def test_a_header_whose_numbers_do_not_read_is_one_line_and_exit_2(tmp_path, capsys):
    path = tmp_path / "c.csv"
    path.write_text("# start x=0.6q, duration 2 s\nt_s,x\n0,2048\n")
    assert main(["run", "gantry", "--commands", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "line 1" in err and "0.6q" in err, err


@pytest.mark.parametrize("line, says", [("# start x=5, duration 2 s", r"its header's start: start x=5 m is outside"),
                                        ("# start q=0.5, duration 2 s", r"its header's start: unknown axis 'q'")])
def test_a_header_whose_start_the_scene_refuses_names_the_file(tmp_path, capsys, line, says):
    path = tmp_path / "c.csv"
    path.write_text(f"{line}\nt_s,x\n0,2048\n")
    assert main(["run", "gantry", "--commands", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--commands {path}" in err and __import__("re").search(says, err), err
