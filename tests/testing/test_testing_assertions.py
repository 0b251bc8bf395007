"""pneumanip.testing's assertions: pass and fail decided as the runs' own samples say, messages whose figures are
the runs', commands that reproduce them.

Oracles: each run's recorded trace read independently here (final sample against the target, the last sample
outside the band, the largest excursion past the target); the sweep's records through numpy's percentile; the
``pneumanip run`` command of a message run again and compared with the run it names.
"""

import io
import json
import math
import re
import shlex
from contextlib import redirect_stdout

import numpy as np
import pytest

from pneumanip.errors import ArgumentTypeError, ConfigError
from pneumanip.testing import RequirementFailed, SweepRun, assert_settles, assert_sweep
from pneumanip.testing.invocation import fmt
from pneumanip.testing.plugin import run_scene, run_sweep

TARGET, BAND = 0.225, 0.3e-3  # the gantry's task: x from 100 mm to 225 mm, its 0.3 mm band


@pytest.fixture(scope="module")
def good():
    """trajectory on the gantry: settles the 125 mm move in about 0.46 s to about 0.017 mm."""
    return run_scene("gantry", controller="trajectory", duration_s="1s")


@pytest.fixture(scope="module")
def seed_controller():
    """The seed's two-phase controller on the gantry: overshoots by about 175 mm, never settles."""
    return run_scene("gantry", controller="two-phase", duration_s="2s")


def _trace(result):
    """The x samples and, from them alone, the final error, the settling time in ``band`` and the overshoot."""
    t, x = result.t, result.position[:, 0, 0]
    e = np.abs(x - TARGET)

    def settling(band):
        out = np.nonzero(e > band)[0]
        return None if out.size and out[-1] == len(x) - 1 else (t[out[-1] + 1] if out.size else 0.0)

    return x, e[-1], settling, max(0.0, float(np.max(x - TARGET)))


def _cli_json(command: str) -> dict:
    """``pneumanip run ... --json`` of a message's command, run here; its summary."""
    from pneumanip.cli import main

    words = shlex.split(command)
    assert words[:2] == ["pneumanip", "run"]
    out = io.StringIO()
    with redirect_stdout(out):
        assert main([*words[1:], "--json", "--no-progress"]) == 0
    return json.loads(out.getvalue())


def test_a_settling_controller_passes_as_its_samples_say(good):
    x, error, settling, over = _trace(good)
    assert error < BAND and settling(BAND) <= 0.5 and over < BAND  # the oracle: the figure is met
    assert_settles(good, "x", band="0.3mm", within="0.5s", overshoot="0.3mm")
    assert_settles(good, "x")  # the axis' own band, no time limit


def test_another_band_is_measured_on_the_trace(good):
    x, error, settling, _ = _trace(good)
    assert settling(0.05e-3) is not None and error > 0.01e-3  # settles into 50 um, ends outside 10 um
    assert_settles(good, "x", band="0.05mm", within=f"{settling(0.05e-3) + 0.002}s")
    with pytest.raises(RequirementFailed, match=r"never settled into ±0\.010 mm"):
        assert_settles(good, "x", band="10um")


def test_the_seed_controller_fails_with_its_own_figures(seed_controller):
    x, error, _, over = _trace(seed_controller)
    with pytest.raises(AssertionError) as info:
        assert_settles(seed_controller, "x", band="0.3mm", within="0.5s", overshoot="1mm")
    text = str(info.value)
    assert "axis x of gantry did not settle as required (two-phase, seed 0" in text
    assert re.search(rf"target +{TARGET * 1e3:.3f} mm +from 100\.000 mm", text), text
    assert re.search(rf"final +{x[-1] * 1e3:.3f} mm", text), text
    assert re.search(rf"error +{error * 1e3:.3f} mm +against the band ±0\.300 mm: outside", text), text
    assert re.search(r"settling time +never +against the limit 0\.500 s", text), text
    assert re.search(rf"overshoot +{over * 1e3:.3f} mm +against the limit 1\.000 mm", text), text
    assert f"it overshot by {over * 1e3:.3f} mm, more than 1.000 mm" in text
    assert "reproduce: pneumanip run gantry --controller two-phase --seed 0 --duration 2s" in text


