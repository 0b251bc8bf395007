"""What a scene leaves out of MuJoCo's work: objects it does not use, bodies at rest.

Oracles: the same runs on the full model (brick and table in), and with island sleeping off.
"""

import mujoco
import numpy as np
import pytest

from pneumanip.episode import run
from pneumanip.scenes.gantry import Gantry
from pneumanip.scenes.pick import GantryPick


class _FullGantry(Gantry):
    unused = ()


class _AwakePick(GantryPick):
    sleep = False


def test_the_x_move_leaves_out_the_brick_and_its_table():
    model = Gantry().model(Gantry().tree())
    names = {model.body(i).name for i in range(model.nbody)} | {model.geom(i).name for i in range(model.ngeom)}
    assert "brick" not in names and "table" not in names
    full = _FullGantry().model(Gantry().tree())
    assert full.nq == model.nq + 7  # the brick's free joint, and nothing else, is gone


@pytest.mark.parametrize("controller", ["servo", "trajectory"])
def test_the_x_move_is_bit_identical_without_the_brick(controller):
    """The brick's contacts form their own constraint island, so leaving it out changes nothing at all."""
    trimmed = run(Gantry(), controller=controller, duration_s=1.0, trajectory=True)
    full = run(_FullGantry(), controller=controller, duration_s=1.0, trajectory=True)
    np.testing.assert_array_equal(trimmed.position, full.position)
    assert np.ptp(trimmed.position[:, 0, 0]) > 0.1  # it did move


@pytest.mark.slow
def test_sleeping_changes_no_pick_metric_beyond_one_encoder_count():
    """gantry-pick with the brick asleep while it rests, against the same run with every body awake."""
    scene = GantryPick()
    assert scene.model(scene.tree()).opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
    asleep, awake = run(scene, trajectory=False), run(_AwakePick(), trajectory=False)
    assert asleep.error is None and awake.error is None
    count = scene.tree()["encoder"].resolution_m  # 20 um; the rotary's metrics are in rad, far below it too
    for axis in scene.axes:
        a, b = asleep.metrics[axis.name][0], awake.metrics[axis.name][0]
        for field in ("final", "steady_state_error", "overshoot"):
            assert abs(getattr(a, field) - getattr(b, field)) <= count, (axis.name, field)
        assert (a.settling_time_s is None) == (b.settling_time_s is None), axis.name
        if a.settling_time_s is not None:
            assert abs(a.settling_time_s - b.settling_time_s) <= 0.01, axis.name  # ten control periods


@pytest.mark.slow
def test_a_sleeping_batch_equals_its_runs_one_by_one():
    """Sleeping needs a persistent batch (its state lives in mjData): still bit for bit the single runs."""
    scene = GantryPick()
    seeds = np.array([3, 4])
    batch = run(scene, duration_s=4.0, nsim=2, seeds=seeds, trajectory=True)
    for i in range(2):
        one = run(scene, duration_s=4.0, seeds=seeds[i:i + 1], trajectory=True)
        np.testing.assert_array_equal(one.position[:, 0], batch.position[:, i])
