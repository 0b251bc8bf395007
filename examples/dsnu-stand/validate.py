"""The DSNU-20 stand, measured beside (a) the catalogue-only scene and (b) the scene fitted on run 1.

    python validate.py [DATA_DIR] [--json validation.json] [--plots DIR] [--sensitivity]
                       [--start [--vary PATH=VALUE[,PATH=VALUE...]] ...]

DATA_DIR (or $PNEUMANIP_DSNU_DATA) holds data11_1_{1,2,3}.mat (README.md: how to fetch them). Both
scenes replay the records' valve commands (commands.csv, the same in all three records); (b) is
``stand.toml`` with fit.json (``pneumanip identify`` on run 1 only): the plant the fit started from (its
``parameters``) with every value its report fitted, determined or not (the record tells some of them apart
only together). Per stroke it prints t5, t50, t95, peak speed and peak flows as measure.py defines them,
and the position RMS over the stroke (from the switch to the next switch, or the record's end) against each
record.

``--start`` prints when each stroke leaves its end (measure.starts: 0.5 mm, 2 mm, the flow sensor's 2 l/min and the
mean acceleration over the 0.15 s after the first half millimetre) in the records and in (b), and in (b) with each
``--vary`` (comma-separated ``drives.x...=value`` settings replayed on (b), nothing refitted) or a plant file
(``--vary plant.json``: a fit's ``--out``, its values as ``fitted_plant`` reads them).

``--json`` writes the simulated figures and the RMS against each record (figures, no samples);
``--plots DIR`` draws position and flows against time, measured (run 2, held out) beside (a) and
(b); ``--sensitivity`` runs (a) with each unpublished number at the ends of its range and prints
how t50 moves (the method of ``pneumanip sensitivity``, on the strokes' t50 rather than its
settling metrics).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import dsnu_record as rec  # noqa: E402
import measure  # noqa: E402

SCENES = {"a": [], "b": ["--params", "FITTED"]}
NAMES = {"a": "(a) catalogue only", "b": "(b) fitted on run 1"}
KEYS = ("t5_s", "t50_s", "t95_s", "peak_speed_m_s", "peak_flow_a_in_lpm", "peak_flow_a_out_lpm")

SENSITIVITY = (
    ("throttle settings 0.7 closer / 0.7 more open (flow x0.8 / x1.4)",
     ("flow_control_a.setting", "flow_control_b.setting"), ("+0.7", "-0.7")),
    ("throttle direction", ("flow_control_a.direction", "flow_control_b.direction"), ("meter-in", "meter-out")),
    ("free flow of both flow controls (check valve with valve and line), l/min",
     ("flow_control_a.free_flow_lpm", "flow_control_b.free_flow_lpm"), (20.0, 100.0)),
    ("valve flow, l/min", ("valve.nominal_flow_lpm",), (250.0, 1000.0)),
    ("cushion restriction, l/min", ("cushion_a.flow_lpm", "cushion_b.flow_lpm"), (2.0, 20.0)),
    ("dry friction, x0.5 / x2", ("friction.scale",), (0.5, 2.0)),
    ("line length, m", ("tube_a.length_m", "tube_b.length_m"), (0.5, 2.0)),
    ("reservoir line, l/min", ("reservoir.line_flow_lpm",), (30.0, 200.0)),
    ("switching delay, s", ("valve.switching_delay_s",), (0.005, 0.03)),
)
"""Each unpublished number of (a) and the ends of its range: the throttles' table read 0.7 settings either
way (about x0.8 and x1.4 in flow at settings 2 and 4), the other direction, the free path's flow (the
GRP-160's 245 l/min through a valve, lines and a sensor that pass less), a valve between the VUVG family's
small and large sizes, a cushion's bleed, friction, lines, the refilling line, the solenoid's delay."""


def fitted_plant(path: Path = HERE / "fit.json") -> dict:
    """The plant of (b): fit.json's starting plant with every value its report fitted."""
    doc = json.loads(Path(path).read_text())
    return {**doc["parameters"], **{p: v["value"] for p, v in doc["report"]["params"].items()}}