def test_the_message_command_reproduces_the_run(seed_controller):
    with pytest.raises(RequirementFailed) as info:
        assert_settles(seed_controller, "x")
    command = str(info.value).split("reproduce: ")[1].splitlines()[0]
    again = _cli_json(command)["axes"]["x"]
    assert again["final"] == seed_controller.metrics["x"][0].final
    assert again["overshoot"] == seed_controller.metrics["x"][0].overshoot


def test_a_run_from_run_itself_names_what_it_knows():
    """A RunResult made by ``pneumanip.episode.run`` keeps no overrides: the command says so, and the positions
    that differ from the scene's task are flags."""
    from pneumanip.episode import run
    from pneumanip.scenes import get_scene

    result = run(get_scene("gantry"), controller="two-phase", duration_s=0.2, targets={"x": 0.3})
    with pytest.raises(RequirementFailed) as info:
        assert_settles(result, "x")
    line = str(info.value).split("reproduce: ")[1]
    assert line.startswith("pneumanip run gantry --controller two-phase --seed 0 --duration 200ms --target x=300mm")
    assert "not known here" in line


def test_a_hinge_is_shown_in_degrees():
    assert fmt(math.radians(30.0), "rad") == "30.000 deg"
    assert fmt(0.125, "m") == "125.000 mm"


@pytest.mark.parametrize("kw, error, match", [
    (dict(axis="q"), ConfigError, r"^assert_settles\(\): axis 'q' is not one of the result's \(scene 'gantry'\) \(axes: x, y, z, rot, grip\)$"),
    (dict(axis="x", band="1deg"), ConfigError, r"^assert_settles\(\): band is a length, but 'deg' measures an angle; give it in m, mm"),
    (dict(axis="x", within="3mm"), ConfigError, r"^assert_settles\(\): within is a time, but 'mm' measures a length; give it in s, ms"),
    (dict(axis="x", band=-1), ConfigError, r"^assert_settles\(\): band must be positive, got -1$"),
    (dict(axis="x", overshoot=[1]), ArgumentTypeError, r"^assert_settles\(\): overshoot must be a value with a unit"),
    (dict(axis="x", sim=3), ConfigError, r"^assert_settles\(\): sim must be an integer in \[0, 1\), got 3$"),
])
def test_bad_use_of_assert_settles_is_one_line(good, kw, error, match):
    axis = kw.pop("axis")
    with pytest.raises(error, match=match) as info:
        assert_settles(good, axis, **kw)
    assert "\n" not in str(info.value) and not isinstance(info.value, AssertionError)


def test_a_result_that_is_not_a_run_is_refused():
    with pytest.raises(ArgumentTypeError, match=r"^assert_settles\(\): result must be a RunResult .* got dict$"):
        assert_settles({"x": 1}, "x")


# --- sweeps -------------------------------------------------------------------------------------------------------

VARY = {"payload_kg": "uniform:23kg:60kg", "drives.x.supply_gauge_pa": "uniform:5bar:7bar"}


@pytest.fixture(scope="module")
def good_sweep(tmp_path_factory):
    return run_sweep("gantry", n=4, vary=VARY, seed=3, controller="trajectory", duration_s="1.5s",
                     out=tmp_path_factory.mktemp("sweep") / "runs.jsonl")


@pytest.fixture(scope="module")
def unsettled_sweep(tmp_path_factory):
    return run_sweep("gantry", n=3, vary=VARY, seed=5, controller="two-phase", duration_s="0.5s",
                     out=tmp_path_factory.mktemp("sweep") / "runs.jsonl")


def _p(sweep, metric, q):
    axis, name = metric.split(".")
    return float(np.percentile([r["axes"][axis][name] for r in sweep.records], q))


@pytest.mark.parametrize("source", ["fixture", "records", "jsonl"])
def test_a_sweep_passes_and_fails_at_its_own_percentile(good_sweep, source):
    runs = {"fixture": good_sweep, "records": good_sweep.records, "jsonl": good_sweep.path}[source]
    p95 = _p(good_sweep, "x.steady_state_error", 95)
    assert p95 < 0.05e-3  # measured: trajectory holds the Monte Carlo within 0.05 mm
    assert_sweep(runs, "x.steady_state_error", percentile=95, below=f"{p95 * 1.001 * 1e3}mm", scene="gantry")
    with pytest.raises(RequirementFailed, match=rf"x.steady_state_error p95 is {p95 * 1e3:.3f} mm, not below"):
        assert_sweep(runs, "x.steady_state_error", percentile=95, below=p95 * 0.999, scene="gantry")
    p50 = _p(good_sweep, "x.settling_time_s", 50)
    assert_sweep(runs, "x.settling_time_s", percentile=50, below=f"{p50 + 1e-3}s")


