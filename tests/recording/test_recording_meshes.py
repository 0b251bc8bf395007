"""Mesh geoms in a recording: the vertices and faces MuJoCo compiled, logged once under the geom's entity.

A carriage whose body is a mesh (a tetrahedron written here as OBJ, off its own centre, with a non-uniform
``scale`` on the asset) rides a slide joint on a pneumatic drive from a TOML scene file. Oracles: MuJoCo's
compiled ``mesh_vert`` and ``mesh_face`` (what is read back from the ``.rrd``), and the OBJ file itself: the
logged vertices, posed by the geom's logged frame, are the file's vertices times the scale at the geom's
position, so their bounding box is the file's extents times the scale.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pneumanip.recording import read_entity_paths, read_static
from pneumanip.recording.geometry import machine_bounds
from pneumanip.scenes import get_scene

OBJ_VERTICES = np.array([[0, 0, 0], [4, 0, 0], [0, 2, 0], [0, 0, 1]], float)  # asymmetric: MuJoCo rotates it
OBJ_FACES = [(1, 3, 2), (1, 2, 4), (1, 4, 3), (2, 3, 4)]  # 1-based, outward
SCALE = np.array([0.1, 0.2, 0.3])
GEOM_POS = np.array([-0.2, -0.04, -0.03])
ROOT = Path(__file__).parents[2]

XML = """<mujoco model="meshcart">
  <compiler angle="radian" meshdir="."/>
  <option timestep="0.001"/>
  <asset><mesh name="wedge" file="wedge.obj" scale="{scale}"/></asset>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="rail" type="box" pos="0.15 -0.08 0.05" size="0.25 0.03 0.03" rgba="0.5 0.5 0.55 1"/>
    <body name="cart" pos="0 0 0.1">
      <joint name="slide" type="slide" axis="1 0 0" range="0 0.3"/>
      <geom name="wedge" type="mesh" mesh="wedge" pos="{pos}" mass="12" rgba="0.2 0.6 0.9 1"/>
    </body>
  </worldbody>
  <actuator><motor name="slide" joint="slide"/></actuator>
  <keyframe><key name="home" qpos="0.05"/></keyframe>
</mujoco>
"""

TOML = """name = "meshcart"
model = "meshcart.xml"

[drives.slide]
actuator = "slide"
cylinder = { bore_m = "25mm", stroke_m = "300mm", rod_m = "10mm" }
valve = { kind = "proportional" }
supply_gauge_pa = "6bar"
friction = { static_n = "15N", coulomb_n = "10N", viscous_n_s_m = 20 }

[axes.slide]
joint = "slide"
drive = "slide"
range = ["10mm", "290mm"]
band = "0.3mm"
encoder = { resolution_m = "20um" }

[task]
start = { slide = "50mm" }
target = { slide = "200mm" }
controller = "servo"
duration_s = "2s"

[set]
"servo.kp_ma_per_m" = 16950
"servo.kv_ma_s_per_m" = 3250
"servo.kf_ma_per_n" = 2.5
"servo.ki_ma_per_m_s" = 3000
"""


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """``(scene file, recording, stdout, stderr)`` of the mesh carriage's 2 s move, ``pneumanip run --rrd``."""
    d = tmp_path_factory.mktemp("mesh")
    with open(d / "wedge.obj", "w") as f:
        f.writelines(f"v {x:g} {y:g} {z:g}\n" for x, y, z in OBJ_VERTICES)
        f.writelines(f"f {a} {b} {c}\n" for a, b, c in OBJ_FACES)
    (d / "meshcart.xml").write_text(XML.format(scale=" ".join(map(str, SCALE)), pos=" ".join(map(str, GEOM_POS))))
    (d / "meshcart.toml").write_text(TOML)
    rrd = d / "run.rrd"
    # its own process, so that everything written to stderr (rerun's native log too) is seen
    p = subprocess.run([sys.executable, "-W", "always", "-m", "pneumanip", "run", str(d / "meshcart.toml"),
                        "--rrd", str(rrd), "--no-progress", "--json"], cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=600)
    assert p.returncode == 0, p.stderr
    return d / "meshcart.toml", rrd, p.stdout, p.stderr


