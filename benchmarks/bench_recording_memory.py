"""Peak memory of a long run with and without a recording (``pneumanip run gantry --duration D [--rrd x.rrd]``).

Each run is its own process; its peak resident set is the kernel's high-water mark of that
program's memory (``VmHWM`` in ``/proc/self/status``, read as it exits). Not ``wait4``'s
``ru_maxrss``: that counts the parent's pages shared into the child between fork and exec, so
under a 1.4 GB pytest process every run "peaked" at 1.4 GB. A short run first fills numba's cache, so every measured
run loads the same compiled kernels; with ``--repeat`` the two variants alternate and the median
is reported. The recording's cost is the difference: rerun's import (rerun, pyarrow) plus the
recorder, which should not grow with the duration (the samples are sent every
``SEND_PERIOD_S`` of simulated time; see pneumanip.recording.recorder).

Run: .venv/bin/python benchmarks/bench_recording_memory.py [--durations 60,600] [--repeat 1]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

CLI = """import atexit, os, sys
def _hwm():
    with open('/proc/self/status') as f:
        kb = next(line.split()[1] for line in f if line.startswith('VmHWM:'))
    with open(os.environ['PNEUMANIP_HWM_FILE'], 'w') as f:
        f.write(kb)
atexit.register(_hwm)
from pneumanip.cli import main
sys.exit(main())"""


def peak_mb(args: list[str]) -> float:
    """Peak RSS (MB) of ``pneumanip <args>`` in a process of its own (its ``VmHWM``)."""
    with tempfile.TemporaryDirectory() as d:
        hwm = os.path.join(d, "hwm")
        proc = subprocess.run([sys.executable, "-c", CLI, *args], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              env={**os.environ, "PNEUMANIP_HWM_FILE": hwm})
        if proc.returncode != 0:
            raise SystemExit(f"pneumanip {' '.join(args)} failed ({proc.returncode}): {proc.stderr.decode().strip()}")
        with open(hwm) as f:
            return int(f.read()) / 1024  # kB


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--durations", default="600", help="simulated seconds, comma-separated")
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    peak_mb(["run", "gantry", "--duration", "0.1", "--no-progress"])  # numba's cache
    rows = []
    with tempfile.TemporaryDirectory() as d:
        rrd = os.path.join(d, "x.rrd")
        for duration in (float(s) for s in a.durations.split(",")):
            base = ["run", "gantry", "--duration", f"{duration:g}", "--no-progress"]
            plain, recorded = [], []
            for _ in range(a.repeat):
                plain.append(peak_mb(base))
                recorded.append(peak_mb(base + ["--rrd", rrd]))
            p, r = statistics.median(plain), statistics.median(recorded)
            size = os.path.getsize(rrd) / 2**20
            rows.append({"duration_s": duration, "peak_mb": p, "peak_rrd_mb": r, "ratio": r / p,
                         "recording_cost_mb": r - p, "rrd_mb": size})
            print(f"gantry {duration:g} s: peak {p:.0f} MB without --rrd, {r:.0f} MB with ({r / p:.2f}x, "
                  f"+{r - p:.0f} MB); the recording is {size:.0f} MB")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
