"""Speed of pneumanip against bare MuJoCo of the same model, side by side in one process (``make bench``).

The rows of docs/performance.md, each over ``--repeat`` rounds (a range, since the machine is shared):

1. single axis (bench.xml), one simulation at 1 ms: ``Simulation.step`` (layer and ``mj_step`` in
   one compiled loop) against a Python loop of bare ``mujoco.mj_step`` (the usual way of timing MuJoCo from Python), and
   against MuJoCo's own loop in C (``mj_step(..., nstep=)``: no Python per step on either side), also
   with the friction loss the layer writes;
2. the gantry scene's model, batches of N = 1, 64, 1024: simulation-steps/s of bare ``Batch.step()``
   against the episode's control periods (controllers, then layer and MuJoCo in the batch's threads),
   alternating, best of three;
3. one 2 s gantry run at 1 kHz control: real-time factor of the loop, and bare MuJoCo's own, without and
   with the friction loss the layer writes (five friction constraints the solver then carries);
4. whole processes, warm caches: ``pneumanip run gantry`` and ``pneumanip scenes``, against the
   interpreter starting and importing mujoco;
5. with ``--sweep``: 1000 gantry moves of 2 s (Monte Carlo, servo, benchmarks/bench_sweep.py);
6. one warm 2 s gantry run under the servo and under the trajectory controller, the gantry's model sleeping in
   MuJoCo as it comes (``Gantry.sleep``: its tree sleeps once its drives do) and with its sleeping off, against bare
   ``mj_step(nstep=2000)``, and 256 such runs as one batch, set-up included, against bare ``Batch.step`` of the same
   model (its batch made and stepped 2000 times); a warm period's CPU time with and without the controllers
   (:func:`bench_warm_periods`). The bare side always steps the model awake, as its MJCF comes;
7. with ``--identify``: ``identify`` on a 20 s gantry excitation (benchmarks/bench_identify.py), against bare
   ``mj_step`` for as many steps as its simulations took, on one thread.

Both sides step with MuJoCo's stage timers off (``pneumanip.sim.simulation.stage_timers_off``, as ``episode.run``
steps) and, where no geoms can collide, its collision stage off (as a ``Simulation`` steps its copy,
:func:`pneumanip.sim.simulation.contacts_possible`): the ratios compare the same MuJoCo work. Bare MuJoCo as it comes
(timers and collision stage on) is shown beside them.

Run: ``.venv/bin/python benchmarks/bench_layer.py [--quick] [--repeat 3] [--sweep] [--identify] [--json out.json]``;
prints a table and one JSON object.
"""

import argparse
import copy
import os
import subprocess
import sys
import time

import mujoco
import numpy as np
from _made import write_results  # benchmarks/_made.py: how the results were made
from mujoco import batch as mjbatch

from pneumanip import mjcf
from pneumanip._native.jit import njit
from pneumanip.controllers.base import bind
from pneumanip.episode.loop import run, start_episode
from pneumanip.scenes import get_scene
from pneumanip.scenes.gantry import gantry_drives
from pneumanip.sim.simulation import Simulation, contacts_possible, stage_timers_off


