"""``pneumanip limit``: the fastest open-loop valve sequence of a move.

Oracle: the sequence it reports, written as a commands file and replayed by the ``replay``
controller (the route a rig's or a user's commands take, not the search's own), settles into
the band when the search says it does and stays there.
"""

import json

import numpy as np
import pytest

from pneumanip.analysis.fastest import commands, find_limit
from pneumanip.cli import main
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene
from pneumanip.scenes.gantry import gantry_drives


@pytest.fixture(scope="module")
def short_move():
    return find_limit(get_scene("gantry"), 0.2, 0.225, refine=3)


def test_the_sequence_replayed_settles_when_the_search_says(short_move, tmp_path):
    lim = short_move
    assert lim.time_s is not None and lim.steady_state_error <= 0.3e-3
    path = tmp_path / "seq.csv"
    path.write_text("t_s,x\n" + "".join(f"{t!r},{c}\n" for t, c in commands(lim, gantry_drives()["x"].valve)))
    r = run(get_scene("gantry"), controller="replay", starts={"x": 0.2}, targets={"x": 0.225}, duration_s=2.0,
            overrides={"replay.commands": str(path)})
    m = r.metrics["x"][0]
    assert m.settling_time_s is not None
    assert abs(m.settling_time_s - lim.time_s) <= 0.01
    assert m.steady_state_error <= 0.3e-3


def test_the_floor_is_below_the_controllers(short_move):
    """Measured on +25 mm: the floor 0.19-0.2 s; trajectory 0.24 s, servo 1.1 s."""
    for controller in ("trajectory", "servo"):
        r = run(get_scene("gantry"), controller=controller, starts={"x": 0.2}, targets={"x": 0.225}, duration_s=2.0)
        assert r.metrics["x"][0].settling_time_s >= short_move.time_s


def test_cli_prints_one_json_object(capsys):
    assert main(["limit", "gantry", "--start", "x=200mm", "--target", "x=225mm", "--budget", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["axis"] == "x" and out["time_s"] is not None and np.isfinite(out["t1_s"])


@pytest.mark.parametrize("argv, message", [
    (["limit", "gantry", "--start", "y=0.1"], r"--start takes only the main axis 'x', got 'y'"),
    (["limit", "gantry", "--start", "x=0.2", "--target", "x=0.2"], r"start and target are equal"),
    (["limit", "gantry", "--budget", "-1"], r"--budget must be at least 0"),
])
def test_cli_bad_input_one_line_exit_2(argv, message, capsys):
    import re

    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]), err


def test_second_reopening_replays_as_the_search_simulates_it(tmp_path):
    """The sequence with its second re-opening after a closed gap, as the search simulates it
    (``simulate``) and as a commands file replayed by the ``replay`` controller: the same path."""
    from pneumanip.analysis.fastest import Limit, simulate

    p = np.array([0.12, 0.08, 0.3, 0.02, -0.2, 0.015, 0.1])
    t, x = simulate(get_scene("gantry"), 0.2, 0.3, p[None, :], 0.6)
    lim = Limit(0.2, 0.3, None, *p[:4], s4=p[4], t4_s=p[5], tg_s=p[6], steady_state_error=0.0, overshoot=0.0,
                horizon_s=0.6, evaluations=1)
    path = tmp_path / "seq.csv"
    rows = commands(lim, gantry_drives()["x"].valve)
    assert len(rows) == 6  # +1, -1, s3, closed, s4, closed
    path.write_text("t_s,x\n" + "".join(f"{t!r},{c}\n" for t, c in rows))
    r = run(get_scene("gantry"), controller="replay", starts={"x": 0.2}, targets={"x": 0.3}, duration_s=0.6,
            overrides={"replay.commands": str(path)})
    assert np.abs(x[:, 0] - x[0, 0]).max() > 0.02  # it moved
    assert np.allclose(r.position[:, 0, 0], x[:, 0], atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("start, target", [(0.05, 1.05), (1.05, 0.05)], ids=["+1000mm@50", "-1000mm@1050"])
@pytest.mark.xfail(strict=True, reason=(
    "no floor on the 1000 mm moves: no searched sequence arrives and stays within 0.3 mm. Measured: budget 0 "
    "(this test) the best ends 10.4 mm (+1000) and 27.9 mm (-1000) off, budget 20 (benchmarks/bench_floor.py) "
    "21.6 and 21.9 mm, budget 10 on +1000 13.8 mm. Cause: the closed-centre valve's null leakage (20 l/min, the "
    "MPYE's data-sheet maximum) fills the chamber with 150 mm of stroke left towards the null's equal pressures "
    "much faster than the large one, and 1.3 s after the valve closes the force passes the 34 N breakaway and "
    "drives the carriage back. A valve leaking 2 l/min gives floors of 1.069 s on +1000 and 1.096 s on -1000 mm "
    "(budget 10; test_a_tighter_valve_gives_the_1000mm_move_a_floor); an exhaust-centre 5/3 valve or a rod brake "
    "holding the carriage once it stops should too (not measured)."))
def test_the_1000mm_moves_have_a_floor(start, target):
    lim = find_limit(get_scene("gantry"), start, target, refine=0)
    assert lim.time_s is not None, lim.describe()


@pytest.mark.slow
def test_a_tighter_valve_gives_the_1000mm_move_a_floor(tmp_path):
    """The reason the 1000 mm moves have no floor, checked: with the valve's null leakage cut from 20 to
    2 l/min (nothing else changed) the search finds a sequence that settles and stays on +1000 mm.
    Measured 1.069 s (budget 10), 0.081 mm off; the replayed sequence is the oracle that it stays."""
    over = {"drives.x.valve.leakage_lpm": 2.0}
    lim = find_limit(get_scene("gantry"), 0.05, 1.05, refine=10, overrides=over)
    assert lim.time_s is not None and lim.steady_state_error <= 0.3e-3, lim.describe()
    path = tmp_path / "seq.csv"
    path.write_text("t_s,x\n" + "".join(f"{t!r},{c}\n" for t, c in commands(lim, gantry_drives()["x"].valve)))
    r = run(get_scene("gantry"), controller="replay", starts={"x": 0.05}, targets={"x": 1.05},
            duration_s=lim.horizon_s, overrides={**over, "replay.commands": str(path)})
    m = r.metrics["x"][0]
    assert m.settling_time_s is not None and abs(m.settling_time_s - lim.time_s) <= 0.01
    assert m.steady_state_error <= 0.3e-3
