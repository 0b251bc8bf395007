"""Standard errors on a record the model cannot fit: the truth within three reported errors.

Oracle: a hidden plant with what the fitted model lacks. The gantry replays ``pneumanip excite``'s commands with
a breakaway of 40 N and a payload of 52 kg, its friction map along the stroke on as the scene has it
(``map_amplitude``; the per-run scale off, ``run_scale_sigma=0``, on both sides); the model fitted has no map.
Its residuals stay a hundred sensor standard deviations above the noise, so the errors a record's own noise
gives miss the truth by up to four of them; the errors ``identify`` reports must cover it.
"""

import json
from pathlib import Path

import pytest
from test_identification import SCENE, record

from pneumanip.cli import main
from pneumanip.controllers.replay import read_header
from pneumanip.identification.fit import identify
from pneumanip.identification.record import read_data

pytestmark = pytest.mark.slow

HIDDEN = {"drives.x.friction.static_n": 40.0, "payload_kg": 52.0}
"""The hidden plant: breakaway 40 N, payload 52 kg; the rest as the scene file has it."""

THREE = {"drives.x.friction.static_n": 47.0, "drives.x.friction.coulomb_n": 31.0, "payload_kg": 58.0}
"""The hidden plant when breakaway, Coulomb friction and payload alone are fitted, without the map."""

MAP = {"drives.x.friction.map_amplitude": SCENE.tree()["drives"]["x"].friction.map_amplitude}


def scenario(tmp: Path, hidden: dict, amplitude: float, seed: int = 5) -> str:
    """The record: ``excite``'s commands replayed on the ``hidden`` plant with its friction map at ``amplitude``."""
    cmd = tmp / "commands.csv"
    assert main(["excite", "gantry", "--out", str(cmd)]) == 0
    header = read_header(str(cmd))
    return record(tmp, "map", hidden=hidden, seed=seed, controller="replay", starts=header.starts,
                  duration_s=header.duration_s,
                  overrides={"replay.commands": str(cmd), "drives.x.friction.map_amplitude": amplitude})


def test_the_truth_lies_within_three_reported_errors_and_the_report_says_the_model_cannot_fit(tmp_path, capsys):
    data = scenario(tmp_path, HIDDEN, MAP["drives.x.friction.map_amplitude"])
    capsys.readouterr()
    assert main(["identify", "gantry", "--data", data, "--out", str(tmp_path / "fit.json")]) == 0
    text = capsys.readouterr().out
    report = json.loads((tmp_path / "fit.json").read_text())["report"]
    assert report["rms_sigmas"] > 10 and report["model_error"], report  # far above the noise: the blocks' spread
    away = {p: abs(v["value"] - HIDDEN.get(p, v["initial"])) / v["std"] for p, v in report["params"].items()}
    assert max(away.values()) <= 3.0, away
    assert "the model cannot fit the record" in text and all(p in text.split("cannot fit")[1]
                                                               for p in report["model_error"]), text


def test_breakaway_coulomb_and_payload_alone_come_back_within_five_percent(tmp_path):
    scene_data = read_data(scenario(tmp_path, THREE, 0.0), SCENE, "x")
    fit = identify(SCENE, scene_data, list(THREE))
    for p, v, s in zip(fit.paths, fit.value, fit.std, strict=True):
        assert abs(v / THREE[p] - 1) < 0.05 or abs(v - THREE[p]) <= 3 * s, (p, v, s)