def simulate(extra: list[str]) -> dict:
    """A replay of commands.csv on stand.toml: a record-like dict of the trace (position, command, flows, supply);
    ``--params FITTED`` for the plant of (b)."""
    with tempfile.TemporaryDirectory() as d:
        trace = Path(d) / "sim.csv"
        if "FITTED" in extra:
            (Path(d) / "fitted.json").write_text(json.dumps(fitted_plant()))
            extra = [str(Path(d) / "fitted.json") if e == "FITTED" else e for e in extra]
        cmd = [sys.executable, "-m", "pneumanip", "run", str(HERE / "stand.toml"), "--controller", "replay",
               "--commands", str(HERE / "commands.csv"), "--trace", str(trace), "--no-progress", *extra]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(HERE.parent.parent),
                                                                          os.environ.get("PYTHONPATH")]))}
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if p.returncode != 0 or not trace.is_file():
            rec.fail(f"{' '.join(cmd[2:5])}: exit {p.returncode}: {(p.stderr or p.stdout).strip().splitlines()[-1:]}")
        return read_trace(trace)


def read_trace(path: Path) -> dict:
    """A trace of stand.toml as a record-like dict (``t``, ``LeverPosition``, coils, flows, supply in bar)."""
    rows = [r for r in Path(path).read_text().splitlines() if r and not r.startswith("#")]
    head = rows[0].split(",")
    a = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    c = a[:, head.index("x_cmd")]

    def col(name, scale=1.0):
        return a[:, head.index(name)] * scale if name in head else np.zeros(len(a))

    return {"t": a[:, head.index("t_s")], "LeverPosition": a[:, head.index("x")],
            "outValveWP": (c > 0).astype(float), "outValveHP": (c < 0).astype(float),
            "FlowExtrusion": col("x_flow_a_in_lpm"), "FlowContraction": col("x_flow_a_out_lpm"),
            "AirPressure": col("x_supply_gauge_pa", 1e-5)}


def stroke_rms(sim: dict, meas: dict) -> dict:
    """Position RMS (m) of ``sim`` against record ``meas`` over each stroke, on the record's samples."""
    x = np.interp(meas["t"], sim["t"], sim["LeverPosition"])
    sw = rec.switches(meas)
    out = {}
    for n, (_, i0, kind) in enumerate(sw):
        i1 = sw[n + 1][1] if n + 1 < len(sw) else meas["t"].size
        out[kind] = float(np.sqrt(np.mean((x[i0:i1] - meas["LeverPosition"][i0:i1]) ** 2)))
    return out


def figures(sim: dict) -> dict:
    return {s["stroke"]: {k: s[k] for k in KEYS} for s in measure.strokes(sim)}


def start_rows(records: dict, variants: list[str]) -> list[str]:
    """The ``--start`` table: the records, (b) and (b) with each variant."""
    rows = [(f"run {k}", measure.starts(r)) for k, r in records.items()]
    rows.append(("(b)", measure.starts(simulate(["--params", "FITTED"]))))
    for var in variants:
        if var.endswith(".json"):
            with tempfile.TemporaryDirectory() as d:
                plant = Path(d) / "plant.json"
                plant.write_text(json.dumps(fitted_plant(Path(var))))
                rows.append((var, measure.starts(simulate(["--params", str(plant)]))))
        else:
            extra = [a for kv in var.split(",") for a in ("--set", kv)]
            rows.append((f"(b), {var}", measure.starts(simulate(["--params", "FITTED", *extra]))))
    lines = ["| | extend: 0.5 mm / 2 mm s | flow into A 2 l/min s | accel m/s^2 | retract: 0.5 mm / 2 mm s | "
             "flow out of A 2 l/min s | accel m/s^2 |", "|" + " --- |" * 7]
    for name, st in rows:
        cells = []
        for s in st:
            cells += [f"{s['lift_0.5mm_s']:.3f} / {s['lift_2mm_s']:.3f}", f"{s['flow_onset_s']:.3f}",
                      f"{s['accel_m_s2']:.2f}"]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def table(measured: list[dict], sims: dict, rms: dict) -> str:
    mean = {s["stroke"]: s for s in measure.mean_rows(measured)}
    head = "| | stroke | t5 s | t50 s | t95 s | peak speed m/s | peak flow in l/min | peak flow out l/min | " \
           "position RMS mm (runs 1 / 2 / 3) |"
    lines = [head, "|" + " --- |" * 9]
    for stroke in ("extend", "retract"):
        m = mean[stroke]
        lines.append(f"| measured, mean of 3 | {stroke} | " + " | ".join(_f(k, m[k]) for k in KEYS) + " | - |")
        for key, f in sims.items():
            r = " / ".join(f"{rms[key][run][stroke] * 1e3:.1f}" for run in ("1", "2", "3"))
            lines.append(f"| {NAMES[key]} | {stroke} | " + " | ".join(_f(k, f[stroke][k]) for k in KEYS)
                         + f" | {r} |")
    return "\n".join(lines)


