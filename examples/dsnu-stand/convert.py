"""One record of the DSNU-20 stand as a pneumanip trace CSV: python convert.py MAT CSV [--no-extras] [--rest-every N]

The columns are those ``pneumanip identify --data`` reads (pneumanip/identification/record.py,
pneumanip/episode/trace.py), for the axis ``x`` of stand.toml:

  t_s             time, s (the record's row times; 1 kHz)
  x               piston position, m: the encoder (LeverPosition), 0 at the bottom end, + up (extend)
  x_cmd           the 5/2 valve's command applied from that sample: +1 extend (coil WP on), -1
                  retract (coil HP on); a bistable valve holds its position with neither coil on

and, unless --no-extras, what the stand measured besides (no chamber pressure was measured, so
there are no x_p_a_pa / x_p_b_pa columns):

  x_flow_a_in_lpm   flow into chamber A (FlowExtrusion), l/min as the sensor gives it
  x_flow_a_out_lpm  flow out of chamber A (FlowContraction), l/min as the sensor gives it
  x_supply_gauge_pa reservoir pressure (AirPressure, bar gauge), Pa gauge

the columns a trace of stand.toml's drive x has (its flow sensor in line A and its reservoir), which
``pneumanip identify`` fits as channels.

``--rest-every N`` keeps every sample of the strokes (the ``--stroke-s`` after each valve switch, 0.8 s:
the start, the acceleration and the run up to the dampers) and every N-th elsewhere (the carriage at rest or
creeping into a damper). ``pneumanip identify`` weighs every sample of a record alike, so a whole record
weighs its 8.4 s of rest and creep five times its 1.6 s of strokes; at N = 10 the strokes hold 1 600 of its
2 440 samples (README.md, "The fit").

The data are not committed (the repository has no licence): README.md says how to fetch them.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dsnu_record as rec  # noqa: E402

STROKE_S = 0.8
"""Seconds after each valve switch that ``--rest-every`` keeps whole: the records' strokes reach the
dampers' start 1.01-1.02 s (extend) and 0.62 s (retract) after their switch (README.md, "Measured"); 0.8 s
holds the start, the acceleration and most of the run of each."""


def kept(t, switches, rest_every: int, stroke_s: float = STROKE_S):
    """Indices of the samples at times ``t`` (s) to write: all within ``stroke_s`` after a switch time in
    ``switches``, every ``rest_every``-th of the others (counted over the whole record)."""
    import numpy as np

    t = np.asarray(t, dtype=float)
    stroke = np.zeros(t.size, dtype=bool)
    for ts in switches:
        stroke |= (t >= ts - 1e-9) & (t < ts + stroke_s - 1e-9)
    return np.nonzero(stroke | (np.arange(t.size) % rest_every == rest_every - 1))[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mat", help="a record, e.g. $PNEUMANIP_DSNU_DATA/data11_1_1.mat")
    ap.add_argument("csv", help="the CSV to write")
    ap.add_argument("--no-extras", action="store_true",
                    help="only t_s, x, x_cmd (the columns pneumanip identify replays)")
    ap.add_argument("--rest-every", type=int, default=1, metavar="N",
                    help="outside the strokes keep every N-th sample only (default 1: every sample)")
    ap.add_argument("--stroke-s", type=float, default=STROKE_S, metavar="S",
                    help=f"how long after each valve switch every sample is kept (default {STROKE_S} s)")
    args = ap.parse_args(argv)
    if args.rest_every < 1:
        rec.fail(f"--rest-every {args.rest_every}: allowed is a whole number of samples, 1 or more")
    if not args.stroke_s >= 0.0:
        rec.fail(f"--stroke-s {args.stroke_s}: allowed is a duration of 0 s or more")
    if not Path(args.mat).is_file():
        rec.fail(f"{args.mat}: no such file (how to fetch the records: examples/dsnu-stand/README.md)")
    try:
        r = rec.load(args.mat)
    except rec.RecordError as exc:
        rec.fail(str(exc))
    cmd = rec.command(r)
    head = ["t_s", "x", "x_cmd"]
    cols = [r["t"], r["LeverPosition"], cmd]
    if not args.no_extras:
        head += ["x_flow_a_in_lpm", "x_flow_a_out_lpm", "x_supply_gauge_pa"]
        cols += [r["FlowExtrusion"], r["FlowContraction"], r["AirPressure"] * 1e5]
    s = {k: r["settings"].get(k, float("nan")) for k in rec.SETTINGS}
    try:
        with open(args.csv, "w") as f:
            f.write(f"# made by examples/dsnu-stand/convert.py from {Path(args.mat).name}: "
                    f"{rec.SOURCE}\n")
            f.write("# run: scene=dsnu-stand controller=replay seed=0 (a measured record, not a simulation)\n")
            f.write(f"# settings: load {s['Settings.Load']:g} kg, throttle valves {s['ThrottleValve1']:g} "
                    f"(B side) and {s['ThrottleValve2']:g} (A side), small dampers upper "
                    f"{s['SmallDamper_upper']:g} bottom {s['SmallDamper_bottom']:g}, fault code {s['FaultCode']:.0f}\n")
            f.write("# axis x: unit=m drive=x band=0.0003\n")
            if args.rest_every > 1:
                f.write(f"# samples: every one within {args.stroke_s:g} s after each valve switch, every "
                        f"{args.rest_every}th elsewhere (--rest-every {args.rest_every})\n")
            f.write(",".join(head) + "\n")
            rows = kept(r["t"], [t for t, _, _ in rec.switches(r)], args.rest_every, args.stroke_s)
            for i in rows:
                row = [repr(round(float(r["t"][i]), 6)), repr(float(cols[1][i])), str(int(cmd[i]))]
                row += [repr(float(c[i])) for c in cols[3:]]
                f.write(",".join(row) + "\n")
    except OSError as exc:
        rec.fail(f"{args.csv}: cannot write it ({exc.strerror})")
    sw = ", ".join(f"{k} at {t:.3f} s" for t, _, k in rec.switches(r))
    print(f"wrote {args.csv}: {rows.size} of {r['t'].size} samples, {r['t'][0]:g}..{r['t'][-1]:g} s; valve: {sw}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
