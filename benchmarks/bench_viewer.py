"""What watching a run costs (``pneumanip run gantry --viewer``), and how well it keeps to its pace.

1. A frame's work on the run's thread (copy the state into the viewer's own ``MjData``, ``mj_forward`` it),
   as a ratio to one bare ``mj_step`` of the same model in the same process, and what that is at 60 frames
   per wall second.
2. With a display (``DISPLAY`` set, e.g. under ``xvfb-run -a``): 2 s of the gantry in MuJoCo's real viewer at
   each ``--speed``, the wall time against ``duration / speed`` (the window's opening excluded: it is not the
   run's ``wall_s``) and the frames shown per wall second.

Run: xvfb-run -a .venv/bin/python benchmarks/bench_viewer.py [--speeds 1,4] [--duration 2]
"""

import argparse
import copy
import os
import time

import mujoco

from pneumanip.episode.live import FRAME_HZ, LiveViewer
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene


def per_call_s(f, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n


def frame_cost() -> None:
    scene = get_scene("gantry")
    model = scene.model(scene.tree())
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    for _ in range(200):
        mujoco.mj_step(model, data)
    shown_model = copy.copy(model)
    shown = mujoco.MjData(shown_model)

    def frame():
        mujoco.mj_copyData(shown, shown_model, data)
        mujoco.mj_forward(shown_model, shown)

    best = min(per_call_s(frame, 2000) for _ in range(5))
    step = min(per_call_s(lambda: mujoco.mj_step(model, data), 2000) for _ in range(5))
    print(f"a frame's copy + mj_forward: {best * 1e6:.1f} us = {best / step:.2f} bare mj_steps of the gantry "
          f"({step * 1e6:.1f} us); at {FRAME_HZ:g} frames/s {best * FRAME_HZ * 100:.3f} % of a wall second")


def paced(speeds, duration_s: float) -> None:
    scene = get_scene("gantry")
    run(scene, duration_s=0.01)  # numba's cache
    for speed in speeds:
        viewer = LiveViewer(speed)
        try:
            r = run(scene, duration_s=duration_s, watch=viewer)
        finally:
            viewer.close()
        want = r.duration_s / speed
        print(f"--speed {speed:g}: {r.duration_s:.3f} s simulated in {r.wall_s:.3f} s wall (schedule {want:.3f} s, "
              f"ratio {r.wall_s / want:.3f}); {viewer.frames / r.wall_s:.1f} frames/s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", default="1,4")
    ap.add_argument("--duration", type=float, default=2.0)
    a = ap.parse_args()
    frame_cost()
    if os.environ.get("DISPLAY"):
        paced([float(s) for s in a.speeds.split(",")], a.duration)
    else:
        print("no DISPLAY: the paced runs need one (xvfb-run -a ...)")


if __name__ == "__main__":
    main()