def test_recording_a_model_with_meshes_warns_nothing(recorded):
    _, rrd, out, err = recorded
    assert err == "", err  # no Python warning (-W always), nothing from the recorder or rerun's own log
    assert json.loads(out)["warnings"] == []
    assert rrd.stat().st_size > 0


def test_the_mesh_read_back_is_the_compiled_one(recorded):
    toml, rrd, _, _ = recorded
    scene = get_scene(str(toml))
    model = scene.model(scene.tree())
    mesh = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MESH, "wedge")
    v0, nv, f0, nf = (int(a[mesh]) for a in (model.mesh_vertadr, model.mesh_vertnum, model.mesh_faceadr,
                                             model.mesh_facenum))
    vertices, faces, normals = read_static(rrd, "world/cart/wedge", ["Mesh3D:vertex_positions",
                                                                     "Mesh3D:triangle_indices", "Mesh3D:vertex_normals"])
    assert np.array_equal(vertices, model.mesh_vert[v0 : v0 + nv])  # float32 both, bit for bit
    assert np.array_equal(faces, model.mesh_face[f0 : f0 + nf])
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-6)
    # MuJoCo moved the mesh to its own centre and axes: the vertices are not the file's
    assert not np.allclose(np.sort(vertices, axis=0), np.sort(OBJ_VERTICES * SCALE, axis=0), atol=1e-3)


def test_the_mesh_posed_in_its_logged_frame_is_the_obj_times_its_scale(recorded):
    toml, rrd, _, _ = recorded
    (vertices,) = read_static(rrd, "world/cart/wedge", ["Mesh3D:vertex_positions"])
    translation, quaternion = read_static(rrd, "world/cart/wedge", ["Transform3D:translation",
                                                                   "Transform3D:quaternion"])
    x, y, z, w = quaternion[0]
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.array([w, x, y, z], float))
    in_body = translation[0] + vertices.astype(float) @ rot.reshape(3, 3).T
    want = OBJ_VERTICES * SCALE + GEOM_POS
    np.testing.assert_allclose(in_body, want, atol=1e-6)  # the same vertices, in the file's order
    np.testing.assert_allclose(in_body.max(axis=0) - in_body.min(axis=0), np.ptp(OBJ_VERTICES, axis=0) * SCALE,
                               atol=1e-6)


def test_the_mesh_is_logged_once_static(recorded):
    from rerun.chunk import RrdReader

    toml, rrd, _, _ = recorded
    assert "world/cart/wedge" in read_entity_paths(rrd)
    chunks = [c for c in RrdReader(rrd).stream() if "Mesh3D:vertex_positions" in c.to_record_batch().schema.names]
    assert len(chunks) == 1 and chunks[0].entity_path.lstrip("/") == "world/cart/wedge"
    assert list(RrdReader(rrd).stream().filter(content="/world/cart/wedge", is_static=True)) != []
    assert list(RrdReader(rrd).stream().filter(content="/world/cart/wedge", has_timeline="sim_time")) == []


def test_the_machine_bounds_take_the_mesh_vertices_exactly():
    xml = XML.replace('file="wedge.obj"', 'vertex="{}"'.format(" ".join(map(str, OBJ_VERTICES.ravel()))))
    xml = xml.format(scale=" ".join(map(str, SCALE)), pos=" ".join(map(str, GEOM_POS)))
    model = mujoco.MjModel.from_xml_string(xml.replace('<geom name="rail"', '<geom name="rail" group="4"'))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    lo, hi = machine_bounds(model, data)
    body = np.array([0.0, 0.0, 0.1])  # the cart at qpos 0
    np.testing.assert_allclose(lo, body + GEOM_POS, atol=1e-6)
    np.testing.assert_allclose(hi, body + GEOM_POS + np.ptp(OBJ_VERTICES, axis=0) * SCALE, atol=1e-6)
