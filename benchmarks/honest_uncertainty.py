"""Standard errors against the truth on a plant the model cannot fit exactly (not a test).

The gantry replays ``pneumanip excite``'s commands on a plant with a hidden breakaway of 40 N and a payload of
52 kg, its friction map along the stroke on as the scene has it (``map_amplitude``) and the per-run scale off
(``run_scale_sigma=0``, on both sides); the model fitted has no map. Prints each parameter of the default fit, its
reported standard error, the truth, how many errors away the truth lies, and which errors the spread of the record's
segments set (``Fit.model_error``). With ``three``: breakaway, Coulomb and payload alone fitted on a plant without the
map, hidden 47 N, 31 N and 58 kg.

    PYTHONPATH=. .venv/bin/python benchmarks/honest_uncertainty.py [three] [--seed N]

``--seed`` (default 5) seeds the plant's run (its friction map's draw) and the sensors' noise.
"""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests" / "identification"))

from test_identification import SCENE, record  # noqa: E402

from pneumanip.cli import main  # noqa: E402
from pneumanip.identification.fit import identify  # noqa: E402
from pneumanip.identification.record import read_data  # noqa: E402

HIDDEN = {"drives.x.friction.static_n": 40.0, "payload_kg": 52.0}
"""The hidden plant: breakaway 40 N, payload 52 kg; the rest as the scene file has it."""


THREE = {"drives.x.friction.static_n": 47.0, "drives.x.friction.coulomb_n": 31.0, "payload_kg": 58.0}
"""The hidden plant of ``three``, without the map."""


def scenario(tmp: Path, hidden: dict, amplitude: float, seed: int) -> str:
    """The record: ``excite``'s commands replayed on the ``hidden`` plant with its friction map at ``amplitude``."""
    cmd = tmp / "commands.csv"
    assert main(["excite", "gantry", "--out", str(cmd)]) == 0
    text = cmd.read_text()
    start = float(text.split("start x=")[1].split(",")[0])
    t_end = float(text.split("duration ")[1].split(" s")[0])
    return record(tmp, "map", hidden=hidden, seed=seed, controller="replay", starts={"x": start}, duration_s=t_end,
                  overrides={"replay.commands": str(cmd), "drives.x.friction.map_amplitude": amplitude})


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", choices=["default", "three"], default="default",
                    help="the default fit on the map's record, or breakaway, Coulomb and payload without the map")
    ap.add_argument("--seed", type=int, default=5, help="the friction map's draw and the sensors' noise")
    args = ap.parse_args()
    three, seed = args.case == "three", args.seed
    hidden = THREE if three else HIDDEN
    amplitude = 0.0 if three else SCENE.tree()["drives"]["x"].friction.map_amplitude
    data = read_data(scenario(Path(tempfile.mkdtemp()), hidden, amplitude, seed), SCENE, "x")
    t0 = time.perf_counter()
    fit = identify(SCENE, data, list(THREE) if three else None)
    wall = time.perf_counter() - t0
    print(f"{data.t[-1]:.1f} s record: fitted in {wall:.1f} s, {fit.evaluations} simulations, residual "
          f"{fit.rms_position_m * 1e3:.3f} mm, {fit.rms_sigmas:.1f} sensor sigmas; at bound {fit.at_bound}, "
          f"unseen {fit.unseen}, the blocks' spread sets {fit.model_error}")
    for p, v, s, s0, i in zip(fit.paths, fit.value, fit.std, fit.std_sandwich, fit.initial, strict=True):
        truth = hidden.get(p, i)
        print(f"  {p:42s} {v:11.5g} +- {s:8.2g}  truth {truth:11.5g}  ({abs(v - truth) / s:5.2f} errors; "
              f"{abs(v - truth) / s0:5.2f} of the sandwich's {s0:8.2g})")
