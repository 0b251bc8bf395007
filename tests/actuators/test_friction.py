"""Dry friction through MuJoCo's friction constraint: it opposes the motion, always, and holds.

Oracle: the sign of the power friction delivers (dissipation, never work on the motion) and,
for the held carriage, statics (a net force below breakaway moves nothing).
"""

import numpy as np
import pytest
from conftest import slide_model

from pneumanip.actuators import friction
from pneumanip.actuators.cylinders import origa_p210
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.friction import Friction, origa_p210_friction
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.errors import ConfigError
from pneumanip.sim.simulation import Simulation


def _sim(dt=1e-3, x0=0.6, **friction):
    f = origa_p210_friction(run_scale_sigma=0.0, map_amplitude=0.0, **friction)
    drive = PneumaticDrive("x", "x", origa_p210(), valve=ProportionalValve(dither_amplitude_ma=0.0), friction=f)
    return Simulation(slide_model(dt=dt, x0=x0), [drive]), drive


def _friction_power(sim, currents, dt):
    """Largest power (W) the friction constraint delivers to the carriage over a schedule of valve currents."""
    v = sim.layer.drives[0].valve
    worst, moved = 0.0, 0.0
    for t_end, i_ma in currents:
        while sim.time < t_end - 0.5 * dt:
            sim.layer.cmd[0, 0] = v.code(i_ma)
            sim.step()
            worst = max(worst, sim.data.qfrc_constraint[0] * sim.data.qvel[0])
            moved = max(moved, abs(sim.data.qvel[0]))
    return worst, moved


@pytest.mark.parametrize("dt", [1e-3, 2e-4])
def test_friction_never_pushes_along_a_reversing_move(dt):
    """Full towards A 0.3 s, closed, half towards B 0.4 s, closed: two reversals, several stops."""
    sim, _ = _sim(dt)
    worst, speed = _friction_power(sim, [(0.3, 0.0), (0.5, 550.0), (0.9, 700.0), (2.0, 550.0)], dt)
    assert speed > 0.2  # a real move (m/s), not a carriage that never left
    # MuJoCo's default 20 ms time constant gave 0.78 W (1 ms) and 0.91 W (0.2 ms) along the motion
    assert worst < 1e-4


def test_friction_never_pushes_in_stick_slip():
    """A barely open valve: the carriage breaks away, sticks, breaks away again (stick-slip)."""
    sim, drive = _sim()
    v = drive.valve
    stuck, slid, worst = 0, 0, 0.0
    for _ in range(3000):
        sim.layer.cmd[0, 0] = v.code(v.zones_ma[1] - 12.0)  # 6 % open towards A
        sim.step()
        stuck += abs(sim.data.qvel[0]) < 1e-4
        slid += abs(sim.data.qvel[0]) > 1e-2
        worst = max(worst, sim.data.qfrc_constraint[0] * sim.data.qvel[0])
    assert stuck > 500 and slid > 100 and sim.data.qpos[0] < 1.1  # it sticks and slips, far from the stop
    assert worst < 1e-4


def test_a_carriage_held_just_below_breakaway_does_not_creep():
    """Chamber A pressurised so the piston force is 95 % of the breakaway: the carriage must stay put."""
    sim, drive = _sim()
    area = drive.cylinder.area_a
    f_s = drive.friction.static_n
    sim.step()
    pa, pb = sim.layer.pressures("x")[0]
    dp = 0.95 * f_s / area
    x0 = sim.data.qpos[0]
    for _ in range(1000):  # 1 s with the chambers held at a fixed difference (valve closed, no leak path)
        sim.layer.state("p_a_pa")[0, 0] = 0.5 * (pa + pb) + 0.5 * dp
        sim.layer.state("p_b_pa")[0, 0] = 0.5 * (pa + pb) - 0.5 * dp
        sim.step()
    # MuJoCo's soft constraint creeps at (F/M) (1 - d)/d tau/2: 0.07 um/s here (it was 71 um/s at MuJoCo's
    # 20 ms time constant and the MJCF's d = 0.99)
    creep = 0.95 * f_s / 46.0 * (1 - 0.9999) / 0.9999 * 2e-3 / 2
    assert abs(sim.data.qpos[0] - x0) == pytest.approx(creep * 1.0, rel=0.2)
    assert abs(sim.data.qpos[0] - x0) < 0.5e-6  # m, far below one 20 um count


def test_the_time_constant_is_two_steps_unless_set_and_never_below():
    sim, _ = _sim(dt=1e-3)
    np.testing.assert_array_equal(sim.model.dof_solref[0], [2e-3, 1.0])
    sim, _ = _sim(dt=1e-3, solref_time_s=0.01)
    np.testing.assert_array_equal(sim.model.dof_solref[0], [0.01, 1.0])
    with pytest.raises(ConfigError, match=r"friction.solref_time_s = 0.001 s is below two timesteps \(0.002 s\)"):
        _sim(dt=1e-3, solref_time_s=1e-3)


