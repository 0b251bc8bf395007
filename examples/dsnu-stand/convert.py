"""One record of the DSNU-20 stand as a pneumanip trace CSV: python convert.py MAT CSV [--no-extras]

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

The data are not committed (the repository has no licence): README.md says how to fetch them.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dsnu_record as rec  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mat", help="a record, e.g. $PNEUMANIP_DSNU_DATA/data11_1_1.mat")
    ap.add_argument("csv", help="the CSV to write")
    ap.add_argument("--no-extras", action="store_true",
                    help="only t_s, x, x_cmd (the columns pneumanip identify replays)")
    args = ap.parse_args(argv)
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
            f.write(",".join(head) + "\n")
            for i in range(r["t"].size):
                row = [repr(round(float(r["t"][i]), 6)), repr(float(cols[1][i])), str(int(cmd[i]))]
                row += [repr(float(c[i])) for c in cols[3:]]
                f.write(",".join(row) + "\n")
    except OSError as exc:
        rec.fail(f"{args.csv}: cannot write it ({exc.strerror})")
    sw = ", ".join(f"{k} at {t:.3f} s" for t, _, k in rec.switches(r))
    print(f"wrote {args.csv}: {r['t'].size} samples, {r['t'][0]:g}..{r['t'][-1]:g} s; valve: {sw}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
