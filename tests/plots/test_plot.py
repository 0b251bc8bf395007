"""``pneumanip plot``: a run's step response, a sweep's histograms, and one line for every bad input.

Oracles: the PNG's own header (its size is the figure's, in pixels); the run's metrics (what the
error panel's title says); the sweep's own ``--json`` summary (the percentiles the histograms mark);
the file the run wrote (its axes, units and band).
"""

import builtins
import json
import struct

import numpy as np
import pytest

from pneumanip.cli import main
from pneumanip.plots import (
    STEP_SIZE_PX,
    SWEEP_ROW_PX,
    error_unit,
    fmt_error,
    read_step_csv,
    read_step_rrd,
    read_sweep,
    step_figure,
    sweep_figure,
    sweep_scene,
)

pytest.importorskip("matplotlib", reason="the plot command needs matplotlib (the plot extra)")


def png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def run_files(tmp_path_factory):
    """A 0.5 s servo move recorded and traced: ``(rrd, csv, json summary)``."""
    d = tmp_path_factory.mktemp("plot")
    rrd, trace = d / "run.rrd", d / "run.csv"
    args = ["run", "gantry", "--controller", "servo", "--duration", "0.5", "--no-progress", "--json"]
    assert main(args + ["--rrd", str(rrd), "--trace", str(trace)]) == 0
    return rrd, trace


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    """A six-run servo sweep: ``(runs.jsonl, the --json summary)``."""
    import contextlib
    import io

    path = tmp_path_factory.mktemp("sweep") / "runs.jsonl"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["sweep", "gantry", "--controller", "servo", "--n", "6", "--duration", "1.0", "--out", str(path),
                     "--json", "--no-progress"])
    assert code == 0
    return path, json.loads(out.getvalue())


