"""The Ray executor against the local one: the local executor is the oracle."""

import json
import re
import sys

import pytest

from pneumanip.errors import ConfigError
from pneumanip.scenes import get_scene
from pneumanip.sweep import runner as sw
from pneumanip.sweep.cluster import INSTALL_HINT, _run_chunk_task, _versions, ray_executor, shutdown

N, CHUNK, DURATION_S = 8, 2, 0.3


@pytest.fixture(scope="module")
def gantry():
    return get_scene("gantry")


@pytest.fixture(scope="module")
def planned(gantry):
    vary = {p: sw.Distribution.parse(d) for p, d in get_scene("gantry").variations.items()}
    return sw.plan(gantry, N, vary, seed=0)


@pytest.fixture(scope="module")
def local_result(gantry, planned):
    """The oracle: the whole sweep on the local executor."""
    return sw.sweep(gantry, planned, duration_s=DURATION_S, chunk=CHUNK)


@pytest.fixture(scope="module")
def ray_2cpu():
    """A local Ray instance with 2 CPUs for the module; shut down after it."""
    ray = pytest.importorskip("ray")
    shutdown()
    executor = ray_executor(num_cpus=2)
    assert ray.cluster_resources()["CPU"] == 2
    yield executor
    shutdown()


@pytest.mark.slow
def test_ray_sweep_equals_local_executor(gantry, planned, local_result, ray_2cpu):
    arrived = []  # one call per finished chunk, as the progress bar sees them
    got = sw.sweep(gantry, planned, duration_s=DURATION_S, chunk=CHUNK, executor=ray_2cpu, on_result=arrived.append)
    assert arrived == [CHUNK] * (N // CHUNK)
    assert [r["index"] for r in got] == list(range(N))
    assert not any(r["failed"] for r in local_result)
    for mine, oracle in zip(got, local_result, strict=True):
        assert mine["seed"] == oracle["seed"] and mine["params"] == oracle["params"]
        assert mine["air_consumption_nl"] == oracle["air_consumption_nl"]
        assert mine["axes"] == oracle["axes"]  # every axis' metrics, exactly
    assert got == local_result


@pytest.mark.slow
def test_resumed_ray_sweep_completes_exactly_the_missing_runs(gantry, planned, local_result, ray_2cpu, tmp_path):
    out = str(tmp_path / "runs.jsonl")
    sw.sweep(gantry, planned[:4], duration_s=DURATION_S, chunk=CHUNK, out=out)  # the part that finished earlier
    done = sw.done_indices(out)
    assert done == {0, 1, 2, 3}
    todo = [r for r in planned if r["index"] not in done]
    sw.sweep(gantry, todo, duration_s=DURATION_S, chunk=CHUNK, out=out, executor=ray_2cpu)
    with open(out) as f:
        lines = [json.loads(line) for line in f]
    assert sorted(r["index"] for r in lines) == list(range(N))  # each index exactly once
    oracle = [json.loads(json.dumps(r)) for r in local_result]  # JSON round trip, as the file holds them
    assert sorted(lines, key=lambda r: r["index"]) == oracle


@pytest.mark.slow
def test_task_failing_after_retries_is_recorded_as_failed_runs(planned, ray_2cpu):
    with pytest.raises(ConfigError) as info:  # oracle: the error the worker meets, raised here
        get_scene("no-such-scene")
    executor = ray_executor(max_retries=0)
    chunks = [planned[:2], planned[2:3]]
    got = sorted((r for recs in executor("no-such-scene", chunks) for r in recs), key=lambda r: r["index"])
    assert [r["index"] for r in got] == [0, 1, 2]
    for r, p in zip(got, planned, strict=False):
        assert r == {**p, "failed": True, "error": f"ray task failed after 0 retries: ConfigError: {info.value}"}


@pytest.mark.slow
def test_ray_executor_reuses_an_initialised_ray(ray_2cpu, monkeypatch):
    import ray

    def no_init(*args, **kwargs):
        raise AssertionError("ray.init called although Ray is initialised")

    monkeypatch.setattr(ray, "init", no_init)
    assert callable(ray_executor())


def test_without_ray_raises_the_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ConfigError, match=re.escape("--executor ray needs Ray: pip install -e '.[cluster]'")):
        ray_executor()
    assert "\n" not in INSTALL_HINT


def test_num_cpus_with_an_address_is_refused():
    pytest.importorskip("ray")
    with pytest.raises(ConfigError, match=r"num_cpus=4 applies to a local Ray instance only; the cluster at "
                                          r"'head:6379' has its own"):
        ray_executor("head:6379", num_cpus=4)


@pytest.mark.parametrize("kwargs, message", [
    ({"num_cpus": 0}, "num_cpus must be a positive integer, got 0"),
    ({"max_retries": -1}, "max_retries must be an integer >= 0, got -1"),
])
def test_bad_arguments_are_refused(kwargs, message):
    pytest.importorskip("ray")
    with pytest.raises(ConfigError, match=re.escape(message)):
        ray_executor(**kwargs)


def test_worker_with_other_versions_records_its_runs_as_failed(planned):
    driver = {**_versions(), "mujoco": "0.0.0"}
    got = _run_chunk_task("gantry", planned[:2], None, DURATION_S, None, driver)
    mine = _versions()["mujoco"]
    assert [r["index"] for r in got] == [0, 1]
    for r in got:
        assert r["failed"] is True
        assert re.fullmatch(rf"worker \S+ has mujoco {re.escape(mine)} \(driver 0\.0\.0\); install the driver's "
                            r"versions", r["error"])


def test_unreachable_address_is_refused_at_once():
    pytest.importorskip("ray")
    import socket

    with socket.socket() as s:  # a port that was free a moment ago: nothing listens on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ConfigError, match=re.escape(f"--address 127.0.0.1:{port}: nothing answers at 127.0.0.1:{port} "
                                                    "(Connection refused); is `ray start --head` running there?")):
        ray_executor(f"127.0.0.1:{port}")
