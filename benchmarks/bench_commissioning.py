"""The commissioning table: generated axes given without gains, each under its default controller and trajectory.

Each plant is one of ``tests/oracles/generated_plants.py``'s (bores 10-63 mm, strokes 50 mm to 3 m, 4-8 bar,
0.5-200 kg, level or vertical, rod or rodless; drawn from a fixed seed), written as a scene file with no gains.
For each: the default controller's (the scene file's, ``servo``) and ``trajectory``'s steady-state error,
settling time into the 0.3 mm band, overshoot as a share of the travel, and the settling time over the floor
(``pneumanip limit``: the fastest open-loop valve sequence found that arrives and stays in the band; "-" where
the search finds none or the controller never settles). Prints a table, writes it into docs/commissioning.md
between its markers (unless ``--no-write``), then prints one JSON object.

With ``--on-off`` the same plants get the drive's on/off 5/3 valve and run under their scene file's default
(``on-off-servo``) alone: error, overshoot and the stated band (the minimum-pulse move ``dx_min``), written between
the on/off markers.

Run: .venv/bin/python benchmarks/bench_commissioning.py [--n 12] [--seed 3] [--budget 0] [--on-off]
(about 5 min on the shared 2-core machine at --budget 0; the limit searches are most of it).
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from oracles.generated_plants import draw_many, write  # noqa: E402

from pneumanip.analysis.fastest import find_limit  # noqa: E402
from pneumanip.episode.loop import run  # noqa: E402
from pneumanip.scenes import get_scene  # noqa: E402

DOC = ROOT / "docs" / "commissioning.md"
BEGIN, END = "<!-- bench_commissioning: begin -->", "<!-- bench_commissioning: end -->"
CONTROLLERS = ("default", "trajectory")
ONOFF_BEGIN, ONOFF_END = "<!-- bench_commissioning on-off: begin -->", "<!-- bench_commissioning on-off: end -->"


def _fmt(value, digits: int, none: str = "-") -> str:
    return none if value is None else f"{value:.{digits}f}"


def measure(plant, folder: Path, budget: int) -> dict:
    """One plant's row: the floor and each controller's figures (SI; None where there is none)."""
    scene = get_scene(str(write(plant, folder)))
    lim = find_limit(scene, plant.start_m, plant.target_m, refine=budget)
    row = {
        "plant": plant.label(),
        "travel_m": float(plant.travel_m),
        "floor_s": None if lim.time_s is None else float(lim.time_s),
        "controllers": {},
    }
    for c in CONTROLLERS:
        name = scene.default_controller if c == "default" else c
        r = run(scene, controller=name)
        a = r.summary()["axes"]["axis"]
        ts = a["settling_time_s"] if a["steady_state_error"] <= a["settling_band"] else None
        row["controllers"][c] = {
            "name": name,
            "steady_state_error_m": float(a["steady_state_error"]),
            "settling_time_s": None if ts is None else float(ts),
            "overshoot_fraction": float(a["overshoot"] / plant.travel_m),
            "ratio": None if ts is None or lim.time_s is None else float(ts / lim.time_s),
            "settled": bool(ts is not None and a["overshoot"] <= 0.01 * plant.travel_m),
        }
    return row


def table(rows: list[dict]) -> str:
    """The rows as a markdown table."""
    head = "| plant | floor, s |" + "".join(
        f" {c}: error, mm | settling, s | overshoot, % | / floor |" for c in CONTROLLERS
    )
    out = [head, "| --- | --- |" + " --- | --- | --- | --- |" * len(CONTROLLERS)]
    for r in rows:
        line = f"| {r['plant']} | {_fmt(r['floor_s'], 3)} |"
        for c in CONTROLLERS:
            d = r["controllers"][c]
            line += (
                f" {d['steady_state_error_m'] * 1e3:.3f} | {_fmt(d['settling_time_s'], 2, 'never')} |"
                f" {100 * d['overshoot_fraction']:.2f} | {_fmt(d['ratio'], 2)} |"
            )
        out.append(line)
    return "\n".join(out)


def onoff_rows(seed: int, n: int) -> list[dict]:
    """The grid's plants with the drive's on/off 5/3 valve under the scene file's default (``on-off-servo``)."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, plant in enumerate(draw_many(seed, n)):
            r = run(get_scene(str(write(plant, Path(tmp) / str(k), valve="on-off"))))
            a, rep = r.summary()["axes"]["axis"], r.reports["axis"][0]
            band = rep["gains"]["minimum_pulse_move_m"]
            out.append({"plant": plant.label(), "travel_m": float(plant.travel_m), "band_m": float(band),
                        "error_m": float(a["steady_state_error"]),
                        "overshoot_fraction": float(a["overshoot"] / plant.travel_m), "pulses": rep["pulses"],
                        "settled": bool(a["steady_state_error"] <= band and a["overshoot"] <= 0.01 * plant.travel_m)})
            print(json.dumps(out[-1]), flush=True)
    return out


