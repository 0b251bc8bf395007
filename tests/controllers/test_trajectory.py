"""The trajectory controller on the gantry's X axis, against its specification.

Oracle: the specification measured with :mod:`pneumanip.episode.metrics` on the current
plant: the seed's 125 mm move settled to 0.3 mm in at most 0.5 s (nominal); on every move of
the gantry README table at most 1 mm overshoot and 0.05 mm steady-state error; with payload
23-60 kg and supply 5-7 bar the 125 mm move settled in at most 0.8 s; air no more than the
servo's on the same moves; with friction x0.5-1.5 as well, p95 steady-state error at most
0.05 mm and none unsettled. The flow inversion is checked against FlowLaw, the reference
against its closed form, the friction the controller measures against the plant's hidden one.
"""

import itertools
import math

import numpy as np
import pytest

from pneumanip.actuators.flow_inverse import FlowLaw
from pneumanip.controllers.trajectory import TrajectoryParams, double_s, sample_profile
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene
from pneumanip.scenes.gantry import gantry_drives

SEED_BAND = 0.3e-3
MOVES = [(0.1, 0.225), (0.2, 0.225), (0.225, 0.2), (0.05, 1.05), (1.05, 0.05), (0.6, 0.85), (0.9, 0.4), (0.3, 0.35)]
IDS = [f"{(t - s) * 1e3:+.0f}mm@{s * 1e3:.0f}" for s, t in MOVES]


def moves(controller):
    """The eight moves in one batch, each with seed 0 (as the README table's single runs)."""
    n = len(MOVES)
    r = run(get_scene("gantry"), controller=controller, starts={"x": np.array([m[0] for m in MOVES])},
            targets={"x": np.array([m[1] for m in MOVES])}, duration_s=3.0, nsim=n, seeds=np.zeros(n, dtype=int))
    assert r.error is None
    return r


@pytest.fixture(scope="module")
def table():
    return {"trajectory": moves("trajectory"), "servo": moves("servo")}


def test_seed_move_settles_within_0_3mm_in_0_5s():
    """Measured 0.46 s, 0.017 mm off (seed 0)."""
    r = run(get_scene("gantry"), controller="trajectory", starts={"x": 0.1}, targets={"x": 0.225}, duration_s=2.0)
    m = r.metrics["x"][0]
    assert m.steady_state_error <= SEED_BAND
    assert m.settling_time_s is not None and m.settling_time_s <= 0.5


@pytest.mark.parametrize("k", range(len(MOVES)), ids=IDS)
def test_every_move_overshoot_1mm_steady_state_0_05mm(table, k):
    """Measured 0.011-0.028 mm off, 0-0.13 mm overshoot over the eight moves (the +-25 mm ones, whose reference
    lasts the least move time, 0.018 and 0.027 mm off with none)."""
    m = table["trajectory"].metrics["x"][k]
    assert m.overshoot <= 1e-3
    assert m.steady_state_error <= 0.05e-3
    assert m.settling_time_s is not None


@pytest.mark.parametrize("k", range(len(MOVES)), ids=IDS)
def test_air_no_more_than_servo(table, k):
    """Measured 2.48-4.50 NL against the servo's 3.10-7.15 NL (closest: +1000 mm, 4.47 against 5.56)."""
    assert table["trajectory"].air_nl[k] <= table["servo"].air_nl[k]


def test_payload_and_supply_worst_case_settles_in_0_8s():
    """Payload 23, 46, 60 kg x supply 5, 6, 7 bar on the 125 mm move: measured worst 0.54 s
    (60 kg, 5 bar); every run within 0.02 mm."""
    grid = list(itertools.product([23.0, 46.0, 60.0], [5e5, 6e5, 7e5]))
    vary = {"payload_kg": np.array([g[0] for g in grid]), "drives.x.supply_gauge_pa": np.array([g[1] for g in grid])}
    r = run(get_scene("gantry"), controller="trajectory", duration_s=3.0, nsim=len(grid),
            seeds=np.arange(len(grid)) + 100, vary=vary)
    assert r.error is None
    t = [m.settling_time_s for m in r.metrics["x"]]
    assert None not in t, t
    assert max(t) <= 0.8, dict(zip(grid, t, strict=True))
    assert max(m.steady_state_error for m in r.metrics["x"]) <= SEED_BAND


