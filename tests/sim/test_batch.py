"""Batch stepping and sweeps: a batch equals the same runs one by one, bit for bit."""

import json

import numpy as np
import pytest

from pneumanip.episode.loop import run
from pneumanip.errors import ConfigError
from pneumanip.scenes import get_scene
from pneumanip.sweep import runner as sw


def test_batch_equals_runs_one_by_one_bit_for_bit():
    """Oracle: the single-simulation path (one MjData, mj_step) for each member of a batch.

    Each simulation has its own payload, supply pressure, friction draw and seed.
    The batch runs on a thread pool; MuJoCo's batch is bit-identical to a loop
    over MjData, and the layer and controllers loop over simulations in the
    same order, so equality is exact (0.0), not within a tolerance.
    """
    scene = get_scene("gantry")
    vary = {"payload_kg": np.array([23.0, 46.0, 60.0]), "drives.x.supply_gauge_pa": np.array([5e5, 6e5, 7e5]),
            "friction_scale": np.array([0.5, 1.0, 1.5])}
    seeds = np.array([11, 12, 13])
    batch = run(scene, controller="servo", duration_s=0.4, nsim=3, seeds=seeds, vary=vary, nthread=2)
    for i in range(3):
        one = run(scene, controller="servo", duration_s=0.4, nsim=1, seeds=seeds[i:i + 1],
                  vary={k: v[i:i + 1] for k, v in vary.items()})
        np.testing.assert_array_equal(one.position[:, 0], batch.position[:, i])
        assert one.air_nl[0] == batch.air_nl[i]
    assert np.ptp(batch.position[-1, :, 0]) > 0  # the three really differ


def test_a_large_batch_on_the_thread_pool_equals_single_runs():
    """64 simulations on MuJoCo's batch threads: still bit for bit the single runs."""
    scene = get_scene("gantry")
    n = 64
    seeds = np.arange(n) + 500
    vary = {"payload_kg": np.linspace(23.0, 60.0, n)}
    batch = run(scene, controller="servo", duration_s=0.15, nsim=n, seeds=seeds, vary=vary)
    for i in (0, n // 2, n - 1):
        one = run(scene, controller="servo", duration_s=0.15, seeds=seeds[i:i + 1],
                  vary={"payload_kg": vary["payload_kg"][i:i + 1]})
        np.testing.assert_array_equal(one.position[:, 0], batch.position[:, i])


def test_sweep_plan_is_independent_of_chunking_and_resumes(tmp_path):
    scene = get_scene("gantry")
    vary = {p: sw.Distribution.parse(d) for p, d in get_scene("gantry").variations.items()}
    runs = sw.plan(scene, 6, vary, seed=3)
    assert sw.plan(scene, 6, vary, seed=3) == runs  # same seed, same plan
    whole = sw.sweep(scene, runs, duration_s=0.2, chunk=6)
    out = tmp_path / "runs.jsonl"
    sw.sweep(scene, runs[:2], duration_s=0.2, chunk=2, out=str(out))  # "killed" after 2 runs
    todo = [r for r in runs if r["index"] not in sw.done_indices(str(out))]
    assert [r["index"] for r in todo] == [2, 3, 4, 5]
    sw.sweep(scene, todo, duration_s=0.2, chunk=3, out=str(out))
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert sorted(r["index"] for r in lines) == list(range(6))
    by_index = {r["index"]: r for r in lines}
    for r in whole:
        assert by_index[r["index"]]["axes"] == r["axes"]


def test_percentiles_count_unsettled_and_failed():
    mk = lambda st, e: {"axes": {"x": {"steady_state_error": e, "settling_time_s": st, "overshoot": 0.0}},  # noqa: E731
                        "air_consumption_nl": 1.0}
    res = [mk(0.4, 1e-4), mk(None, 1e-3), mk(0.6, 2e-4), {"failed": True, "index": 9}]
    p = sw.percentiles(res)
    assert p["unsettled"] == 1 and p["failed"] == 1
    assert p["axes"]["x"]["settling_time_s"]["max"] == 0.6
    assert p["axes"]["x"]["steady_state_error"]["p50"] == pytest.approx(2e-4)


@pytest.mark.parametrize("text, message", [
    ("uniform:7bar:5bar", r"uniform low 700000 is above high 500000"),
    ("normal:1:-1", r"normal sigma must be >= 0"),
    ("gauss:1:2", r"unknown distribution 'gauss'"),
    ("uniform:1", r"uniform takes uniform:LOW:HIGH"),
    ("choice:", r"choice takes choice:A,B"),
    ("uniform:1furlong:2", r"unknown unit 'furlong'"),
])
def test_bad_distributions_are_refused(text, message):
    with pytest.raises(ConfigError, match=message):
        sw.Distribution.parse(text)
