"""The DSNU-20 stand's strokes, measured: python measure.py [DATA_DIR] [--json measured.json]

DATA_DIR (or $PNEUMANIP_DSNU_DATA) holds data11_1_{1,2,3}.mat (README.md: how to fetch them).
Per record and stroke (extend at the valve's first switch, retract at its second), with ``t`` the
time after the switch:

  t5, t50, t95     first sample at which the position has covered 5, 50, 95 % of the travel
  travel           |x_end - x_start|; x_start the median position over the 0.1 s before the
                   switch, x_end the median over the 0.1 s before the next switch (or the record's end)
  peak speed       max |dx/dt|, dx/dt from a Savitzky-Golay filter of the 1 kHz encoder samples
                   (quadratic, 21 samples = 21 ms, first derivative; scipy.signal.savgol_filter)
  peak flows       max of the flow into chamber A (FlowExtrusion) and out of it (FlowContraction)
                   from the switch to the next switch (or the record's end), l/min as measured
  supply           reservoir gauge pressure (AirPressure): mean over the 0.1 s before the switch,
                   minimum from the switch to the next switch (or the record's end)

Prints a markdown table (and the mean of the three records); --json writes the figures.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dsnu_record as rec  # noqa: E402

WINDOW = 21
"""Savitzky-Golay window, samples (21 ms at 1 kHz)."""
PRE_S = 0.1
FRACTIONS = (0.05, 0.5, 0.95)


def speed(t: np.ndarray, x: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """dx/dt, m/s: quadratic Savitzky-Golay fit over ``window`` samples, first derivative."""
    dt = float(np.median(np.diff(t)))
    return savgol_filter(x, window, 2, deriv=1, delta=dt)


def _each_stroke(r: dict):
    """Each stroke of record ``r``: its switch's time, its first and past-last sample, its kind, the samples of the
    :data:`PRE_S` before the switch."""
    sw = rec.switches(r)
    for n, (ts, i0, kind) in enumerate(sw):
        i1 = sw[n + 1][1] if n + 1 < len(sw) else r["t"].size
        yield ts, i0, i1, kind, slice(max(0, i0 - int(round(PRE_S * 1000))), i0)


def strokes(r: dict, window: int = WINDOW) -> list[dict]:
    """The figures of each stroke of record ``r`` (module docstring)."""
    t, x = r["t"], r["LeverPosition"]
    v = speed(t, x, window)
    out = []
    for ts, i0, i1, kind, pre in _each_stroke(r):
        end = slice(max(i0, i1 - int(round(PRE_S * 1000))), i1)
        x0, x1 = float(np.median(x[pre])), float(np.median(x[end]))
        travel = abs(x1 - x0)
        moved = np.abs(x[i0:i1] - x0)
        times = {}
        for f in FRACTIONS:
            k = np.nonzero(moved >= f * travel)[0]
            times[f"t{int(f * 100)}_s"] = float(t[i0 + k[0]] - ts) if k.size else float("nan")
        out.append({"stroke": kind, "switch_s": ts, **times, "travel_m": travel,
                    "x_start_m": x0, "x_end_m": x1,
                    "peak_speed_m_s": float(np.max(np.abs(v[i0:i1]))),
                    "peak_flow_a_in_lpm": float(np.max(r["FlowExtrusion"][i0:i1])),
                    "peak_flow_a_out_lpm": float(np.max(r["FlowContraction"][i0:i1])),
                    "supply_before_bar": float(np.mean(r["AirPressure"][pre])),
                    "supply_min_bar": float(np.min(r["AirPressure"][i0:i1]))})
    return out


LIFT_M = (0.0005, 0.002)
"""The travel (m) at which a stroke's start is read: the first half millimetre and 2 mm."""
FLOW_ONSET_LPM = 2.0
"""The flow sensor's reading (l/min) taken as the valve's opening: into A extending, out of A retracting."""
ACCEL_S = 0.15
"""The time after the first half millimetre over which the mean acceleration of the start is taken, s."""


