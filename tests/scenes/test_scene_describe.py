"""``pneumanip scenes --describe`` and ``--export``.

Oracles: every parameter ``--describe`` prints, typed back as ``--set PATH=TEXT``, gives the tree's own
value (the text is what ``--set`` reads); its meaning is the owning dataclass's docstring; an exported
gantry run through the scene-file route gives bit-equal metrics to the built-in scene's.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pneumanip.cli import main
from pneumanip.params.config import get_path
from pneumanip.scenes import get_scene

ROOT = Path(__file__).parents[2]


def _json(args, capsys) -> dict:
    assert main([*args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("name", ["gantry", "tsiclon", str(ROOT / "examples" / "lift" / "lift.toml")],
                         ids=["gantry", "tsiclon", "lift.toml"])
def test_every_described_default_is_what_set_reads_back(name, capsys):
    info = _json(["scenes", "--describe", name], capsys)
    scene = get_scene(name)
    tree = scene.tree()
    assert [p["path"] for p in info["parameters"]] == scene.parameter_paths()
    for p in info["parameters"]:
        value = get_path(tree, p["path"])
        if isinstance(value, (bool, str)) or value is None or p["text"] == "":
            continue
        back = get_path(scene.configure({p["path"]: p["text"] if not p["text"].startswith("[")
                                         else json.loads(re.sub(r"([0-9.e+-]+)([a-zA-Z]*)", r'"\1\2"', p["text"]))}),
                        p["path"])
        assert back == pytest.approx(value, rel=1e-5, abs=1e-12), p
    assert {c["name"] for c in info["controllers"] if c["default"]} == {scene.default_controller}


def test_describe_gives_each_axis_drive_and_parameter_its_source(capsys):
    info = _json(["scenes", "--describe", "gantry"], capsys)
    params = {p["path"]: p for p in info["parameters"]}
    assert params["drives.x.cylinder.bore_m"]["text"] == "25mm"
    assert "piston diameter" in params["drives.x.cylinder.bore_m"]["doc"]
    assert "MPYE" in params["drives.x.valve.nominal_flow_lpm"]["doc"]  # a data sheet named
    assert "seed's 46" in params["payload_kg"]["doc"]  # the scene's own parameter, documented by the scene
    # the y axis' lines are the scene's 0.5 m, not the class default the docstring describes: said so
    assert params["drives.y.tube_a.length_m"]["doc"].startswith("[this scene's value; Tube's default is 1.0]")
    x = info["axes"][0]
    assert (x["name"], x["unit"], x["range"], x["band"], x["encoder_resolution"]) == ("x", "m", [0.0, 1.2], 3e-4, 2e-5)
    assert info["drives"][4]["valve"] == "on-off-2" and info["drives"][0]["bore_m"] == 0.025
    assert main(["scenes", "--describe", "gantry"]) == 0
    text = capsys.readouterr().out
    assert "trajectory (default)" in text and "drives.x.cylinder.bore_m" in text and "= 25mm" in text


@pytest.mark.parametrize("args, message", [
    (["scenes", "--describe", "gantri"], r"unknown scene 'gantri' \(scenes: .*did you mean 'gantry'"),
    (["scenes", "--describe", "examples/lift/lfit.toml"], r"scene file 'examples/lift/lfit.toml' not found "
                                                            r"\(scene files there: .*lift.toml\).*did you mean"),
    (["scenes", "--describe", "nowhere/x.toml"], r"not found \(no folder 'nowhere'\)"),
    (["scenes", "--export", "gantry-pick"], r"cannot be written as a scene file: its task is a program"),
    (["scenes", "--export", "tsiclon"], r"its parameters observer\.\* \(the lqr-observer's Kalman filter"),
    (["scenes", "--export", "examples/lift/lift.toml"], r"is a scene file already"),
    (["scenes", "-o", "x.toml"], r"-o/--output names the file --export writes"),
    (["scenes", "--describe", "gantry", "--export", "gantry"], r"not allowed with argument"),
])
def test_a_bad_scene_name_or_export_is_one_line_and_exit_2(args, message, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err


def test_the_listing_imports_neither_python_control_nor_scipy_signal():
    """``pneumanip scenes`` stays light: what it imports, by ``python -X importtime``."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-m", "pneumanip", "scenes"], capture_output=True,
                         text=True, cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": ""}, check=True)
    modules = {line.rsplit("|", 1)[-1].strip() for line in out.stderr.splitlines() if line.startswith("import time:")}
    assert "pneumanip.registry" in modules and "gantry" in out.stdout
    assert not {m for m in modules if m == "control" or m.startswith(("control.", "scipy.signal", "matplotlib"))}


@pytest.mark.parametrize("controller", [None, "trajectory"])
def test_the_exported_gantry_runs_bit_equal_to_the_built_in_scene(controller, tmp_path, capsys):
    path = tmp_path / "gantry.toml"
    assert main(["scenes", "--export", "gantry", "-o", str(path)]) == 0
    assert capsys.readouterr().err == ""
    args = ["--duration", "1", *(["--controller", controller] if controller else [])]
    want = _json(["run", "gantry", *args, "--no-progress"], capsys)
    got = _json(["run", str(path), *args, "--no-progress"], capsys)
    for k in ("wall_s", "realtime_factor"):
        want.pop(k), got.pop(k)
    assert got == want
    assert want["axes"]["x"]["final"] != want["axes"]["x"]["target"]  # a move that ran, not two empty runs
