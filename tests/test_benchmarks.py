"""Every benchmark script still runs: each with small arguments, in a process of its own, to its last line.

The benchmarks' figures are not asserted (speed is measured in benchmarks/, never in tests); what is tested
is that a script the docs point to does not break unseen (a change to AxisIO, say, that a benchmark's own
controller loop depends on). Oracle: the script's exit status and the result it prints or writes.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]

pytestmark = pytest.mark.slow

CASES = [
    ("bench_layer.py", ["--quick", "--repeat", "1", "--json", "{out}"], "json:rounds"),
    ("bench_closed_loop.py", ["--repeat", "1", "--ref-rtol", "1e-6", "--json", "{out}"], "json:ratio"),
    ("bench_accuracy_speed.py", [], "speed ratio solve_ivp / layer"),
    ("bench_gym.py", ["--repeat", "1"], "gym env / episode.run"),
    ("bench_identify.py", [], "residual RMS"),
    ("bench_nstep.py", [], "compiled_layer_us"),
    ("bench_sweep.py", ["--n", "20", "--chunk", "10"], '"unsettled": 0'),
    ("friction_reversal.py", [], "dt 0.0001"),
    ("step_accuracy.py", ["--json"], "STRANG"),
    ("bench_floor.py", ["--budget", "2", "--controllers", "servo"], "worst_ratio"),
    ("bench_commissioning.py", ["--n", "1", "--no-write"], "worst_ratio"),
    ("bench_recording_memory.py", ["--durations", "2"], "peak"),
    ("bench_viewer.py", ["--speeds", "1", "--duration", "0.5"], "mj_forward"),
]


@pytest.mark.parametrize("script, args, expect", CASES, ids=[c[0] for c in CASES])
def test_the_benchmark_runs_to_its_result(script, args, expect, tmp_path):
    out = tmp_path / "out.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *(a.format(out=out) for a in args)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-3000:]
    if expect.startswith("json:"):
        result = json.loads(out.read_text())
        assert expect[5:] in result and "made_by" in result
    else:
        assert expect in done.stdout, done.stdout[-2000:]
