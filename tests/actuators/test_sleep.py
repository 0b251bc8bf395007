"""Idle drives sleep (``_kernel.SLEEP``): a drive whose valve cannot move under its command, with its piston still,
integrates its chambers over many steps at once, and where the model has MuJoCo's sleeping on, a tree whose drives
all sleep sleeps in MuJoCo (``PneumaticLayer.let_trees_sleep``, ``_kernel._hold_trees``). The oracle is the same run
with every drive and tree stepped at every step (``sleep=False``): a sleeping drive's axis stays within one encoder
count of it, on every scene and example."""

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pneumanip import mjcf
from pneumanip.actuators import _kernel as kernel
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.episode.loop import run, start_episode
from pneumanip.errors import ConfigError
from pneumanip.scenes import get_scene
from pneumanip.scenes.gantry import gantry_drives
from pneumanip.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[2]
STAND = ROOT / "examples" / "dsnu-stand"
RUNS = [("gantry", None, {}), ("gantry", "servo", {}), ("gantry", "two-phase", {}), ("tsiclon", None, {}),
        ("tsiclon", "lqr-observer", {})] + [(str(ROOT / "examples" / e), None, {}) for e in
                                             ("arm/arm.toml", "lift/lift.toml", "transfer/transfer.toml")] + [
    (str(STAND / "stand.toml"), "replay", {"replay.commands": str(STAND / "commands.csv")})]
UNMET = {("gantry", "servo"): "measured: x, awake all through its move, leaves the awake run by 38.9 um (1.9 counts) "
         "at 0.36 s. Of the drives asleep only y matters (y alone asleep gives the same; grip, rot, z or x alone "
         "nothing above 0.1 nm): held at its stop with its chambers up to 100 Pa behind, it pushes 1 mN differently, "
         "and MuJoCo's constraint solver, solving every axis' friction row together, stops at its 1e-8 tolerance "
         "elsewhere, x's acceleration 5.9e-4 m/s^2 apart at 0.12 s (at a tolerance of 1e-15 the two runs' x stay "
         "within 0.06 nm). By 0.22 s x is 0.18 um apart and one encoder reading falls a count apart; the braking "
         "curve's set-point is the same to the bit in both runs, and the braking at full valve (0.24-0.34 s) carries "
         "the count to 38.9 um. The awake run started 0.1 um further along x departs 33-66 um there (0.05-5 um: "
         "15-112 um): the loop's own sensitivity; x ends 0.05 um from the awake run"}


def _pair(scene, controller, overrides):
    awake, asleep = (run(scene, controller=controller, overrides=overrides, sleep=s) for s in (False, True))
    assert awake.error is None and asleep.error is None, (awake.error, asleep.error)
    return awake, asleep


def _counts(scene) -> np.ndarray:
    tree = scene.tree()
    return np.array([scene.sensors(tree, a.name)[0].resolution_m for a in scene.axes])


@pytest.mark.parametrize("name,controller,overrides", [
    pytest.param(n, c, o, marks=[pytest.mark.xfail(strict=True, reason=UNMET[(n, c)])] if (n, c) in UNMET else [])
    for n, c, o in RUNS], ids=[f"{Path(n).stem}-{c or 'default'}" for n, c, _ in RUNS])
def test_a_sleeping_drive_stays_within_one_encoder_count_of_the_drive_stepped_awake(name, controller, overrides):
    scene = get_scene(name)
    awake, asleep = _pair(scene, controller, overrides)
    assert asleep.t.shape == awake.t.shape
    worst = np.max(np.abs(asleep.position - awake.position), axis=(0, 1))
    assert np.all(worst <= _counts(scene)), dict(zip([a.name for a in scene.axes], worst, strict=True))
    # the air follows the axes, an encoder count apart at most (the drives that slept: the bench test below)
    assert asleep.air_nl == pytest.approx(awake.air_nl, rel=1e-2, abs=1e-3)


@pytest.fixture(scope="module")
def pick():
    return _pair(get_scene("gantry-pick"), None, {})


