"""pneumanip.gym: Gymnasium's own checker, the env against pneumanip's episode loop, seeds, bad input.

The oracle of the stepping is :func:`pneumanip.episode.loop.run`: the valve commands a registered
controller wrote in a run, replayed through the env as its actions, must give that run's
trajectory bit for bit.
"""

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from pneumanip.episode.loop import run  # noqa: E402
from pneumanip.errors import ConfigError  # noqa: E402
from pneumanip.gym import ENV_ID, PneumaticAxisEnv  # noqa: E402
from pneumanip.scenes import get_scene  # noqa: E402

TRANSFER = "examples/transfer/transfer.toml"
# Gymnasium's checker recommends a [-1, 1] Box for actions; the env's action is the valve's current in mA on
# purpose (the valve's own unit and limits, as its data sheet gives them): gymnasium.wrappers.RescaleAction
# gives the normalised space for an agent that wants it. No other warning is filtered.
ACTION_SCALE_ADVICE = "For Box action spaces, we recommend using a symmetric and normalized space"


class CommandLog:
    """A run's recorder that keeps the valve command of one drive of simulation 0, every control period."""

    def __init__(self, drive: str):
        self.drive, self.cmd = drive, []

    def start(self, *, sim, **kw):
        self.j = sim.layer.index(self.drive)

    def log(self, *, sim, t, position, controllers):
        self.cmd.append(float(sim.layer.cmd[0, self.j]))  # what the controllers wrote for the period just stepped

    def close(self):
        pass


@pytest.mark.parametrize("kw", [
    {"scene": "gantry", "axis": "x"},            # proportional valve: a Box in mA
    {"scene": "gantry", "axis": "y"},            # 5/3 on/off valve: Discrete(3, start=-1)
    {"scene": "gantry", "axis": "grip"},         # 5/2 valve: Discrete(2)
    {"scene": "tsiclon"},                        # a hinge, its main axis
    {"scene": TRANSFER},                         # a TOML scene file
], ids=["gantry-x", "gantry-y", "gantry-grip", "tsiclon", "transfer.toml"])
def test_gymnasium_env_checker_passes(kw):
    env = gymnasium.make(ENV_ID, **kw)  # through the registry, so the checker also sees its spec
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    messages = [str(w.message) for w in caught if ACTION_SCALE_ADVICE not in str(w.message)]
    assert messages == []


def test_action_spaces_are_the_valves_own():
    x = PneumaticAxisEnv("gantry", "x")
    valve = get_scene("gantry").tree()["drives"]["x"].valve
    assert (x.action_space.low[0], x.action_space.high[0]) == (0.0, valve.full_scale_ma)
    assert PneumaticAxisEnv("gantry", "y").action_space == gymnasium.spaces.Discrete(3, start=-1)
    assert PneumaticAxisEnv("gantry", "grip").action_space == gymnasium.spaces.Discrete(2)


def test_an_actions_dac_code_is_the_valves_own():
    """The env's scalar rounding gives ProportionalValve.code's DAC code for every current, half-codes included."""
    env = PneumaticAxisEnv("gantry", "x")
    rng = np.random.default_rng(0)
    half = (np.arange(0, 4096) + 0.5) * env.valve.full_scale_ma / env.valve.levels
    currents = np.concatenate([rng.uniform(-100.0, 1100.0, 2000), half, [0.0, 1000.0, -1e9, 1e9]])
    ours = np.array([env._command(np.array([c])) for c in currents])
    np.testing.assert_array_equal(ours, env.valve.code(currents))


@pytest.mark.parametrize("scene, overrides, seed", [
    ("gantry", {"payload_kg": "60kg"}, 3),
    (TRANSFER, {"drives.slide.supply_gauge_pa": "5bar"}, 1),
], ids=["gantry-x", "transfer.toml"])
def test_replayed_servo_commands_give_the_runs_trajectory_bit_for_bit(scene, overrides, seed):
    """The servo's DAC codes from ``episode.run``, given to the env as currents (mA), reproduce the run."""
    s = get_scene(scene)
    a = s.axis(s.main_axis)
    log = CommandLog(a.drive)
    res = run(s, controller="servo", seed=seed, overrides=overrides, recorder=log, trajectory=True)
    x_run = res.position[1:, 0, s.axes.index(a)]
    valve = s.configure(overrides)["drives"][a.drive].valve
    env = PneumaticAxisEnv(scene, a.name, controller="servo", set=overrides, settle_time_s=None)
    obs, info = env.reset(seed=seed)
    x_env, readings = [], [obs[0]]
    for code in log.cmd:
        obs, reward, terminated, truncated, info = env.step(np.array([valve.current_of_code(code)]))
        x_env.append(info["position"])
        readings.append(obs[0])
        assert reward == -abs(info["position"] - res.target[0, s.axes.index(a)])
    assert truncated and not terminated and len(x_env) == len(x_run)
    np.testing.assert_array_equal(np.array(x_env), x_run)
    # the observation is the encoder's count of the same trajectory
    res_m = env.encoder_resolution
    counts = np.floor(np.concatenate([[res.position[0, 0, s.axes.index(a)]], x_run]) / res_m + 0.5)
    np.testing.assert_array_equal(np.array(readings), counts * res_m)
    assert info["air_nl"] == pytest.approx(res.air_nl[0], rel=1e-12)


