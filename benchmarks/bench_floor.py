"""Each gantry controller's settling time as a ratio to the floor, on the gantry README table's moves.

The floor is ``pneumanip limit`` (pneumanip/analysis/fastest.py): the fastest open-loop valve sequence found
that arrives and stays within the 0.3 mm band, on the nominal plant (46 kg, 6 bar, seed 0). Each
controller runs the same move for 3 s (as docs/gantry_moves.py, which makes the README table);
its settling time into the band over the floor's is the ratio (1 is the floor itself, "-" where
either never settles). Prints a table, then one JSON object.

Run: .venv/bin/python benchmarks/bench_floor.py [--budget 20] [--controllers two-phase,servo,trajectory]
(about 13 min on the shared 2-core machine, nearly all of it the eight limit searches; --budget 0
skips their refinement).
"""

import argparse
import json
import time

from pneumanip.analysis.fastest import find_limit
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene

MOVES = [(0.1, 0.225), (0.2, 0.225), (0.225, 0.2), (0.05, 1.05), (1.05, 0.05), (0.6, 0.85), (0.9, 0.4), (0.3, 0.35)]
"""The gantry README table's moves, (start, target) in m."""


def _fmt(value, digits: int, none: str) -> str:
    return none if value is None else f"{value:.{digits}f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=20, help="the limit search's refinement steps (pneumanip limit)")
    ap.add_argument("--controllers", default="two-phase,servo,trajectory")
    a = ap.parse_args()
    controllers = [c for c in a.controllers.split(",") if c]
    scene = get_scene("gantry")
    rows = []
    t0 = time.perf_counter()
    head = f"{'move':>22} {'floor':>8}" + "".join(f" {c + ' s':>14} {'ratio':>6}" for c in controllers)
    print(head)
    for s, t in MOVES:
        lim = find_limit(scene, s, t, refine=a.budget)
        row = {"start_m": s, "target_m": t, "floor_s": lim.time_s, "floor_error_m": lim.steady_state_error,
               "controllers": {}}
        for c in controllers:
            r = run(scene, controller=c, starts={"x": s}, targets={"x": t}, duration_s=3.0)
            ts = r.metrics["x"][0].settling_time_s
            ratio = None if ts is None or lim.time_s is None else ts / lim.time_s
            row["controllers"][c] = {"settling_time_s": ts, "ratio": ratio,
                                     "steady_state_error_m": r.metrics["x"][0].steady_state_error}
        rows.append(row)
        line = f"{(t - s) * 1e3:+8.0f} mm from {s * 1e3:5.0f} {_fmt(lim.time_s, 3, 'never'):>8}"
        for c in controllers:
            d = row["controllers"][c]
            line += f" {_fmt(d['settling_time_s'], 3, 'never'):>14} {_fmt(d['ratio'], 2, '-'):>6}"
        print(line, flush=True)
    worst = {c: max((r["controllers"][c]["ratio"] for r in rows if r["controllers"][c]["ratio"] is not None),
                    default=None) for c in controllers}
    print("worst ratio: " + ", ".join(f"{c} {_fmt(w, 2, '-')}" for c, w in worst.items()))
    print(json.dumps({"moves": rows, "worst_ratio": worst, "budget": a.budget, "wall_s": time.perf_counter() - t0}))


if __name__ == "__main__":
    main()