def test_on_gantry_pick_every_axis_ends_within_one_encoder_count_of_the_awake_run(pick):
    awake, asleep = pick
    scene = get_scene("gantry-pick")
    ends = np.abs(asleep.position[-1, 0] - awake.position[-1, 0])
    assert np.all(ends <= _counts(scene)), dict(zip([a.name for a in scene.axes], ends, strict=True))


@pytest.mark.xfail(strict=True, reason="measured: on gantry-pick the sleeping run's z starts its move 6 ms before the "
                   "awake run's (the sequencer's thresholds on the true state crossed a period apart), so along the way "
                   "x is up to 4.6 mm, z 16 mm and rot 0.56 rad from it; the awake run started 10 nm further along x "
                   "departs as far (x 2.7 mm, z 9.9 mm, rot 0.34 rad): the scene's own sensitivity, which no "
                   "approximation of the step escapes")
def test_on_gantry_pick_the_sleeping_run_stays_within_one_encoder_count_all_along(pick):
    awake, asleep = pick
    worst = np.max(np.abs(asleep.position - awake.position), axis=(0, 1))
    assert np.all(worst <= _counts(get_scene("gantry-pick")))


def _trace(scene, controller=None, duration_s=2.0, sleep=True):
    """The scene's default task, every control period: ``(position, asleep, names)``, each axis' true position
    ``(nperiod, naxis)``, each drive's flag from the layer ``(nperiod, ndrive)`` and the drives' names."""
    tree = scene.tree()
    starts, targets = scene.default_task()
    ep = start_episode(scene, [tree], tree, scene.check_controller(controller), starts, targets, np.arange(1),
                       sleep=sleep)
    layer = ep.sim.layer
    position, asleep = [], []
    for _ in range(int(round(duration_s / (ep.sim.dt * ep.every)))):
        ep.control_period()
        position.append(ep.sim.qpos[0, ep.qidx].copy())
        asleep.append(layer.state("asleep")[0] != 0.0)
    return np.array(position), np.array(asleep), list(layer.names)


def _sleep_share(scene, controller=None, duration_s=2.0, sleep=True):
    """The share of the run's steps each drive slept, from the layer's own flag."""
    _, asleep, names = _trace(scene, controller, duration_s, sleep)
    return dict(zip(names, asleep.mean(axis=0), strict=True))


def test_on_the_gantrys_servo_move_each_drive_asleep_is_within_one_encoder_count_and_every_axis_ends_there():
    """Whenever a drive sleeps (the four idle ones through x's move, x once settled) its axis is within one encoder
    count of the awake run; every axis ends within one count of it (the whole run all along: ``UNMET``)."""
    scene = get_scene("gantry")
    (awake, _, names), (position, asleep, _) = (_trace(scene, "servo", sleep=s) for s in (False, True))
    assert names == [a.name for a in scene.axes]  # each gantry drive moves the axis of its name
    off = np.abs(position - awake)
    assert asleep.any(axis=0).all()  # each drive slept: x once settled, the idle ones through its move
    assert np.all((off <= _counts(scene)) | ~asleep), dict(zip(names, np.where(asleep, off, 0.0).max(axis=0),
                                                                strict=True))
    assert np.all(off[-1] <= _counts(scene)), dict(zip(names, off[-1], strict=True))


def test_on_the_gantrys_x_move_the_four_idle_drives_sleep_and_x_only_once_held_at_its_target():
    """x sleeps only under the servo's hold (its reading within ``hold_band_m`` of the target, the command the
    holding demand): its true position within that band and the encoder's count, after the run's settling time."""
    scene = get_scene("gantry")
    position, asleep, names = _trace(scene, "servo")
    share = dict(zip(names, asleep.mean(axis=0), strict=True))
    assert share["x"] > 0.0 and all(share[d] > 0.9 for d in ("y", "z", "rot", "grip")), share
    _, targets = scene.default_task()
    hold = scene.tree()["servo"].hold_band_m + _counts(scene)[0]
    assert np.abs(position[asleep[:, 0], 0] - targets["x"]).max() <= hold
    settled = run(scene, controller="servo").metrics["x"][0].settling_time_s
    first = (int(np.argmax(asleep[:, 0])) + 1) * scene.control_period_s  # the flag after the first period's steps
    assert settled is not None and first > settled, (first, settled)


