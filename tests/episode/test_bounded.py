"""Memory bounded by design, and long work announced with an estimate before it starts.

Oracles: the metrics of the whole kept trajectory (pneumanip.episode.metrics.move_metrics) for the metrics
computed block by block; tracemalloc for what a run holds; the wall clock for the estimate.
"""

import io
import signal
import subprocess
import time
import tracemalloc

import numpy as np
import pytest
from conftest import pneumanip_command

import pneumanip.episode.loop as episode
from pneumanip.cli.common import Progress
from pneumanip.episode.loop import run
from pneumanip.episode.metrics import move_metrics
from pneumanip.errors import ConfigError
from pneumanip.scenes import get_scene
from pneumanip.sweep import runner as sw


@pytest.mark.parametrize("name, controller, duration, nsim", [
    ("gantry", "two-phase", 1.5, 2), ("gantry", "servo", 1.6, 2), ("tsiclon", None, 1.0, 2), ("gantry-pick", None, 1.0, 1),
])
def test_metrics_computed_block_by_block_are_those_of_the_whole_trajectory(name, controller, duration, nsim,
                                                                            monkeypatch):
    scene = get_scene(name)
    whole = run(scene, controller=controller, duration_s=duration, nsim=nsim, trajectory=True)
    monkeypatch.setattr(episode, "BLOCK", 7)  # many blocks, and crossings at their edges
    monkeypatch.setattr(episode, "BLOCK_BYTES", 0)
    streamed = run(scene, controller=controller, duration_s=duration, nsim=nsim, trajectory=False)
    assert streamed.t is None and streamed.position is None
    for k, a in enumerate(scene.axes):
        for i in range(nsim):
            oracle = move_metrics(whole.t, whole.position[:, i, k], whole.target[i, k], a.band)
            assert whole.metrics[a.name][i] == oracle
            assert streamed.metrics[a.name][i] == oracle  # bit for bit
    assert streamed.warnings == whole.warnings and np.array_equal(streamed.air_nl, whole.air_nl)


def test_a_run_without_trajectory_holds_a_block_not_the_run():
    scene = get_scene("gantry")
    run(scene, duration_s=0.01)  # compiled and cached before measuring
    trajectory = (30_001 * 4 * len(scene.axes) + 30_001) * 8  # what keeping 30 s of 4 runs would take: 5 MB
    tracemalloc.start()
    try:
        run(scene, nsim=4, duration_s=30.0, trajectory=False, nthread=1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 0.3 * trajectory, f"{peak / 1e6:.1f} MB held"


def test_a_trajectory_too_large_to_keep_is_refused_unless_asked_for(monkeypatch):
    monkeypatch.setattr(episode, "MAX_TRAJECTORY_BYTES", 1 << 19)
    with pytest.raises(ConfigError, match=r"run\(\): keeping the trajectory \(3,001 samples x 8 simulations x 5 axes\) "
                                          r"would take 0.0 GiB; pass trajectory=False"):
        run(get_scene("gantry"), nsim=8, duration_s=3.0)
    assert run(get_scene("gantry"), nsim=8, duration_s=0.02, trajectory=True).position.shape == (21, 8, 5)


def test_a_plan_of_two_million_runs_is_compact_and_quick():
    scene = get_scene("gantry")
    vary = {p: sw.Distribution.parse(d) for p, d in scene.variations.items()}
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        planned = sw.plan(scene, 2_000_000, vary, 0)
        took = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert took < 20 and peak < 250e6, (took, peak)  # was 300 s and 1.45 GB as dicts
    assert len(planned) == 2_000_000 and planned[:3] == [planned[0], planned[1], planned[2]]
    assert planned[7] == {"index": 7, "seed": int(planned.seeds[7]),
                          "params": {p: float(v[7]) for p, v in planned.samples.items()}}
    done = np.ones(2_000_000, bool)
    done[[5, 1_999_999]] = False
    assert [r["index"] for r in planned.without(done)] == [5, 1_999_999]


def test_the_progress_bar_moves_and_estimates_from_the_first_runs(monkeypatch):
    partial, whole = [], []
    scene = get_scene("gantry")
    sw.sweep(scene, sw.plan(scene, 2, {}, 0), duration_s=0.5, chunk=2, on_partial=partial.append,
             on_result=whole.append)
    assert whole == [2] and partial and 0 < partial[0] < 2  # within the first (and only) chunk

    class Tty(io.StringIO):
        def isatty(self):
            return True

    err = Tty()
    monkeypatch.setattr("sys.stderr", err)
    bar = Progress(True, "sweep")
    bar.t0 -= 10.0  # ten seconds in, a quarter done
    bar(0.25, "5/20 runs")
    assert "25.0% 5/20 runs ETA 30 s" in err.getvalue()


def _announced(*args: str, wait: float = 0.0) -> tuple[str, int, str]:
    """Start ``pneumanip ARGS``, read its first stderr line, stop it with SIGTERM ``wait`` s later; the line,
    the exit status and the rest of stderr."""
    proc = subprocess.Popen(pneumanip_command(*args), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        first = proc.stderr.readline()
        took = time.monotonic() - t0
        time.sleep(wait)
        proc.send_signal(signal.SIGTERM)
        _, rest = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert took < 120, f"the estimate came after {took:.0f} s"
    return first.strip(), proc.returncode, rest


def test_a_sweep_of_hours_says_so_before_it_starts(tmp_path):
    out = tmp_path / "runs.jsonl"
    first, code, rest = _announced("sweep", "gantry", "--n", "1999999", "--out", str(out), "--no-progress")
    assert first.startswith("pneumanip: this sweep of 1,999,999 runs of 2 s will take about ")
    hours = first.split("will take about ")[1]
    assert (" h " in hours or "days" in hours) and "measured on a first batch; --resume continues" in first
    assert code == 143 and "stopped by SIGTERM" in rest
    assert not out.exists()  # stopped before a run finished: no empty file left to block the next command


def test_a_search_of_days_says_so_before_it_starts():
    first, code, rest = _announced("tune", "gantry", "--controller", "servo", "--robust", "1000000", "--no-progress",
                                   wait=3.0)
    assert first.startswith("pneumanip: this search of 200 evaluations of 1000000 runs will take about ")
    assert "days" in first
    assert code == 143 and rest.strip().splitlines()[-1] in (  # in its first evaluation, or just before it
        "pneumanip: tune stopped by SIGTERM before its first evaluation; nothing written", "pneumanip: stopped by SIGTERM")
