"""The layout a recording opens with, and the framing of its 3D view.

Oracles: the scenes' own axes, drives and valves (which panel, which unit, which range); the
entities the recording holds (every panel draws something that was logged); the model's geoms
(the machine's bounding box, by hand for the gantry); MuJoCo's own free camera for the view's eye.
"""

import math
import re

import mujoco
import numpy as np
import pytest
import rerun.blueprint as rrb

from pneumanip import mjcf
from pneumanip.episode.loop import run
from pneumanip.recording import RerunRecorder, read_entity_paths
from pneumanip.recording.blueprint import ERROR_RANGE_BANDS
from pneumanip.recording.geometry import FLOOR_MARGIN, floor_under, framing_camera, geom_primitive, machine_bounds
from pneumanip.scenes import get_scene

LABEL = re.compile(r"^[\w-]+( [\w=+\-,.±()]+)*( \((mm|deg|bar abs|mA|NL, DIN 1343|[a-zA-Z/]+)\))?(, band ±[0-9.]+ (mm|deg))?$")
"""The one label style: ``<subject> <quantity> (<unit>)``, e.g. ``x error (mm), band ±0.3 mm``."""


def _views(container):
    """Every view under a container, depth first."""
    for c in container.contents:
        if isinstance(c, rrb.View):
            yield c
        else:
            yield from _views(c)


def _range(view):
    return view.properties["ScalarAxis"].range.as_arrow_array().to_pylist()[0]


@pytest.fixture(scope="module", params=["gantry", "tsiclon"])
def recorded(request, tmp_path_factory):
    """``(scene, recorder, entity paths)`` of a 0.05 s run of each scene."""
    scene = get_scene(request.param)
    path = tmp_path_factory.mktemp("bp") / "run.rrd"
    rec = RerunRecorder(path)
    assert run(scene, duration_s=0.05, recorder=rec).error is None
    return scene, rec, set(read_entity_paths(path))


def test_the_scene_is_left_and_one_tab_per_axis_right(recorded):
    scene, rec, _ = recorded
    root = rec.blueprint.root_container
    assert root.kind == rrb.components.ContainerKind.Horizontal and list(root.column_shares) == [1, 1]
    view3d, tabs = root.contents
    assert isinstance(view3d, rrb.Spatial3DView) and view3d.origin == "world"
    names = [t.name for t in tabs.contents]
    assert names[: len(scene.axes)] == [a.name for a in scene.axes]
    assert names[len(scene.axes):] == ["controllers", "air drawn (NL, DIN 1343)"]
    assert tabs.active_tab == names.index(scene.main_axis)


def test_each_axis_tab_shows_position_error_pressures_and_valve_in_engineering_units(recorded):
    scene, rec, entities = recorded
    tabs = rec.blueprint.root_container.contents[1]
    for axis, tab in zip(scene.axes, tabs.contents, strict=False):
        unit, factor = {"m": ("mm", 1e3), "rad": ("deg", 180 / math.pi)}[axis.unit]
        drive = scene.tree()["drives"][axis.drive]
        position, error, pressure, valve = tab.contents
        assert tab.kind == rrb.components.ContainerKind.Grid and tab.grid_columns == 2
        assert (position.name, position.origin) == (f"{axis.name} position and target ({unit})",
                                                    f"display/axes/{axis.name}/position")
        band = axis.band * factor
        assert error.origin == f"display/axes/{axis.name}/error"
        assert error.name == f"{axis.name} error ({unit}), band ±{band:.3g} {unit}"
        assert _range(error) == pytest.approx([-ERROR_RANGE_BANDS * band, ERROR_RANGE_BANDS * band])
        assert pressure.origin == f"display/drives/{axis.drive}/pressure"
        assert pressure.name == f"{axis.drive} chamber pressures (bar abs)"
        top = _range(pressure)[1]
        assert _range(pressure)[0] == 0 and drive.supply_pa * 1e-5 < top <= drive.supply_pa * 1e-5 + 1
        if hasattr(drive.valve, "full_scale_ma"):
            assert (valve.name, valve.origin) == (f"{axis.drive} valve current (mA)", f"drives/{axis.drive}/current_ma")
            assert _range(valve) == [0.0, drive.valve.full_scale_ma]
        else:
            assert valve.origin == f"drives/{axis.drive}/command" and _range(valve) == [-1.25, 1.25]
        for v in (position, error, pressure, valve):
            assert v.origin in entities, v.origin  # every panel draws an entity that was logged
            assert v.contents == "$origin"


