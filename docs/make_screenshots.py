"""Make docs/gantry_viewer.png: a gantry recording as rerun's own viewer shows it, rendered headless.

Records the 125 mm X move under the servo (3 s), opens it in ``rerun --headless`` (1600 x 900) and
saves the window: the 3D scene framed on the machine beside the X tab (position and target, error
with the 0.3 mm band, chamber pressures, valve current). Prints how much of the 3D view the machine
takes. Needs a Vulkan driver for the viewer (Debian, Ubuntu: ``apt-get install mesa-vulkan-drivers``)
and Pillow (with matplotlib, the ``plot`` extra). Run: ``make screenshots``.
"""

import os
import sys
import tempfile

import mujoco

from pneumanip.episode.loop import run
from pneumanip.recording import RerunRecorder
from pneumanip.recording.geometry import geom_colour
from pneumanip.recording.viewer import HeadlessViewer, machine_fraction, renderer_missing
from pneumanip.scenes import get_scene

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> int:
    missing = renderer_missing()
    if missing:
        print(f"make_screenshots: {missing}", file=sys.stderr)
        return 2
    scene = get_scene("gantry")
    model = scene.model(scene.tree())
    floor = geom_colour(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor"))
    with tempfile.TemporaryDirectory() as d:
        rrd = os.path.join(d, "servo.rrd")
        run(scene, controller="servo", duration_s=3.0, recorder=RerunRecorder(rrd))
        with HeadlessViewer((1600, 900)) as viewer:
            viewer.open(rrd)
            out = os.path.join(HERE, "gantry_viewer.png")
            viewer.save(out)
            scene_view = next(v for name, kind, v in viewer.views() if kind == "3D")
            area, height, width = machine_fraction(viewer.screenshot(scene_view), floor)
    print(f"{out}: the machine takes {area:.0%} of the 3D view, {height:.0%} of its height, {width:.0%} of its width")
    return 0


if __name__ == "__main__":
    sys.exit(main())
