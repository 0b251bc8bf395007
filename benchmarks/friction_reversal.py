"""Friction at reversals: does MuJoCo's friction constraint ever push along the motion?

The reversing open-loop move of the gantry's X drive (46 kg): full towards A for 0.3 s, closed,
half towards B for 0.4 s, closed, 2 s in all. Prints the largest power the friction constraint
delivers to the carriage (qfrc_constraint x qvel > 0 is friction pushing the motion) and how
long it did so, and the final position, at several MuJoCo steps.

    .venv/bin/python benchmarks/friction_reversal.py
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from conftest import slide_model  # noqa: E402

from pneumanip.actuators.cylinders import origa_p210  # noqa: E402
from pneumanip.actuators.drive import PneumaticDrive  # noqa: E402
from pneumanip.actuators.friction import origa_p210_friction  # noqa: E402
from pneumanip.actuators.valves import ProportionalValve  # noqa: E402
from pneumanip.sim.simulation import Simulation  # noqa: E402


def move(dt: float, **friction) -> dict:
    f = origa_p210_friction(run_scale_sigma=0.0, map_amplitude=0.0, **friction)
    drive = PneumaticDrive("x", "x", origa_p210(), valve=ProportionalValve(dither_amplitude_ma=0.0), friction=f)
    sim = Simulation(slide_model(dt=dt, x0=0.6), [drive])
    v = drive.valve
    n = int(round(2.0 / dt))
    push, worst, x = 0, 0.0, []
    for k in range(n):
        t = k * dt
        i = v.full_scale_ma * 0.0 if t < 0.3 else (v.null_ma if t < 0.5 else (700.0 if t < 0.9 else v.null_ma))
        sim.layer.cmd[0, 0] = v.code(i)
        sim.step()
        p = sim.data.qfrc_constraint[0] * sim.data.qvel[0]
        if p > 1e-9:
            push += 1
            worst = max(worst, p)
        x.append(sim.data.qpos[0])
    return {"final_m": x[-1], "push_ms": push * dt * 1e3, "worst_w": worst}


if __name__ == "__main__":
    for dt in (1e-3, 2e-4, 1e-4):
        print(f"dt {dt:g}: {move(dt)}")
