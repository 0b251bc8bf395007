"""The Gymnasium env's stepping cost beside pneumanip's own episode loop and bare MuJoCo, one process.

Three ways through the gantry's 2 s seed move, timed side by side, best of ``--repeat``:

- bare MuJoCo: ``mj_step`` of the same compiled model, 2000 control periods of its steps;
- ``episode.run`` with the servo (``trajectory=False``), set-up included;
- ``PneumaticAxisEnv("gantry", "x")`` driven by the servo's recorded currents (one ``step`` per
  control period, ``reset`` included): what an agent's loop costs beyond its own policy.

Run: PYTHONPATH=. .venv/bin/python benchmarks/bench_gym.py [--repeat 5]
"""

import argparse
import time

import mujoco
import numpy as np

from pneumanip.episode.loop import run
from pneumanip.gym import PneumaticAxisEnv
from pneumanip.scenes import get_scene


class _Log:
    def start(self, *, sim, **kw):
        self.sim, self.cmd = sim, []

    def log(self, **kw):
        self.cmd.append(float(self.sim.layer.cmd[0, 0]))

    def close(self):
        pass


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    scene = get_scene("gantry")
    log = _Log()
    run(scene, controller="servo", recorder=log, trajectory=False)  # compile, and the commands to replay
    env = PneumaticAxisEnv("gantry", "x", controller="servo", settle_time_s=None)
    currents = [np.array([env.valve.current_of_code(c)]) for c in log.cmd]
    model = scene.model(scene.tree())
    nmj = len(currents) * int(round(scene.control_period_s / model.opt.timestep))

    def bare():
        d = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, d, 0)
        for _ in range(nmj):
            mujoco.mj_step(model, d)

    def episode():
        run(scene, controller="servo", trajectory=False)

    def gym():
        env.reset(seed=0)
        for u in currents:
            env.step(u)

    best = {}
    for _ in range(a.repeat):
        for name, f in (("bare MuJoCo", bare), ("episode.run", episode), ("gym env", gym)):
            t0 = time.perf_counter()
            f()
            best[name] = min(best.get(name, np.inf), time.perf_counter() - t0)
    sim_s = len(currents) * scene.control_period_s
    for name, wall in best.items():
        print(f"{name:12s} {wall:.3f} s for {sim_s:g} s simulated: {sim_s / wall:6.1f}x real time, "
              f"{len(currents) / wall:8.0f} control periods/s, {wall / best['bare MuJoCo']:.2f}x bare MuJoCo")
    print(f"gym env / episode.run: {best['gym env'] / best['episode.run']:.2f}")


if __name__ == "__main__":
    main()