def onoff_table(rows: list[dict]) -> str:
    """The on/off rows as a markdown table."""
    out = ["| plant | travel, mm | stated band dx_min, mm | possible | error, mm | overshoot, % | pulses |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    out += [f"| {r['plant']} | {r['travel_m'] * 1e3:.1f} | {r['band_m'] * 1e3:.1f} |"
            f" {'yes' if r['band_m'] < r['travel_m'] else 'no'} | {r['error_m'] * 1e3:.2f} |"
            f" {100 * r['overshoot_fraction']:.2f} | {r['pulses']} |" for r in rows]
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=12, help="plants in the grid")
    ap.add_argument("--seed", type=int, default=3, help="the grid's seed (generated_plants.draw_many)")
    ap.add_argument("--budget", type=int, default=0, help="the limit search's refinement steps (pneumanip limit)")
    ap.add_argument("--no-write", action="store_true", help="print only; leave docs/commissioning.md as it is")
    ap.add_argument("--on-off", action="store_true", help="only the grid with on/off 5/3 valves (no limit search)")
    a = ap.parse_args()
    t0 = time.perf_counter()
    if a.on_off:
        rows = onoff_rows(a.seed, a.n)
        text = onoff_table(rows)
        print(text)
        if not a.no_write:
            doc = DOC.read_text()
            i, j = doc.index(ONOFF_BEGIN) + len(ONOFF_BEGIN), doc.index(ONOFF_END)
            possible = [r for r in rows if r["band_m"] < r["travel_m"]]
            note = (f"\n\n{a.n} plants, `draw_many({a.seed}, {a.n})`, on/off 5/3 valve: "
                    "`python benchmarks/bench_commissioning.py --on-off`. Positioning possible (dx_min under the "
                    f"travel) on {len(possible)}; of those, within the stated band with overshoot at most 1 % of the "
                    f"travel: {sum(r['settled'] for r in possible)}.\n\n")
            DOC.write_text(doc[:i] + note + text + "\n\n" + doc[j:])
        print(json.dumps({"rows": rows, "n": a.n, "seed": a.seed, "wall_s": time.perf_counter() - t0}))
        return
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, plant in enumerate(draw_many(a.seed, a.n)):
            rows.append(measure(plant, Path(tmp) / str(k), a.budget))
            print(rows[-1]["plant"], json.dumps(rows[-1]["controllers"]), flush=True)
    text = table(rows)
    print(text)
    settled = {c: sum(r["controllers"][c]["settled"] for r in rows) for c in CONTROLLERS}
    if not a.no_write:
        doc = DOC.read_text()
        i, j = doc.index(BEGIN) + len(BEGIN), doc.index(END)
        note = (
            f"\n\n{a.n} plants, `draw_many({a.seed}, {a.n})`, limit refinement {a.budget}: "
            "`python benchmarks/bench_commissioning.py` (`make bench`). Into the band with overshoot at most "
            f"1 % of the travel: the default controller on {settled['default']}, `trajectory` on "
            f"{settled['trajectory']}.\n\n"
        )
        DOC.write_text(doc[:i] + note + text + "\n\n" + doc[j:])
    worst = {
        c: max((r["controllers"][c]["ratio"] for r in rows if r["controllers"][c]["ratio"] is not None), default=None)
        for c in CONTROLLERS
    }
    print(
        json.dumps(
            {
                "rows": rows,
                "settled": settled,
                "worst_ratio": worst,
                "n": a.n,
                "seed": a.seed,
                "budget": a.budget,
                "wall_s": time.perf_counter() - t0,
            }
        )
    )


if __name__ == "__main__":
    main()
