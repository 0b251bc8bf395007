"""The pytest plugin: fixtures, the failure picture, --pneumanip-seeds, and the example run as a user runs it.

Oracles: the picture's trace, made by running the message's command again, ends where the message says the run
ended; each repeated test's run carries the seed it was given; a cached sweep is the very object the first test
made; the examples pass under trajectory and fail under the seed's two-phase controller (measured: it never
settles on the gantry).
"""

import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

ROOT = Path(__file__).parents[2]
PLUGIN = "pneumanip.testing.plugin"


@pytest.fixture(autouse=True, scope="module")
def _loaded():
    """pneumanip's modules imported and its kernels compiled before pytester's in-process runs: those restore
    ``sys.modules`` after each run, and a compiled kernel must not meet a second copy of its module."""
    import matplotlib.backends.backend_agg

    import pneumanip.cli  # noqa: F401
    import pneumanip.episode.trace  # noqa: F401
    import pneumanip.plots  # noqa: F401
    import pneumanip.sweep  # noqa: F401
    from pneumanip.testing.plugin import run_scene

    for controller in ("trajectory", "two-phase"):
        result = run_scene("gantry", controller=controller, duration_s="10ms")
    import io

    import numpy as np

    from pneumanip.plots import Step, step_figure

    step = Step("warm-up", "", "x", "m", "x", result.t, result.position[:, 0, 0], 0.225, 3e-4,
                np.ones_like(result.t), np.ones_like(result.t), np.ones_like(result.t), "valve current (mA)")
    fig = step_figure(step)
    matplotlib.backends.backend_agg.FigureCanvasAgg(fig)
    fig.savefig(io.BytesIO(), format="png")  # every matplotlib module a picture needs


def _registered() -> bool:
    return any(ep.value == PLUGIN for ep in importlib.metadata.entry_points(group="pytest11"))


def _plugin_args() -> list[str]:
    """``-p pneumanip.testing.plugin`` unless the installed entry point loads it already (twice would be refused)."""
    return [] if _registered() else ["-p", PLUGIN]


FAILING = """
from pneumanip.testing import assert_settles

def test_seed_controller(pneumanip_run):
    result = pneumanip_run("gantry", controller="two-phase", duration_s="1s")
    assert_settles(result, "x", band="0.3mm", within="0.5s")
"""


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_a_failed_run_writes_its_step_response_and_names_it(pytester):
    pytester.makepyfile(FAILING)
    res = pytester.runpytest(*_plugin_args(), "--pneumanip-artifacts", "pictures")
    res.assert_outcomes(failed=1)
    out = res.stdout.str()
    png = Path(re.search(r"step response of x: (\S+\.png)", out).group(1))
    csv = Path(re.search(r"its trace \(pneumanip run \.\.\. --trace\): (\S+\.csv)", out).group(1))
    assert png.parent.parent == pytester.path / "pictures"
    assert _png_size(png) == (1200, 1000)  # pneumanip plot's step figure (pneumanip.plots.STEP_SIZE_PX)
    final_mm = float(re.search(r"final +([0-9.]+) mm", out).group(1))
    rows = [r for r in csv.read_text().splitlines() if r and not r.startswith("#")]
    x = rows[0].split(",").index("x")
    assert abs(float(rows[-1].split(",")[x]) * 1e3 - final_mm) < 0.0006  # the command re-ran the same run


def test_the_default_artifacts_folder(pytester):
    pytester.makepyfile(FAILING)
    res = pytester.runpytest(*_plugin_args())
    res.assert_outcomes(failed=1)
    assert list((pytester.path / ".pneumanip-artifacts").glob("*/x.png"))


def test_marked_tests_run_over_the_seeds_asked(pytester):
    pytester.makepyfile("""
        import pytest

        @pytest.mark.pneumanip_seeds
        def test_seeded(pneumanip_run, pneumanip_seed):
            result = pneumanip_run("gantry", controller="trajectory", duration_s="20ms")
            assert result.seed == pneumanip_seed

        def test_unmarked(pneumanip_seed):
            assert pneumanip_seed == 0
    """)
    res = pytester.runpytest(*_plugin_args(), "--pneumanip-seeds", "3", "-v")
    res.assert_outcomes(passed=4)
    res.stdout.fnmatch_lines(["*test_seeded?seed0?*PASSED*", "*test_seeded?seed1?*PASSED*",
                              "*test_seeded?seed2?*PASSED*"])


