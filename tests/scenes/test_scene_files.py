"""Scenes from TOML files: pneumatic drives on a model of one's own, or on one nobody here wrote."""

import hashlib
import importlib.resources
import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.cli import main
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene
from pneumanip.scenes.file import FileScene

EXAMPLE = Path(__file__).parents[2] / "examples" / "transfer" / "transfer.toml"


def test_the_files_drive_is_the_one_written_by_hand_and_its_actuator_a_motor():
    sc = get_scene(str(EXAMPLE))
    want = PneumaticDrive("slide", "slide", Cylinder(bore_m=0.025, stroke_m=0.3, rod_m=0.01), valve=ProportionalValve(),
                          supply_gauge_pa=6e5, friction=Friction(static_n=15.0, coulomb_n=10.0, viscous_n_s_m=20.0))
    assert sc.tree()["drives"]["slide"] == want
    m = sc.model(sc.tree())
    a = m.actuator("slide")
    assert (m.actuator_gaintype[a.id], m.actuator_biastype[a.id], m.actuator_ctrllimited[a.id]) == (
        mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_NONE, 0)
    assert m.actuator_gainprm[a.id, 0] == 1.0 and np.all(m.actuator_biasprm[a.id] == 0.0)


def test_the_example_settles_as_its_file_says(capsys):
    digest = hashlib.sha256((EXAMPLE.parent / "transfer.xml").read_bytes()).hexdigest()
    assert main(["run", str(EXAMPLE), "--json", "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    m = out["axes"]["slide"]
    assert m["steady_state_error"] <= 0.3e-3 and m["settling_time_s"] is not None and m["settling_time_s"] < 2.0
    assert hashlib.sha256((EXAMPLE.parent / "transfer.xml").read_bytes()).hexdigest() == digest  # untouched


def _gym_scene(tmp_path) -> Path:
    xml = importlib.resources.files("gymnasium") / "envs/mujoco/assets/inverted_pendulum.xml"
    path = tmp_path / "cart.toml"
    path.write_text(f'''
name = "cart"
description = "Gymnasium's inverted pendulum, its cart on a rodless 25 mm cylinder"
model = "{xml}"
timestep_s = "1ms"

[drives.cart]
actuator = "slide"
gear = 1
cylinder = {{ bore_m = "25mm", stroke_m = "2m" }}
length_at_zero_m = "-1m"
friction = {{ static_n = "10N", coulomb_n = "7N", viscous_n_s_m = 10 }}

[axes.cart]
joint = "slider"
range = ["-0.9m", "0.9m"]
band = "1mm"

[task]
target = {{ cart = "0.3m" }}
controller = "servo"
duration_s = "2s"

[set]  # the servo's gantry gains scaled to the 15 kg cart and pole (the loop gain goes with 1/mass)
"servo.kp_ma_per_m" = 20000
"servo.kv_ma_s_per_m" = 4000
"servo.kf_ma_per_n" = 3.0
"servo.ki_ma_per_m_s" = 3600
''')
    return path


def test_a_published_mjcf_gets_a_pneumatic_drive_from_a_file_run_swept_and_recorded(tmp_path, capsys):
    """Gymnasium's inverted pendulum (a package nobody here wrote): its cart on a pneumatic cylinder.

    Its motor (gear 100, control-limited) becomes the piston's force actuator, its 20 ms step 1 ms.
    """
    pytest.importorskip("gymnasium")
    path = _gym_scene(tmp_path)
    sc = get_scene(str(path))
    m = sc.model(sc.tree())
    assert m.actuator_gear[m.actuator("slide").id, 0] == 1.0 and sc.timestep(sc.tree()) == 1e-3
    r = run(sc, duration_s=1.0)
    assert r.error is None and r.position[-1, 0, 0] > 0.1  # it moved towards 0.3 m
    capsys.readouterr()
    assert main(["run", str(path), "--rrd", str(tmp_path / "cart.rrd"), "--no-progress"]) == 0
    assert (tmp_path / "cart.rrd").stat().st_size > 0
    assert main(["sweep", str(path), "--n", "2", "--out", str(tmp_path / "s.jsonl"),
                 "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "warning" not in err.lower()  # the conversion is a note, once; MuJoCo warned of nothing


BAD = [
    ('name = "x"\nmodel = "transfer.xml"\n[drives]\n[axes]\n[task]\nfoo = 1\n', r"unknown key 'foo'"),
    ('name = "x"\nmodell = "transfer.xml"\n', r"unknown key 'modell' .*did you mean 'model'"),
    ('name = "x"\nmodel = "nope.xml"\n[drives]\n[axes]\n[task]\n', r"model 'nope.xml' not found"),
    ("DRIVE", r"actuator 'slid' not in transfer.xml \(actuators: slide\).*did you mean 'slide'"),
    ("JOINT", r"joint 'slid' not in transfer.xml \(joints: slide\)"),
    ("STROKE", r"puts the piston at 0.01..0.29 m, outside the cylinder's stroke 0..0.1 m"),
    ("VALVE", r"valve kind 'servo' is not one of proportional, on-off, on-off-2"),
    ("FIELD", r"unknown parameter 'drives.slide.supply_gauge'"),
    ("WITHOUT", r"no body or geom 'slid' to leave out.*did you mean 'slide'"),
    ("WITHOUT-TYPE", r"without must be a list of body or geom names, got 'slide'"),
    ("SLEEP-TYPE", r"sleep must be true or false \(MuJoCo's island sleeping\), got 'yes'"),
    ("UNUSED", r"\[drives.spare\]: leaves out actuator and no axis uses it"),
    ("TAKEN", r"the one on joint 'slide', 'slide', is already the actuator of drive 'slide' \(allowed: one drive per actuator\)"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_a_bad_scene_file_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    good = EXAMPLE.read_text()
    text = {"DRIVE": good.replace('actuator = "slide"', 'actuator = "slid"'),
            "JOINT": good.replace('joint = "slide"', 'joint = "slid"'),
            "STROKE": good.replace('stroke_m = "300mm"', 'stroke_m = "100mm"'),
            "VALVE": good.replace('kind = "proportional"', 'kind = "servo"'),
            "FIELD": good.replace('supply_gauge_pa = "6bar"', 'supply_gauge = "6bar"'),
            "WITHOUT": good.replace('model = "transfer.xml"', 'model = "transfer.xml"\nwithout = ["slid"]'),
            "WITHOUT-TYPE": good.replace('model = "transfer.xml"', 'model = "transfer.xml"\nwithout = "slide"'),
            "SLEEP-TYPE": good.replace('model = "transfer.xml"', 'model = "transfer.xml"\nsleep = "yes"'),
            "UNUSED": good.replace("[axes.slide]", '[drives.spare]\ncylinder = { bore_m = "25mm", stroke_m = "1m" }\n'
                                   "[axes.slide]"),
            "TAKEN": good.replace("[axes.slide]", '[drives.spare]\ncylinder = { bore_m = "25mm", stroke_m = "1m" }\n'
                                  "[axes.slide]").replace('drive = "slide"', 'drive = "spare"'),
            }.get(text, text)
    (tmp_path / "transfer.xml").write_bytes((EXAMPLE.parent / "transfer.xml").read_bytes())
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err


@pytest.mark.parametrize("sleep, flag", [("", False), ("sleep = true", True), ("sleep = false", False)])
def test_a_files_sleep_sets_mujocos_island_sleeping_in_its_model(tmp_path, sleep, flag):
    """The key against the compiled model's own flag (``mjENBL_SLEEP``); without it, the MJCF's (off here)."""
    (tmp_path / "transfer.xml").write_bytes((EXAMPLE.parent / "transfer.xml").read_bytes())
    path = tmp_path / "s.toml"
    path.write_text(EXAMPLE.read_text().replace('model = "transfer.xml"', f'model = "transfer.xml"\n{sleep}'))
    scene = FileScene(str(path))
    assert bool(scene.model(scene.tree()).opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP) == flag


def _reacher_scene(tmp_path) -> Path:
    """Gymnasium's reacher, whose two motors are unnamed: its elbow on a 16 mm cylinder through its unnamed motor,
    its target's slide (no actuator) on a 10 mm one; neither drive names an actuator."""
    xml = importlib.resources.files("gymnasium") / "envs/mujoco/assets/reacher.xml"
    path = tmp_path / "reach.toml"
    path.write_text(f'''
name = "reach"
model = "{xml}"
timestep_s = "1ms"

[drives.elbow]
gear = 0.05
cylinder = {{ bore_m = "16mm", stroke_m = "100mm" }}
length_at_zero_m = "-50mm"

[drives.mark]
cylinder = {{ bore_m = "10mm", stroke_m = "540mm" }}
length_at_zero_m = "-270mm"

[axes.elbow]
joint = "joint1"
range = ["-1", "1"]
band = "0.5deg"

[axes.mark]
joint = "target_x"
range = ["-0.25m", "0.25m"]

[task]
target = {{ elbow = "0.5" }}
duration_s = "2s"
''')
    return path


def _transmission(m: mujoco.MjModel, actuator: str) -> np.ndarray:
    """The joint forces MuJoCo's own transmission makes of a unit control on ``actuator`` (nv,)."""
    d = mujoco.MjData(m)
    d.ctrl[m.actuator(actuator).id] = 1.0
    mujoco.mj_forward(m, d)
    return d.qfrc_actuator.copy()


def test_drives_that_name_no_actuator_bind_to_the_unnamed_motor_on_their_joint_or_to_the_joint_alone(tmp_path,
                                                                                                     capsys):
    """Oracle: MuJoCo's transmission. A unit force on the drive's actuator is the gear on its joint's dof and
    nothing on any other; the reacher's other unnamed motor is left as the file has it."""
    pytest.importorskip("gymnasium")
    sc = get_scene(str(_reacher_scene(tmp_path)))
    drives = sc.tree()["drives"]
    assert (drives["elbow"].actuator, drives["mark"].actuator) == ("joint1", "target_x")
    m = sc.model(sc.tree())
    assert m.nu == 3  # the reacher's two motors and one added on target_x
    for actuator, joint, gear in (("joint1", "joint1", 0.05), ("target_x", "target_x", 1.0)):
        want = np.zeros(m.nv)
        want[m.jnt_dofadr[m.joint(joint).id]] = gear
        assert np.allclose(_transmission(m, actuator), want, rtol=0, atol=1e-12), actuator
    other = next(i for i in range(m.nu) if m.actuator_trnid[i, 0] == m.joint("joint0").id)
    assert m.actuator(other).name == "" and m.actuator_gear[other, 0] == 200.0 and m.actuator_ctrllimited[other]
    err = capsys.readouterr().err
    assert "drive 'elbow' names no actuator: it drives joint 'joint1' through its unnamed actuator" in err
    assert "drive 'mark' names no actuator: it drives joint 'target_x' through a motor added on it" in err


SLIDE_ALONE = """<mujoco model="bare">
  <option timestep="0.001"/>
  <worldbody>
    <body name="carriage">
      <joint name="x" type="slide" axis="1 0 0" range="0 0.2"/>
      <geom type="box" size="0.05 0.05 0.02" mass="2"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_a_drive_on_a_model_with_no_actuator_positions_its_joint(tmp_path):
    """A 2 kg carriage whose MJCF has no actuator at all, on a 16 mm cylinder with the servo's gains from the plant.

    Oracle: the axis' band."""
    (tmp_path / "bare.xml").write_text(SLIDE_ALONE)
    (tmp_path / "bare.toml").write_text('''
name = "bare"
model = "bare.xml"

[drives.x]
cylinder = { bore_m = "16mm", stroke_m = "200mm" }

[axes.x]
range = ["0mm", "200mm"]
band = "0.3mm"

[task]
start = { x = "20mm" }
target = { x = "120mm" }
duration_s = "2s"
''')
    r = run(get_scene(str(tmp_path / "bare.toml")), duration_s=2.0)
    m = r.metrics["x"][0]
    assert r.error is None and m.steady_state_error <= 0.3e-3 and m.settling_time_s is not None, m
