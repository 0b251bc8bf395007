"""Outputs that cannot be written, inputs that cannot be read: one line, never a traceback, nothing lost.

Tune's file is written atomically and holds the best so far while the search runs. A full disk
is simulated with a file size limit (``RLIMIT_FSIZE``: writes fail with EFBIG as they would with
ENOSPC) or ``/dev/full``.
"""

import json
import resource
import signal
import subprocess
import sys
import time

import pytest
from conftest import cli, one_line, pneumanip_command

from pneumanip.analysis.tuning import tune
from pneumanip.scenes import get_scene

TUNE = ["tune", "gantry", "--controller", "servo", "--robust", "1", "--duration", "0.05", "--no-progress"]


def _file_size_limit(nbytes: int):
    """A preexec_fn: files may not grow past ``nbytes`` (writes fail with EFBIG instead of SIGXFSZ)."""

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return limit


def test_tune_reports_every_new_best_as_it_finds_it():
    calls = []
    res = tune(get_scene("gantry"), "servo", budget=10, robust=1, duration_s=0.05,
               on_best=lambda p, c, n: calls.append((dict(p), c, n)))
    assert calls and calls[0][2] == 1
    costs = [c for _, c, _ in calls]
    assert costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)  # each strictly better
    assert costs[-1] == min(c for _, c in res.history)
    assert [n for *_, n in calls] == sorted(n for *_, n in calls)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_tune_keeps_its_best_on_disk_while_it_runs_and_a_signal_keeps_it(tmp_path):
    best = tmp_path / "best.json"
    proc = subprocess.Popen(pneumanip_command(*TUNE, "--budget", "2000", "--out", str(best)),
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not best.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no best so far was written: {proc.communicate()[1]}")
        time.sleep(0.01)
    early = json.loads(best.read_text())  # complete JSON at any moment: written by rename
    assert early["complete"] is False and early["evaluations"] >= 1 and "servo.kp_ma_per_m" in early["parameters"]
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143
    saved = json.loads(best.read_text())
    line = one_line(err)
    assert line.startswith(f"pneumanip: tune stopped by SIGTERM after {saved['evaluations']} evaluations; best so far "
                           f"(cost {saved['cost']:.4f}); written to {best}: --set servo.kp_ma_per_m=")
    assert saved["interrupted"] is True and saved["evaluations"] >= early["evaluations"]
    assert saved["cost"] <= early["cost"] and saved["default_cost"] is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.json"]  # no temporary file left
    p = cli("run", "gantry", "--controller", "servo", "--params", str(best), "--duration", "0.05", "--json")
    assert p.returncode == 0, p.stderr


def test_a_tune_that_cannot_write_keeps_the_older_file_and_prints_its_result(tmp_path):
    best = tmp_path / "best.json"
    old = '{"parameters": {"servo.kp_ma_per_m": 1000}}\n'
    best.write_text(old)
    p = cli(*TUNE, "--budget", "10", "--out", str(best), preexec_fn=_file_size_limit(len(old) + 10))
    assert p.returncode == 1
    warning, error = p.stderr.strip().splitlines()
    assert warning == (f"pneumanip: warning: cannot write --out {best} (File too large); the search goes on and its "
                       "result will be printed")
    assert error == f"pneumanip: cannot write --out {best} (File too large); the result is printed above"
    assert "--set servo.kp_ma_per_m=" in p.stdout  # the search is not lost
    assert best.read_text() == old  # the older file is not truncated
    assert sorted(f.name for f in tmp_path.iterdir()) == ["best.json"]


# --- outputs that cannot be written -------------------------------------------------------------------------

def test_a_recording_to_a_full_disk_is_one_line_and_exit_1():
    p = cli("run", "gantry", "--duration", "0.1", "--rrd", "/dev/full", "--no-progress")
    assert p.returncode == 1 and p.stdout == ""
    assert one_line(p.stderr) == "pneumanip: cannot write --rrd /dev/full (No space left on device)"


def test_a_trace_to_a_full_disk_keeps_the_runs_metrics():
    p = cli("run", "gantry", "--duration", "1", "--trace", "/dev/full", "--no-progress", "--json")
    assert p.returncode == 1
    assert one_line(p.stderr, warnings=True) == ("pneumanip: cannot write --trace /dev/full (No space left on device); the run went "
                                  "on without it, its metrics are above")
    assert json.loads(p.stdout)["axes"]["x"]["final"] > 0


def test_a_recording_that_fills_the_disk_midway_keeps_the_runs_metrics(tmp_path):
    rrd = tmp_path / "run.rrd"
    p = cli("run", "gantry", "--duration", "2", "--rrd", str(rrd), "--no-progress", "--json",
            preexec_fn=_file_size_limit(200_000))  # a 2 s recording takes about 1.1 MB
    assert p.returncode == 1
    assert one_line(p.stderr, warnings=True) == (f"pneumanip: cannot write --rrd {rrd} (File too large); the run went on without it, "
                                  "its metrics are above")
    assert json.loads(p.stdout)["duration_s"] == pytest.approx(2.0)


def test_a_sweep_that_fills_the_disk_keeps_its_finished_runs_and_resumes(tmp_path):
    from pneumanip.sweep import runner as sw

    out = tmp_path / "runs.jsonl"
    args = ["sweep", "gantry", "--n", "5", "--chunk", "1", "--duration", "0.05", "--out", str(out), "--no-progress"]
    p = cli(*args, preexec_fn=_file_size_limit(3000))  # the header and about two runs
    assert p.returncode == 1
    assert one_line(p.stderr, warnings=True) == (f"pneumanip: cannot write --out {out} (File too large); the runs written before it "
                                  "are kept (--resume continues once there is room)")
    kept = sw.done_indices(str(out))  # a torn last line is not a run
    assert 1 <= len(kept) < 5
    p = cli(*args, "--resume")
    assert p.returncode == 0, p.stderr
    assert sorted(r["index"] for r in sw.read_results(str(out))[1]) == [0, 1, 2, 3, 4]


UNWRITABLE = [
    (["run", "gantry", "--rrd", "{fifo}"], r"--rrd {fifo}: is a FIFO or socket; give a regular file"),
    (["run", "gantry", "--trace", "{fifo}"], r"--trace {fifo}: is a FIFO or socket"),
    (["sweep", "gantry", "--n", "2", "--out", "{fifo}"], r"--out {fifo}: is a FIFO or socket"),
    (["tune", "gantry", "--controller", "servo", "--out", "{fifo}"], r"--out {fifo}: is a FIFO or socket"),
    (["sweep", "gantry", "--n", "2", "--out", "/dev/full"], r"--out /dev/full: not a regular file"),
    (["tune", "gantry", "--controller", "servo", "--out", "/dev/full"], r"--out /dev/full: not a regular file"),
    (["run", "gantry", "--trace", "/proc/version"], r"--trace /proc/version: cannot write to it \((Permission denied|Invalid argument)\)"),
    (["run", "gantry", "--rrd", "/proc/version"], r"--rrd /proc/version: cannot write to it \((Permission denied|Invalid argument)\)"),
    (["sweep", "gantry", "--n", "2", "--out", "/proc/version", "--resume"], r"--out /proc/version: cannot write to it"),
    (["tune", "gantry", "--controller", "servo", "--out", "/proc/version"], r"--out /proc/version: cannot write to it"),
]


@pytest.mark.parametrize("argv, message", UNWRITABLE, ids=[" ".join(a) for a, _ in UNWRITABLE])
def test_an_output_that_cannot_be_written_is_refused_before_anything_runs(argv, message, tmp_path, capsys):
    import os
    import re

    from pneumanip.cli import main

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    argv = [a.replace("{fifo}", str(fifo)) for a in argv]
    assert main(argv) == 2
    line = one_line(capsys.readouterr().err)
    assert re.search(message.replace("{fifo}", re.escape(str(fifo))), line), line


@pytest.mark.skipif(sys.platform == "win32" or __import__("os").geteuid() == 0,
                    reason="root writes a read-only file (the /proc/version cases above cover root)")
def test_a_read_only_file_is_refused(tmp_path):
    f = tmp_path / "ro.csv"
    f.write_text("old\n")
    f.chmod(0o444)
    p = cli("run", "gantry", "--trace", str(f))
    assert p.returncode == 2
    assert one_line(p.stderr) == f"pneumanip: error: --trace {f}: cannot write to it (Permission denied)"


@pytest.mark.parametrize("shell, code, message", [
    ("scenes | head -0", 141, None),  # the reader went away: quiet, as `cat` is
    ("scenes > /dev/full", 1, "pneumanip: cannot write to stdout (No space left on device)"),
    ("run gantry --duration 0.05 --json > /dev/full", 1, "pneumanip: cannot write to stdout (No space left on device)"),
])
def test_a_closed_or_full_stdout(shell, code, message):
    import shlex

    cmd = " ".join(shlex.quote(a) for a in pneumanip_command())
    p = subprocess.run(["bash", "-c", f"set -o pipefail; {cmd} {shell}"], stdin=subprocess.DEVNULL,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == code
    if message is None:
        assert p.stderr == ""
    else:
        assert one_line(p.stderr) == message


# --- inputs that cannot be read -----------------------------------------------------------------------------

MALFORMED = [
    ("null", r"line 2 is a JSON null, not a run record \(null\)"),
    ("[1, 2]", r"line 2 is a JSON list, not a run record \(\[1, 2\]\)"),
    ('{"seed": 1, "params": {}}', r"line 2 is a JSON object without a run index"),
    ('{"index": true}', r"line 2 is a JSON object without a run index"),
    ('{"index": -1}', r"line 2 is a JSON object without a run index"),
    ('{"index": 7, "seed": 1, "params": {}}', r"line 2 is run 7, beyond the sweep's --n 2"),
    ("not json at all", r"line 2 is not JSON \(not json at all\)"),
    ('{"index": 0, "params": [1]}', r"line 2 is a run record whose params are not an object"),
]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    from pneumanip.cli import main

    out = tmp_path_factory.mktemp("finished") / "runs.jsonl"
    assert main(["sweep", "gantry", "--n", "2", "--duration", "0.02", "--out", str(out), "--no-progress"]) == 0
    return out.read_text().splitlines(keepends=True)


@pytest.mark.parametrize("line, message", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_a_malformed_line_in_a_results_file_is_named(line, message, finished, tmp_path, capsys):
    import re

    from pneumanip.cli import main

    out = tmp_path / "runs.jsonl"
    out.write_text(finished[0] + line + "\n" + "".join(finished[1:]))
    assert main(["sweep", "gantry", "--n", "2", "--duration", "0.02", "--out", str(out), "--resume"]) == 2
    got = one_line(capsys.readouterr().err)
    assert re.search(rf"--resume {re.escape(str(out))}: {message}.*; remove or repair that line$", got), got


def test_a_malformed_results_file_through_the_command(finished, tmp_path):
    out = tmp_path / "runs.jsonl"
    out.write_text(finished[0] + "null\n" + "".join(finished[1:]))
    p = cli("sweep", "gantry", "--n", "2", "--duration", "0.02", "--out", str(out), "--resume")
    assert p.returncode == 2
    assert one_line(p.stderr) == (f"pneumanip: error: --resume {out}: line 2 is a JSON null, not a run record (null); "
                                  "remove or repair that line")


PARAMS = [
    ("[" * 100_000 + "]" * 100_000, r"nested too deeply to be a file of PATH: VALUE"),
    ('{"payload_kg": ' + "[" * 50 + "1" + "]" * 50 + "}", r"payload_kg must be a number, got \[\[\[\[\.\.\.\]\]\]\]$"),
    ('{"payload_kg": ' + "4" * 400 + "}", r"payload_kg must be finite, got an integer of 400 digits"),
    ('{"payload_kg": ' + "4" * 5000 + "}", r"cannot read a JSON object \(Exceeds the limit \(4300 digits\)"),
    ('{"payload_kg": "' + "4" * 400 + 'kg"}', r"payload_kg: .* is not a finite number"),
    ('{"payload_kg": "1e308mg"}', None),  # 1e302 kg: finite, and refused by the field's own range
]


@pytest.mark.parametrize("content, message", PARAMS, ids=["deep", "deep value", "400 digits", "5000 digits",
                                                          "400 digits with a unit", "1e308mg"])
def test_absurd_parameter_files_give_one_line(content, message, tmp_path):
    import re

    from pneumanip.cli import main

    f = tmp_path / "p.json"
    f.write_text(content)
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["run", "gantry", "--params", str(f), "--duration", "0.02"]) == 2
    line = one_line(err.getvalue())
    assert len(line) < 300
    if message:
        assert re.search(message, line), line


def test_a_huge_parameter_file_is_refused_unread(tmp_path, capsys):
    from pneumanip.cli import main

    f = tmp_path / "p.json"
    f.write_bytes(b" " * (17 << 20))
    assert main(["run", "gantry", "--params", str(f)]) == 2
    assert "larger than 16 MiB" in one_line(capsys.readouterr().err)


def test_a_validation_error_inside_tune_is_not_wrapped_by_scipy(monkeypatch):
    import pneumanip.analysis.tuning as tuning
    from pneumanip.errors import ConfigError

    def refuse(*a, **k):
        raise ConfigError("drives.x.valve.dac_bits must be in [1, 24], got 40")

    monkeypatch.setattr(tuning, "run", refuse)
    with pytest.raises(ConfigError, match=r"^drives.x.valve.dac_bits must be in \[1, 24\], got 40$"):
        tune(get_scene("gantry"), "servo", budget=10, robust=1, duration_s=0.05)


def test_tune_refuses_a_duration_below_one_control_period(capsys):
    from pneumanip.cli import main

    assert main(["tune", "gantry", "--controller", "servo", "--duration", "0.1ms", "--budget", "10"]) == 2
    assert one_line(capsys.readouterr().err) == ("pneumanip: error: duration must be at least one control period "
                                                 "(0.001 s), got 0.0001 s")
