"""The recorder interface (pneumanip.episode.recorder): any object with its three methods records a run.

Oracle: the run's own trajectory; what a recorder is given each period must be the positions the run returns.
"""

import numpy as np

from pneumanip.episode import run
from pneumanip.episode.recorder import Recorder, is_recorder
from pneumanip.recording import RerunRecorder
from pneumanip.scenes import get_scene


class ListRecorder:
    """Keeps what it is given."""

    def __init__(self):
        self.calls, self.times, self.positions = [], [], []

    def start(self, *, scene, sim, config, controller, seed, axes, target, controllers):
        self.calls.append("start")
        self.axes = [a.name for a in axes]

    def log(self, *, sim, t, position, controllers):
        self.times.append(t)
        self.positions.append(np.array(position[0], copy=True))

    def close(self):
        self.calls.append("close")


def test_the_shipped_recorder_and_a_users_are_recorders(tmp_path):
    shipped = RerunRecorder(tmp_path / "run.rrd")
    assert isinstance(shipped, Recorder) and is_recorder(shipped)
    assert is_recorder(ListRecorder()) and not is_recorder(object())

    class Half:
        start = log = 5

        def close(self):
            pass

    assert not is_recorder(Half())  # attributes that cannot be called are not methods


def test_a_users_recorder_is_given_every_period_of_the_run():
    rec = ListRecorder()
    r = run(get_scene("gantry"), controller="servo", duration_s=0.2, seed=0, recorder=rec, trajectory=True)
    assert rec.calls == ["start", "close"] and rec.axes == [a.name for a in r.axes]
    t, pos = np.asarray(r.t), np.asarray(r.position)[:, 0, :]
    assert len(rec.times) == len(t) - 1  # every control period after the start
    np.testing.assert_array_equal(np.asarray(rec.times), t[1:])
    np.testing.assert_array_equal(np.stack(rec.positions), pos[1:])