def test_only_the_drives_named_sleep():
    share = _sleep_share(get_scene("gantry"), "servo", sleep=["y", "grip"])
    assert share["y"] > 0.9 and share["grip"] > 0.9 and share["z"] == share["rot"] == share["x"] == 0.0, share
    with pytest.raises(ConfigError, match=r"unknown drive 'q'; drives: x, y, z, rot, grip"):
        run(get_scene("gantry"), duration_s=0.01, sleep=["y", "q"])


def test_axes_that_take_turns_wake_and_sleep_again():
    """gantry-pick moves its axes one after another: each drive sleeps, and every one but x (which moves first)
    wakes for its move and sleeps again."""
    scene = get_scene("gantry-pick")
    tree = scene.tree()
    starts, targets = scene.default_task()
    ep = start_episode(scene, [tree], tree, scene.check_controller(None), starts, targets, np.arange(1))
    layer = ep.sim.layer
    flags = []
    for _ in range(int(round(scene.duration_s / (ep.sim.dt * ep.every)))):
        ep.control_period()
        flags.append(layer.state("asleep")[0].copy())
    flags = np.array(flags)
    wakes = (np.diff(flags, axis=0) < 0).sum(axis=0)
    naps = (np.diff(flags, axis=0) > 0).sum(axis=0)
    turns = dict(zip(layer.names, zip(wakes.tolist(), naps.tolist(), strict=True), strict=True))
    assert turns["x"][1] >= 1, turns
    assert all(turns[d][0] >= 1 and turns[d][1] >= 2 for d in ("y", "z", "rot", "grip")), turns


def _bench(sleep: bool, push_at_s: float, push_n: float):
    """The single axis (bench.xml) left with its valve closed and its carriage held by friction, then pushed
    past breakaway by a force from outside the drive at ``push_at_s``: ``(x, p_a, p_b, asleep)`` every step."""
    model = mjcf.load("bench", "bench.xml")
    sim = Simulation(model, [gantry_drives()["x"]])
    sim.layer.sleep = sleep
    layer = sim.layer
    layer.cmd[:] = layer.drives[0].valve.code(layer.drives[0].valve.null_ma)
    dof = sim.model.jnt_dofadr[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, layer.drives[0].actuator)]
    out = []
    for k in range(1500):
        sim.data.qfrc_applied[dof] = push_n if k * sim.dt >= push_at_s else 0.0
        sim.step(1)
        out.append((float(sim.data.qpos[0]), *layer.state_at(sim.time, sim.qpos, sim.qvel)[0, 0, [kernel.PA,
                                                                                                    kernel.PB]],
                    float(layer.state("asleep")[0, 0])))
    return np.array(out)


def test_a_sleeping_drive_wakes_when_mujoco_moves_its_carriage_and_follows_the_awake_one():
    awake, asleep = _bench(False, 0.8, 120.0), _bench(True, 0.8, 120.0)
    assert asleep[:790, 3].mean() > 0.5  # held by friction with its valve closed: it slept before the push
    moved = np.abs(awake[:, 0] - awake[799, 0]) > 1e-4
    assert moved.any(), "the push must break the carriage away (else the test tests nothing)"
    first = int(np.argmax(moved))
    assert asleep[first, 3] == 0.0  # awake as it moves
    assert np.max(np.abs(asleep[:, 0] - awake[:, 0])) <= 1e-8  # a two-thousandth of the 20 um count
    # the chambers brought to each step's instant (state_at): the steps slept, integrated as one, give the awake
    # drive's pressures to within 1 Pa (a two-hundredth of the pressure sensor's 244 Pa step)
    assert np.max(np.abs(asleep[:, 1:3] - awake[:, 1:3])) <= 1.0


# -- trees asleep in MuJoCo ---------------------------------------------------------------------------------------


def _sleeping(model: mujoco.MjModel) -> mujoco.MjModel:
    """``model`` with MuJoCo's island sleeping on (``mjENBL_SLEEP``)."""
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    return model


