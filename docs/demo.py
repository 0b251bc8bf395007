"""``make demo``: the seed's 125 mm move under the seed's two-phase controller and under the best one.

One line each; ``--rrd FILE`` also writes the best controller's run as a rerun recording.
The two-phase controller is the seed's, reproduced as published (pneumanip/controllers/twophase.py):
on this honestly modelled plant it does not reach the seed's figures (pneumanip/mjcf/gantry/README.md).

    .venv/bin/python docs/demo.py --rrd demo.rrd
"""

import argparse

from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene

BEST = get_scene("gantry").default_controller
"""The gantry's default controller, the best one here."""


def line(controller: str, note: str, recorder=None) -> str:
    r = run(get_scene("gantry"), controller=controller, recorder=recorder)  # the scene's task: 100 -> 225 mm
    m = r.metrics["x"][0]
    settle = "never settles" if m.settling_time_s is None else f"settles in {m.settling_time_s:.2f} s"
    return (f"{controller:10s} 125 mm move: {settle} to 0.3 mm, ends {m.steady_state_error * 1e3:.3f} mm off, "
            f"overshoot {m.overshoot * 1e3:.1f} mm, air {r.air_nl[0]:.1f} NL  ({note})")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rrd", metavar="FILE")
    args = p.parse_args()
    rec = None
    if args.rrd:
        from pneumanip.recording import RerunRecorder

        rec = RerunRecorder(args.rrd)
    print(line("two-phase", "the seed's controller, reproduced: it fails on honest physics, see the gantry README"))
    note = "the gantry's default, the best controller here" + (f"; recording {args.rrd}" if args.rrd else "")
    print(line(BEST, note, rec))