def test_an_on_off_axis_replaces_the_scenes_command_for_it(tmp_path):
    """Gantry Y on its 5/3 valve: out, back, centre, as a replay run commands it, and as the env's actions
    with the replay holding Y at rest (the env's command replaces it): the same trajectory, bit for bit."""
    s = get_scene("gantry")
    both, x_only = tmp_path / "both.csv", tmp_path / "x.csv"
    null = s.tree()["drives"]["x"].valve.code(550.0)
    both.write_text(f"t_s,x,y\n0,{null:g},1\n0.2,{null:g},-1\n0.4,{null:g},0\n")
    x_only.write_text(f"t_s,x\n0,{null:g}\n")
    res = run(s, controller="replay", overrides={"replay.commands": str(both)}, duration_s=0.6, trajectory=True)
    y = s.axes.index(s.axis("y"))
    env = PneumaticAxisEnv("gantry", "y", controller="replay", set={"replay.commands": str(x_only)},
                           duration_s=0.6, settle_time_s=None)
    env.reset(seed=0)
    ys = [env.step(1 if k < 200 else -1 if k < 400 else 0)[4]["position"] for k in range(600)]
    np.testing.assert_array_equal(np.array(ys), res.position[1:, 0, y])
    assert max(ys) > 0.05  # it moved out (and the replay alone would have held it at rest)


def test_settling_ends_the_episode_when_the_trajectory_has_stayed_in_the_band():
    """Terminated (settled) at the first sample that ends ``settle_time_s`` of samples inside the band,
    found on the run's own trajectory."""
    s = get_scene("gantry")
    log = CommandLog("x")
    res = run(s, controller="servo", seed=0, recorder=log, trajectory=True)
    e = np.abs(res.position[1:, 0, 0] - res.target[0, 0])
    n = 100  # settle_time_s = 0.1 s at 1 kHz
    inside = np.convolve(e <= s.axis("x").band, np.ones(n), "valid") == n
    assert inside.any(), "the servo's seed move settles within its 2 s (README: 1.41 s)"
    k_settle = int(np.argmax(inside)) + n - 1
    env = PneumaticAxisEnv("gantry", "x", controller="servo", settle_time_s=0.1)
    env.reset(seed=0)
    valve = env.valve
    for code in log.cmd:
        _, _, terminated, truncated, info = env.step([valve.current_of_code(code)])
        if terminated or truncated:
            break
    assert (round(info["time_s"] / 1e-3) - 1, terminated, info["settled"]) == (k_settle, True, True)
    with pytest.raises(gymnasium.error.ResetNeeded, match="after the episode ended"):
        env.step([550.0])


def test_leaving_the_range_fails_the_episode_with_the_remaining_steps_penalty():
    """400 mA opens the valve towards A: the carriage runs into the far end stop; the episode fails the
    first step it is there (the rigid stop holds it at ``hi``, the joint's range) and the reward adds
    ``-(hi - lo)`` for every step left."""
    env = PneumaticAxisEnv("gantry", "x", settle_time_s=None)
    a = env.axis
    env.reset(seed=0)
    total, k = 0.0, 0
    while True:
        _, r, terminated, truncated, info = env.step([400.0])
        k += 1
        if terminated or truncated:
            break
        assert a.lo - a.band <= info["position"] <= a.hi + a.band
        assert r == -abs(info["error"])
        total += r
    assert terminated and info["out_of_range"] and info["position"] == a.hi == 1.2  # the joint's range (gantry.xml)
    assert r == pytest.approx(-abs(info["error"]) - (a.hi - a.lo) * (env.nstep - k), rel=1e-12)


def test_same_seed_same_trajectory_another_seed_other_noise():
    def episode(seed, nstep=300):
        env = PneumaticAxisEnv("gantry", "x", duration_s=0.3)
        env.action_space.seed(7)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(nstep):
            obs, r, *_ = env.step(env.action_space.sample())
            out.append(np.append(obs, r))
        return np.concatenate(out)

    a, b, c = episode(11), episode(11), episode(12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)  # the pressure sensors' noise is seeded