def _settled_axis(sleep: bool, command_at: int | None = None, code: float = 3000.0, nstep: int = 1500):
    """The single axis (bench.xml, MuJoCo's sleeping on) with its valve closed, its carriage held by friction, and
    from step ``command_at`` the valve at ``code``: ``(x, p_a, p_b, tree asleep, constraint rows)`` after every
    step."""
    sim = Simulation(_sleeping(mjcf.load("bench", "bench.xml")), [gantry_drives()["x"]], sleep=sleep)
    valve = sim.layer.drives[0].valve
    sim.layer.cmd[:] = valve.code(valve.null_ma)
    out = []
    for k in range(nstep):
        if k == command_at:
            sim.layer.cmd[:] = code
        sim.step(1)
        pa, pb = sim.layer.state_at(sim.time, sim.qpos, sim.qvel)[0, 0, [kernel.PA, kernel.PB]]
        out.append((float(sim.data.qpos[0]), pa, pb, float(sim.data.tree_asleep[0] >= 0), sim.data.nefc))
    return np.array(out)


def test_a_settled_axis_sleeps_in_mujoco_without_its_friction_row_and_keeps_the_awake_runs_state():
    awake, asleep = _settled_axis(False), _settled_axis(True)
    assert awake[:, 3].max() == 0.0 and asleep[:, 3].mean() > 0.95  # the tree sleeps once its drive has
    both = (asleep[1:, 3] == 1.0) & (asleep[:-1, 3] == 1.0)  # asleep through the whole step
    assert awake[:, 4].min() == 1 and asleep[1:, 4][both].max() == 0  # its friction row left the solver
    # the awake carriage creeps 33 nm on its soft friction constraint, which the sleeping one does not
    assert np.max(np.abs(asleep[:, 0] - awake[:, 0])) <= 1e-7  # a two-hundredth of the 20 um count
    assert np.max(np.abs(asleep[:, 1:3] - awake[:, 1:3])) <= 1.0  # Pa: a two-hundredth of the sensor's step


def test_a_command_wakes_the_tree_in_the_step_it_comes_and_the_move_follows_the_awake_one():
    awake, asleep = _settled_axis(False, command_at=800), _settled_axis(True, command_at=800)
    assert asleep[799, 3] == 1.0 and asleep[800, 3] == 0.0  # asleep until the step the command changed in
    assert abs(awake[-1, 0] - awake[799, 0]) > 0.1, "the command must move the carriage (else this tests nothing)"
    assert np.max(np.abs(asleep[:, 0] - awake[:, 0])) <= 1e-7
    assert np.max(np.abs(asleep[:, 1:3] - awake[:, 1:3])) <= 1.0


VERTICAL = """<mujoco><option timestep="0.001"><flag sleep="enable"/></option>
  <default><joint solimpfriction="0.99 0.999 0.001"/><geom contype="0" conaffinity="0"/></default>
  <worldbody><body name="carriage"><joint name="x" type="slide" axis="0 0 1" range="0 1.2"/>
    <geom type="box" size="0.06 0.05 0.02" mass="10"/></body></worldbody>
  <actuator><motor name="x" joint="x"/></actuator>
  <keyframe><key name="home" qpos="0.6"/></keyframe>
</mujoco>"""


def _leaking_vertical_axis(sleep: bool, nstep: int = 2500):
    """X's drive holding 10 kg on a vertical stroke, its valve closed at null and its chambers starting 2 bar apart
    (the weight's force): the valve's leakage evens them out until friction no longer holds the load.
    ``(x, p_a, p_b, tree asleep)`` after every step."""
    drive = dataclasses.replace(gantry_drives()["x"], initial_gauge_pa=(4e5, 2e5))
    sim = Simulation(mujoco.MjModel.from_xml_string(VERTICAL), [drive], sleep=sleep)
    sim.layer.cmd[:] = drive.valve.code(drive.valve.null_ma)
    out = []
    for _ in range(nstep):
        sim.step(1)
        pa, pb = sim.layer.state_at(sim.time, sim.qpos, sim.qvel)[0, 0, [kernel.PA, kernel.PB]]
        out.append((float(sim.data.qpos[0]), pa, pb, float(sim.data.tree_asleep[0] >= 0)))
    return np.array(out)