def as_pneumanip_steps(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` set as a ``Simulation`` steps its own: the collision stage off where it can find
    nothing (the same bits)."""
    model = copy.copy(model)
    if not contacts_possible(model):
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return model


def awake(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` with MuJoCo's island sleeping off, as its MJCF comes: the bare side of every row."""
    model = copy.copy(model)
    model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    return model


def best_of(fn, repeat=3):
    return min(fn() for _ in range(repeat))


def bench_single(nstep: int) -> dict:
    as_it_comes = mjcf.load("bench", "bench.xml")
    model = as_pneumanip_steps(as_it_comes)
    data = mujoco.MjData(model)

    def bare(model=model):
        t = time.perf_counter()
        for _ in range(nstep):
            mujoco.mj_step(model, data)
        return time.perf_counter() - t

    sim = Simulation(model, [gantry_drives()["x"]])
    sim.layer.cmd[:] = 1800
    sim.step(10)

    def layered():
        sim.reset()
        sim.layer.cmd[:] = 2200
        t = time.perf_counter()
        sim.step(nstep)
        return time.perf_counter() - t

    def bare_in_c(model=model):  # MuJoCo's own loop (mj_step's nstep), as pneumanip's steps run: no Python per step
        d = mujoco.MjData(model)
        t = time.perf_counter()
        mujoco.mj_step(model, d, nstep=nstep)
        return time.perf_counter() - t

    td = best_of(lambda: bare(as_it_comes))  # MuJoCo as it comes: its stage timers and collision stage on
    with stage_timers_off():  # as pneumanip steps (episode.run), and bare MuJoCo likewise
        tb, tl, tc = best_of(bare), best_of(layered), best_of(bare_in_c)
        # and with the friction loss the layer wrote at the end (the friction constraint's row MuJoCo then solves)
        tf = best_of(lambda: bare_in_c(copy.copy(sim.model)))
    return {"bare_steps_per_s": nstep / tb, "layer_steps_per_s": nstep / tl, "ratio": tl / tb,
            "bare_timed_steps_per_s": nstep / td, "bare_c_steps_per_s": nstep / tc, "ratio_c": tl / tc,
            "bare_c_friction_steps_per_s": nstep / tf}


def bench_batch(nsim: int, nstep: int) -> dict:
    """Sim-steps/s of the episode's control periods (controllers, layer, MuJoCo) against bare
    ``Batch.step()`` of the same model and batch size, alternating, best of three each."""
    scene = get_scene("gantry")
    tree = scene.tree()
    as_it_comes = awake(scene.model(tree))  # the scene's own model (no brick or table for the X move)
    b, bt = (mjbatch.Batch(m, nsim=nsim, nthread=0) for m in (as_pneumanip_steps(as_it_comes), as_it_comes))
    b.step()
    bt.step()
    s0, r0 = scene.default_task()
    ep = start_episode(scene, [tree] * nsim, tree, scene.check_controller(None), s0, r0, np.arange(nsim))
    ep.control_period()  # compile and warm up

    def bare(b=b):
        t = time.perf_counter()
        for _ in range(nstep):
            b.step()
        return time.perf_counter() - t

    def full():
        t = time.perf_counter()
        for _ in range(nstep // ep.every):
            ep.control_period()
        return time.perf_counter() - t

    tb, tf, td = np.inf, np.inf, np.inf
    for _ in range(3):
        td = min(td, bare(bt))  # MuJoCo as it comes: stage timers and collision stage on
        with stage_timers_off():  # as pneumanip steps, and bare MuJoCo likewise
            tb, tf = min(tb, bare()), min(tf, full())
    return {"nsim": nsim, "bare_sim_steps_per_s": nsim * nstep / tb, "full_sim_steps_per_s": nsim * nstep / tf,
            "ratio": tf / tb, "bare_timed_sim_steps_per_s": nsim * nstep / td}


def bench_run() -> dict:
    scene = get_scene("gantry")
    run(scene, duration_s=0.02, trajectory=False)  # its kernels loaded (or, after a source change, compiled)
    r = run(scene, duration_s=2.0, trajectory=False)
    as_it_comes = awake(scene.model(scene.tree()))
    data = mujoco.MjData(as_it_comes)
    t = time.perf_counter()
    for _ in range(2000):
        mujoco.mj_step(as_it_comes, data)
    timed = 2.0 / (time.perf_counter() - t)  # MuJoCo as it comes: stage timers and collision stage on
    model = as_pneumanip_steps(as_it_comes)
    mujoco.mj_resetData(model, data)
    with stage_timers_off():  # as episode.run steps
        t = time.perf_counter()
        for _ in range(2000):
            mujoco.mj_step(model, data)
        bare = 2.0 / (time.perf_counter() - t)
    # bare MuJoCo again, with the friction loss the layer writes (its constraint rows cost the solver): the
    # model as the layer leaves it after the same run, stepped from the same start without the layer
    sim = scene.build([scene.tree()], seeds=np.arange(1))
    sim.step(2000)
    with_friction = awake(sim.model)
    data = mujoco.MjData(with_friction)
    mujoco.mj_resetDataKeyframe(with_friction, data, sim._key)
    with stage_timers_off():
        t = time.perf_counter()
        for _ in range(2000):
            mujoco.mj_step(with_friction, data)
        friction = 2.0 / (time.perf_counter() - t)
    return {"run_realtime_factor": r.realtime_factor, "bare_realtime_factor": bare,
            "bare_with_friction_realtime_factor": friction, "bare_timed_realtime_factor": timed}


def _key(stem: str, controller: str, islands: bool) -> str:
    """A result's key: ``stem`` for the servo on the gantry as it comes (its model sleeping in MuJoCo),
    ``stem_<controller>`` for another controller, ``..._awake`` with the model's sleeping off."""
    return stem + ("" if controller == "servo" else f"_{controller}") + ("" if islands else "_awake")


def _gantry(islands: bool):
    """The gantry scene, its model sleeping in MuJoCo (``Gantry.sleep``, as it comes) where ``islands``."""
    scene = get_scene("gantry")
    scene.sleep = islands
    return scene


def bench_warm_run(controller: str = "servo", islands: bool = True) -> dict:
    """One warm 2 s gantry run under ``controller`` (its kernels loaded, as in a sweep, tune or gym loop), its model
    sleeping in MuJoCo where ``islands``: the whole ``run()`` call and the run's own time (``wall_s``) against bare
    ``mj_step(nstep=2000)`` of the same model awake, alternating, best of five; keys as :func:`_key` makes them."""
    scene = _gantry(islands)
    run(scene, controller=controller, duration_s=0.05, trajectory=False)
    model = as_pneumanip_steps(awake(scene.model(scene.tree())))
    data = mujoco.MjData(model)
    bare, call, wall = np.inf, np.inf, np.inf
    for _ in range(5):
        mujoco.mj_resetData(model, data)
        with stage_timers_off():
            t = time.perf_counter()
            mujoco.mj_step(model, data, nstep=2000)
            bare = min(bare, time.perf_counter() - t)
        t = time.perf_counter()
        r = run(scene, controller=controller, duration_s=2.0, trajectory=False)
        call, wall = min(call, time.perf_counter() - t), min(wall, r.wall_s)
    key = _key("warm", controller, islands)
    return {f"{key}_run_s": wall, f"{key}_run_call_s": call, f"{key}_bare_s": bare}


@njit(cache=True, any_layout=True)
def _replay(count, cmds, cmd):
    """Period ``count[0]``'s recorded valve commands ``cmds (nperiod x ndrive)`` into ``cmd (1 x ndrive)``."""
    k = count[0]
    for j in range(cmd.shape[1]):
        cmd[0, j] = cmds[k, j]
    count[0] = k + 1


def bench_warm_periods(nperiod: int = 2000, repeat: int = 5, controller: str = "servo", islands: bool = True) -> dict:
    """Where a warm gantry run's control periods under ``controller`` (its model sleeping in MuJoCo where
    ``islands``) spend their CPU time (``time.process_time``, which the machine's load disturbs less than the wall
    clock), us a period, best of ``repeat``: the run's periods from C (the controllers' compiled updates, the layer,
    MuJoCo, the loop's logging and checks); the same periods replaying the valve commands they wrote (one call a
    period writing them: the same physics, positions equal bit for bit, without the controllers); bare ``mj_step``
    of the same model, every tree awake; keys as :func:`_key` makes them (``warm_period...``)."""
    scene = _gantry(islands)
    run(scene, controller=controller, duration_s=0.05, trajectory=False)  # the updates compiled

    def episode():
        cfg = scene.tree()
        starts, targets = scene.default_task()
        ep = start_episode(scene, scene.per_sim_configs(cfg, None, 1), cfg, controller, starts, targets,
                           np.arange(1))
        return ep, np.zeros(nperiod + 1), np.zeros((nperiod + 1, 1, len(ep.qidx)))

    def timed(ep, periods):
        with stage_timers_off():
            t = time.process_time()
            ep.sim.run_periods(periods, ep.every, nperiod, 0)
            return time.process_time() - t

    ep, t_log, pos = episode()
    cmd = ep.sim.layer.cmd
    written = np.zeros((nperiod + 1, 1, cmd.shape[1]))
    periods = ep.periods(t_log, pos, [(cmd[0, j:].ctypes.data, 0) for j in range(cmd.shape[1])], written)
    ep.sim.run_periods(periods, ep.every, nperiod, 0)
    cmds, moved = np.ascontiguousarray(written[1:, 0]), pos.copy()
    _replay(np.zeros(1, np.int64), cmds[:1].copy(), np.zeros_like(cmd))  # compiled before it is bound
    full, replayed, bare = np.inf, np.inf, np.inf
    for _ in range(repeat):
        ep, t_log, pos = episode()
        full = min(full, timed(ep, ep.periods(t_log, pos)))
        ep, t_log, pos = episode()
        calls = bind(_replay, np.zeros(1, np.int64), cmds, ep.sim.layer.cmd)
        replayed = min(replayed, timed(ep, ep.sim.periods(calls, ep.qidx, t_log, pos)))
        if not np.array_equal(pos, moved):
            raise RuntimeError("the replayed commands moved the gantry otherwise than the run")
        bare_model = awake(ep.sim.model)  # no tree sleeps
        data = mujoco.MjData(bare_model)
        with stage_timers_off():
            t = time.process_time()
            mujoco.mj_step(bare_model, data, nstep=nperiod * ep.every)
            bare = min(bare, time.process_time() - t)
    us = 1e6 / nperiod
    key = _key("warm_period", controller, islands)
    return {f"{key}_us": full * us, f"{key}_replayed_us": replayed * us, f"{key}_bare_us": bare * us}


def bench_sweep_batch(nsim: int = 256, controller: str = "servo", islands: bool = True) -> dict:
    """``nsim`` 2 s gantry runs under ``controller`` as one batch (``run(nsim=)``, set-up included), the model
    sleeping in MuJoCo where ``islands`` (its batch then keeps one ``MjData`` per simulation), against bare
    ``Batch.step`` of the scene's model awake (the batch made, then 2000 steps), alternating, best of three;
    ``sweep_loop_s`` the run's control periods alone (its ``wall_s``), the rest of the call its set-up and results;
    keys as :func:`_key` makes them."""
    scene = _gantry(islands)
    run(scene, controller=controller, duration_s=0.05, nsim=2, trajectory=False)
    model = as_pneumanip_steps(awake(get_scene("gantry").model(scene.tree())))
    bare, full, loop = np.inf, np.inf, np.inf
    for _ in range(3):
        with stage_timers_off():
            t = time.perf_counter()
            b = mjbatch.Batch(model, nsim=nsim, nthread=0)
            b.step(nstep=2000)
            bare = min(bare, time.perf_counter() - t)
        t = time.perf_counter()
        r = run(scene, controller=controller, duration_s=2.0, nsim=nsim, trajectory=False)
        if time.perf_counter() - t < full:
            full, loop = time.perf_counter() - t, r.wall_s
    key = _key("sweep", controller, islands)
    return {"sweep_nsim": nsim, f"{key}_s": full, f"{key}_loop_s": loop, f"{key}_bare_s": bare}


def bench_identify() -> dict:
    """``identify`` from the defaults on a 20 s excitation of the gantry's X axis (benchmarks/bench_identify.py's
    data), against bare ``mj_step(nstep=)`` of the same model for as many steps as its simulations took."""
    import tempfile
    from pathlib import Path

    from bench_identify import make_record

    from pneumanip.identification.fit import identify
    from pneumanip.identification.record import read_data

    scene = get_scene("gantry")
    data = read_data(make_record(Path(tempfile.mkdtemp()), 20.0), scene, "x")
    t = time.perf_counter()
    fit = identify(scene, data)
    wall = time.perf_counter() - t
    model = as_pneumanip_steps(scene.model(scene.tree()))
    d = mujoco.MjData(model)
    with stage_timers_off():
        t = time.perf_counter()
        mujoco.mj_step(model, d, nstep=data.t.size)
        per_run = time.perf_counter() - t
    return {"identify_s": wall, "identify_duration_s": float(data.t[-1]), "identify_simulations": fit.evaluations,
            "identify_bare_one_thread_s": per_run * fit.simulated_s / float(data.t[-1])}


def process_seconds(args: list[str], repeat: int) -> float:
    """Median wall time of a whole process (the cache is warm: one run first, not counted)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    ts = []
    for k in range(repeat + 1):
        t = time.perf_counter()
        subprocess.run([sys.executable, *args], env=env, capture_output=True, check=False)
        if k:
            ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def bench_processes(repeat: int) -> dict:
    return {"run_gantry_s": process_seconds(["-m", "pneumanip", "run", "gantry", "--no-progress"], repeat),
            "run_tsiclon_s": process_seconds(["-m", "pneumanip", "run", "tsiclon", "--no-progress"], repeat),
            "scenes_s": process_seconds(["-m", "pneumanip", "scenes"], repeat),
            "import_mujoco_s": process_seconds(["-c", "import mujoco"], repeat),
            "python_s": process_seconds(["-c", "pass"], repeat)}


def bench_sweep() -> dict:
    from pneumanip.sweep import runner as sw

    scene = get_scene("gantry")
    vary = {p: sw.Distribution.parse(d) for p, d in scene.variations.items()}
    runs = sw.plan(scene, 1000, vary, seed=0)
    sw.sweep(scene, runs[:2], controller="servo", duration_s=0.05, chunk=2)
    t = time.perf_counter()
    sw.sweep(scene, runs, controller="servo", duration_s=2.0, chunk=250)
    return {"monte_carlo_1000_s": time.perf_counter() - t}


def one_round(quick: bool, sweep: bool) -> dict:
    out = {"single_axis": bench_single(5000 if quick else 50000)}
    out["gantry_batch"] = [bench_batch(n, s) for n, s in ((1, 2000), (64, 300), (1024, 40 if quick else 100))]
    out.update(bench_run())
    for controller in ("servo", "trajectory"):
        for islands in (True, False):
            out.update(bench_warm_run(controller, islands))
    out.update(bench_warm_periods())
    out.update(bench_warm_periods(controller="trajectory"))
    out.update(bench_warm_periods(controller="trajectory", islands=False))
    out.update(bench_sweep_batch())
    out.update(bench_sweep_batch(controller="trajectory"))
    out.update(bench_sweep_batch(islands=False))
    out.update(bench_processes(2 if quick else 3))
    if sweep:
        out.update(bench_sweep())
    return out


def _range(values, fmt="{:.2f}") -> str:
    lo, hi = min(values), max(values)
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}-{fmt.format(hi)}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sweep", action="store_true", help="also time 1000 gantry moves of 2 s")
    ap.add_argument("--identify", action="store_true", help="also time identify on a 20 s excitation (once)")
    ap.add_argument("--json", metavar="FILE", help="write the rounds as JSON")
    a = ap.parse_args()
    rounds = [one_round(a.quick, a.sweep) for _ in range(a.repeat)]
    load = os.getloadavg()[0]
    sa = [r["single_axis"] for r in rounds]
    rows = [("single axis, one simulation, 1 ms: layer + mj_step / bare mj_step", [s["ratio"] for s in sa],
             f"{_range([s['layer_steps_per_s'] / 1e3 for s in sa], '{:.0f}')}k against "
             f"{_range([s['bare_steps_per_s'] / 1e3 for s in sa], '{:.0f}')}k steps/s (as it comes, timers and "
             f"collision on {_range([s['bare_timed_steps_per_s'] / 1e3 for s in sa], '{:.0f}')}k)"),
            ("the same against bare MuJoCo's own loop in C (mj_step nstep)", [s["ratio_c"] for s in sa],
             f"{_range([s['bare_c_steps_per_s'] / 1e3 for s in sa], '{:.0f}')}k steps/s; with the layer's friction "
             f"loss {_range([s['bare_c_friction_steps_per_s'] / 1e3 for s in sa], '{:.0f}')}k")]
    for k, n in enumerate((1, 64, 1024)):
        b = [r["gantry_batch"][k] for r in rounds]
        rows.append((f"gantry batch N = {n}: layer + controllers / bare Batch.step", [x["ratio"] for x in b],
                     f"{_range([x['full_sim_steps_per_s'] / 1e3 for x in b], '{:.0f}')}k against "
                     f"{_range([x['bare_sim_steps_per_s'] / 1e3 for x in b], '{:.0f}')}k sim-steps/s (as it comes "
                     f"{_range([x['bare_timed_sim_steps_per_s'] / 1e3 for x in b], '{:.0f}')}k)"))
    rows.append(("one 2 s gantry run (loop), x real time", [r["run_realtime_factor"] for r in rounds],
                 f"bare MuJoCo {_range([r['bare_realtime_factor'] for r in rounds], '{:.0f}')}x, with the layer's "
                 f"friction loss {_range([r['bare_with_friction_realtime_factor'] for r in rounds], '{:.0f}')}x; "
                 f"MuJoCo as it comes {_range([r['bare_timed_realtime_factor'] for r in rounds], '{:.0f}')}x"))
    for key, what in (("warm", "one warm 2 s gantry run, servo: the run / bare mj_step(nstep=2000)"),
                      ("warm_trajectory", "the same under the trajectory controller (the scene's default)"),
                      ("warm_awake", "the servo's, the model's sleeping off (Gantry.sleep = False)"),
                      ("warm_trajectory_awake", "the trajectory controller's, the model's sleeping off")):
        rows.append((what, [r[f"{key}_run_s"] / r[f"{key}_bare_s"] for r in rounds],
                     f"{_range([2.0 / r[f'{key}_run_s'] for r in rounds], '{:.0f}')}x real time; the whole run() call "
                     f"{_range([r[f'{key}_run_call_s'] / r[f'{key}_bare_s'] for r in rounds], '{:.1f}')}x; bare "
                     f"{_range([2.0 / r[f'{key}_bare_s'] for r in rounds], '{:.0f}')}x real time"))
    for key, what in (("warm_period", "a warm servo period's CPU time, us: the run's periods from C"),
                      ("warm_period_trajectory", "the same under the trajectory controller"),
                      ("warm_period_trajectory_awake", "the same, the model's sleeping off")):
        replayed = _range([r[f"{key}_replayed_us"] for r in rounds])
        rows.append((what, [r[f"{key}_us"] for r in rounds],
                     f"replaying their valve commands (no controller) {replayed} us; bare mj_step "
                     f"{_range([r[f'{key}_bare_us'] for r in rounds])} us"))
    for key, what in (("sweep", f"{rounds[0]['sweep_nsim']} gantry runs of 2 s, servo, one batch, set-up included / "
                                "bare Batch.step"),
                      ("sweep_trajectory", "the same under the trajectory controller"),
                      ("sweep_awake", "the servo's, the model's sleeping off (no MjData kept per simulation)")):
        rows.append((what, [r[f"{key}_s"] / r[f"{key}_bare_s"] for r in rounds],
                     f"{_range([r[f'{key}_s'] for r in rounds])} s (its periods "
                     f"{_range([r[f'{key}_loop_s'] for r in rounds])} s) against "
                     f"{_range([r[f'{key}_bare_s'] for r in rounds])} s"))
    rows.append(("pneumanip run gantry, whole process (warm), s", [r["run_gantry_s"] for r in rounds],
                 f"python -c 'import mujoco' {_range([r['import_mujoco_s'] for r in rounds])} s"))
    rows.append(("pneumanip run tsiclon (lqr), whole process (warm), s", [r["run_tsiclon_s"] for r in rounds],
                 f"python -c 'import mujoco' {_range([r['import_mujoco_s'] for r in rounds])} s"))
    rows.append(("pneumanip scenes, whole process, s", [r["scenes_s"] for r in rounds],
                 f"python -c pass {_range([r['python_s'] for r in rounds])} s"))
    if a.sweep:
        rows.append(("1000 gantry moves of 2 s (servo, chunks of 250), s", [r["monte_carlo_1000_s"] for r in rounds],
                     ""))
    if a.identify:
        f = rounds[0]["identify"] = bench_identify()  # once: it takes a minute
        rows.append((f"identify, {f['identify_duration_s']:.0f} s gantry excitation, default fit, s", [f["identify_s"]],
                     f"{f['identify_simulations']} simulations; bare mj_step for as many steps on one thread "
                     f"{f['identify_bare_one_thread_s']:.1f} s "
                     f"({f['identify_s'] / f['identify_bare_one_thread_s']:.2f}x)"))
    print(f"{a.repeat} rounds, load average {load:.1f} on {os.cpu_count()} cores")
    print(f"{'what':72s} {'measured':>12s}  beside it")
    for what, values, beside in rows:
        print(f"{what:72s} {_range(values):>12s}  {beside}")
    out = {"load_average": load, "rounds": rounds}
    write_results(a.json, out)


if __name__ == "__main__":
    main()
