"""The DSNU-20 stand, measured beside pneumanip's catalogue-only scene: python compare.py [DATA_DIR]

DATA_DIR (or $PNEUMANIP_DSNU_DATA) holds data11_1_{1,2,3}.mat (README.md: how to fetch them).
Runs ``pneumanip run stand.toml --controller replay --commands commands.csv`` (the records' valve
commands) and, to show what the throttles do, the same with the valve's flow cut to the throttle's
fully open flow in its flow-control direction (75.8 l/min, Festo GRP-160-1/8-AL data sheet, part
542023); then prints t5, t50, t95, travel and peak speed of each stroke as measure.py defines them
(the mean of the three records) beside the simulated ones. The simulated travel is the joint's
0..200 mm; the stand's ends are its dampers', 193.8 mm apart.
"""

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import dsnu_record as rec  # noqa: E402
import measure  # noqa: E402

VARIANTS = (("pneumanip, catalogue only", []),
            ("pneumanip, valve cut to 75.8 l/min", ["--set", "drives.x.valve.nominal_flow_lpm=75.8"]))


def simulate(extra: list[str]) -> dict:
    """A replay of commands.csv on stand.toml: the trace as a record-like dict (``t``, ``LeverPosition``, command)."""
    with tempfile.TemporaryDirectory() as d:
        trace = Path(d) / "sim.csv"
        cmd = [sys.executable, "-m", "pneumanip", "run", str(HERE / "stand.toml"), "--controller", "replay",
               "--commands", str(HERE / "commands.csv"), "--trace", str(trace), "--no-progress", *extra]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(HERE.parent.parent),
                                                                          os.environ.get("PYTHONPATH")]))}
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if p.returncode != 0 or not trace.is_file():
            rec.fail(f"{' '.join(cmd[2:5])}: exit {p.returncode}: {(p.stderr or p.stdout).strip().splitlines()[-1:]}")
        rows = [r for r in trace.read_text().splitlines() if r and not r.startswith("#")]
    head = rows[0].split(",")
    a = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    c = a[:, head.index("x_cmd")]
    return {"t": a[:, head.index("t_s")], "LeverPosition": a[:, head.index("x")],
            "outValveWP": (c > 0).astype(float), "outValveHP": (c < 0).astype(float),
            "FlowExtrusion": np.zeros(len(a)), "FlowContraction": np.zeros(len(a)),
            "AirPressure": np.full(len(a), np.nan)}


KEYS = (("t5_s", "t5 s", 3), ("t50_s", "t50 s", 3), ("t95_s", "t95 s", 3), ("travel_m", "travel mm", 1),
        ("peak_speed_m_s", "peak speed m/s", 3))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", help=f"folder of data11_1_{{1,2,3}}.mat (default ${rec.ENV})")
    args = ap.parse_args(argv)
    folder = rec.data_dir(args.data)
    rows = measure.measure(folder)
    lines = []
    for name, extra in [("measured, mean of 3 records", None), *VARIANTS]:
        got = measure.mean_rows(rows) if extra is None else measure.strokes(simulate(extra))
        for s in got:
            cells = [f"{s[k] * 1e3:.1f}" if k == "travel_m" else f"{s[k]:.{d}f}" for k, _, d in KEYS]
            lines.append(f"| {name} | {s['stroke']} | " + " | ".join(cells) + " |")
    print("| | stroke | " + " | ".join(h for _, h, _ in KEYS) + " |")
    print("|" + " --- |" * (2 + len(KEYS)))
    print("\n".join(sorted(lines, key=lambda ln: ln.split("|")[2])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