def test_a_vertical_axis_whose_chambers_leak_wakes_its_tree_before_the_load_slides():
    awake, asleep = _leaking_vertical_axis(False), _leaking_vertical_axis(True)
    slides = [int(np.argmax(r[:, 0] < 0.6 - 1e-4)) for r in (awake, asleep)]  # the load 0.1 mm down
    assert 1000 < slides[0] < 2400, "the load must slide within the run, after a hold (else this tests nothing)"
    breakaway = int(np.argmax(np.abs(np.diff(awake[:, 0])) > 1e-7))  # the awake load past 0.1 mm/s
    woke = int(np.flatnonzero(asleep[:breakaway, 3])[-1]) + 1
    assert asleep[:breakaway, 3].mean() > 0.9 and woke < breakaway  # asleep on the hold, awake before it moves
    assert abs(slides[1] - slides[0]) <= 2  # steps
    assert np.max(np.abs(asleep[:, 0] - awake[:, 0])) <= 20e-6  # one count, along the slide too
    assert np.max(np.abs(asleep[:, 1:3] - awake[:, 1:3])) <= 244.0  # one step of the pressure sensor


def test_on_the_gantrys_move_its_tree_sleeps_after_its_five_drives_and_leaves_the_solver():
    """The 2 s trajectory run (the scene's default) settles at about 0.5 s: with the gantry's model sleeping in
    MuJoCo, the tree the X carriage moves, which holds every drive's joint, falls asleep ``mjMINAWAKE`` steps after
    the last of them, and the run stays within one encoder count of the awake run."""
    scene = get_scene("gantry")
    assert scene.sleep  # the scene's own setting
    tree = scene.tree()
    starts, targets = scene.default_task()
    ep = start_episode(scene, [tree], tree, scene.check_controller(None), starts, targets, np.arange(1))
    assert ep.sim.sleeping_trees == (0,)
    drives, trees, rows = [], [], []
    for _ in range(int(round(scene.duration_s / (ep.sim.dt * ep.every)))):
        ep.control_period()
        drives.append(ep.sim.layer.state("asleep")[0].all())
        trees.append(ep.sim.data.tree_asleep[0] >= 0)
        rows.append(ep.sim.data.nefc)
    drives, trees, rows = np.array(drives), np.array(trees), np.array(rows)
    assert trees.mean() > 0.5
    assert np.all(drives[trees])  # never asleep while a drive is awake
    assert int(np.argmax(trees)) == int(np.argmax(drives)) + mujoco.mjMINAWAKE - 1
    assert rows[1:][trees[1:] & trees[:-1]].max() == 0 and rows.max() >= 5  # the friction rows left the solver
    awake, asleep = _pair(scene, None, {})
    worst = np.max(np.abs(asleep.position - awake.position), axis=(0, 1))
    assert np.all(worst <= _counts(scene)), dict(zip([a.name for a in scene.axes], worst, strict=True))


def test_a_model_in_which_no_tree_may_sleep_steps_with_mujocos_sleeping_off_to_the_bit():
    """The gantry's one tree holds all five drives: with X kept awake (as ``identify`` keeps the drive it fits) no
    tree may ever sleep, so the model steps with MuJoCo's sleeping off and its batch keeps no ``MjData`` per
    simulation. Oracle: the same batch of the scene with its sleeping off, bit for bit; gantry-pick's brick, which
    has no drive, may still sleep, so its model keeps the flag."""
    others = ["y", "z", "rot", "grip"]
    scene, off = get_scene("gantry"), get_scene("gantry")
    off.sleep = False
    sim = scene.build([scene.tree()] * 2, seeds=np.arange(2), sleep=others)
    assert not sim.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP and not sim.batch.persistent
    asleep = scene.build([scene.tree()] * 2, seeds=np.arange(2), sleep=True)
    assert asleep.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP and asleep.batch.persistent
    kw = {"duration_s": 0.6, "nsim": 2, "sleep": others, "vary": {"payload_kg": np.array([30.0, 50.0])}}
    a, b = run(scene, **kw), run(off, **kw)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.air_nl, b.air_nl)
    pick = get_scene("gantry-pick")
    kept = pick.build([pick.tree()] * 2, seeds=np.arange(2), sleep=False)
    assert kept.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP and kept.batch.persistent