def _f(key, v) -> str:
    return f"{v:.1f}" if "flow" in key else f"{v:.3f}"


def plots(folder: Path, meas: dict, sims: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    for stroke, (t0, t1) in (("extend", (0.9, 4.0)), ("retract", (5.9, 7.6))):
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True, dpi=80)
        m = (meas["t"] >= t0) & (meas["t"] <= t1)
        ax1.plot(meas["t"][m], meas["LeverPosition"][m] * 1e3, "k", lw=1.5, label="measured (run 2)")
        flow = "FlowExtrusion" if stroke == "extend" else "FlowContraction"
        ax2.plot(meas["t"][m], meas[flow][m], "k", lw=1.0, label="measured (run 2)")
        for key, style in (("a", "C0--"), ("b", "C3-")):
            if key not in sims:
                continue
            s = sims[key]
            k = (s["t"] >= t0) & (s["t"] <= t1)
            ax1.plot(s["t"][k], s["LeverPosition"][k] * 1e3, style, lw=1.2, label=NAMES[key])
            ax2.plot(s["t"][k], s[flow][k], style, lw=1.0, label=NAMES[key])
        ax1.set_ylabel("position, mm")
        ax2.set_ylabel(f"flow {'into' if stroke == 'extend' else 'out of'} A, l/min")
        ax2.set_xlabel("time, s")
        ax1.legend(fontsize=8)
        ax1.set_title(f"DSNU-20 stand, {stroke}")
        fig.tight_layout()
        fig.savefig(out / f"dsnu_{stroke}.png")
        plt.close(fig)


def sensitivity() -> list[str]:
    base = figures(simulate([]))
    lines = ["| assumption | low | high | extend t50 s (low / high) | retract t50 s (low / high) |",
             "| --- | --- | --- | --- | --- |",
             f"| (a) as it stands | - | - | {base['extend']['t50_s']:.3f} | {base['retract']['t50_s']:.3f} |"]
    for label, paths, ends in SENSITIVITY:
        got = []
        for end in ends:
            extra = []
            for p in paths:
                value = end
                if isinstance(end, str) and end[0] in "+-":  # a shift of the stand's own setting
                    own = {"flow_control_a.setting": 2.0, "flow_control_b.setting": 4.0}[p]
                    value = own + float(end)
                extra += ["--set", f"drives.x.{p}={value}"]
            got.append(figures(simulate(extra)))
        lo, hi = (f"{e}" for e in ends)
        lines.append(f"| {label} | {lo} | {hi} | {got[0]['extend']['t50_s']:.3f} / {got[1]['extend']['t50_s']:.3f} "
                     f"| {got[0]['retract']['t50_s']:.3f} / {got[1]['retract']['t50_s']:.3f} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", help=f"folder of data11_1_{{1,2,3}}.mat (default ${rec.ENV})")
    ap.add_argument("--json", metavar="FILE", help="write the simulated figures and the RMS against each record")
    ap.add_argument("--plots", metavar="DIR", help="draw position and flow against time (PNG)")
    ap.add_argument("--sensitivity", action="store_true", help="how t50 of (a) moves with each unpublished number")
    ap.add_argument("--start", action="store_true", help="when each stroke leaves its end, records and (b)")
    ap.add_argument("--vary", action="append", default=[], metavar="PATH=VALUE[,...]|PLANT.json",
                    help="with --start: (b) with these settings, or a fit's plant, as a further row (repeat)")
    args = ap.parse_args(argv)
    folder = rec.data_dir(args.data)
    records = {str(k): rec.load(folder / f"data11_1_{k}.mat") for k in (1, 2, 3)}
    measured = measure.measure(folder)
    scenes = {k: e for k, e in SCENES.items() if k == "a" or (HERE / "fit.json").is_file()}
    sims = {key: simulate(extra) for key, extra in scenes.items()}
    figs = {key: figures(s) for key, s in sims.items()}
    rms = {key: {run: stroke_rms(s, r) for run, r in records.items()} for key, s in sims.items()}
    print(table(measured, figs, rms))
    if args.json:
        doc = {"source": "examples/dsnu-stand/validate.py on github.com/xvoron/thesis models/models_datastore/"
                         "data11_1_{1,2,3}.mat (figures derived from the records, no samples)",
               "simulated": figs, "position_rms_m": rms}
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    if args.plots:
        plots(folder, records["2"], sims, Path(args.plots))
    if args.sensitivity:
        print("\n".join(sensitivity()))
    if args.start:
        print("\n".join(start_rows(records, args.vary)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
