"""The public Python API refuses arguments of the wrong type or range with an error naming the function
and the argument (an ArgumentTypeError is a ConfigError and a TypeError), never a raw traceback from
deep inside, nor a silent empty result."""

import re

import numpy as np
import pytest

from pneumanip.analysis.tuning import tune
from pneumanip.episode.loop import run
from pneumanip.errors import ArgumentTypeError, ConfigError
from pneumanip.scenes import get_scene
from pneumanip.sweep import runner as sw

G = get_scene("gantry")
D = sw.Distribution.parse("uniform:23:60")
PLANNED = sw.plan(G, 2, {"payload_kg": D}, 0)

TYPE = [
    (lambda: run("gantry"), r"run\(\): scene must be a Scene \(get_scene\('gantry'\) looks it up by name\), got str"),
    (lambda: run(None), r"run\(\): scene must be a Scene, got NoneType"),
    (lambda: run(G, duration_s="2"), r"run\(\): duration_s must be a number or None, got str '2'"),
    (lambda: run(G, nsim="4"), r"run\(\): nsim must be an integer, got str"),
    (lambda: run(G, nsim=2.5), r"run\(\): nsim must be an integer, got float 2.5"),
    (lambda: run(G, seed=True), r"run\(\): seed must be an integer, got bool"),
    (lambda: run(G, controller=3), r"run\(\): controller must be a controller name or None, got int 3"),
    (lambda: run(G, targets=[0.1]), r"run\(\): targets must be a dict or None, got list"),
    (lambda: run(G, targets={"x": "125mm"}), r"run\(\): targets\['x'\] must be a number or a 1-d array of numbers, got str"),
    (lambda: run(G, overrides=[("payload_kg", 40)]), r"run\(\): overrides must be a dict or None, got list"),
    (lambda: run(G, overrides={1: 2}), r"run\(\): a key of overrides must be text, got int 1"),
    (lambda: run(G, seeds=[1.5], nsim=1), r"run\(\): seeds must be 1 integers \(one per simulation\)"),
    (lambda: run(G, recorder=object()), r"run\(\): recorder must have start\(\), log\(\) and close\(\) methods \(a pneumanip\.episode\.recorder\.Recorder\), got object"),
    (lambda: run(G, progress=5), r"run\(\): progress must be callable or None, got int 5"),
    (lambda: run(G, sleep=1), r"run\(\): sleep must be True, False or a list of drive names, got int 1"),
    (lambda: sw.plan("gantry", 4, {}, 0), r"plan\(\): scene must be a Scene"),
    (lambda: sw.plan(G, 2.0, {}, 0), r"plan\(\): n must be an integer, got float 2.0"),
    (lambda: sw.plan(G, 2, {"payload_kg": "uniform:23:60"}, 0), r"plan\(\): vary\['payload_kg'\] must be a Distribution"),
    (lambda: sw.plan(G, 2, {}, "0"), r"plan\(\): seed must be an integer, got str"),
    (lambda: sw.sweep(G, "abc"), r"sweep\(\): runs must be a list of planned runs \(from plan\(\)\), got str"),
    (lambda: sw.sweep(G, [{"index": 0}]), r"sweep\(\): runs must be planned runs \(dicts with index, seed, params"),
    (lambda: sw.sweep(G, PLANNED, chunk="8"), r"sweep\(\): chunk must be an integer, got str"),
    (lambda: sw.sweep(G, PLANNED, out=3), r"sweep\(\): out must be a path or a ResultsFile or None, got int"),
    (lambda: sw.sweep(G, PLANNED, on_result=3), r"sweep\(\): on_result must be callable or None"),
    (lambda: sw.percentiles("abc"), r"percentiles\(\): results must be a list of run records"),
    (lambda: sw.percentiles([1, 2]), r"percentiles\(\): results must be run records"),
    (lambda: sw.Distribution.parse(3), r"Distribution.parse\(\): text must be text such as 'uniform:23kg:60kg', got int"),
    (lambda: tune("gantry", "servo"), r"tune\(\): scene must be a Scene"),
    (lambda: tune(G, 3), r"tune\(\): controller must be a controller name, got int"),
    (lambda: tune(G, "servo", budget="10"), r"tune\(\): budget must be an integer, got str"),
    (lambda: tune(G, "servo", robust=1.5), r"tune\(\): robust must be an integer, got float"),
    (lambda: tune(G, "servo", band="1mm"), r"tune\(\): band must be a number or None, got str"),
]

VALUE = [
    (lambda: run(G, nsim=0), r"run\(\): nsim must be an integer >= 1, got 0"),
    (lambda: run(G, seed=-1), r"run\(\): seed must be an integer in \[0, \d+\], got -1"),
    (lambda: run(G, nthread=-1), r"run\(\): nthread must be an integer >= 0, got -1"),
    (lambda: run(G, nsim=2, targets={"x": np.array([0.1, 0.2, 0.3])}), r"run\(\): targets\['x'\] has 3 values for nsim = 2"),
    (lambda: run(G, nsim=2, seeds=[-1, 2]), r"run\(\): seeds must be >= 0, got -1"),
    (lambda: run(G, duration_s=float("nan")), r"run\(\): duration_s must be a finite number, got nan"),
    (lambda: sw.plan(G, 2, {}, -1), r"--seed must be an integer in \[0, 2\^63\), got -1"),
    (lambda: sw.sweep(G, PLANNED, chunk=-1), r"sweep\(\): chunk must be an integer >= 1, got -1"),
    (lambda: sw.sweep(G, PLANNED, chunk=0), r"sweep\(\): chunk must be an integer >= 1, got 0"),
    (lambda: tune(G, "servo", seed=-1), r"tune\(\): seed must be an integer in \[0, \d+\], got -1"),
]


@pytest.mark.parametrize("call, message", TYPE, ids=[m for _, m in TYPE])
def test_a_wrong_type_is_a_type_error_naming_the_argument(call, message):
    with pytest.raises(TypeError) as info:
        call()
    assert isinstance(info.value, ArgumentTypeError) and isinstance(info.value, ConfigError)
    assert re.search(message, str(info.value)), str(info.value)


@pytest.mark.parametrize("call, message", VALUE, ids=[m for _, m in VALUE])
def test_a_wrong_value_is_a_config_error_naming_the_argument(call, message):
    with pytest.raises(ConfigError, match=message):
        call()


def test_the_numpy_types_a_user_has_in_hand_are_accepted():
    r = run(G, duration_s=np.float64(0.02), nsim=np.int64(2), seed=np.int64(3), targets={"x": np.array([0.1, 0.2])})
    assert r.error is None and r.position.shape[1] == 2