TREES = """<mujoco><option timestep="0.001"/>
  <worldbody>
    <body name="driven"><joint name="a" type="slide" axis="1 0 0"/><geom size="0.05" mass="1"/></body>
    <body name="motor" pos="1 0 0"><joint name="b" type="slide" axis="1 0 0"/><geom size="0.05" mass="1"/></body>
    <body name="passive" pos="2 0 0"><joint name="c" type="slide" axis="1 0 0"/><geom size="0.05" mass="1"/></body>
  </worldbody>
  <actuator><motor name="a" joint="a"/><motor name="b" joint="b"/></actuator>
</mujoco>"""


def test_only_a_tree_whose_every_actuator_is_a_drive_may_sleep_the_others_keep_mujocos_rules():
    model = mujoco.MjModel.from_xml_string(TREES)
    compiled = model.tree_sleep_policy.copy()  # MuJoCo's own: the actuated trees never, the passive allowed
    assert list(compiled) == [mujoco.mjtSleepPolicy.mjSLEEP_AUTO_NEVER] * 2 + [mujoco.mjtSleepPolicy.mjSLEEP_AUTO_ALLOWED]
    drive = PneumaticDrive("a", "a", gantry_drives()["x"].cylinder)
    off = Simulation(model, [drive], keyframe=None, sleep=True)  # the model's sleeping off: nothing changes
    assert off.sleeping_trees == () and list(off.model.tree_sleep_policy) == list(compiled)
    sim = Simulation(_sleeping(model), [drive], keyframe=None, sleep=True)
    m = sim.model
    assert sim.sleeping_trees == (0,)
    assert list(m.tree_sleep_policy) == [mujoco.mjtSleepPolicy.mjSLEEP_ALLOWED, *compiled[1:]]
    assert list(m.dof_length) == [0.0, 1.0, 1.0]
    assert Simulation(model, [drive], keyframe=None).sleeping_trees == () and model.dof_length[0] == 1.0  # the copy's
    spec = mujoco.MjSpec.from_string(TREES)
    spec.body("driven").sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER  # the model's own word: never
    assert Simulation(_sleeping(spec.compile()), [drive], keyframe=None, sleep=True).sleeping_trees == ()


def _bench_batch(seeds, nstep: int = 1200):
    """The settled single axis as one simulation or a batch (``seeds``, one each) of bench.xml, MuJoCo's sleeping on,
    its valve opened at step 300 and closed at 850, at the end stop: each simulation's carriage after every step and
    whether its tree slept before the command and at the stop."""
    sim = Simulation(_sleeping(mjcf.load("bench", "bench.xml")), [gantry_drives()["x"]], nsim=len(seeds), nthread=2,
                     seeds=seeds, sleep=True)
    valve = sim.layer.drives[0].valve
    sim.layer.cmd[:] = valve.code(valve.null_ma)
    x, slept = [], []
    for k in range(nstep):
        if k in (300, 850):
            sim.layer.cmd[:] = 3000.0 if k == 300 else valve.code(valve.null_ma)
        sim.step(1)
        x.append(sim.qpos[:, 0].copy())
        if sim.batch is None and k in (299, nstep - 1):
            slept.append(bool(sim.data.tree_asleep[0] >= 0))
    return sim, np.array(x), slept


def test_a_batch_whose_trees_sleep_equals_its_runs_one_at_a_time():
    batch, x_batch, _ = _bench_batch([3, 4])
    assert batch.sleeping_trees == (0,) and batch.batch.persistent
    for i, seed in enumerate((3, 4)):
        one, x_one, slept = _bench_batch([seed])
        assert one.sleeping_trees == (0,) and slept == [True, True]  # asleep held, woken, asleep at the stop
        np.testing.assert_array_equal(x_batch[:, i], x_one[:, 0])  # oracle: the simulation run alone
    assert np.ptp(x_batch[:, 0]) > 0.1  # the command moved it


