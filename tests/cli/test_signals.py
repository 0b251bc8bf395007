"""SIGTERM and SIGHUP stop a command as Ctrl-C does, in a real process: the recording finished and
valid, finished runs kept, a one-line message, exit 128 + the signal; with Ray no worker left.

Oracles: ``rerun rrd verify`` for the recording, the results file read back, ``/proc`` for
processes still carrying the test's environment marker.
"""

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from conftest import cli, one_line, pneumanip_command

from pneumanip.sweep import runner as sw

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def _wait_for(predicate, proc, what, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"{what} did not happen: {proc.communicate()[1]}")
        time.sleep(0.01)


def _start(*args, env=None):
    return subprocess.Popen(pneumanip_command(*args), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _rerun_verify(path: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("rerun")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rerun"]
    return subprocess.run([*cmd, "rrd", "verify", str(path)], stdin=subprocess.DEVNULL, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_a_signal_finishes_the_recording_and_the_trace(tmp_path, sig):
    rrd, trace = tmp_path / "run.rrd", tmp_path / "run.csv"
    proc = _start("run", "gantry", "--duration", "600", "--rrd", str(rrd), "--trace", str(trace), "--no-progress")
    _wait_for(lambda: trace.exists() and trace.stat().st_size > 70_000, proc, "the run writing its trace")
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig
    assert one_line(err) == f"pneumanip: stopped by {sig.name}; kept {rrd}, {trace}"
    verify = _rerun_verify(rrd)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    rows = [r for r in trace.read_text().splitlines() if not r.startswith("#")]  # provenance, then the columns
    width = len(rows[0].split(","))
    assert len(rows) > 100 and all(len(r.split(",")) == width for r in rows)  # every row whole, the last too
    assert out == ""


def test_a_signal_keeps_the_finished_runs_of_a_sweep_and_resume_completes_it(tmp_path):
    out = tmp_path / "runs.jsonl"
    args = ["sweep", "gantry", "--n", "4", "--chunk", "1", "--duration", "10", "--out", str(out), "--no-progress"]
    proc = _start(*args)
    _wait_for(lambda: out.exists() and out.read_bytes().count(b"\n") >= 2, proc, "a first finished run")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    kept = sw.done_indices(str(out))
    assert proc.returncode == 143
    assert one_line(err) == (f"pneumanip: stopped by SIGTERM after {len(kept)} runs; finished runs kept in {out} "
                             "(--resume continues)")
    assert 1 <= len(kept) < 4
    p = cli(*args, "--resume")
    assert p.returncode == 0, p.stderr
    assert sorted(r["index"] for r in sw.read_results(str(out))[1]) == [0, 1, 2, 3]  # each run once


def _marked(marker: str) -> list[str]:
    """Command lines of the processes whose environment holds ``marker``."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/environ", "rb") as f:
                if marker.encode() not in f.read():
                    continue
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                found.append(f"{pid}: " + f.read().replace(b"\0", b" ").decode(errors="replace")[:120])
        except OSError:
            continue
    return found


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc to find the worker processes")
def test_a_signal_stops_a_ray_sweep_and_leaves_no_worker(tmp_path):
    pytest.importorskip("ray", reason="--executor ray needs the cluster extra")
    marker = f"PNEUMANIP_SIGNAL_TEST={uuid.uuid4().hex}"
    env = {**os.environ, marker.split("=")[0]: marker.split("=")[1]}
    out = tmp_path / "runs.jsonl"
    proc = _start("sweep", "gantry", "--n", "4", "--chunk", "1", "--duration", "600", "--executor", "ray",
                  "--out", str(out), "--no-progress", env=env)
    # a worker names itself after the task it runs: the driver has submitted the chunks
    _wait_for(lambda: any("ray::_run_chunk_task" in c for c in _marked(marker)), proc, "Ray tasks running",
              timeout=300)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("pneumanip: stopped by SIGTERM after 0 runs; finished runs kept")
    deadline = time.monotonic() + 60
    while _marked(marker) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert _marked(marker) == []