def test_a_marked_test_that_uses_no_seed_is_refused(pytester):
    pytester.makepyfile("""
        import pytest

        @pytest.mark.pneumanip_seeds(2)
        def test_nothing():
            pass
    """)
    res = pytester.runpytest(*_plugin_args())
    assert res.ret != 0
    res.stdout.fnmatch_lines(["*test_nothing is marked pneumanip_seeds but uses none of pneumanip_run, "
                              "pneumanip_sweep, pneumanip_seed*"])


def test_a_sweep_asked_for_twice_runs_once(pytester):
    pytester.makepyfile("""
        SEEN = []

        def _sweep(pneumanip_sweep):
            return pneumanip_sweep("gantry", n=2, controller="trajectory", duration_s="50ms", seed=4,
                                   vary={"payload_kg": "uniform:40kg:50kg"})

        def test_first(pneumanip_sweep):
            SEEN.append(_sweep(pneumanip_sweep))

        def test_second(pneumanip_sweep):
            again = _sweep(pneumanip_sweep)
            assert again is SEEN[0] and len(again.records) == 2
            assert again.path.read_text().count("\\n") == 3  # its header and two runs: written once
    """)
    pytester.runpytest(*_plugin_args()).assert_outcomes(passed=2)


def test_without_matplotlib_the_report_says_so_in_one_line(pytester):
    pytester.makeconftest("""
        import sys
        sys.modules["matplotlib"] = None  # as if it were not installed
    """)
    pytester.makepyfile("""
        from pneumanip.testing import Invocation, RequirementFailed

        def test_fails():
            raise RequirementFailed("x did not settle", invocation=Invocation("gantry"), axis="x")
    """)
    res = pytester.runpytest_subprocess(*_plugin_args())
    res.assert_outcomes(failed=1)
    assert "\nno step-response picture: matplotlib is not installed (pip install 'pneumanip[plot]')\n" in \
        res.stdout.str()


def test_the_plugin_loads_no_simulation_libraries():
    code = ("import sys, pneumanip.testing.plugin; "
            "print(sorted(m for m in ('numpy', 'mujoco', 'numba', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout
    assert out.strip() == "[]"


def test_the_entry_point_names_the_plugin():
    with open(ROOT / "pyproject.toml", "rb") as f:
        entry = tomllib.load(f)["project"]["entry-points"]["pytest11"]
    assert entry == {"pneumanip": PLUGIN}


def _run_example(tmp_path: Path, controller: str | None):
    """The examples copied to a fresh folder, run there by a fresh ``python -m pytest`` as a user runs them."""
    for name in ("pytest", "transfer"):
        shutil.copytree(ROOT / "examples" / name, tmp_path / "examples" / name, dirs_exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    env.pop("CONTROLLER", None)
    if controller:
        env["CONTROLLER"] = controller
    return subprocess.run([sys.executable, "-m", "pytest", *_plugin_args(), "-p", "no:cacheprovider",
                           "examples/pytest"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_the_example_passes_for_a_working_controller(tmp_path):
    res = _run_example(tmp_path, None)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert re.search(r"\b6 passed\b", res.stdout), res.stdout[-2000:]


@pytest.mark.slow
def test_the_example_fails_for_the_seed_controller_with_figures_and_a_picture(tmp_path):
    res = _run_example(tmp_path, "two-phase")
    out = res.stdout
    assert res.returncode == 1 and re.search(r"\b4 failed, 2 passed\b", out), out[-3000:]
    assert "axis x of gantry did not settle as required (two-phase, seed 0, 1.000 s simulated): it never settled" in out
    assert "reproduce: pneumanip run gantry --controller two-phase --seed 0 --duration 1s" in out
    assert "runs never settled on x (allowed 0)" in out
    pictures = sorted((tmp_path / ".pneumanip-artifacts").glob("*/x.png"))
    assert len(pictures) == 4 and all(_png_size(p) == (1200, 1000) for p in pictures)