# -- steps of a model asleep ----------------------------------------------------------------------------------------


def _data_arrays(data: mujoco.MjData) -> dict:
    """Every array and number of ``data`` but its stage timers (which count MuJoCo's steps) and the constraint
    and contact arrays in its arena (beyond their counts, kept here, they hold whatever the arena held last)."""
    out = {}
    for name in dir(data):
        value = getattr(data, name, None) if not name.startswith(("_", "efc_", "contact")) else None
        if isinstance(value, np.ndarray | int | float):
            out[name] = np.copy(value)
    return out


def _blocks(scene_name, controller, nsim, frozen, monkeypatch, push=None):
    """``scene_name``'s 2 s run under ``controller`` in blocks of 250 periods from C (Python between them, where
    ``push`` = (block, body, N) holds a force on a body along x for that block), the frozen steps of a model
    asleep taken (``frozen``) or every step MuJoCo's own: the log, the layer's state, MuJoCo's state rows or its
    ``mjData``'s arrays, and the steps MuJoCo took (one simulation)."""
    from pneumanip.actuators.layer import PneumaticLayer

    if not frozen:
        monkeypatch.setattr(PneumaticLayer, "frozen_steps", property(lambda self: False))
    scene = get_scene(scene_name)
    tree = scene.tree()
    starts, targets = scene.default_task()
    ep = start_episode(scene, [tree] * nsim, tree, scene.check_controller(controller), starts, targets,
                       np.arange(nsim))
    run(scene, controller=controller, duration_s=0.01)  # the controllers' updates compiled: periods from C
    n = 2000
    t, pos = np.zeros(n + 1), np.zeros((nsim, n + 1, len(ep.qidx))).transpose(1, 0, 2)
    periods = ep.periods(t, pos)
    for b in range(n // 250):
        if push is not None and nsim == 1:
            ep.sim.data.xfrc_applied[push[1], 0] = push[2] if b == push[0] else 0.0
        assert ep.sim.run_periods(periods, ep.every, 250, 250 * b) == (250, None)
    state = ep.sim.batch.state.copy() if ep.sim.batch is not None else _data_arrays(ep.sim.data)
    steps = None if ep.sim.batch is not None else ep.sim.data.timer[mujoco.mjtTimer.mjTIMER_STEP].number
    return np.array(pos), ep.sim.layer.state_at(ep.sim.time, ep.sim.qpos, ep.sim.qvel), state, steps


@pytest.mark.parametrize("scene_name, controller, nsim, push", [
    ("gantry", "trajectory", 1, None), ("gantry", "servo", 1, (6, 1, 300.0)), ("gantry", "trajectory", 3, None)])
def test_a_step_of_a_model_whose_every_tree_sleeps_is_mujocos_own_to_the_bit(scene_name, controller, nsim, push,
                                                                             monkeypatch):
    """Once every tree sleeps and nothing wakes one, the compiled loop advances MuJoCo's time alone instead of
    calling ``mj_step``. Oracle: MuJoCo's own step, every step: the same log, drives and MuJoCo state to the bit
    (every ``mjData`` array and count, one simulation; the batch's state rows), on the gantry's moves, and with a
    push on the X carriage from Python between two blocks (which the first step after Python wakes)."""
    frozen = _blocks(scene_name, controller, nsim, True, monkeypatch, push)
    monkeypatch.undo()
    stepped = _blocks(scene_name, controller, nsim, False, monkeypatch, push)
    np.testing.assert_array_equal(frozen[0], stepped[0])
    np.testing.assert_array_equal(frozen[1], stepped[1])
    if nsim == 1:
        assert frozen[2].keys() == stepped[2].keys()
        for name in frozen[2]:
            np.testing.assert_array_equal(frozen[2][name], stepped[2][name], err_msg=name)
        assert stepped[3] == 2000 and frozen[3] < 1800, (frozen[3], stepped[3])  # it took steps of its own
    else:
        np.testing.assert_array_equal(frozen[2], stepped[2])
    assert np.ptp(frozen[0][:, :, 0]) > 0.05  # X moved


def test_a_model_that_may_hold_something_moving_while_asleep_steps_with_mujoco_every_step():
    """A sensor of the clock, contacts, the energy's computation, an integrator of several stages or a MuJoCo
    callback a step runs: the loop calls ``mj_step`` every step (``PneumaticLayer.frozen_steps``); the single axis as it comes,
    its joint's position sensed, takes the time alone."""

    def frozen(model):
        sim = Simulation(_sleeping(model), [gantry_drives()["x"]], sleep=True)
        sim.step(1)  # the loop's frame made
        return sim, sim.layer.frozen_steps

    def changed(change):
        model = mjcf.load("bench", "bench.xml")
        change(model)
        return frozen(model)[1]

    spec = mujoco.MjSpec.from_file(str(ROOT / "pneumanip" / "mjcf" / "bench" / "bench.xml"))
    spec.add_sensor(type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                    objname=spec.joints[0].name)
    sensed, ok = frozen(spec.compile())
    assert ok and sensed.model.nsensor >= 1
    floor = mujoco.MjSpec.from_file(str(ROOT / "pneumanip" / "mjcf" / "bench" / "bench.xml"))
    floor.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.1], pos=[0.0, 0.0, -1.0], contype=1,
                             conaffinity=1)
    ball = floor.worldbody.add_body(pos=[0.0, 0.0, -0.5])
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0.0, 0.0], contype=1, conaffinity=1)
    sim, ok = frozen(floor.compile())
    assert not ok and not sim.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT  # contacts possible
    spec.add_sensor(type=mujoco.mjtSensor.mjSENS_CLOCK)
    assert not frozen(spec.compile())[1]
    assert not changed(lambda m: setattr(m.opt, "enableflags", m.opt.enableflags | mujoco.mjtEnableBit.mjENBL_ENERGY))
    assert not changed(lambda m: setattr(m.opt, "integrator", mujoco.mjtIntegrator.mjINT_RK4))
    mujoco.set_mjcb_passive(lambda m, d: None)  # a callback set
    try:
        assert not sensed.layer.frozen_steps
    finally:
        mujoco.set_mjcb_passive(None)
    assert sensed.layer.frozen_steps


