"""The five-axis pick-and-place scene: the sequence completes and the brick ends where it was put."""

import math

import numpy as np

from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene
from pneumanip.scenes.pick import PLACE_X, WAYPOINTS


class _Brick:
    def start(self, **kw):
        self.path = []

    def log(self, sim, t, position, controllers):
        self.path.append((t, sim.data.body("brick").xpos.copy(), sim.data.body("brick").xquat.copy()))

    def close(self):
        pass


def test_pick_and_place_reaches_every_waypoint_and_moves_the_brick():
    probe = _Brick()
    r = run(get_scene("gantry-pick"), recorder=probe)
    seq = r.summary()["sequence"]
    assert r.error is None and seq["completed"] and not seq["failed"]
    times = [w["reached_s"] for w in seq["waypoints"]]
    assert len(times) == len(WAYPOINTS) and all(t is not None for t in times)
    assert times == sorted(times)
    # oracle: the geometry of the task. The brick was lifted, carried to the place x, set down on
    # the table top (0.51 m + half its 60 mm height) and turned half a turn about the vertical.
    t, pos, quat = zip(*probe.path, strict=True)
    pos = np.array(pos)
    lift = pos[(np.array(t) > times[3]) & (np.array(t) < times[4]), 2]
    assert lift.max() > 0.54 + 0.15
    final, q = pos[-1], quat[-1]
    # along the jaws (x) the grasp centres the brick; along its long side (y) it may slip in the jaws
    assert abs(final[0] - PLACE_X) < 3e-3 and abs(final[1] - 0.3) < 10e-3 and abs(final[2] - 0.54) < 2e-3
    yaw = 2 * math.atan2(q[3], q[0])
    assert abs(abs(yaw) - math.pi) < math.radians(3)
    # X came home within the seed's band
    assert r.metrics["x"][0].steady_state_error <= 0.3e-3