def starts(r: dict, window: int = WINDOW) -> list[dict]:
    """The start of each stroke of record ``r``, times after the switch: ``lift_0.5mm_s``, ``lift_2mm_s`` (the first
    sample past 0.5 and 2 mm of travel), ``flow_onset_s`` (the first past :data:`FLOW_ONSET_LPM` in line A) and
    ``accel_m_s2``, the mean acceleration over the :data:`ACCEL_S` after the 0.5 mm (the speed as :func:`speed`)."""
    t, x = r["t"], r["LeverPosition"]
    v = speed(t, x, window)
    out = []
    for ts, i0, i1, kind, pre in _each_stroke(r):
        x0 = float(np.median(x[pre]))
        moved = np.abs(x[i0:i1] - x0)
        row = {"stroke": kind}
        for lift in LIFT_M:
            k = np.nonzero(moved >= lift)[0]
            row[f"lift_{lift * 1e3:g}mm_s"] = float(t[i0 + k[0]] - ts) if k.size else float("nan")
        flow = r["FlowExtrusion" if kind == "extend" else "FlowContraction"][i0:i1]
        k = np.nonzero(flow >= FLOW_ONSET_LPM)[0]
        row["flow_onset_s"] = float(t[i0 + k[0]] - ts) if k.size else float("nan")
        k = np.nonzero(moved >= LIFT_M[0])[0]
        if k.size:
            j0 = i0 + k[0]
            j1 = int(np.searchsorted(t, t[j0] + ACCEL_S - 1e-9))
            row["accel_m_s2"] = float(abs(v[j1] - v[j0]) / (t[j1] - t[j0])) if j1 < t.size else float("nan")
        else:
            row["accel_m_s2"] = float("nan")
        out.append(row)
    return out


COLS = (("t5_s", "t5 s", 3), ("t50_s", "t50 s", 3), ("t95_s", "t95 s", 3), ("travel_m", "travel mm", None),
        ("peak_speed_m_s", "peak speed m/s", 3), ("peak_flow_a_in_lpm", "peak flow into A l/min", 1),
        ("peak_flow_a_out_lpm", "peak flow out of A l/min", 1), ("supply_before_bar", "supply before bar", 2),
        ("supply_min_bar", "supply min bar", 2))


def _cell(key, value, digits):
    if key == "travel_m":
        return f"{value * 1e3:.1f}"
    return f"{value:.{digits}f}"


def table(rows: list[dict]) -> str:
    head = "| run | stroke | switch s | " + " | ".join(c[1] for c in COLS) + " |"
    lines = [head, "|" + " --- |" * (3 + len(COLS))]
    for row in rows:
        lines.append(f"| {row['run']} | {row['stroke']} | {row['switch_s']:.3f} | "
                     + " | ".join(_cell(k, row[k], d) for k, _, d in COLS) + " |")
    return "\n".join(lines)


def measure(folder: Path, window: int = WINDOW) -> list[dict]:
    rows = []
    for i in rec.RUNS:
        try:
            r = rec.load(folder / f"data11_1_{i}.mat")
        except rec.RecordError as exc:
            rec.fail(str(exc))
        for s in strokes(r, window):
            rows.append({"run": i, **s})
    return rows


def mean_rows(rows: list[dict]) -> list[dict]:
    out = []
    for kind in ("extend", "retract"):
        sel = [r for r in rows if r["stroke"] == kind]
        m = {k: float(np.mean([r[k] for r in sel])) for k in sel[0] if k not in ("run", "stroke")}
        out.append({"run": "mean", "stroke": kind, **m})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", help=f"folder of data11_1_{{1,2,3}}.mat (default ${rec.ENV})")
    ap.add_argument("--json", metavar="FILE", help="write the figures (measured.json)")
    args = ap.parse_args(argv)
    folder = rec.data_dir(args.data)
    rows = measure(folder)
    means = mean_rows(rows)
    print(table(rows + means))
    wide = [(r["run"], r["stroke"], r["peak_speed_m_s"]) for r in measure(folder, 51)]
    print("\npeak speed with a 51-sample window instead of 21: "
          + ", ".join(f"run {a} {b} {c:.3f}" for a, b, c in wide))
    if args.json:
        keep = ("switch_s", "t5_s", "t50_s", "t95_s", "travel_m", "peak_speed_m_s", "peak_flow_a_in_lpm",
                "peak_flow_a_out_lpm", "supply_before_bar", "supply_min_bar")
        doc = {"source": rec.SOURCE,
               "method": "examples/dsnu-stand/measure.py (its docstring: definitions; speed by a quadratic "
                         "Savitzky-Golay filter over 21 samples of the 1 kHz encoder)",
               "units": {"switch_s": "s after the record's start", "t5_s": "s after the switch",
                         "travel_m": "m", "peak_speed_m_s": "m/s",
                         "peak_flow_a_in_lpm": "l/min as the flow sensor gives it",
                         "supply_before_bar": "bar gauge"},
               "runs": {str(i): {r["stroke"]: {k: round(r[k], 5) for k in keep} for r in rows if r["run"] == i}
                        for i in rec.RUNS},
               "mean": {r["stroke"]: {k: round(r[k], 5) for k in keep} for r in means}}
        with open(args.json, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