def test_controller_panels_read_logged_signals_one_family_each(recorded):
    scene, rec, entities = recorded
    tab = rec.blueprint.root_container.contents[1].contents[len(scene.axes)]
    views = list(_views(tab))
    shown = [c for v in views for c in v.contents]
    assert set(shown) <= entities
    signals = {e for e in entities if e.startswith("controllers/")}
    assert signals <= set(shown)  # every controller signal is on a panel
    if scene.name == "gantry":
        # the sequencer's four on/off commands share one panel; the DAC code of X's valve has its own
        assert "point-to-point command" in [v.name for v in views]
        assert [v.contents for v in views if v.name == "DAC codes"] == [["drives/x/dac_code"]]


def test_every_label_has_the_one_style(recorded):
    _, rec, _ = recorded
    names = [v.name for v in _views(rec.blueprint.root_container)]
    assert len(names) > 5
    for name in names:
        assert LABEL.match(name), name
        assert "_" not in name.replace("p_A", "").replace("p_B", ""), name  # no raw signal names


def test_series_names_have_the_one_style_and_distinct_chamber_colours(recorded):
    _, rec, _ = recorded
    for path, name, _ in rec._series:
        assert LABEL.match(name), (path, name)
        assert "_" not in name.replace("p_A", "").replace("p_B", ""), (path, name)
    pressures = [c for path, _, c in rec._series if "/pressure_" in path]
    assert len({tuple(c) for c in pressures}) == len(pressures)  # one colour per chamber and drive


def test_the_3d_view_looks_at_the_machine_from_mujocos_free_camera(recorded):
    scene, rec, _ = recorded
    eye = rec.blueprint.root_container.contents[0].properties["EyeControls3D"]
    position = np.array(eye.position.as_arrow_array().to_pylist()[0])
    target = np.array(eye.look_target.as_arrow_array().to_pylist()[0])
    model = scene.model(scene.tree())
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    lo, hi = machine_bounds(model, data)
    np.testing.assert_allclose(target, (lo + hi) / 2, atol=0.05)  # the machine's centre (its start pose)
    # MuJoCo's free camera at the model's azimuth and elevation, at the same distance, sits where the eye does
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation = model.vis.global_.azimuth, model.vis.global_.elevation
    cam.lookat[:] = target
    cam.distance = float(np.linalg.norm(position - target))
    scn = mujoco.MjvScene(model, maxgeom=100)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    head = (np.array(scn.camera[0].pos) + np.array(scn.camera[1].pos)) / 2  # the two eyes sit ipd/2 either side
    np.testing.assert_allclose(position, head, atol=1e-5)
    assert 0.5 * np.linalg.norm(hi - lo) < cam.distance < 5 * np.linalg.norm(hi - lo)


def test_the_camera_fits_the_box_tightly():
    lo, hi = np.array([-0.35, -0.4, 0.0]), np.array([1.55, 0.64, 1.48])
    fovy, aspect, fill = 45.0, 1.3, 0.9
    position, target = framing_camera(lo, hi, 120.0, -20.0, fovy_deg=fovy, aspect=aspect, fill=fill)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0, 0, 1])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    rel = corners - position
    depth = rel @ forward
    ty = np.tan(math.radians(fovy) / 2)
    used = np.maximum(np.abs(rel @ up) / (depth * ty), np.abs(rel @ right) / (depth * ty * aspect))
    assert np.all(depth > 0)
    assert used.max() == pytest.approx(fill, rel=1e-9)  # every corner inside, the outermost on the margin


def test_the_floor_is_sized_to_the_machine_not_the_model_extent():
    model = mjcf.load("gantry", "scene.xml")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    lo, hi = machine_bounds(model, data)
    # by hand from scene.xml: feet at x -0.35 .. 1.55 and y -0.4 .. 0.4, the wall to y 0.64, the equipment on the carriage to z 1.5
    np.testing.assert_allclose(lo, [-0.35, -0.4, 0.0], atol=1e-9)
    np.testing.assert_allclose(hi, [1.55, 0.64, 1.5], atol=1e-9)
    centre, half = floor_under(lo, hi)
    np.testing.assert_allclose(centre, [0.6, 0.12], atol=1e-12)
    np.testing.assert_allclose(half, [0.95 + FLOOR_MARGIN * 1.9, 0.52 + FLOOR_MARGIN * 1.9])
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    slab = geom_primitive(model, floor, (centre, half))
    hx, hy, _ = slab.half_sizes.as_arrow_array().to_pylist()[0]
    cx, cy, _ = slab.centers.as_arrow_array().to_pylist()[0]
    assert (hx, hy) == pytest.approx(half) and (cx, cy) == pytest.approx(centre)
    assert max(hx, hy) < 2.0 * model.stat.extent / 2  # a quarter of the old slab's width, or less