def test_random_payload_and_supply_settle_in_0_8s():
    """48 runs, payload uniform 23-60 kg and supply 5-7 bar, each with its own seed (and so its own
    draw of the seals' friction along the stroke): measured p50 0.48 s, max 0.58 s, all within
    0.03 mm at 2 s."""
    n = 48
    rng = np.random.default_rng(1)
    vary = {"payload_kg": rng.uniform(23, 60, n), "drives.x.supply_gauge_pa": rng.uniform(5e5, 7e5, n)}
    r = run(get_scene("gantry"), controller="trajectory", duration_s=2.0, nsim=n, seed=0, vary=vary)
    t = [m.settling_time_s for m in r.metrics["x"]]
    assert None not in t
    assert max(t) <= 0.8


def test_mass_estimate_follows_the_payload():
    """The online estimate from the acceleration phase: measured 25.3, 46.5, 60.1 kg for 23, 46, 60 kg
    (the carriage's seal friction is not known exactly, so the light mass is overestimated)."""
    masses = np.array([23.0, 46.0, 60.0])
    r = run(get_scene("gantry"), controller="trajectory", duration_s=0.6, nsim=3, seeds=np.arange(3) + 100,
            vary={"payload_kg": masses})
    est = np.array([rep["mass_estimate_kg"] for rep in r.reports["x"]])
    assert np.all(np.abs(est / masses - 1.0) <= 0.2), est


def test_flow_inversion_inverts_the_gantrys_flow_law():
    """The compiled law the trajectory calls: its opening makes the demanded rate (oracle: the forward law),
    and the plant table is the drive's (FlowLaw reads the same row)."""
    d = gantry_drives()["x"]
    law = FlowLaw(d, 1.0)
    rng = np.random.default_rng(0)
    # imported here, not at the top: pytest's collection probes a module's names, and probing a lazy
    # kernel (pneumanip._native.jit.Lazy) readies numba before the layer's kernel module is imported, which then
    # compiles steps_with_mujoco before bind_mujoco (LLVM: 'Symbol not found: mj_step')
    from pneumanip.actuators.flow_inverse import NPLANT, opening_at, rate_at
    from pneumanip.controllers.trajectory import plant_table

    class _IO:  # the attribute plant_table reads
        drives = (d,)

    P = plant_table(_IO)[0]
    assert P.shape == (NPLANT,)
    np.testing.assert_array_equal(P, law.P[0])
    inverted = 0
    for _ in range(200):
        pa, pb = rng.uniform(1.2e5, 6.8e5, 2)
        x = rng.uniform(0.0, 1.2)
        va, vb = (float(v) for v in law.volumes(x))
        u = rng.uniform(-3e6, 3e6)
        s, saturated = opening_at(u, pa, pb, va, vb, P)
        assert -1.0 <= s <= 1.0
        if saturated:
            assert abs(s) == 1.0 and abs(u) >= abs(rate_at(s, pa, pb, va, vb, P))
        elif s != 0.0:
            assert rate_at(s, pa, pb, va, vb, P) == pytest.approx(u, rel=1e-9, abs=1e-3)
            inverted += 1
    assert inverted > 100


@pytest.mark.parametrize("distance, jerk, accel, speed", [(0.125, 80.0, 3.0, 0.8), (0.025, 80.0, 3.0, 0.8),
                                                         (1.0, 40.0, 3.0, 0.8), (0.001, 200.0, 3.0, 0.8)])
def test_double_s_reaches_the_distance_within_its_limits(distance, jerk, accel, speed):
    segs = double_s(distance, jerk, accel, speed)
    prof = sample_profile(segs, 1e-4)
    assert prof[-1, 0] == pytest.approx(distance, rel=1e-9)
    assert np.all(prof[-1, 1:] == 0.0)
    assert np.abs(prof[:, 1]).max() <= speed * (1 + 1e-6)
    assert np.abs(prof[:, 2]).max() <= accel * (1 + 1e-6)
    assert np.abs(prof[:, 3]).max() <= jerk * (1 + 1e-6)
    assert np.all(np.diff(prof[:, 0]) >= -1e-15)  # rest to rest without reversing
    total = sum(dt for dt, _ in segs)
    assert total >= 2 * math.sqrt(distance / accel) - 1e-12  # never faster than bang-bang on accel


