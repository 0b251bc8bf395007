"""A results file carries its provenance; --resume refuses any other experiment, naming the difference.

Also: the results file is locked while a sweep writes it, the summary comes from the runs in
memory (the path may be deleted or replaced meanwhile), and a refused command leaves no file.
"""

import json
import os
import re
import subprocess
import time

import pytest
from conftest import cli, one_line, pneumanip_command

from pneumanip import __version__
from pneumanip.cli import main
from pneumanip.params.config import get_path
from pneumanip.scenes import get_scene
from pneumanip.sweep import runner as sw

BASE = ["sweep", "gantry", "--n", "2", "--duration", "0.05", "--seed", "3", "--chunk", "1",
        "--vary", "friction_scale=uniform:0.5:1.5", "--no-progress"]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A finished two-run results file (``--set payload_kg=40kg``) and its bytes."""
    out = tmp_path_factory.mktemp("made") / "runs.jsonl"
    assert main([*BASE, "--set", "payload_kg=40kg", "--out", str(out)]) == 0
    return out, out.read_bytes()


def test_the_header_holds_everything_that_decides_the_numbers(made):
    import mujoco

    out, _ = made
    header, records = sw.read_results(str(out))
    assert header["pneumanip_results"] == 1
    assert (header["scene"], header["controller"], header["duration_s"]) == ("gantry", "trajectory", 0.05)
    assert header["overrides"] == {"payload_kg": 40.0} and header["set"] == ["payload_kg=40kg"]
    assert (header["seed"], header["n"]) == (3, 2)
    assert header["variations"] == {"friction_scale": ["uniform", 0.5, 1.5]}
    assert header["versions"]["pneumanip"] == __version__ and header["versions"]["mujoco"] == mujoco.__version__
    assert header["command"].startswith("pneumanip sweep gantry --n 2")
    assert header["plan"].startswith("sha256:") and sorted(r["index"] for r in records) == [0, 1]


def test_the_plan_identity_does_not_depend_on_the_chunks(tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    args = ["sweep", "gantry", "--n", "3", "--duration", "0.02", "--no-progress"]
    assert main([*args, "--chunk", "1", "--out", str(a)]) == 0
    assert main([*args, "--chunk", "3", "--out", str(b)]) == 0
    assert sw.read_results(str(a))[0]["plan"] == sw.read_results(str(b))[0]["plan"]


def _params(tmp_path, content):
    f = tmp_path / "p.json"
    f.write_text(json.dumps(content))
    return str(f)


# what a resume changes -> the message naming it
REFUSED = [
    (["--controller", "servo"], r"--controller trajectory in the file, servo now"),
    (["--duration", "60ms"], r"--duration 0.05 in the file, 0.06 now"),
    (["--set", "payload_kg=41kg"], r"payload_kg=40 in the file, 41 now \(--set/--params\)"),
    (["--params", {"payload_kg": 40, "drives.x.friction.static_n": 30}], r"drives.x.friction.static_n=\S+ in the file, 30 now"),
    (["--seed", "4"], r"--seed 3 in the file, 4 now"),
    (["--n", "3"], r"--n 2 in the file, 3 now"),
    (["--vary", "friction_scale=uniform:0.5:1.4"], r"--vary friction_scale uniform:0.5:1.5 in the file, uniform:0.5:1.4 now"),
    (["--vary", "drives.x.supply_gauge_pa=uniform:5bar:6bar"], r"--vary drives.x.supply_gauge_pa not varied in the file, uniform:500000:600000 now"),
    (["scene", "tsiclon"], r"scene gantry in the file, tsiclon now"),
]


@pytest.mark.parametrize("change, message", REFUSED, ids=[" ".join(map(str, c)) for c, _ in REFUSED])
def test_resume_refuses_another_experiment_naming_it(made, change, message, tmp_path, capsys):
    out, before = made
    argv = [*BASE, "--set", "payload_kg=40kg", "--out", str(out), "--resume"]
    if change[0] == "scene":
        argv[1] = change[1]
        argv.remove("--set"), argv.remove("payload_kg=40kg")
    elif change[0] == "--params":
        argv = [a for a in argv if a not in ("--set", "payload_kg=40kg")] + ["--params", _params(tmp_path, change[1])]
    elif change[0] in ("--set", "--vary"):
        if change[0] == "--set":
            argv = [a for a in argv if a not in ("--set", "payload_kg=40kg")]
        else:
            argv = [a for a in argv if a not in ("--vary", "friction_scale=uniform:0.5:1.5")]
            if "supply" in change[1]:
                argv += ["--vary", "friction_scale=uniform:0.5:1.5"]
        argv += change
    else:
        i = argv.index(change[0]) if change[0] in argv else None
        if i is None:
            argv += change
        else:
            argv[i + 1] = change[1]
    assert main(argv) == 2
    line = one_line(capsys.readouterr().err)
    assert re.search(rf"--resume {re.escape(str(out))}: the file was made by another sweep: .*{message}", line), line
    assert out.read_bytes() == before  # nothing appended


def test_another_mujoco_or_pneumanip_is_refused(made, monkeypatch, capsys):
    out, before = made
    import pneumanip.sweep.results as results

    real = results._versions
    monkeypatch.setattr(results, "_versions", lambda: {**real(), "mujoco": "0.0.1"})
    assert main([*BASE, "--set", "payload_kg=40kg", "--out", str(out), "--resume"]) == 2
    line = one_line(capsys.readouterr().err)
    assert re.search(r"mujoco \S+ made the file, 0.0.1 is installed", line), line
    assert out.read_bytes() == before


def test_the_same_experiment_written_otherwise_resumes(made, tmp_path, capsys):
    """46000 g is 46 kg, --chunk may change, a default set explicitly is the default."""
    out, before = made
    copy = tmp_path / "copy.jsonl"
    copy.write_bytes(before)
    static = get_path(get_scene("gantry").tree(), "drives.x.friction.static_n")
    argv = [a for a in BASE if a not in ("--chunk", "1")] + [
        "--chunk", "2", "--set", "payload_kg=40000g", "--set", f"drives.x.friction.static_n={static!r}",
        "--out", str(copy), "--resume", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs"] == 2 and copy.read_bytes() == before  # nothing to run, nothing appended


def test_a_file_without_header_is_readable_but_not_resumed(made, tmp_path, capsys):
    out, before = made
    legacy = tmp_path / "old.jsonl"
    legacy.write_bytes(b"".join(before.splitlines(keepends=True)[1:]))  # as pneumanip wrote them before headers
    header, records = sw.read_results(str(legacy))
    assert header is None and sorted(r["index"] for r in records) == [0, 1]
    assert sw.done_indices(str(legacy)) == {0, 1}
    assert main([*BASE, "--set", "payload_kg=40kg", "--out", str(legacy), "--resume"]) == 2
    assert "the file has no pneumanip header" in one_line(capsys.readouterr().err)


def test_bad_input_leaves_no_file_behind_and_the_corrected_command_runs(tmp_path):
    out = tmp_path / "runs.jsonl"
    p = cli("sweep", "gantry", "--n", "2", "--duration", "0.1ms", "--out", str(out), "--no-progress")
    assert p.returncode == 2
    assert "duration must be at least one control period" in one_line(p.stderr)
    assert not out.exists()
    p = cli("sweep", "gantry", "--n", "2", "--duration", "20ms", "--out", str(out), "--no-progress")
    assert p.returncode == 0, p.stderr


def test_dev_null_is_not_a_results_file(capsys):
    assert main(["sweep", "gantry", "--n", "2", "--out", "/dev/null", "--resume"]) == 2
    assert "--out /dev/null: not a regular file" in one_line(capsys.readouterr().err)


def _start_sweep(out, duration="10"):
    """A sweep of three runs in a subprocess, returned once its results file holds its header."""
    proc = subprocess.Popen(pneumanip_command("sweep", "gantry", "--n", "3", "--chunk", "1", "--duration", duration,
                                              "--out", str(out), "--no-progress", "--json"),
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out.exists() and out.read_bytes().endswith(b"\n")):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the sweep did not start: {proc.communicate()[1]}")
        time.sleep(0.01)
    return proc


def test_a_second_sweep_on_a_locked_file_is_refused(tmp_path):
    out = tmp_path / "runs.jsonl"
    first = _start_sweep(out, duration="600")  # minutes: it is killed when the second has been refused
    try:
        p = cli("sweep", "gantry", "--n", "3", "--chunk", "1", "--duration", "600", "--out", str(out), "--resume",
                "--no-progress")
        assert first.poll() is None, "the first sweep ended before the second was tried"
        assert p.returncode == 2
        assert one_line(p.stderr) == (f"pneumanip: error: --out {out} is in use by another pneumanip sweep (locked); "
                                      "wait for it to finish, or choose another file")
    finally:
        first.kill()
        first.wait()


@pytest.mark.parametrize("how", ["deleted", "replaced"])
def test_the_summary_comes_from_memory_when_the_file_goes_away(tmp_path, how):
    out = tmp_path / "runs.jsonl"
    proc = _start_sweep(out)
    if how == "deleted":
        out.unlink()
    else:
        other = tmp_path / "other.jsonl"
        other.write_text('{"index": 0}\n')
        os.replace(other, out)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 1
    assert one_line(stderr, warnings=True) == (f"pneumanip: --out {out} was deleted or replaced during the sweep: the runs written to "
                                "it are not at that path any more (the summary above is from memory)")
    summary = json.loads(stdout)
    assert summary["runs"] == 3 and summary["axes"]["x"]["overshoot"]["p50"] is not None