def test_an_axis_woken_by_a_command_from_python_and_asleep_again_steps_as_mujoco_steps_it(monkeypatch):
    """The single axis stepped 100 steps a call: asleep, a command from Python between two calls (the first step
    after Python is MuJoCo's), the move, the valve closed, asleep again at the end stop. Oracle: every step
    MuJoCo's own: the same carriage, chambers and ``mjData`` to the bit."""
    from pneumanip.actuators.layer import PneumaticLayer

    def axis(frozen):
        with monkeypatch.context() as m:
            if not frozen:
                m.setattr(PneumaticLayer, "frozen_steps", property(lambda self: False))
            sim = Simulation(_sleeping(mjcf.load("bench", "bench.xml")), [gantry_drives()["x"]], sleep=True)
            valve = sim.layer.drives[0].valve
            sim.layer.cmd[:] = valve.code(valve.null_ma)
            x = []
            for k in range(30):
                if k in (8, 17):
                    sim.layer.cmd[:] = 3000.0 if k == 8 else valve.code(valve.null_ma)
                sim.step(100)
                x.append(float(sim.data.qpos[0]))
            steps = sim.data.timer[mujoco.mjtTimer.mjTIMER_STEP].number
            return np.array(x), sim.layer.state_at(sim.time, sim.qpos, sim.qvel), _data_arrays(sim.data), steps

    frozen, stepped = axis(True), axis(False)
    np.testing.assert_array_equal(frozen[0], stepped[0])
    np.testing.assert_array_equal(frozen[1], stepped[1])
    for name in stepped[2]:
        np.testing.assert_array_equal(frozen[2][name], stepped[2][name], err_msg=name)
    assert stepped[3] == 3000 and frozen[3] < 2000, (frozen[3], stepped[3])
    assert np.ptp(frozen[0]) > 0.1  # the command moved it
