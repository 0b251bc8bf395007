"""A recording's memory: what it costs, and that the cost does not grow with the run's duration.

Each run is a process of its own, measured as ``benchmarks/bench_recording_memory.py`` measures it
(the program's own peak resident set, ``VmHWM``). The oracle is the same run without ``--rrd``:
whatever the run itself costs, and however it grows with the duration, is in both.
"""
import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

_BENCH = Path(__file__).parents[2] / "benchmarks" / "bench_recording_memory.py"
_spec = importlib.util.spec_from_file_location("bench_recording_memory", _BENCH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

SHORT_S, LONG_S = 5.0, 120.0


@pytest.fixture(scope="module")
def peaks(tmp_path_factory):
    """Peak MB of the gantry run, short and long, without and with a recording."""
    rrd = tmp_path_factory.mktemp("memory") / "x.rrd"
    bench.peak_mb(["run", "gantry", "--duration", "0.1", "--no-progress"])  # numba's cache
    out = {}
    for d in (SHORT_S, LONG_S):
        base = ["run", "gantry", "--duration", f"{d:g}", "--no-progress"]
        # the smaller of two: a process that compiles a kernel the cache lacks peaks higher
        out[d] = (min(bench.peak_mb(base) for _ in range(2)),
                  min(bench.peak_mb(base + ["--rrd", str(rrd)]) for _ in range(2)))
    return out


def test_a_recordings_memory_does_not_grow_with_the_runs_duration(peaks):
    # 24x the simulated time: the recording's own cost (with minus without) grows by less than 10 MB
    (plain_short, rec_short), (plain_long, rec_long) = peaks[SHORT_S], peaks[LONG_S]
    growth = (rec_long - plain_long) - (rec_short - plain_short)
    assert growth < 10.0, peaks


@pytest.mark.xfail(strict=True, reason=(
    "measured (rerun-sdk 0.46.1, 2 cores, VmHWM): the gantry run peaks at 202 MB without --rrd and 316-321 MB "
    "with (1.57-1.59x), for 5 s as for 120 s; the 115-119 MB are rerun's own and fixed: importing rerun and "
    "pyarrow takes 67 MB, and the first blueprint rerun builds (an in-memory recording) 48 MB more, where "
    "rerun-sdk 0.45.0 took 13 MB. The recorder's buffers are a few MB. 1.2x of 202 MB leaves 40 MB, "
    "less than the import alone."))
def test_a_recording_costs_at_most_a_fifth_of_the_run(peaks):
    plain, recorded = peaks[LONG_S]
    assert recorded <= 1.2 * plain, peaks
