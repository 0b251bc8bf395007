"""Tests of the MJCF models in ``pneumanip/mjcf``.

Smoke tests in the style of MuJoCo Menagerie (every file compiles on its own,
every scene steps under random control without a warning) carry ``smoke`` in
their names. The others each have an independent oracle: the seed paper's
figures (46 kg moved by the X axis), Newton's law about a fixed axis
(``I phi'' = l F``), the parallel-axis theorem, statics (``F = -m g``) or the
closed form of MuJoCo's semi-implicit Euler step.
"""

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from pneumanip import mjcf

XMLS = sorted(mjcf.ROOT.glob("*/*.xml"))
SCENES = sorted(mjcf.ROOT.glob("*/scene.xml"))

# Random-control amplitudes for the smoke test, N (piston forces), per actuator:
# large slides +-300 N (the X cylinder gives 295 N at 6 bar), small axes less.
CTRL_AMPLITUDE_N = {"x": 300.0, "y": 200.0, "z": 300.0, "rot": 50.0, "grip": 20.0, "arm": 300.0}

LEVER_M = 0.03  # Tsiclon pinion radius l (tsiclon/README.md)
PINION_ROT_M = 0.01  # gantry rotary pinion radius (gantry/README.md)
X_MOVING_MASS_KG = 46.0  # seed, section 3.1: "the payload moved by this cylinder is 46 kg"


def _ids(paths):
    return [f"{p.parent.name}/{p.name}" for p in paths]


def _home(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, n: int) -> set[str]:
    return {mujoco.mj_id2name(model, obj, i) for i in range(n)} - {None, ""}


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    return {
        mujoco.mjtWarning(i).name: data.warning[i].number
        for i in range(len(data.warning))
        if data.warning[i].number
    }


@pytest.fixture(scope="module")
def tsiclon() -> mujoco.MjModel:
    return mjcf.load("tsiclon")


@pytest.fixture(scope="module")
def gantry() -> mujoco.MjModel:
    return mjcf.load("gantry")


# --- smoke tests: every file ------------------------------------------------------------------


def test_smoke_the_robot_folders_are_there():
    folders = {p.parent.name for p in XMLS}
    assert {"tsiclon", "gantry"} <= folders
    assert {p.parent.name for p in SCENES} >= {"tsiclon", "gantry"}


