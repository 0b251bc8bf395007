"""Step accuracy of the pneumatic layer: a reversing move against the converged solution, and its error budget.

The reversing open-loop move of the gantry's X drive (46 kg on the Origa P210, the default valve with
its dither, hysteresis and leakage, the default 1 m lines and heat-exchanging chambers, nominal
friction): full towards A for 0.3 s, closed, half towards B (700 mA) for 0.4 s, closed, 2 s in
all, from x = 0.6 m. The reference is tests/oracles/reversing_move.py's oracle, the same axis written out
by hand and integrated by solve_ivp (Radau, rtol 1e-10; dry friction as a hybrid system); the
simulator itself at 2e-5 and 1e-5 s is shown against it (the converged solution both agree on). Errors are the
largest over a 1 ms grid, position in mm and pressure (either chamber) in kPa, with the dry friction
and without it (viscous friction kept): the friction-free move isolates the chambers and coupling.

1. per step: the first-order step (``scheme=0``, every correction off) and the step (``SCHEME_ALL``);
2. the budget at 1 ms: each correction of :mod:`pneumanip.actuators.layer` alone on the first-order
   step, and each left out of the step; and the step with the mean force over the step (what a
   predictor-corrector of the chamber states would apply) instead of the force at the step's start.

    .venv/bin/python benchmarks/step_accuracy.py [--json]
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from oracles.reversing_move import errors, oracle, reversing_drive, simulate  # noqa: E402

from pneumanip.actuators import _kernel as kernel  # noqa: E402

STEPS = (1e-3, 5e-4, 2e-4, 1e-4)
CORRECTIONS = ("SPOOL_EXACT", "DELAY_INTERP", "DITHER_MID", "STRANG", "FLOW2", "VEL_EXTRAP", "REVERSAL")


def measure() -> dict:
    out = {}
    for name, dry in (("friction", True), ("no dry friction", False)):
        drive = reversing_drive(dry)
        ref = oracle(drive)
        res = {"travel_mm": float(np.ptp(ref[:, 1]) * 1e3)}
        res["converged"] = {f"{dt * 1e3:g} ms": errors(simulate(dt, drive), ref) for dt in (2e-5, 1e-5)}
        res["first order"] = {f"{dt * 1e3:g} ms": errors(simulate(dt, drive, scheme=0), ref) for dt in STEPS}
        res["second order"] = {f"{dt * 1e3:g} ms": errors(simulate(dt, drive), ref) for dt in STEPS}
        dt = STEPS[0]
        res["alone on first order, 1 ms"] = {c: errors(simulate(dt, drive, scheme=getattr(kernel, c)), ref)
                                        for c in CORRECTIONS}
        res["left out of second order, 1 ms"] = {
            c: errors(simulate(dt, drive, scheme=kernel.SCHEME_ALL & ~getattr(kernel, c)), ref) for c in CORRECTIONS}
        res["left out of second order, 1 ms"]["(mean force instead)"] = errors(
            simulate(dt, drive, scheme=kernel.SCHEME_ALL | kernel.MEAN_FORCE), ref)
        out[name] = res
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true", help="print JSON only")
    a = ap.parse_args()
    out = measure()
    if not a.json:
        for name, res in out.items():
            print(f"{name} (travel {res['travel_mm']:.0f} mm): max |dx| mm / max |dp| kPa against solve_ivp")
            print("  the simulator converged: " + ", ".join(f"{k} {ex:.1e} mm / {ep:.1e} kPa"
                                                         for k, (ex, ep) in res["converged"].items()))
            print(f"  {'step':>8s} {'first order':>18s} {'second order':>18s}")
            for k in res["first order"]:
                (bx, bp), (ax, ap_) = res["first order"][k], res["second order"][k]
                print(f"  {k:>8s} {bx:8.4f} / {bp:7.3f} {ax:8.4f} / {ap_:7.3f}")
            print(f"  budget at 1 ms: {'correction':>22s} {'alone, 1st order':>18s} {'left out, 2nd':>18s}")
            for c in (*CORRECTIONS, "(mean force instead)"):
                alone = res["alone on first order, 1 ms"].get(c)
                left = res["left out of second order, 1 ms"][c]
                cell = f"{alone[0]:8.4f} / {alone[1]:7.3f}" if alone else f"{'-':>18s}"
                print(f"  {'':>15s} {c:>22s} {cell} {left[0]:8.4f} / {left[1]:7.3f}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