def test_a_parquet_sweep_from_the_command_line_reads_as_the_fixture_made_it(good_sweep, tmp_path):
    from pneumanip.cli import main

    out = tmp_path / "runs.parquet"
    words = ["sweep", "gantry", "--controller", "trajectory", "--n", "4", "--seed", "3", "--duration", "1.5s",
             *[w for p, d in VARY.items() for w in ("--vary", f"{p}={d}")], "--out", str(out), "--no-progress"]
    with redirect_stdout(io.StringIO()):
        assert main(words) == 0
    p95 = _p(good_sweep, "x.steady_state_error", 95)
    assert_sweep(out, "x.steady_state_error", percentile=95, below=p95 * 1.001)
    with pytest.raises(RequirementFailed, match=rf"p95 is {p95 * 1e3:.3f} mm"):
        assert_sweep(out, "x.steady_state_error", percentile=95, below=p95 * 0.999)


def test_unsettled_runs_fail_unless_allowed_and_the_worst_run_is_reproduced(unsettled_sweep):
    records = unsettled_sweep.records
    assert all(r["axes"]["x"]["settling_time_s"] is None for r in records)  # the oracle: none settled
    with pytest.raises(RequirementFailed, match=r"3 of 3 runs never settled on x \(allowed 0\)") as info:
        assert_sweep(unsettled_sweep, "x.steady_state_error", percentile=95, below="1m")
    assert_sweep(unsettled_sweep, "x.steady_state_error", percentile=95, below="1m", allow_unsettled=3)
    worst = max(records, key=lambda r: r["axes"]["x"]["steady_state_error"])
    text = str(info.value)
    assert f"worst run: index {worst['index']}, seed {worst['seed']}" in text
    assert f"final {worst['axes']['x']['final'] * 1e3:.3f} mm" in text
    again = _cli_json(text.split("reproduce it: ")[1].splitlines()[0])["axes"]["x"]
    assert again["final"] == worst["axes"]["x"]["final"]
    with pytest.raises(RequirementFailed, match=r"x.settling_time_s p95 is never, not below 2\.000 s"):
        assert_sweep(unsettled_sweep, "x.settling_time_s", percentile=95, below="2s", allow_unsettled=3)


@pytest.mark.parametrize("metric, kw, match", [
    ("x.speed", {}, r"^assert_sweep\(\): unknown metric 'x.speed': give AXIS.METRIC, METRIC one of steady_state_error, settling_time_s, overshoot \(axes: x, y, z, rot, grip\)$"),
    ("q.overshoot", {}, r"^assert_sweep\(\): axis 'q' is not one of the sweep's \(axes: x, y, z, rot, grip\)$"),
    ("x.overshoot", dict(below="2s"), r"^assert_sweep\(\): below is a length, but 's' measures a time"),
    ("x.settling_time_s", dict(below="2mm"), r"^assert_sweep\(\): below is a time, but 'mm' measures a length"),
    ("x.overshoot", dict(percentile=0), r"^assert_sweep\(\): percentile must be a number in \(0, 100\], got 0$"),
    ("x.overshoot", dict(allow_unsettled=-1), r"^assert_sweep\(\): allow_unsettled must be a number of runs"),
])
def test_bad_use_of_assert_sweep_is_one_line(good_sweep, metric, kw, match):
    kw = {"percentile": 95, "below": "1mm", **kw}
    with pytest.raises(ConfigError, match=match) as info:
        assert_sweep(good_sweep, metric, **kw)
    assert "\n" not in str(info.value)


def test_sweep_results_that_are_none_are_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"^assert_sweep\(\): no results file '.*missing.jsonl'$"):
        assert_sweep(tmp_path / "missing.jsonl", "x.overshoot", percentile=95, below="1mm")
    with pytest.raises(ArgumentTypeError, match=r"^assert_sweep\(\): results must be a sweep's run records"):
        assert_sweep(42, "x.overshoot", percentile=95, below="1mm")
    assert isinstance(SweepRun([], None, None, "gantry"), SweepRun)