def test_a_least_move_time_of_zero_is_refused():
    with pytest.raises(ValueError, match=r"TrajectoryParams\.min_move_s must be in \(0, inf\], got 0"):
        TrajectoryParams(min_move_s=0.0)


def _monte_carlo(n):
    from pneumanip.sweep import runner as sw

    sc = get_scene("gantry")
    vary = {p: sw.Distribution.parse(d) for p, d in sc.variations.items()}
    runs = sw.plan(sc, n, vary, seed=0, controller="trajectory")
    res = sw.sweep(sc, runs, controller="trajectory", chunk=n)
    e = np.array([r["axes"]["x"]["steady_state_error"] for r in res])
    unsettled = sum(r["axes"]["x"]["settling_time_s"] is None for r in res)
    return e, unsettled


def test_monte_carlo_with_friction_p95_within_0_05mm_and_none_unsettled():
    """The Monte Carlo target on 64 runs of the scene's own variations (payload 23-60 kg,
    supply 5-7 bar, friction x0.5-1.5; one batch): measured p95 0.027 mm, max 0.029 mm, none unsettled.
    The full 1000 runs are not in the suite (about 3 min on 2 cores, and slow tests run in `make test`):
    `pneumanip sweep gantry --controller trajectory --n 1000` measured p95 0.028 mm, max 0.077 mm, none
    unsettled, settling p95 0.72 s, max 0.87 s (without the controller's measurement of the friction it
    meets: p95 0.164 mm, 10 unsettled)."""
    e, unsettled = _monte_carlo(64)
    assert np.percentile(e, 95) <= 0.05e-3 and unsettled == 0, (np.percentile(e, 95), unsettled)


def test_coulomb_estimate_follows_the_seals_friction():
    """The Coulomb friction the controller measures (each slide's momentum balance, from the pressure
    sensors and the encoder) against the plant's, which it never reads: the same run (seed, payload,
    friction map) at friction x0.5, x1 and x1.5 scales the seals' dry friction by exactly 1 : 2 : 3, so
    the estimates must too. Measured 12.9, 23.4, 35.2 N (ratios 0.55 : 1 : 1.51)."""
    scales = np.array([0.5, 1.0, 1.5])
    r = run(get_scene("gantry"), controller="trajectory", duration_s=0.8, nsim=3, seeds=np.full(3, 7),
            vary={"friction_scale": scales})
    est = np.array([rep["coulomb_estimate_n"] for rep in r.reports["x"]])
    ratio = est / est[1]
    assert np.all(np.abs(ratio / scales - 1.0) <= 0.15), est
    assert abs(est[1] / (0.7 * 3.5 * 9.80665) - 1.0) <= 0.35, est  # the nominal 24 N, within the seals' spread


@pytest.mark.slow
def test_minus_500mm_within_1_3_times_the_floor():
    """The -500 mm move (900 -> 400 mm) settles within 1.3 times the floor: the fastest open-loop valve
    sequence ``pneumanip limit`` finds on the same plant, searched here afresh (refinement budget 5,
    about 25 s on 2 cores; it found 0.7452 s, budget 20 0.7445 s). Measured: trajectory 0.910 s, ratio
    1.22 (1.30 with a 0.8 m/s speed limit: the move then cruises at 62 % of the floor's 1.29 m/s)."""
    from pneumanip.analysis.fastest import find_limit

    lim = find_limit(get_scene("gantry"), 0.9, 0.4, refine=5)
    assert lim.time_s is not None and lim.steady_state_error <= SEED_BAND, lim.describe()
    r = run(get_scene("gantry"), controller="trajectory", starts={"x": 0.9}, targets={"x": 0.4}, duration_s=3.0)
    m = r.metrics["x"][0]
    assert m.settling_time_s is not None
    assert m.settling_time_s >= lim.time_s  # the floor is below the controller (or the search is broken)
    assert m.settling_time_s <= 1.3 * lim.time_s, (m.settling_time_s, lim.time_s, m.settling_time_s / lim.time_s)