def test_the_dry_friction_pairs_rule_is_the_dataclass_own():
    """``coulomb_above_breakaway`` finds exactly the pairs ``Friction`` refuses; ``coulomb_within_breakaway``
    makes every pair one it accepts (the oracle: the dataclass's own check, pair by pair)."""
    from pneumanip.actuators.friction import coulomb_above_breakaway, coulomb_within_breakaway

    static = np.array([10.0, 20.0, 30.0, 0.0, 5.0])
    coulomb = np.array([5.0, 25.0, 30.0, 1.0, 0.0])
    refused = []
    for i, (s, c) in enumerate(zip(static, coulomb, strict=True)):
        try:
            Friction(static_n=s, coulomb_n=c)
        except ConfigError:
            refused.append(i)
    assert coulomb_above_breakaway(static, coulomb).tolist() == refused == [1, 3]
    for s, c in zip(static, coulomb_within_breakaway(static, coulomb), strict=True):
        Friction(static_n=s, coulomb_n=c)  # accepted


def _map_one_by_one(friction, rng):
    """A run's friction scale and map drawn and shaped alone, in scalars: mode by mode, point by point."""
    import math

    scale = math.exp(rng.normal(0.0, friction.run_scale_sigma)) if friction.run_scale_sigma else 1.0
    if friction.map_amplitude == 0.0:
        return scale, np.ones(16)
    amp = [a / k for a, k in zip(rng.normal(0.0, 1.0, 3), (1, 2, 3), strict=True)]
    phase = rng.uniform(0.0, 2 * np.pi, 3)
    points = np.linspace(0.0, 1.0, 16)
    shape = [0.0] * 16
    for m in range(3):  # the sum of the modes in their order, as the maps sum them
        for p in range(16):
            shape[p] += amp[m] * math.sin(np.pi * (m + 1) * points[p] + phase[m])
    peak = max(max(abs(s) for s in shape), 1e-12)
    return scale, np.array([1.0 + friction.map_amplitude * (s / peak) for s in shape])


def test_a_batchs_friction_draws_are_each_simulations_own_shaped_as_one_run_alone_shapes_them():
    """The layer draws every simulation's friction scales and maps from the simulation's own generator, drive after
    drive, and shapes the maps of all in one go: the same numbers as each run's drawn and shaped alone in scalars
    (a second method), the drives of one tree mixing maps with none and a per-run scale with none."""
    from pneumanip.actuators.layer import PneumaticLayer

    frictions = [origa_p210_friction(), origa_p210_friction(map_amplitude=0.0),
                 origa_p210_friction(run_scale_sigma=0.0, map_amplitude=0.4), origa_p210_friction(map_amplitude=0.9)]
    drives = [PneumaticDrive(f"d{k}", f"d{k}", origa_p210(), friction=f) for k, f in enumerate(frictions)]
    seeds = np.array([0, 7, 123456789, 3, 3])
    layer = PneumaticLayer.__new__(PneumaticLayer)  # the draws alone: no model to step
    layer.nsim, layer.ndrive, layer.drives_per_sim = len(seeds), len(drives), [drives] * len(seeds)
    layer._MAP, layer._P, layer._scale = np.zeros((len(seeds), len(drives), 16)), np.zeros((len(seeds), 4, 200)), 1.0
    layer.reseed(seeds)
    for i, seed in enumerate(seeds):
        rng = np.random.default_rng([int(seed), friction.RUN_KEY])
        for j, f in enumerate(frictions):
            scale, fmap = _map_one_by_one(f, rng)
            assert layer.run_scale[i, j] == scale
            np.testing.assert_array_equal(layer._MAP[i, j], fmap)
    for f in frictions:  # one run's sample alone, as its layer's
        scale, fmap = f.sample(np.random.default_rng(5))
        alone = _map_one_by_one(f, np.random.default_rng(5))
        assert scale == alone[0] and fmap.tolist() == alone[1].tolist()
    np.testing.assert_array_equal(layer._MAP[3], layer._MAP[4])  # one seed, one draw
    assert not np.array_equal(layer._MAP[0, 0], layer._MAP[1, 0]) and np.ptp(layer._MAP[:, 3]) > 0.5


def test_each_simulations_generator_is_numpys_own_of_its_seed_and_numpys_where_the_seeding_differs(monkeypatch):
    """``run_generators`` against ``np.random.default_rng([seed, RUN_KEY])`` (numpy's SeedSequence and PCG64, the
    oracle): the state and the next draws of each, for seeds of one and two 32-bit words and the words' edges; a
    seeding worked out wrong falls back to numpy's generators, the same draws."""
    rng = np.random.default_rng(11)
    seeds = np.concatenate([np.arange(40), rng.integers(0, 2**63 - 1, 40), [2**32 - 1, 2**32, 2**32 + 1, 2**63 - 1]])

    def draws(generators):
        return [(g.bit_generator.state, g.standard_normal(3).tolist(), g.uniform(size=2).tolist()) for g in generators]

    oracle = draws(np.random.default_rng([int(s), friction.RUN_KEY]) for s in seeds)
    assert draws(friction.run_generators(seeds)) == oracle
    wrong = friction._pcg64_states
    monkeypatch.setattr(friction, "_pcg64_states", lambda s: [{**st, "state": {**st["state"], "state": 1}}
                                                              for st in wrong(s)])
    assert draws(friction.run_generators(seeds)) == oracle