@pytest.mark.parametrize("path", XMLS, ids=_ids(XMLS))
def test_smoke_compiles_on_its_own(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nbody > 1
    assert model.opt.timestep == 0.001


@pytest.mark.parametrize("path", SCENES, ids=_ids(SCENES))
def test_smoke_scene_includes_the_robot(path):
    includes = [e.get("file") for e in ET.parse(path).getroot().iter("include")]
    assert includes, f"{path} includes no robot file"
    scene = mujoco.MjModel.from_xml_path(str(path))
    for file in includes:
        robot_path = path.parent / file
        assert robot_path.is_file(), f"{path} includes {file}, which is not in {path.parent}"
        robot = mujoco.MjModel.from_xml_path(str(robot_path))
        for obj, n in [
            (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
            (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
            (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
            (mujoco.mjtObj.mjOBJ_SITE, "nsite"),
            (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor"),
        ]:
            missing = _names(robot, obj, getattr(robot, n)) - _names(scene, obj, getattr(scene, n))
            assert not missing, f"{path.name} lacks {obj.name} {sorted(missing)} of {file}"


@pytest.mark.parametrize("path", SCENES, ids=_ids(SCENES))
def test_smoke_scene_loads_from_its_own_directory(path, monkeypatch, tmp_path):
    # what `python -m mujoco.viewer --mjcf=scene.xml` does, run from the folder and from elsewhere
    monkeypatch.chdir(path.parent)
    here = mujoco.MjModel.from_xml_path("scene.xml")
    monkeypatch.chdir(tmp_path)
    elsewhere = mujoco.MjModel.from_xml_path(str(path))
    assert here.nq == elsewhere.nq and here.nbody == elsewhere.nbody


@pytest.mark.parametrize("path", XMLS, ids=_ids(XMLS))
@pytest.mark.parametrize("control", ["random", "zero"])
def test_smoke_steps_one_second_without_warnings(path, control):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = _home(model)
    names = [model.actuator(i).name for i in range(model.nu)]
    amplitude = np.array([CTRL_AMPLITUDE_N[n] for n in names])
    assert not model.actuator_ctrllimited.any(), "pneumatic motors must not be ctrllimited"
    rng = np.random.default_rng(20240611)
    nstep = round(1.0 / model.opt.timestep)
    for _ in range(nstep):
        if control == "random":
            data.ctrl[:] = rng.uniform(-amplitude, amplitude)
        mujoco.mj_step(model, data)
    assert _warnings(data) == {}
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


# --- Tsiclon angle manipulator (seed, section 2) ----------------------------------------------


def test_tsiclon_hinge_axis_is_vertical(tsiclon):
    data = _home(tsiclon)
    np.testing.assert_array_equal(data.joint("arm").xaxis, [0.0, 0.0, 1.0])
    assert np.linalg.norm(tsiclon.opt.gravity[:2]) == 0.0


@pytest.mark.parametrize("phi0", [0.0, 0.7, -1.2])
def test_tsiclon_gravity_gives_no_torque(tsiclon, phi0):
    # oracle: a vertical hinge axis is parallel to gravity, so no torque about it at any phi
    data = _home(tsiclon)
    data.joint("arm").qpos[0] = phi0
    for _ in range(1000):
        mujoco.mj_step(tsiclon, data)
    assert abs(data.joint("arm").qpos[0] - phi0) < 1e-12
    assert abs(data.joint("arm").qvel[0]) < 1e-12


def test_tsiclon_gear_is_the_lever(tsiclon):
    # oracle: Newton about a fixed axis, I phi'' = l F, and MuJoCo's Euler step
    # v_N = N dt phi'' for a constant acceleration
    F = 200.0
    data = _home(tsiclon)
    data.actuator("arm").ctrl[0] = F
    mujoco.mj_forward(tsiclon, data)
    M = np.zeros((tsiclon.nv, tsiclon.nv))
    mujoco.mj_fullM(tsiclon, data, M)
    I_zz = M[0, 0]
    assert data.qacc[0] == pytest.approx(LEVER_M * F / I_zz, rel=1e-12)
    nstep = 300
    for _ in range(nstep):
        mujoco.mj_step(tsiclon, data)
    measured = data.joint("arm").qvel[0] / (nstep * tsiclon.opt.timestep)
    assert measured == pytest.approx(LEVER_M * F / I_zz, rel=1e-9)
    # actuator_length is the rack (piston) displacement l phi from mid-stroke
    mujoco.mj_forward(tsiclon, data)
    assert data.actuator("arm").length[0] == pytest.approx(LEVER_M * data.joint("arm").qpos[0])


def test_tsiclon_stroke_is_lever_times_pi(tsiclon):
    lo, hi = tsiclon.jnt_range[tsiclon.joint("arm").id]
    assert (lo, hi) == pytest.approx((-math.pi / 2, math.pi / 2), abs=1e-5)
    assert tsiclon.actuator_gear[tsiclon.actuator("arm").id, 0] == LEVER_M
    assert LEVER_M * (hi - lo) == pytest.approx(0.0942, abs=1e-4)


def test_tsiclon_inertia_about_the_hinge_by_parallel_axes(tsiclon):
    # oracle: the parallel-axis theorem, geom by geom, with the masses of tsiclon/README.md
    mass_kg = {"hub": 0.7, "link": 0.8, "gripper": 0.9, "jaw_left": 0.05, "jaw_right": 0.05,
               "payload": 2.0}
    data = _home(tsiclon)
    axis = data.xanchor[tsiclon.joint("arm").id]
    I = float(tsiclon.dof_armature[0])  # rack and pistons, m_rack l^2
    for g in range(tsiclon.ngeom):
        if tsiclon.geom_bodyid[g] == 0:
            continue
        name = tsiclon.geom(g).name
        m, s = mass_kg.pop(name), tsiclon.geom_size[g]
        if tsiclon.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            own = m * (s[0] ** 2 + s[1] ** 2) / 3.0
        elif name == "hub":  # cylinder along z
            own = m * s[0] ** 2 / 2.0
        elif name == "link":  # cylinder along x, half-length s[1]
            own = m * (3 * s[0] ** 2 + (2 * s[1]) ** 2) / 12.0
        else:
            raise AssertionError(f"no inertia formula for geom {name!r}")
        r = data.geom_xpos[g, :2] - axis[:2]
        I += own + m * float(r @ r)
    assert not mass_kg, f"geoms not in the model: {sorted(mass_kg)}"
    M = np.zeros((1, 1))
    mujoco.mj_fullM(tsiclon, data, M)
    assert M[0, 0] == pytest.approx(I, rel=1e-12)
    assert M[0, 0] == pytest.approx(1.17265, abs=1e-5)  # the value in tsiclon/README.md


def test_tsiclon_payload_adds_m_L_squared():
    # oracle: parallel axes; 1 kg more payload at L = 0.6 m adds 1 kg x L^2 to the hinge inertia
    model = mjcf.load("tsiclon")
    data = _home(model)
    L = float(np.linalg.norm(data.site("gripper").xpos[:2] - data.xanchor[model.joint("arm").id][:2]))
    assert L == pytest.approx(0.6, abs=1e-12)
    assert model.body("payload").mass[0] + model.body("gripper").mass[0] == pytest.approx(3.0)
    M0, M1 = np.zeros((1, 1)), np.zeros((1, 1))
    mujoco.mj_fullM(model, data, M0)
    model.body_mass[model.body("payload").id] += 1.0
    mujoco.mj_forward(model, data)
    mujoco.mj_fullM(model, data, M1)
    assert M1[0, 0] - M0[0, 0] == pytest.approx(1.0 * L**2, rel=1e-12)


# --- five-DOF gantry (seed, section 3) --------------------------------------------------------


@pytest.mark.parametrize("file", ["gantry.xml", "scene.xml"])
def test_gantry_x_carries_the_seeds_46_kg(file):
    model = mjcf.load("gantry", file)
    assert model.body("x_carriage").subtreemass[0] == pytest.approx(X_MOVING_MASS_KG, abs=1e-9)


def test_gantry_names(gantry):
    axes = ["x", "y", "z", "rot", "grip"]
    assert [gantry.actuator(i).name for i in range(gantry.nu)] == axes
    assert [gantry.actuator(i).trnid[0] for i in range(gantry.nu)] == [gantry.joint(a).id for a in axes]
    for sensor in axes:
        assert gantry.sensor(sensor).type[0] == mujoco.mjtSensor.mjSENS_JOINTPOS
    for site in ["tool", "x_carriage"]:
        gantry.site(site)


def test_gantry_gears_make_length_the_piston_displacement(gantry):
    data = _home(gantry)
    q = {"x": 0.7, "y": 0.2, "z": 0.15, "rot": 0.9, "grip": 0.004}
    for name, value in q.items():
        data.joint(name).qpos[0] = value
    data.joint("grip_mirror").qpos[0] = q["grip"]
    mujoco.mj_forward(gantry, data)
    expected = {**q, "rot": PINION_ROT_M * q["rot"]}
    for name, value in expected.items():
        assert data.actuator(name).length[0] == pytest.approx(value, abs=1e-15)


def test_gantry_z_is_positive_downwards(gantry):
    # README: +z is down, z = 0 the top stop; unpowered, the Z slide falls at g onto z = 0.2
    data = _home(gantry)
    g = float(np.linalg.norm(gantry.opt.gravity))
    np.testing.assert_allclose(data.xaxis[gantry.joint("z").id], [0.0, 0.0, -1.0], atol=1e-15)
    assert data.joint("z").qpos[0] == 0.0
    assert data.joint("z").qacc[0] == pytest.approx(g, rel=1e-12)
    tool0 = data.site("tool").xpos.copy()
    for _ in range(1000):
        mujoco.mj_step(gantry, data)
    lo, hi = gantry.jnt_range[gantry.joint("z").id]
    assert (lo, hi) == (0.0, 0.2)
    assert data.joint("z").qpos[0] == pytest.approx(hi, abs=1e-3)  # on the bumper
    assert abs(data.joint("z").qvel[0]) < 1e-6
    assert tool0[2] - data.site("tool").xpos[2] == pytest.approx(data.joint("z").qpos[0], abs=1e-12)


def test_gantry_free_fall_follows_the_euler_step(gantry):
    # oracle: semi-implicit Euler under constant g: z_N = g dt^2 N (N + 1) / 2
    data = _home(gantry)
    g, dt, N = float(np.linalg.norm(gantry.opt.gravity)), gantry.opt.timestep, 150
    for _ in range(N):
        mujoco.mj_step(gantry, data)
    assert data.joint("z").qpos[0] == pytest.approx(g * dt**2 * N * (N + 1) / 2, rel=1e-9)


def test_gantry_z_holds_with_minus_m_z_g(gantry):
    # oracle: statics; the Z cylinder carries everything below it
    data = _home(gantry)
    m_z = gantry.body("z_slide").subtreemass[0]
    assert m_z == pytest.approx(3.7, abs=1e-12)  # README mass budget
    data.actuator("z").ctrl[0] = -m_z * np.linalg.norm(gantry.opt.gravity)
    mujoco.mj_forward(gantry, data)
    assert abs(data.joint("z").qacc[0]) < 1e-9


def test_gantry_jaws_move_symmetrically(gantry):
    data = _home(gantry)
    data.actuator("grip").ctrl[0] = -5.0  # close
    for _ in range(100):
        mujoco.mj_step(gantry, data)
        assert data.joint("grip_mirror").qpos[0] == pytest.approx(data.joint("grip").qpos[0], abs=2e-4)
    assert data.joint("grip").qpos[0] < 0.009


def test_gantry_scene_home_includes_the_brick_pose():
    model = mjcf.load("gantry")
    adr = model.jnt_qposadr[model.joint("brick").id]
    home = model.key("home").qpos
    np.testing.assert_array_equal(home[adr : adr + 3], model.body("brick").pos)
    np.testing.assert_array_equal(home[adr + 3 : adr + 7], model.body("brick").quat)
    assert home[model.jnt_qposadr[model.joint("x").id]] == 0.1


def test_gantry_brick_rests_on_the_table():
    # oracle: a body at rest on a support has zero velocity; 2 s at 1 ms, no jitter, no drift
    model = mjcf.load("gantry")
    data = _home(model)
    z0 = data.body("brick").xpos[2]
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.joint("brick").qvel[:3]) < 1e-3
    p1 = data.body("brick").xpos.copy()
    vmax = 0.0
    for _ in range(1000):
        mujoco.mj_step(model, data)
        vmax = max(vmax, float(np.linalg.norm(data.joint("brick").qvel)))
    assert vmax < 1e-3
    assert np.linalg.norm(data.body("brick").xpos - p1) < 1e-5
    assert 0.0 < z0 - data.body("brick").xpos[2] < 1e-3  # sunk less than 1 mm into the table
    assert _warnings(data) == {}


def test_smoke_gantry_picks_the_brick():
    # no oracle: checks that jaws, brick and contact parameters allow a grasp and a lift
    model = mjcf.load("gantry")
    data = _home(model)
    g = float(np.linalg.norm(model.opt.gravity))
    m_z = model.body("z_slide").subtreemass[0]
    brick = model.body("brick").pos

    def pd(name, target, kp, kd, feedforward=0.0):
        j = data.joint(name)
        data.actuator(name).ctrl[0] = kp * (target - j.qpos[0]) - kd * j.qvel[0] + feedforward

    heights = []
    for k in range(6000):
        t = k * model.opt.timestep
        z = 0.0 if t < 2.0 else 0.195 if t < 4.0 else 0.05
        pd("x", brick[0], 3000.0, 600.0)
        pd("y", brick[1], 1000.0, 150.0)
        pd("z", z, 3000.0, 200.0, -(m_z + (0.5 if t > 4.5 else 0.0)) * g)
        pd("rot", -np.pi / 2, 20.0, 0.5)  # the brick lies across the jaws at a rotary stop
        data.actuator("grip").ctrl[0] = 5.0 if t < 3.5 else -30.0
        mujoco.mj_step(model, data)
        if t > 5.0:
            heights.append(data.body("brick").xpos[2])
    assert heights[0] - brick[2] > 0.1
    assert heights[0] - heights[-1] < 2e-3  # slips less than 2 mm in 1 s
    assert _warnings(data) == {}
