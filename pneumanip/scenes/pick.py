"""Pick and place with all five gantry axes: a brick moved along the X stroke and turned.

A sequencer steps through waypoints; a waypoint is reached when every axis
it names is inside its band (X, servo-controlled) or at rest against the
stop it is driven to (the point-to-point axes; the gripper's "closed" is at
rest on the brick), held for ``dwell_s``. A waypoint not reached within
``timeout_s`` fails the sequence.
"""

import math

import numpy as np

from pneumanip.controllers.base import Controller
from pneumanip.registry import register_scene
from pneumanip.scenes.gantry import Gantry

BRICK_X, PLACE_X = 0.8, 0.35
WAYPOINTS = (
    ("over the brick", {"x": BRICK_X, "y": 0.3}),
    ("down", {"z": 0.2}),
    ("grip", {"grip": 0.0}),
    ("lift", {"z": 0.0}),
    ("carry and turn", {"x": PLACE_X, "rot": math.pi / 2}),  # half a turn, stop to stop
    ("down", {"z": 0.2}),
    ("release", {"grip": 0.01}),
    ("up", {"z": 0.0}),
    ("home", {"x": 0.1, "y": 0.0, "rot": -math.pi / 2}),
)


class Sequencer(Controller):
    """Walks every simulation through ``WAYPOINTS`` by retargeting the axis controllers."""

    def __init__(self, scene, sim, x_ctl, p2p, *, period_s, dwell_s=0.1, timeout_s=4.0, rest_speed=2e-3):
        self.scene, self.sim, self.x, self.p2p = scene, sim, x_ctl, p2p
        self.period_s, self.dwell_s, self.timeout_s, self.rest_speed = period_s, dwell_s, timeout_s, rest_speed
        self.names = [a.name for a in scene.axes]
        self.q = np.array([sim.qpos_index(a.joint) for a in scene.axes])
        import mujoco

        self.v = np.array([sim.model.jnt_dofadr[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, a.joint)]
                           for a in scene.axes])

    def reset(self, start, target):
        n = self.sim.nsim
        self.k = np.zeros(n, int)
        self.dwell = np.zeros(n)
        self.t_enter = np.zeros(n)
        self.reached = np.full((n, len(WAYPOINTS)), np.nan)
        self.failed = np.zeros(n, bool)
        self._goal = {}
        self._apply(np.arange(n), 0, 0.0)

    def _apply(self, sims, k, t):
        goals = WAYPOINTS[k][1]
        if "x" in goals:
            self.x.retarget(sims, goals["x"])
        rest = [name for name in goals if name != "x"]
        if rest:
            target = self.p2p.target[sims].copy()
            for name in rest:
                target[:, self.p2p.axes.index(name)] = goals[name]
            self.p2p.retarget(sims, target)
        self.t_enter[sims] = t

    def _ok(self, i, k) -> bool:
        for name, value in WAYPOINTS[k][1].items():
            a = self.names.index(name)
            pos, vel = self.sim.qpos[i, self.q[a]], self.sim.qvel[i, self.v[a]]
            if name == "x":
                if abs(pos - value) > self.scene.axes[a].band or abs(vel) > self.rest_speed:
                    return False
            elif abs(vel) > self.rest_speed:
                return False
            elif name != "grip" and abs(pos - value) > 3 * self.scene.axes[a].band:
                return False
        return True

    def update(self, t):
        for i in range(self.sim.nsim):
            k = self.k[i]
            if k >= len(WAYPOINTS) or self.failed[i]:
                continue
            if t - self.t_enter[i] > self.timeout_s:
                self.failed[i] = True
                continue
            self.dwell[i] = self.dwell[i] + self.period_s if self._ok(i, k) else 0.0
            if self.dwell[i] >= self.dwell_s:
                self.reached[i, k] = t
                self.dwell[i] = 0.0
                self.k[i] = k + 1
                if k + 1 < len(WAYPOINTS):
                    self._apply(np.array([i]), k + 1, t)

    def signals(self):
        return {"waypoint": self.k.astype(float)}

    def report(self, sim: int = 0) -> dict:
        """Each waypoint's name and the time it was reached (None if not)."""
        return {"completed": bool(self.k[sim] >= len(WAYPOINTS)), "failed": bool(self.failed[sim]),
                "waypoints": [{"name": n, "reached_s": None if np.isnan(r) else float(r)}
                              for (n, _), r in zip(WAYPOINTS, self.reached[sim], strict=True)]}


class GantryPick(Gantry):
    """All five axes: pick the brick at x = 0.8 m, turn it, place it at x = 0.35 m, go home."""

    name = "gantry-pick"
    description = "five-axis pick and place of a brick along the X stroke (servo on X, end stops elsewhere)"
    default_controller = "servo"
    duration_s = 9.0
    # the MJCF's soft limits: on the rigid Z stop the grip waypoint is not reached (the jaws stall 1.2 mm from
    # closed, not on the brick), where the soft stop lets Z about 1 mm further down
    rigid_stops = False
    export_refusal = ("its task is a program (a sequencer stepping all five axes through the pick-and-place "
                      "waypoints), and a scene file's task is one start and one target per axis")
    unused = ()  # the brick and the table it rests on are the task
    sleep = True  # the brick rests until the jaws close on it and after it is set down (tests/sim/test_model_trim.py)

    def default_task(self):
        # the rotary starts on a stop: an on/off valve can only hold mid-stroke where it happens to stop
        starts = {"x": 0.1, "y": 0.0, "z": 0.0, "rot": -math.pi / 2, "grip": 0.01}
        final = dict(starts)
        return starts, final

    def make_controllers(self, name, config, sim, seeds):
        ctls = super().make_controllers(name, config, sim, seeds)
        seq = Sequencer(self, sim, ctls["x"], ctls["point-to-point"], period_s=self.control_period_s)
        return {"sequence": seq, **ctls}


register_scene(GantryPick)
