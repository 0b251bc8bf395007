"""What a scene leaves out of MuJoCo's work: objects it does not use, bodies at rest, a collision stage
that can find nothing.

Oracles: the same runs on the full model (brick and table in), with island sleeping off, and with
MuJoCo's collision stage on; MuJoCo's own contact filter for which geoms can touch.
"""

import mujoco
import numpy as np
import pytest

from pneumanip import mjcf
from pneumanip.episode.loop import run
from pneumanip.scenes.gantry import Gantry, gantry_drives
from pneumanip.scenes.pick import GantryPick
from pneumanip.sim.simulation import Simulation, contacts_possible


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
    """gantry-pick with the brick asleep while it rests, against the same run with every body awake: the positions
    within an encoder count, the settling times within the time the axis takes to cover one count as it enters its
    band (measured 12.4 ms apart on x, which enters at 1.2 mm/s: a count in 16 ms), and at least ten periods."""
    scene = GantryPick()
    assert scene.model(scene.tree()).opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
    asleep, awake = run(scene, trajectory=False), run(_AwakePick(), trajectory=True)
    assert asleep.error is None and awake.error is None
    count = scene.tree()["encoder"].resolution_m  # 20 um; the rotary's metrics are in rad, far below it too
    for axis in scene.axes:
        a, b = asleep.metrics[axis.name][0], awake.metrics[axis.name][0]
        for field in ("final", "steady_state_error", "overshoot"):
            assert abs(getattr(a, field) - getattr(b, field)) <= count, (axis.name, field)
        assert (a.settling_time_s is None) == (b.settling_time_s is None), axis.name
        if a.settling_time_s is not None:
            k = int(np.searchsorted(awake.t, b.settling_time_s))
            x = awake.position[k - 5:k + 6, 0, scene.axes.index(axis)]
            entry = abs(x[-1] - x[0]) / (awake.t[k + 5] - awake.t[k - 5])  # the speed it enters its band at
            assert abs(a.settling_time_s - b.settling_time_s) <= max(0.01, count / max(entry, 1e-12)), axis.name


@pytest.mark.slow
def test_a_sleeping_batch_equals_its_runs_one_by_one():
    """Sleeping needs a persistent batch (its state lives in mjData): still bit for bit the single runs."""
    scene = GantryPick()
    seeds = np.array([3, 4])
    batch = run(scene, duration_s=4.0, nsim=2, seeds=seeds, trajectory=True)
    for i in range(2):
        one = run(scene, duration_s=4.0, seeds=seeds[i:i + 1], trajectory=True)
        np.testing.assert_array_equal(one.position[:, 0], batch.position[:, i])


def _two_boxes(contype_a, conaffinity_a, contype_b, conaffinity_b, pair=False):
    spec = mujoco.MjSpec()
    for k, (ct, ca) in enumerate(((contype_a, conaffinity_a), (contype_b, conaffinity_b))):
        body = spec.worldbody.add_body(name=f"b{k}", pos=[0.0, 0.0, 0.1 * k])
        body.add_freejoint()
        body.add_geom(name=f"g{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05] * 3, contype=ct, conaffinity=ca)
    if pair:
        spec.add_pair(geomname1="g0", geomname2="g1")
    return spec.compile()


@pytest.mark.parametrize("bits, possible", [
    ((1, 1, 1, 1), True), ((1, 0, 0, 1), True), ((2, 0, 0, 2), True),  # one's contype meets the other's conaffinity
    ((1, 0, 1, 0), False), ((1, 2, 1, 2), False), ((0, 0, 0, 0), False),
    ((3, 1, 0, 0), False),  # a geom's own contype and conaffinity never pair it with itself
])
def test_contacts_possible_follows_mujocos_filter(bits, possible):
    model = _two_boxes(*bits)
    assert contacts_possible(model) is possible
    # the oracle: MuJoCo's own collision stage, the boxes overlapping
    data = mujoco.MjData(model)
    data.qpos[7:10] = [0.0, 0.0, 0.0]
    mujoco.mj_forward(model, data)
    assert (data.ncon > 0) is possible


def test_an_explicit_pair_makes_contacts_possible():
    assert contacts_possible(_two_boxes(0, 0, 0, 0, pair=True))


def test_a_model_without_possible_contacts_steps_bit_identically_with_its_collision_stage_off():
    """bench.xml's geoms never collide: the simulation's copy skips MuJoCo's collision stage, and a run with the
    stage back on gives the same bits; gantry-pick (brick on a table) keeps it."""
    model = mjcf.load("bench", "bench.xml")
    sim = Simulation(model, [gantry_drives()["x"]])
    assert sim.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT  # the caller's model as it was
    runs = []
    for off in (True, False):
        if not off:
            sim.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        sim.reset()
        sim.layer.cmd[:] = 3000  # a move into the end stop at 0: limit and friction constraints, no contacts
        sim.step(600)
        runs.append((sim.qpos.copy(), sim.qvel.copy(), sim.layer.state("p_a_pa").copy()))
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)
    assert runs[0][0][0, 0] < 0.001  # it did move, 0.3 m, into the stop at 0
    pick = GantryPick()
    assert contacts_possible(pick.model(pick.tree()))
