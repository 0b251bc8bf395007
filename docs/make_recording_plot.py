"""Make docs/gantry_recording.png: the gantry's 125 mm X move under the seed's two-phase controller and the
servo, read back from the runs' .rrd recordings, at the scale where the servo's accuracy shows.

Panels: position and target (mm); the error target - position on a scale linear inside a few settling
bands and logarithmic beyond (pneumanip.plots' error axis), so the two-phase controller's 170 mm
overshoot and the servo's tens of micrometres read on one axis, with the 0.3 mm band; the X chamber
pressures of both runs (bar abs). Prints the numbers the README's caption quotes.

Needs matplotlib (the ``plot`` extra). Run: .venv/bin/python docs/make_recording_plot.py
"""

import os
import tempfile

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pneumanip.episode.loop import run
from pneumanip.plots import error_ticks, fmt_error
from pneumanip.recording import RerunRecorder, read_scalars
from pneumanip.scenes import get_scene

HERE = os.path.dirname(os.path.abspath(__file__))
DURATION_S = 3.0
BAND_M = get_scene("gantry").axis("x").band


def main() -> None:
    fig = Figure(figsize=(10, 8.4), dpi=110, layout="constrained")
    ax_x, ax_e, ax_p = fig.subplots(3, 1, sharex=True, height_ratios=[3, 4, 2])
    with tempfile.TemporaryDirectory() as d:
        for controller, colour in (("two-phase", "tab:red"), ("servo", "tab:blue")):
            rrd = os.path.join(d, f"{controller}.rrd")
            result = run(get_scene("gantry"), controller=controller, duration_s=DURATION_S, recorder=RerunRecorder(rrd))
            m = result.metrics["x"][0]
            t, x = read_scalars(rrd, "axes/x/position")
            _, r = read_scalars(rrd, "axes/x/target")
            _, e = read_scalars(rrd, "axes/x/error")
            _, v = read_scalars(rrd, "axes/x/velocity")
            settle = "never settles" if m.settling_time_s is None else f"settled in {m.settling_time_s:.2f} s"
            label = (f"{controller}: steady state {fmt_error(m.steady_state_error, 'm')}, {settle}, "
                     f"overshoot {fmt_error(m.overshoot, 'm')}")
            ax_x.plot(t, x * 1e3, color=colour, lw=1.8, label=controller)
            ax_e.plot(t, e * 1e6, color=colour, lw=1.6, label=label)
            if controller == "two-phase":
                _, phase = read_scalars(rrd, "controllers/x/phase")
                k = int(np.argmax(phase > 1.5))  # the switch to phase 2, latched
                ax_x.plot(t[k], x[k] * 1e3, "o", color=colour, ms=6)
                ax_x.annotate(f"phase 2 from {x[k] * 1e3:.0f} mm at {v[k]:.2f} m/s:\nthe valve near null, "
                              "nothing brakes the carriage", (t[k], x[k] * 1e3), xytext=(12, -34),
                              textcoords="offset points", fontsize=9, color=colour)
                print(f"two-phase: phase 2 at t = {t[k]:.3f} s, x = {x[k] * 1e3:.1f} mm, v = {v[k]:.3f} m/s; "
                      f"peak {x.max() * 1e3:.1f} mm")
            _, pa = read_scalars(rrd, "drives/x/pressure_a")
            _, pb = read_scalars(rrd, "drives/x/pressure_b")
            ax_p.plot(t, pa * 1e-5, color=colour, lw=1.2, label=f"{controller} chamber A")
            ax_p.plot(t, pb * 1e-5, color=colour, lw=1.2, ls="--", label=f"{controller} chamber B")
            print(label)
    ax_x.axhline(r[0] * 1e3, color="0.4", lw=1.0, ls=":", label="target 225 mm")
    ax_x.set_ylabel("X position (mm)")
    ax_x.set_title("gantry, 125 mm X move, 46 kg, 6 bar: read back from the runs' .rrd recordings", fontsize=10)
    ax_x.legend(fontsize=9, loc="lower right")
    b = BAND_M * 1e6
    ax_e.axhspan(-b, b, color="tab:green", alpha=0.15, lw=0)
    for y in (-b, b):
        ax_e.axhline(y, color="tab:green", lw=1.0)
    ax_e.plot([], [], color="tab:green", lw=1.0, label=f"settling band ±{fmt_error(BAND_M, 'm')}")
    ax_e.set_yscale("symlog", linthresh=b, linscale=2.0)
    ax_e.set_ylim(-3e5, 3e5)
    ax_e.yaxis.set_major_formatter(error_ticks("m", 1e6))
    ax_e.set_ylabel("error = target - position")
    ax_e.legend(fontsize=9, loc="upper right")
    ax_p.set_ylabel("X pressure (bar abs)")
    ax_p.set_ylim(0, 8)
    ax_p.set_xlabel("simulated time (s)")
    ax_p.legend(fontsize=8, ncols=2, loc="lower right")
    for ax in (ax_x, ax_e, ax_p):
        ax.grid(alpha=0.3)
    FigureCanvasAgg(fig)
    fig.savefig(os.path.join(HERE, "gantry_recording.png"))


if __name__ == "__main__":
    main()
