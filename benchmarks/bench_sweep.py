"""Wall time of a Monte Carlo sweep of gantry moves (the seed's 125 mm X move, 2 s each).

Default variations (payload 23-60 kg, supply 5-7 bar, friction x0.5-1.5), servo on X,
chunks of --chunk simulations stepped together as one mujoco.batch.

Run: .venv/bin/python benchmarks/bench_sweep.py [--n 1000] [--chunk 250]
"""

import argparse
import json
import time

from pneumanip.scenes import get_scene
from pneumanip.sweep import runner as sw


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--chunk", type=int, default=250)
    ap.add_argument("--controller", default="servo")
    a = ap.parse_args()
    scene = get_scene("gantry")
    vary = {p: sw.Distribution.parse(d) for p, d in get_scene("gantry").variations.items()}
    runs = sw.plan(scene, a.n, vary, seed=0)
    sw.sweep(scene, runs[:2], controller=a.controller, duration_s=0.05, chunk=2)  # compile
    t0 = time.perf_counter()
    results = sw.sweep(scene, runs, controller=a.controller, duration_s=2.0, chunk=a.chunk)
    wall = time.perf_counter() - t0
    stats = sw.percentiles(results)
    x = stats["axes"]["x"]
    print(f"{a.n} gantry moves of 2 s ({a.controller}, chunks of {a.chunk}): {wall:.1f} s wall, "
          f"{a.n / wall:.1f} runs/s, {a.n * 2.0 / wall:.0f}x real time")
    print(f"x steady-state error p50 {x['steady_state_error']['p50'] * 1e3:.3f} mm, "
          f"p95 {x['steady_state_error']['p95'] * 1e3:.3f} mm, max {x['steady_state_error']['max'] * 1e3:.3f} mm; "
          f"unsettled {stats['unsettled']}, failed {stats['failed']}")
    print(json.dumps({"n": a.n, "wall_s": wall, "runs_per_s": a.n / wall, **stats}))


if __name__ == "__main__":
    main()