def test_unseeded_resets_follow_the_first_seed():
    def seeds(env):
        return [env.reset(seed=5)[1]["seed"]] + [env.reset()[1]["seed"] for _ in range(3)]

    s1, s2 = seeds(PneumaticAxisEnv("gantry", "x")), seeds(PneumaticAxisEnv("gantry", "x"))
    assert s1 == s2 and s1[0] == 5 and len(set(s1)) == 4


def test_reset_options_and_target_range():
    env = PneumaticAxisEnv("gantry", "x", target_range=("150mm", "900mm"))
    obs, info = env.reset(seed=0, options={"target": "300mm", "start": 0.2})
    assert (obs[3], info["position"]) == (0.3, 0.2)
    targets = [env.reset()[0][3] for _ in range(20)]
    assert min(targets) >= 0.15 and max(targets) <= 0.9 and len(set(targets)) == 20
    with pytest.raises(ConfigError, match=r"target x=1\.5 m is outside the axis range \[0, 1\.2\] m"):
        env.reset(options={"target": 1.5})
    with pytest.raises(ConfigError, match=r"reset\(\): unknown option 'goal' \(options: target, start\)"):
        env.reset(options={"goal": 0.3})


@pytest.mark.parametrize("kw, message", [
    ({"scene": "gantri"}, r"unknown scene 'gantri' \(scenes: .*gantry.*\); did you mean 'gantry'\?"),
    ({"scene": "gantry", "axis": "rott"}, r"unknown axis 'rott' for scene 'gantry' \(axes: x, y, z, rot, grip\); "
                                          r"did you mean 'rot'\?"),
    ({"scene": "gantry", "controller": "servoo"}, r"unknown controller 'servoo' .*did you mean 'servo'\?"),
    ({"scene": "gantry", "set": {"payload_kgg": "60kg"}}, r"unknown parameter 'payload_kgg'; closest: payload_kg"),
    ({"scene": "gantry", "set": {"payload_kg": "60mm"}}, r"payload_kg is a mass, but 'mm' measures a length"),
    ({"scene": "gantry", "set": {"payload_kg": "500kg"}}, r"payload_kg must be in \(.*, 200\] kg .*got 500"),
    ({"scene": "gantry", "target": "2m"}, r"target x=2 m is outside the axis range \[0, 1\.2\] m"),
    ({"scene": "gantry", "duration_s": -1.0}, r"duration must be a positive number of seconds, got -1"),
    ({"scene": "gantry", "render_mode": "human"}, r"render_mode must be None"),
])
def test_bad_input_is_one_line_config_error(kw, message):
    with pytest.raises(ConfigError, match=message) as exc:
        PneumaticAxisEnv(**kw)
    assert "\n" not in str(exc.value)


def test_bad_actions_are_refused():
    env = PneumaticAxisEnv("gantry", "x")
    with pytest.raises(gymnasium.error.ResetNeeded, match="before reset"):
        env.step([550.0])
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action must be one finite current in mA \(\[0, 1000\]\), got"):
        env.step([math.nan])
    y = PneumaticAxisEnv("gantry", "y")
    y.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action must be one of Discrete\(3, start=-1\), got 2"):
        y.step(2)


def test_pneumanip_does_not_import_gymnasium_and_the_env_names_the_extra():
    """One fresh interpreter: the package, its loop, sweeps, CLI and every scene without gymnasium; then
    pneumanip.gym with gymnasium missing names the extra."""
    code = ("import sys; import pneumanip, pneumanip.episode.loop, pneumanip.sweep.runner, pneumanip.cli, pneumanip.scenes as r; "
            "r.scene_names(); print('gymnasium' in sys.modules); sys.modules['gymnasium'] = None\n"
            "try:\n    import pneumanip.gym\nexcept ModuleNotFoundError as exc:\n    print(exc)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    imported, message = out.stdout.splitlines()
    assert imported == "False"
    assert message.startswith("pneumanip.gym needs gymnasium, the optional extra 'rl': pip install 'pneumanip[rl]'")


def test_the_readme_snippet_runs_and_moves_towards_a():
    """The README's "Research hooks" snippet, run as written: 450 mA opens the valve towards chamber A."""
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    code = readme.split("## Research hooks")[1].split("```python")[1].split("```")[0]
    assert len(code.strip().splitlines()) == 5
    space: dict = {}
    exec(code, space)
    obs, info = space["obs"], space["info"]
    assert obs[3] == 0.3 and info["time_s"] == pytest.approx(0.3)
    assert info["position"] > 0.101  # moved at least 1 mm from its 100 mm start, towards the target
    assert space["reward"] == -abs(info["position"] - 0.3)
