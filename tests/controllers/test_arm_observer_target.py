"""The encoder-only arm controller (``lqr-observer``) against the scene's 0.1 degree specification at rest.

Oracle: the specification, on the true angle (not the encoder's) at the end of the scene's 2 s: every one of
seeds 0-7 (friction scale and map, sensor noise) on the 45 degree move from home.
"""

import math

import numpy as np

from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene

SSE_RAD = math.radians(0.1)


def test_45_degree_move_within_0_1_degree_on_seeds_0_to_7():
    """Measured 0.000-0.035 degree (about 5 s); the law without its closed valve in the hold band
    ended 0.1065 degree off on seed 5, still sliding on its open-loop pressure estimate."""
    scene = get_scene("tsiclon")
    axis = scene.main_axis
    r = run(scene, controller="lqr-observer", nsim=8, seeds=np.arange(8), targets={axis: math.radians(45.0)})
    assert r.error is None
    errors = np.array([m.steady_state_error for m in r.metrics[axis]])
    assert np.all(errors <= SSE_RAD), np.degrees(errors)
