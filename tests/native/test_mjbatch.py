"""MuJoCo's C batch bound with ctypes (pneumanip._native.mjbatch) against mujoco.batch.Batch, the binding MuJoCo ships
of the same C batch: the oracle for every call the simulator makes of it."""

import ctypes

import mujoco
import numpy as np
import pytest
from mujoco import batch as mjbatch

from pneumanip import mjcf
from pneumanip._native.mjbatch import CBatch, field_offsets
from pneumanip.errors import ConfigError
from pneumanip.scenes import get_scene

XML = """
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <body name="cart"><joint name="x" type="slide" axis="1 0 0" frictionloss="0.3" range="-1 1"/>
      <geom type="box" size=".1 .1 .1" mass="2"/>
      <body name="pole" pos="0 0 .1"><joint name="h" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 .6" size=".02" mass=".3"/></body></body>
  </worldbody>
  <actuator><motor joint="x"/></actuator>
  <keyframe><key name="tilted" qpos="0.1 0.3"/></keyframe>
</mujoco>"""


def _both(nsim=6):
    model = mujoco.MjModel.from_xml_string(XML)
    ours, theirs = CBatch(model, nsim, nthread=2), mjbatch.Batch(model, nsim=nsim, nthread=2)
    for b in (ours, theirs):
        b.expand("body_mass")[:, 1] = 1.0 + np.arange(nsim)
        b.expand("dof_frictionloss")[:, 0] = 0.1 * np.arange(nsim)
        b.reset(keyframe=0, stage=mujoco.mjtStage.mjSTAGE_ACC)
    return ours, theirs


def test_step_reset_and_fields_equal_mujocos_batch_bit_for_bit():
    ours, theirs = _both()
    for b in (ours, theirs):
        b.bind("ctrl")[:] = np.linspace(-3, 3, 6)[:, None]
        b.step(nstep=40)
        b.step(stage=mujoco.mjtStage.mjSTAGE_VEL)
    for field in ("time", "qpos", "qvel", "ctrl", "xpos", "actuator_length", "actuator_velocity"):
        np.testing.assert_array_equal(ours.bind(field), theirs.bind(field), err_msg=field)
    assert np.ptp(ours.bind("qpos")[:, 1]) > 0.01  # the per-simulation masses and friction took effect
    np.testing.assert_array_equal(ours.warning, theirs.warning)
    ours.reset(keyframe=-1)
    np.testing.assert_array_equal(ours.bind("qpos"), 0.0)
    assert not ours.bind("xpos").flags.writeable  # an output: a write would be lost at the next call


def test_apply_runs_a_c_function_on_each_simulation_with_its_index():
    """A ctypes function (the batch's mjfBatchFunc) sees each simulation once, with its own state loaded."""
    ours, _ = _both()
    seen = {}
    off = field_offsets()

    @ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p)
    def func(m, d, sim, arg):
        qpos = ctypes.cast(ctypes.c_void_p.from_address(d + off["d.qpos"]).value, ctypes.POINTER(ctypes.c_double))
        seen[sim] = qpos[1]
        qpos[0] = float(sim)  # saved back: the state rows hold it after the call

    ours.apply(ctypes.cast(func, ctypes.c_void_p).value, 0)
    assert sorted(seen) == list(range(6)) and all(v == 0.3 for v in seen.values())
    np.testing.assert_array_equal(ours.bind("qpos")[:, 0], np.arange(6.0))


def test_field_offsets_read_another_models_data():
    """The offsets were found on a small model; they hold for any model's mjData and mjModel."""
    scene = get_scene("gantry")
    model = scene.model(scene.tree())
    data = mujoco.MjData(model)
    data.time = 0.125
    off = field_offsets()
    for name in ("qpos", "qvel", "ctrl", "actuator_length", "actuator_velocity"):
        assert ctypes.c_uint64.from_address(data._address + off["d." + name]).value == getattr(data, name).ctypes.data
    assert ctypes.c_uint64.from_address(model._address + off["m.dof_frictionloss"]).value == \
        model.dof_frictionloss.ctypes.data
    assert ctypes.c_double.from_address(data._address + off["d.time"]).value == 0.125


def test_a_python_physics_callback_is_refused_in_one_line():
    model = mujoco.MjModel.from_xml_string(XML)
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(lambda m, d: None)
    try:
        with pytest.raises(ConfigError, match="mjcb_control is a Python function"):
            CBatch(model, 2)
    finally:
        mujoco.set_mjcb_control(previous)


def test_stage_timers_off_changes_no_physics_and_leaves_a_users_clock_alone():
    """pneumanip.sim.simulation.stage_timers_off: MuJoCo's stage timers read zero inside, the state is the same bit for bit
    (oracle: the same steps with MuJoCo's own clock), and a clock the user set is neither replaced nor unset."""
    from pneumanip.sim.simulation import stage_timers_off

    model = mjcf.load("bench", "bench.xml")
    timed, untimed = mujoco.MjData(model), mujoco.MjData(model)
    timed.ctrl[:] = untimed.ctrl[:] = 20.0
    for _ in range(200):
        mujoco.mj_step(model, timed)
    with stage_timers_off():
        assert mujoco.get_mjcb_time() is not None
        for _ in range(200):
            mujoco.mj_step(model, untimed)
    assert mujoco.get_mjcb_time() is None
    step = mujoco.mjtTimer.mjTIMER_STEP
    assert timed.timer[step].duration > 0.0 and untimed.timer[step].duration == 0.0
    assert timed.timer[step].number == untimed.timer[step].number == 200
    np.testing.assert_array_equal(timed.qpos, untimed.qpos)
    np.testing.assert_array_equal(timed.qvel, untimed.qvel)
    assert np.any(timed.qpos != 0.0)

    users = ctypes.CFUNCTYPE(ctypes.c_double)(lambda: 42.0)
    mujoco.set_mjcb_time(users)
    try:
        with stage_timers_off():
            mine = mujoco.get_mjcb_time()
        assert mine is users and mujoco.get_mjcb_time() is users
    finally:
        mujoco.set_mjcb_time(None)
