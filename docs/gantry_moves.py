"""The gantry README's table of moves: the limit, and the two-phase, servo and trajectory controllers.

3 s runs, seed 0, nominal plant; the floor is ``pneumanip limit`` (pneumanip/analysis/fastest.py), the
fastest open-loop valve sequence found that arrives and stays within 0.3 mm, and each
controller's settling time is also given as a ratio to it. Prints a Markdown table (paste into
pneumanip/mjcf/gantry/README.md).

    .venv/bin/python docs/gantry_moves.py
"""

from pneumanip.analysis.fastest import find_limit
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene

MOVES = [(0.1, 0.225), (0.2, 0.225), (0.225, 0.2), (0.05, 1.05), (1.05, 0.05), (0.6, 0.85), (0.9, 0.4), (0.3, 0.35)]
CONTROLLERS = ("two-phase", "servo", "trajectory")


def cells(controller: str, start: float, target: float, floor: float | None) -> list[str]:
    r = run(get_scene("gantry"), controller=controller, starts={"x": start}, targets={"x": target}, duration_s=3.0)
    m = r.metrics["x"][0]
    t = m.settling_time_s
    settle = "never" if t is None else f"{t:.2f} s"
    ratio = "-" if t is None or floor is None else f"{t / floor:.2f}"
    return [f"{m.steady_state_error * 1e3:.3f} mm", settle, ratio, f"{m.overshoot * 1e3:.1f} mm",
            f"{r.air_nl[0]:.1f} NL"]


if __name__ == "__main__":
    head = ["move", "floor (limit)"]
    for c in CONTROLLERS:
        head += [f"{c} ss error", "settling 0.3 mm", "/ floor", "overshoot", "air"]
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    for s, t in MOVES:
        lim = find_limit(get_scene("gantry"), s, t)
        floor = lim.time_s
        row = [f"{(t - s) * 1e3:+.0f} mm from {s * 1e3:.0f}", "never" if floor is None else f"{floor:.2f} s"]
        for c in CONTROLLERS:
            row += cells(c, s, t, floor)
        print("| " + " | ".join(row) + " |", flush=True)
