"""Commissioning from a record: ``excite``, ``identify``, then ``run --params fit.json`` on a plant whose drive
differs from its file in ways only the record shows.

Oracle: the same move run with the hidden parameters themselves (what the axis does when its controller knows
the true plant), and the hidden values the fit must come back to.
"""

import json
from pathlib import Path

import pytest
from oracles.generated_plants import Plant, write

from pneumanip.cli import main

PLANT = Plant(
    bore_m=0.025, rod_m=0.0, stroke_m=0.3, supply_gauge_pa=6e5, mass_kg=8.0, vertical=False, start_m=0.06, target_m=0.22
)
"""A level 25 mm rodless axis moving 8 kg 160 mm: the middle of the range the generated plants span."""
DETERMINISTIC = ["drives.axis.friction.run_scale_sigma=0", "drives.axis.friction.map_amplitude=0"]
"""The rig's friction without its run-to-run scatter, so the record and the check run see one plant."""


def _hidden(tree) -> dict[str, float]:
    """The rig: friction 1.6 times the file's, viscous twice, valve capacity 0.75 times, leakage 1.5 times."""
    d = tree["drives"]["axis"]
    return {
        "drives.axis.friction.static_n": 1.6 * d.friction.static_n,
        "drives.axis.friction.coulomb_n": 1.6 * d.friction.coulomb_n,
        "drives.axis.friction.viscous_n_s_m": 2.0 * d.friction.viscous_n_s_m,
        "drives.axis.valve.nominal_flow_lpm": 0.75 * d.valve.nominal_flow_lpm,
        "drives.axis.valve.leakage_lpm": 1.5 * d.valve.leakage_lpm,
    }


def _move(capsys, scene: str, *args: str) -> dict:
    assert main(["run", scene, "--json", "--no-progress", *args]) == 0
    return json.loads(capsys.readouterr().out)["axes"]["axis"]


@pytest.mark.slow
def test_excite_identify_run_positions_the_axis_as_the_true_parameters_do(tmp_path: Path, capsys):
    from pneumanip.scenes import get_scene

    scene = str(write(PLANT, tmp_path))
    hidden = _hidden(get_scene(scene).tree())
    rig = [f"{k}={v!r}" for k, v in hidden.items()]
    cmd, data, fit = tmp_path / "commands.csv", tmp_path / "rig.csv", tmp_path / "fit.json"
    assert main(["excite", scene, "--out", str(cmd)]) == 0
    assert (
        main(
            [
                "run",
                scene,
                "--commands",
                str(cmd),
                "--start",  # the file's first three pulses, from the scene's start
                f"axis={PLANT.start_m!r}",
                "--duration",
                "1.66",
                "--trace",
                str(data),
                "--no-progress",
                *[a for p in rig + DETERMINISTIC for a in ("--set", p)],
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "identify",
                scene,
                "--data",
                str(data),
                "--commands",
                str(cmd),
                "--out",
                str(fit),
                "--no-progress",
                *[a for p in DETERMINISTIC for a in ("--set", p)],
            ]
        )
        == 0
    )
    capsys.readouterr()
    doc = json.loads(fit.read_text())
    assert doc["report"]["searches"] == 2 and doc["report"]["balanced"]  # the first search's minimum was a neighbour
    fitted = doc["parameters"]
    for path, value in hidden.items():
        assert fitted[path] == pytest.approx(value, rel=0.05), (path, fitted[path], value)
    true = _move(capsys, scene, *[a for p in rig + DETERMINISTIC for a in ("--set", p)])
    commissioned = _move(capsys, scene, "--params", str(fit), *[a for p in DETERMINISTIC for a in ("--set", p)])
    band = true["settling_band"]
    assert true["steady_state_error"] <= band and commissioned["steady_state_error"] <= band, (true, commissioned)
    assert commissioned["settling_time_s"] == pytest.approx(true["settling_time_s"], rel=0.1), (true, commissioned)
    assert commissioned["overshoot"] <= max(1.1 * true["overshoot"], 0.01 * PLANT.travel_m), (true, commissioned)
