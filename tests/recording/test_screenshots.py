"""The demo recording in rerun's own viewer, rendered headless and read from its pixels.

Skipped where no renderer is installed (no ``rerun`` binary, no Vulkan driver: on Debian or Ubuntu
``apt-get install mesa-vulkan-drivers`` gives a software one). Oracles: the floor's own colour and
the viewer's background (the rest of the 3D view is the machine); grey is the plots' grid, axes and
text, so a panel's coloured pixels are its lines; the colour the recording gives a series, and the
run's span, which a panel's time axis covers, so a series logged all the run draws across its panel.
"""

import mujoco
import pytest

from pneumanip.cli import main
from pneumanip.recording import read_static
from pneumanip.recording.geometry import geom_colour
from pneumanip.scenes import get_scene

pytest.importorskip("PIL", reason="reading screenshots needs Pillow (with matplotlib, the plot extra)")
from pneumanip.recording.viewer import (  # noqa: E402
    HeadlessViewer,
    drawn_columns,
    drawn_pixels,
    machine_fraction,
    renderer_missing,
)

MISSING = renderer_missing()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(MISSING is not None, reason=f"no renderer: {MISSING}")]


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    """The demo recording (``make demo``: the gantry's default run)."""
    path = tmp_path_factory.mktemp("shots") / "demo.rrd"
    assert main(["run", "gantry", "--rrd", str(path), "--no-progress", "--json"]) == 0
    return path


@pytest.fixture(scope="module")
def viewer(rrd):
    """The headless viewer with the demo recording open."""
    with HeadlessViewer((1600, 900)) as v:
        v.open(rrd)
        yield v


def test_the_machine_covers_a_good_part_of_the_3d_view(viewer):
    scene = get_scene("gantry")
    model = scene.model(scene.tree())
    floor = geom_colour(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"))
    (view,) = [v for _, kind, v in viewer.views() if kind == "3D"]
    image = viewer.screenshot(view)
    area, height, width = machine_fraction(image, floor)
    # the seed's blueprint (no camera, floor twice the model's extent) gave 2 % of the area
    assert area >= 0.12, area
    assert height >= 0.45 and width >= 0.45, (height, width)


def test_every_time_series_panel_of_every_tab_has_drawn_data(viewer):
    tabs = viewer.tab_names()
    assert tabs[:5] == ["x", "y", "z", "rot", "grip"]
    seen = 0
    for tab in tabs:
        viewer.show_tab(tab)
        panels = [(name, v) for name, kind, v in viewer.views(tab) if kind == "TimeSeries"]
        assert panels, tab
        for name, view in panels:
            pixels = drawn_pixels(viewer.screenshot(view))
            assert pixels >= 150, (tab, name, pixels)
            seen += 1
    assert seen >= 5 * 4 + 2  # four panels per axis, the controllers' and the air drawn


def test_every_axis_position_draws_across_its_panel_where_it_holds_at_its_target(viewer, rrd):
    # the demo holds z at its target all the run, and x once settled: the target's line lies on the
    # position's there and must leave it in sight; the y-axis labels and the legend take the rest
    for axis in get_scene("gantry").axes:
        (colours,) = read_static(rrd, f"display/axes/{axis.name}/position", ["SeriesLines:colors"])
        rgb = [int(colours[0]) >> shift & 0xFF for shift in (24, 16, 8)]  # RGBA packed, the position first
        viewer.show_tab(axis.name)
        (view,) = [v for name, kind, v in viewer.views(axis.name) if kind == "TimeSeries" and "position" in name]
        columns = drawn_columns(viewer.screenshot(view), rgb)
        assert columns >= 0.5, (axis.name, rgb, columns)