@pytest.mark.parametrize("which", [0, 1], ids=["rrd", "csv"])
def test_a_run_plots_to_a_png_of_the_figures_size(run_files, tmp_path, capsys, which):
    src = run_files[which]
    out = tmp_path / "step.png"
    assert main(["plot", str(src), "-o", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"plot: {out}"
    assert png_size(out) == STEP_SIZE_PX


def test_the_default_output_is_the_input_with_png(run_files, tmp_path):
    src = tmp_path / "copy.rrd"
    src.write_bytes(run_files[0].read_bytes())
    assert main(["plot", str(src)]) == 0
    assert png_size(tmp_path / "copy.png") == STEP_SIZE_PX


@pytest.mark.parametrize("which", [0, 1], ids=["rrd", "csv"])
def test_the_step_response_has_its_panels_labelled_and_the_error_at_the_bands_scale(run_files, which):
    from pneumanip.episode.loop import run
    from pneumanip.scenes import get_scene

    step = (read_step_rrd, read_step_csv)[which](run_files[which])
    assert (step.axis, step.unit, step.drive, step.target, step.band) == ("x", "m", "x", 0.225, 0.3e-3)
    fig = step_figure(step)
    pos, err, pres, valve = fig.axes
    assert pos.get_ylabel() == "x position (mm)"
    assert err.get_ylabel() == "error" and err.get_yscale() == "symlog"
    assert err.yaxis.get_transform().linthresh == pytest.approx(300.0)  # linear inside the band, in um
    assert pres.get_ylabel() == "pressure (bar abs)" and valve.get_ylabel() == "current (mA)"
    assert valve.get_xlabel() == "simulated time (s)"
    assert [t.get_text() for t in pos.get_legend().get_texts()] == ["x position", "x target"]
    assert [t.get_text() for t in pres.get_legend().get_texts()] == ["x chamber A", "x chamber B"]
    # the drawn position is the file's, in mm; the pressures in bar
    np.testing.assert_allclose(pos.lines[0].get_ydata(), step.position * 1e3)
    np.testing.assert_allclose(pres.lines[0].get_ydata(), step.p_a * 1e-5)
    m = run(get_scene("gantry"), controller="servo", duration_s=0.5).metrics["x"][0]
    assert f"steady state {fmt_error(m.steady_state_error, 'm')}" in err.get_title(loc="left")


def test_the_sweep_histograms_mark_the_sweeps_own_percentiles(sweep_file, tmp_path):
    path, summary = sweep_file
    out = tmp_path / "sweep.png"
    assert main(["plot", str(path), "-o", str(out)]) == 0
    assert png_size(out) == (SWEEP_ROW_PX[0], SWEEP_ROW_PX[1] + 60)
    runs = read_sweep(path)
    scene = sweep_scene(runs)
    fig = sweep_figure(runs, scene)
    err_ax, settle_ax = fig.axes
    marked = {ln.get_gid(): ln.get_xdata()[0] for ln in err_ax.lines if ln.get_gid()}
    want = summary["axes"]["x"]["steady_state_error"]
    _, f = error_unit("m", float(np.median([r["axes"]["x"]["steady_state_error"] for r in runs])))
    assert set(marked) == {"p50", "p95", "p99"}
    for k, v in marked.items():
        assert v == pytest.approx(want[k] * f, rel=1e-12)
    marked = {ln.get_gid(): ln.get_xdata()[0] for ln in settle_ax.lines if ln.get_gid()}
    for k, v in marked.items():
        assert v == pytest.approx(summary["axes"]["x"]["settling_time_s"][k], rel=1e-12)
    assert len(marked) == 3 or summary["unsettled"] == 6
    assert err_ax.get_xlabel().startswith("steady-state error (") and settle_ax.get_xlabel() == "settling time (s)"
    assert "band 300 \u00b5m" in err_ax.get_title()


def test_a_parquet_of_the_sweep_plots_the_same(sweep_file, tmp_path):
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    path, _ = sweep_file
    runs = read_sweep(path)
    pq.write_table(pa.Table.from_pylist(runs), tmp_path / "runs.parquet")
    assert read_sweep(tmp_path / "runs.parquet") == runs
    assert main(["plot", str(tmp_path / "runs.parquet"), "-o", str(tmp_path / "p.png")]) == 0
    assert png_size(tmp_path / "p.png") == (SWEEP_ROW_PX[0], SWEEP_ROW_PX[1] + 60)


def _bad_inputs(tmp_path, run_files):
    (tmp_path / "notes.txt").write_text("hello\n")
    (tmp_path / "garbage.rrd").write_bytes(b"\x00not an rrd" * 10)
    (tmp_path / "nohead.csv").write_text("time,x\n0,1\n")
    (tmp_path / "empty.jsonl").write_text("not json\n[1, 2]\n")
    (tmp_path / "odd.jsonl").write_text(json.dumps({"index": 0, "axes": {"q": {}}}) + "\n")
    return [
        ([str(tmp_path / "missing.rrd")], r"^pneumanip: error: plot .*missing.rrd: no such file$"),
        ([str(tmp_path / "notes.txt")], r"expected a \.rrd recording, a \.csv trace, or a sweep's \.jsonl or \.parquet$"),
        ([str(tmp_path / "garbage.rrd")], r"garbage.rrd: not a pneumanip recording"),
        ([str(tmp_path / "nohead.csv")], r"nohead.csv: not a trace: the first column must be t_s$"),
        ([str(tmp_path / "empty.jsonl")], r"empty.jsonl: no sweep runs in it"),
        ([str(tmp_path / "odd.jsonl")], r"no scene has the axes q: pass --scene$"),
        ([str(run_files[0]), "--axis", "w"], r"no axis 'w' \(axes: x, y, z, rot, grip\)$"),
        ([str(run_files[0]), "-o", str(tmp_path / "x.jpg")], r"-o .*x.jpg: the file must end in \.png, \.svg, \.pdf$"),
        ([str(run_files[0]), "-o", str(tmp_path / "nodir" / "x.png")], r"-o .*: directory .*nodir does not exist$"),
    ]


def test_bad_input_is_one_line_and_exit_2_and_nothing_written(run_files, tmp_path, capsys):
    import re

    for args, pattern in _bad_inputs(tmp_path, run_files):
        before = set(tmp_path.rglob("*"))
        assert main(["plot", *args]) == 2, args
        cap = capsys.readouterr()
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1 and re.search(pattern, lines[0]), (args, cap.err)
        assert cap.out == ""
        assert set(tmp_path.rglob("*")) == before, args  # no picture, no directory


@pytest.mark.parametrize(("keep", "rc", "line"), [
    (0.02, 2, r"^pneumanip: error: plot .*cut.rrd: not a pneumanip recording \(.*\)$"),
    (0.6, 0, r"^pneumanip: warning: plot .*cut.rrd: the recording has no footer \(cut short, or still being "
             r"written\): drawn up to its last complete chunk$"),
])
def test_a_recording_cut_short_is_said_in_one_line(run_files, tmp_path, keep, rc, line):
    """The first bytes of a whole recording: too few to hold the run's properties (refused), or most of it
    (drawn); in a process of its own, where rerun's log lines would reach stderr."""
    import os
    import re
    import subprocess
    import sys
    from pathlib import Path

    data = run_files[0].read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[:int(len(data) * keep)])
    env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
    env["PYTHONPATH"] = str(Path(__file__).parents[2])
    r = subprocess.run([sys.executable, "-m", "pneumanip", "plot", str(cut), "-o", str(tmp_path / "cut.png")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == rc, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(line, lines[0]), r.stderr
    assert (tmp_path / "cut.png").exists() == (rc == 0)


def test_without_matplotlib_one_line_says_how_to_install_it(run_files, tmp_path, capsys, monkeypatch):
    real = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    assert main(["plot", str(run_files[0]), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["pneumanip: error: plot needs matplotlib, which is not installed: pip install 'pneumanip[plot]'"]
    assert not (tmp_path / "x.png").exists()


def test_a_rotary_axis_is_drawn_in_degrees(tmp_path):
    trace = tmp_path / "arm.csv"
    assert main(["run", "tsiclon", "--duration", "0.3", "--trace", str(trace), "--no-progress", "--json"]) == 0
    step = read_step_csv(trace)
    assert (step.axis, step.unit) == ("arm", "rad")
    fig = step_figure(step)
    pos, err, _, _ = fig.axes
    assert pos.get_ylabel() == "arm position (deg)"
    np.testing.assert_allclose(pos.lines[0].get_ydata(), np.degrees(step.position))
    assert err.yaxis.get_transform().linthresh == pytest.approx(np.degrees(step.band))
    assert "deg" in err.get_title(loc="left")
