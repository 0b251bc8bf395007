"""The on/off positioner's stopping distance against runs: full opening, then the valve reversed to a stop.

On each plant of the commissioning grid where positioning is possible (``draw_many(3, 12)``, the drive's on/off
5/3 valve, ``minimum_pulse_move`` under the travel), the axis starts at 10 % (90 %) of its stroke towards 90 %
(10 %), opens the valve fully and reverses it after 0.1, 0.2, 0.35 and 0.5 times 0.8 s per metre of stroke,
plus 30 ms; the run's stop (the first period the carriage does not advance) is set against
``OnOffServo.stopping_distance`` at the reversal, the sensors' estimates as the controller has them. A stop
within 1 % of the stroke's ends is left out (the end stop took it). Prints one line per brake, then one JSON
object: the model's largest shortfall (run's stop less ``d_stop``) and excess, in the plant's ``dx_min``.

Run: .venv/bin/python benchmarks/onoff_stopping.py [--seed 3] [--n 12]  (about 1 min)
"""

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from oracles.generated_plants import draw_many, write  # noqa: E402

from pneumanip import registry  # noqa: E402
from pneumanip.controllers.base import ControllerSpec  # noqa: E402
from pneumanip.controllers.onoff import OnOffServo, OnOffServoParams  # noqa: E402
from pneumanip.episode.loop import run  # noqa: E402
from pneumanip.scenes import get_scene  # noqa: E402

FRACTIONS = (0.1, 0.2, 0.35, 0.5)
REVERSE_S = [0.0]
"""When the probe the next run builds reverses its valve, s."""


class BrakeProbe(OnOffServo):
    """Full opening towards the target until ``REVERSE_S``, then reversed until the carriage stops, then shut;
    records ``d_stop`` and the position at the reversal and where the carriage stopped."""

    def reset(self, start, target):
        super().reset(start, target)
        self.way = np.sign(self.target - np.asarray(start, float))
        self.reverse_s, self.phase = REVERSE_S[0], np.zeros(len(self.way))
        self.at, self.predicted, self.stop = (np.full(len(self.way), np.nan) for _ in range(3))
        self.last = np.full(len(self.way), np.nan)

    def update(self, t):
        x, force, _ = self.sense()
        for i in range(len(x)):
            d = self.way[i]
            if self.phase[i] == 0 and t >= self.reverse_s:
                self.phase[i], self.at[i], self.predicted[i] = 1, x[i], self.stopping_distance(i, force[i])
            elif self.phase[i] == 1 and d * (x[i] - self.last[i]) <= 0.0:
                self.phase[i], self.stop[i] = 2, self.last[i]
            self.last[i] = x[i]
            self.cmd[i] = (d, -d, 0.0)[int(self.phase[i])]
        self.write()

    def report(self, sim=0):
        return {**super().report(sim), "reversed_at_m": float(self.at[sim]), "predicted_m": float(self.predicted[sim]),
                "stopped_at_m": float(self.stop[sim])}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3, help="the grid's seed (generated_plants.draw_many)")
    ap.add_argument("--n", type=int, default=12, help="plants in the grid")
    a = ap.parse_args()
    registry.register_controller(ControllerSpec(
        "on-off-brake-probe", "full opening, then reversed to a stop (benchmarks/onoff_stopping.py)",
        lambda io, config, period_s: BrakeProbe(config["on-off-brake-probe"], io, period_s),
        params=OnOffServoParams, valve="on-off", unit="m", pressure=True))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, plant in enumerate(draw_many(a.seed, a.n)):
            for sign in (1, -1):
                lo, hi = 0.1 * plant.stroke_m, 0.9 * plant.stroke_m
                q = dataclasses.replace(plant, start_m=lo if sign > 0 else hi, target_m=hi if sign > 0 else lo)
                scene = get_scene(str(write(q, Path(tmp) / f"{k}_{sign}", valve="on-off")))
                for f in FRACTIONS:
                    REVERSE_S[0] = f * 0.8 * plant.stroke_m + 0.03
                    r = run(scene, controller="on-off-brake-probe", duration_s=REVERSE_S[0] + 1.0)
                    rep = r.reports["axis"][0]
                    dx = rep["gains"]["minimum_pulse_move_m"]
                    if dx >= plant.travel_m:
                        break  # the valve cannot position this axis
                    stop = rep["stopped_at_m"]
                    if not (0.01 * plant.stroke_m < stop < 0.99 * plant.stroke_m):
                        continue
                    run_m = sign * (stop - rep["reversed_at_m"])
                    rows.append({"plant": plant.label(), "direction": sign, "reversed_s": REVERSE_S[0],
                                 "minimum_pulse_move_m": dx, "stop_m": run_m, "d_stop_m": rep["predicted_m"],
                                 "shortfall_dx": (run_m - rep["predicted_m"]) / dx})
                    print(f"{plant.label():42s} {sign:+d} at {REVERSE_S[0]:.2f} s: run {run_m * 1e3:7.1f} mm, "
                          f"d_stop {rep['predicted_m'] * 1e3:7.1f} mm, ({run_m - rep['predicted_m']:+.4f} m) / dx_min "
                          f"= {rows[-1]['shortfall_dx']:+.2f}", flush=True)
    short = [r["shortfall_dx"] for r in rows]
    print(json.dumps({"seed": a.seed, "n": a.n, "brakes": len(rows), "largest_shortfall_dx": max(short),
                      "largest_excess_dx": -min(short), "median_ratio": float(np.median(
                          [r["stop_m"] / r["d_stop_m"] for r in rows])), "rows": rows}))


if __name__ == "__main__":
    main()
