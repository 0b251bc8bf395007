"""Positioning of the Tsiclon arm under the seed's LQR, on the nonlinear MuJoCo plant; each test has an oracle.

The plant: ``pneumanip/mjcf/tsiclon`` (the arm, 1.17 kg m^2 about the hinge at the nominal 2 kg
payload), two 32 mm cylinders on the proportional valve, seal friction with its run-to-run and
along-stroke variation (seeded). The task: the scene's 30 degree move from home. Every case runs
``NSIM`` seeds in one batch (friction scale and map, pressure-sensor noise differ), and every
seed must meet the figure.

Oracles: the design's own closed-loop pole (decay rate), the scene's specification (settling in
the 2 % band within 1 s, 0.1 degree at rest), scipy's Riccati solver (gains), closed forms of the
chamber and arm physics (linearisation) and the pneumatic layer's own integration (flow law).
"""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
import scipy.linalg

from pneumanip.actuators.air import K_AIR
from pneumanip.actuators.flow_inverse import FlowLaw
from pneumanip.actuators.friction import Friction
from pneumanip.actuators.tubes import Tube
from pneumanip.actuators.valves import OnOffValve
from pneumanip.controllers.arm.design import dominant_pole, seed_model
from pneumanip.controllers.arm.model import arm_model, seed_design, side_volumes
from pneumanip.controllers.arm.params import ArmLQRParams
from pneumanip.controllers.arm.regulator import ArmLQR, ArmNonlinearLQR, nonlinear_design
from pneumanip.controllers.base import AxisIO
from pneumanip.episode.loop import run
from pneumanip.errors import ConfigError
from pneumanip.scenes import get_scene
from pneumanip.scenes.tsiclon import MOVE_RAD, NOMINAL_PAYLOAD_KG, Tsiclon
from pneumanip.sim.linearisation import linearise_drive
from pneumanip.sim.simulation import Simulation

SCENE = Tsiclon()
NSIM = 6
SETTLE_S = 1.0  # the specification: settled in the 2 % band within 1 s (the seed: "response time about 1 s")
SSE_RAD = math.radians(0.1)  # the specification: 0.1 degree at rest
DECAY_RTOL = 0.2

NOMINAL = ("lqr", NOMINAL_PAYLOAD_KG)
LIGHT = ("lqr", 0.5 * NOMINAL_PAYLOAD_KG)
HEAVY = ("lqr", 1.5 * NOMINAL_PAYLOAD_KG)
OBSERVER = ("lqr-observer", NOMINAL_PAYLOAD_KG)
CASES = [NOMINAL, LIGHT, HEAVY, OBSERVER]
IDS = ["lqr-nominal", "lqr-0.5x-payload", "lqr-1.5x-payload", "observer-nominal"]

_RUNS: dict = {}


def _run(controller: str, payload_kg: float):
    """The scene's move for ``NSIM`` seeds (cached: several tests read the same runs)."""
    key = (controller, payload_kg)
    if key not in _RUNS:
        _RUNS[key] = run(SCENE, controller=controller, overrides={"payload_kg": payload_kg}, nsim=NSIM, seed=0)
        assert _RUNS[key].error is None, _RUNS[key].error
    return _RUNS[key]


def _design(payload_kg: float):
    """The seed's design the controllers use for this payload, at the target (computed apart from the run)."""
    cfg = SCENE.configure({"payload_kg": payload_kg})
    model = arm_model(SCENE.model(cfg), cfg["drives"]["arm"], "arm", angle_rad=MOVE_RAD)
    return model, seed_design(model, cfg["lqr"])


def fitted_decay(t: np.ndarray, x: np.ndarray, target: float, *, stop_speed: float, step: int = 10) -> complex:
    """The error's dominant mode over the tail of the move, by Prony's method.

    The seed's weights ``Q = diag(0, r2, r3)`` admit no real dominant pole (the pair's damping
    tends to 1/sqrt(2) as r3 grows: the double integrator with only its position weighed), so
    the tail is a damped oscillation about an offset (the sliding friction's, while the arm
    moves one way), ``e = A exp(sigma t) cos(omega t + phi) + c``, and ``log|e|`` against time
    is not a line. Its samples every ``h`` obey ``e[k+2] = a1 e[k+1] + a2 e[k] + c'`` exactly,
    with ``z^2 - a1 z - a2 = 0`` at ``z = exp(lambda h)``: a linear least-squares fit gives
    ``lambda = log(z) / h``, whose real part is the slope of the log of the envelope.

    Window: from the error's fall below 30 % of the move (the valve out of saturation, the fast
    pole decayed) to the arm's slowing below ``stop_speed`` (beyond it the seals hold the arm
    and the integral takes over: not the linear range). The true position is used, so the
    encoder's quantisation (0.022 degree, far below the window's 0.5-9 degrees) does not enter.
    """
    e = x - target
    v = np.gradient(x, t)
    i0 = int(np.argmax(np.abs(e) < 0.3 * abs(e[0])))
    i1 = i0 + int(np.argmax(np.abs(v[i0:]) < stop_speed))
    y = e[i0 : i1 + 1 : step]
    assert y.size >= 12, f"fit window too short: {y.size} samples from t = {t[i0]:.3f} s"
    X = np.column_stack([y[1:-1], y[:-2], np.ones(y.size - 2)])
    a1, a2, _ = np.linalg.lstsq(X, y[2:], rcond=None)[0]
    lam = np.log(np.roots([1.0, -a1, -a2]).astype(complex)) / (step * (t[1] - t[0]))
    return complex(max(lam, key=lambda z: z.real))


# --- positioning on the nonlinear plant ------------------------------------------------------


@pytest.mark.parametrize("controller, payload_kg", CASES, ids=IDS)
def test_error_decays_at_the_design_dominant_pole(controller, payload_kg):
    """Oracle: the dominant pole of the seed's design for this payload (its real part, 20 %).

    With the observer the design's poles are the controller's and the filter's; the filter's
    are not excited by a set-point change (the estimate starts exact: at rest, at the start),
    so the move's dominant pole is the controller's.
    """
    r = _run(controller, payload_kg)
    _, design = _design(payload_kg)
    sigma = -dominant_pole(design.poles).real
    stop = SCENE.default_config()["lqr"].integral_speed_rad_s
    fits = [fitted_decay(r.t, r.position[:, i, 0], r.target[i, 0], stop_speed=stop) for i in range(NSIM)]
    rates = np.array([-f.real for f in fits])
    assert np.all(np.abs(rates - sigma) <= DECAY_RTOL * sigma), (
        f"fitted decay rates {np.round(rates, 2)} 1/s vs design {sigma:.2f} 1/s (fits {np.round(fits, 2)})"
    )


def test_settling_band_is_two_percent_of_the_move():
    assert SCENE.axis("arm").band == pytest.approx(0.02 * MOVE_RAD, rel=1e-15)
    lo, hi = SCENE.axis("arm").lo, SCENE.axis("arm").hi
    assert -math.pi / 2 < lo < 0.0 < MOVE_RAD < hi < math.pi / 2


@pytest.mark.parametrize("controller, payload_kg", CASES, ids=IDS)
def test_settles_in_the_2_percent_band_within_1_s(controller, payload_kg):
    """Oracle: the specification; ``settling_time_s`` is when the error last left the band."""
    r = _run(controller, payload_kg)
    ts = [m.settling_time_s for m in r.metrics["arm"]]
    assert all(t is not None and t <= SETTLE_S for t in ts), f"settling times {ts} s"


@pytest.mark.parametrize(
    "controller, payload_kg",
    [
        NOMINAL,
        LIGHT,
        HEAVY,
        OBSERVER,  # 0.015-0.088 degree over seeds 0-5; 0.06-0.20 before the drive model was grounded
    ],
    ids=IDS,
)
def test_steady_state_error_at_most_0p1_degree(controller, payload_kg):
    """Oracle: the specification, on the true (not the encoder's) angle at the end of the run."""
    r = _run(controller, payload_kg)
    sse = np.array([m.steady_state_error for m in r.metrics["arm"]])
    assert np.all(sse <= SSE_RAD), f"steady-state errors {np.round(np.degrees(sse), 3)} degree"


# --- the design ------------------------------------------------------------------------------


def _balanced_care(A, B, Q, R):
    """scipy's ``solve_continuous_are`` on the problem scaled by powers of two that balance its Hamiltonian.

    On the raw arm problem (rad and Pa: ten decades) scipy's solver is not accurate: at the
    nominal payload its gains differ from the seed method's by 2e-4 and its Riccati residual is
    1e-2 of the equation's terms (the seed method's: 3e-14). Scaled, both agree to round-off.
    """
    n = A.shape[0]
    H = np.block([[A, -B @ np.linalg.solve(R, B.T)], [-Q, -A.T]])
    _, (s, _) = scipy.linalg.matrix_balance(H, permute=False, separate=True)
    t = 2.0 ** np.round(0.5 * np.log2(s[:n] / s[n:]))
    Pz = scipy.linalg.solve_continuous_are(A * t[None, :] / t[:, None], B / t[:, None], Q * np.outer(t, t), R,
                                           balanced=False)
    return Pz / np.outer(t, t)


@pytest.mark.parametrize("payload_kg", [1.0, 2.0, 3.0])
def test_seed_method_gains_equal_scipy_care(payload_kg):
    model, design = _design(payload_kg)
    p = ArmLQRParams()
    A, B = seed_model(*model.coefficients)
    Q, R = np.diag([0.0, p.r2, p.r3]), np.array([[p.rho]])
    K_scipy = np.linalg.solve(R, B.T @ _balanced_care(A, B, Q, R))
    np.testing.assert_allclose(design.K, K_scipy, rtol=1e-9, atol=0.0)
    # and the Riccati equation itself, scale-free (D^-1 residual D^-1, D = sqrt(diag P))
    P = design.P
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T) @ P + Q
    d = np.sqrt(np.diag(P))
    assert np.abs(res / np.outer(d, d)).max() < 1e-12


def test_seed_coefficients_of_the_arm():
    # closed forms: a13 = 2 F_n l / I, a31 = 2 P F_n l / V with V = (1/V_A + 1/V_B)^-1
    model, _ = _design(NOMINAL_PAYLOAD_KG)
    drive = SCENE.default_config()["drives"]["arm"]
    fn, l, I = math.pi * 0.032**2 / 4, 0.03, 1.1726481333  # tsiclon/README.md
    va, vb = side_volumes(drive, l, MOVE_RAD)
    a13, a31 = model.coefficients
    assert model.inertia_kg_m2 == pytest.approx(I, rel=1e-9)
    assert a13 == pytest.approx(2 * fn * l / I, rel=1e-12)
    assert a31 == pytest.approx(2 * 401325.0 * fn * l * (1 / va + 1 / vb), rel=1e-12)


# --- beyond the seed: linearisation and flow law ---------------------------------------------


@pytest.fixture(scope="module")
def linearised():
    cfg = SCENE.default_config()
    model = SCENE.model(cfg)
    return model, cfg["drives"]["arm"], linearise_drive(model, cfg["drives"]["arm"], "arm", angle_rad=MOVE_RAD)


def test_linearisation_matches_the_closed_forms(linearised):
    # oracle: phi'' = count F_n l (p_A - p_B) / I, and the adiabatic chambers'
    # dp_A/dphi_dot = -k p_A count F_n l / V_A, dp_B/dphi_dot = +k p_B count F_n l / V_B
    model, drive, lin = linearised
    am = arm_model(model, drive, "arm", angle_rad=MOVE_RAD)
    c = drive.cylinder
    g = c.count * c.area_a * am.lever_m
    va, vb = side_volumes(drive, am.lever_m, MOVE_RAD)
    pa, pb = drive.initial_pressures()
    np.testing.assert_allclose(lin.A[0, 2:], [g / am.inertia_kg_m2, -g / am.inertia_kg_m2], rtol=1e-3)
    np.testing.assert_allclose(lin.A[2:, 0], [-K_AIR * pa * g / va, K_AIR * pb * g / vb], rtol=1e-3)
    assert lin.A[1, 0] == pytest.approx(1.0, rel=1e-4)


def test_linearisation_input_matches_the_flow_law(linearised):
    # oracle: the controller's flow law, differenced over the same +-delta of the opening
    model, drive, lin = linearised
    fl = FlowLaw(drive, 0.03)
    pa, pb = drive.initial_pressures()
    ds = 2e-3
    hi = np.array(fl.chamber_rates(np.array([ds]), pa, pb, MOVE_RAD)).ravel()
    lo = np.array(fl.chamber_rates(np.array([-ds]), pa, pb, MOVE_RAD)).ravel()
    np.testing.assert_allclose(lin.B[2:, 0], (hi - lo) / (2 * ds), rtol=5e-3)


def test_flow_law_matches_the_layer():
    # oracle: the pneumatic layer's own chamber integration, at rest, over a 0.1 ms step
    cfg = SCENE.default_config()
    model = SCENE.model(cfg)
    model.opt.timestep = 1e-4
    drive = cfg["drives"]["arm"].replace(friction=Friction())
    s = np.linspace(-1.0, 1.0, 9)
    sim = Simulation(model, [drive], nsim=s.size, nthread=1, keyframe=None)
    sim.reset(np.full((s.size, 1), MOVE_RAD))
    layer = sim.layer
    layer.set_state("p_a_pa", 4.6e5, "arm")  # no force: the arm stays put
    layer.set_state("p_b_pa", 4.6e5, "arm")
    sim.step(1)
    layer.set_state("spool_seen_a", s, "arm")  # the opening both ports see over the next step
    layer.set_state("spool_seen_b", s, "arm")
    p = layer.pressures("arm")
    p0 = p[:, 0] - p[:, 1]
    sim.step(1)
    p = layer.pressures("arm")
    rate = (p[:, 0] - p[:, 1] - p0) / sim.dt
    expected = FlowLaw(drive, 0.03).rate(s, 4.6e5, 4.6e5, MOVE_RAD)
    np.testing.assert_allclose(rate, expected, rtol=5e-3, atol=2e3)


def test_flow_law_inversion_round_trip():
    # oracle: the forward flow law; below full opening the inverted opening makes the demand
    fl = FlowLaw(SCENE.default_config()["drives"]["arm"], 0.03)
    rng = np.random.default_rng(7)
    n = 2000
    pa, pb = rng.uniform(1.5e5, 6.8e5, n), rng.uniform(1.5e5, 6.8e5, n)
    phi, u = rng.uniform(-1.4, 1.4, n), rng.uniform(-3e7, 3e7, n)
    s, sat = fl.opening(u, pa, pb, phi)
    r = fl.rate(s, pa, pb, phi)
    assert 0.1 < sat.mean() < 0.9
    np.testing.assert_allclose(r[~sat], u[~sat], rtol=1e-9, atol=1e-3)
    assert np.all(np.abs(s[sat]) == 1.0) and np.all(np.abs(r[sat]) <= np.abs(u[sat]))


def test_flow_law_is_a_number_wherever_its_inputs_are_and_nan_where_they_are_not():
    """Unequal lines take Newton's refinement, which runs off where a chamber is past the supply or below the
    exhaust (a flow backwards: the rate is not monotone there); the closed form stands then. Oracle: where
    the lines' refinement is not needed (equal lines) the same inputs give finite openings too."""
    base = SCENE.default_config()["drives"]["arm"]
    rng = np.random.default_rng(11)
    n = 20000
    pa, pb = rng.uniform(0.5e5, 8.5e5, n), rng.uniform(0.5e5, 8.5e5, n)  # past supply and exhaust on both sides
    phi, u = rng.uniform(-1.4, 1.4, n), rng.uniform(-3e7, 3e7, n)
    outside = (np.minimum(pa, pb) < base.exhaust_pa) | (np.maximum(pa, pb) > base.supply_pa)
    for drive in (base, base.replace(tube_b=Tube(length_m=3.0))):
        s, sat = FlowLaw(drive, 0.03).opening(u, pa, pb, phi)
        assert np.all(np.isfinite(s)) and np.all(np.abs(s) <= 1.0)
        # saturated: full opening, or closed where opening would move the rate away from the demand (an edge
        # flowing backwards, so a chamber past the supply or below the exhaust)
        corner = sat & (np.abs(s) < 1.0)
        assert np.all(s[corner] == 0.0) and np.all(outside[corner])
    law = FlowLaw(base.replace(tube_b=Tube(length_m=3.0)), 0.03)
    for args in ((np.nan, 3e5, 2e5, 0.1), (1e5, np.nan, 2e5, 0.1), (1e5, 3e5, np.nan, 0.1), (1e5, 3e5, 2e5, np.nan)):
        s, sat = law.opening(*args)
        assert np.isnan(s) and not sat, args  # not a full opening the controller would then command
    s, sat = law.opening(1e5, 3e5, 2e5, 0.1)  # numbers in, numbers out (as numpy's own functions give)
    assert isinstance(s, np.floating) and isinstance(sat, np.bool_) and isinstance(law.rate(s, 3e5, 2e5, 0.1),
                                                                                    np.floating)


def test_nonlinear_design_is_the_seed_design_in_other_units(linearised):
    # oracle: the seed's design; the full model differs from the seed's by the adiabatic
    # exponent, the leakage, and the volumes at the target, and LQR is robust to all three
    model, drive, lin = linearised
    d_nl = nonlinear_design(lin, ArmLQRParams())
    _, d_seed = _design(NOMINAL_PAYLOAD_KG)
    b = lin.rate_gain_pa_s
    k = d_nl.K.ravel() * b  # in the seed's units: Pa/s per state
    np.testing.assert_allclose([k[0], k[1], 0.5 * (k[2] - k[3])], d_seed.K.ravel(), rtol=0.05)
    pair_nl = max((z for z in d_nl.poles if abs(z.imag) > 1.0), key=lambda z: z.real)
    assert pair_nl.real == pytest.approx(dominant_pole(d_seed.poles).real, rel=0.05)


# --- bad input -------------------------------------------------------------------------------


def test_unstabilisable_design_raises(linearised):
    # a drive whose pressures do not act on the arm (no lever): the arm, a double integrator, is
    # not controllable from the valve
    _, _, lin = linearised
    A = lin.A.copy()
    A[0, :] = 0.0
    A[1, :] = [1.0, 0.0, 0.0, 0.0]
    B = lin.B.copy()
    B[:2] = 0.0  # (the logarithm's half-step coupling of the opening into the arm, O(dt))
    broken = dataclasses.replace(lin, A=A, B=B)
    with pytest.raises(ConfigError, match=r"\(A, B\) is not stabilisable: mode at lambda = \S+ is uncontrollable"):
        nonlinear_design(broken, ArmLQRParams())


def test_valve_that_cannot_change_the_pressure_difference_raises(linearised):
    _, _, lin = linearised
    B = lin.B.copy()
    B[3, 0] = B[2, 0]  # the opening fills both chambers alike
    with pytest.raises(ConfigError, match=r"the opening does not change the pressure difference"):
        nonlinear_design(dataclasses.replace(lin, B=B), ArmLQRParams())


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("rho", 0.0, r"ArmLQRParams\.rho must be in \(0, inf\], got 0"),
        ("r2", -1.0, r"ArmLQRParams\.r2 must be in \(0, inf\], got -1"),
        ("integral_time_s", float("nan"), r"ArmLQRParams\.integral_time_s must be finite, got nan"),
    ],
)
def test_malformed_weights_raise(field, value, message):
    with pytest.raises(ConfigError, match=message):
        ArmLQRParams(**{field: value})


def test_malformed_model_raises():
    with pytest.raises(ConfigError, match=r"ArmModel\.inertia_kg_m2 must be in \(0, inf\], got -1"):
        dataclasses.replace(_design(NOMINAL_PAYLOAD_KG)[0], inertia_kg_m2=-1.0)


def test_on_off_valve_is_refused():
    drive = SCENE.default_config()["drives"]["arm"].replace(valve=OnOffValve())
    with pytest.raises(ConfigError, match=r"drive 'arm': the arm's LQR needs a ProportionalValve, got OnOffValve"):
        FlowLaw(drive, 0.03)


@pytest.mark.parametrize("payload", [0.0, -1.0, 11.0])
def test_bad_payload_raises(payload):
    with pytest.raises(ConfigError, match=r"payload_kg must be in \(0, 10\] kg, got"):
        SCENE.model(SCENE.configure({"payload_kg": payload}))


def test_payload_cannot_vary_per_simulation():
    with pytest.raises(ConfigError, match=r"payload_kg cannot vary per simulation in scene 'tsiclon'"):
        run(SCENE, nsim=2, vary={"payload_kg": np.array([1.0, 3.0])}, duration_s=0.01)


def test_payload_changes_the_inertia_by_m_L_squared_plus_its_own():
    # oracle: parallel axes; the block keeps its size, so its own inertia scales with its mass
    m2 = SCENE.model(SCENE.configure({"payload_kg": 2.0}))
    m3 = SCENE.model(SCENE.configure({"payload_kg": 3.0}))
    b = mujoco.mj_name2id(m2, mujoco.mjtObj.mjOBJ_BODY, "payload")
    own_z = m2.body_inertia[b, 2] / 2.0  # per kg, about the block's vertical axis
    I2 = arm_model(m2, SCENE.default_config()["drives"]["arm"], "arm").inertia_kg_m2
    I3 = arm_model(m3, SCENE.default_config()["drives"]["arm"], "arm").inertia_kg_m2
    assert I3 - I2 == pytest.approx(1.0 * 0.6**2 + own_z, rel=1e-9)


# --- per-simulation drives -------------------------------------------------------------------


def _flow_inputs(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    pa, pb = rng.uniform(1.5e5, 6.8e5, n), rng.uniform(1.5e5, 6.8e5, n)
    return pa, pb, rng.uniform(-1.4, 1.4, n), rng.uniform(-3e7, 3e7, n), rng.uniform(-1.0, 1.0, n)


@pytest.mark.parametrize("unequal_lines", [False, True], ids=["equal-lines", "unequal-lines"])
def test_flow_law_of_equal_drives_is_the_drive_flow_law(unequal_lines):
    # oracle: the scalar law of the one drive; (nsim,) parameters must give the same bits
    drive = SCENE.default_config()["drives"]["arm"]
    if unequal_lines:  # B's line longer: the inversion takes its Newton branch
        drive = drive.replace(tube_b=Tube(length_m=1.5))
    n = 500
    one, many = FlowLaw(drive, 0.03), FlowLaw.from_drives([drive] * n, 0.03)
    assert many.p_s.shape == (n,) and np.isscalar(one.p_s)
    pa, pb, phi, u, s = _flow_inputs(n)
    for a, b in zip(one.opening(u, pa, pb, phi), many.opening(u, pa, pb, phi), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(one.rate(s, pa, pb, phi), many.rate(s, pa, pb, phi))


def test_flow_law_per_simulation_is_each_drives_own():
    # oracle: each drive's scalar law on its own simulation; supply, lines, temperature and
    # geometry (the lines' volumes) differ between them
    base = SCENE.default_config()["drives"]["arm"]
    drives = [base, base.replace(supply_gauge_pa=5e5), base.replace(tube_b=Tube(length_m=1.5)),
              base.replace(supply_temperature_k=303.15, supply_gauge_pa=7e5)]
    n = 400
    sim = np.arange(n) % len(drives)
    law = FlowLaw.from_drives([drives[k] for k in sim], 0.03)
    pa, pb, phi, u, s = _flow_inputs(n, seed=3)
    s_all, sat_all = law.opening(u, pa, pb, phi)
    r_all = law.rate(s, pa, pb, phi)
    for k, d in enumerate(drives):
        i = sim == k
        own = FlowLaw(d, 0.03)
        s_own, sat_own = own.opening(u[i], pa[i], pb[i], phi[i])
        np.testing.assert_array_equal(s_all[i], s_own)
        np.testing.assert_array_equal(sat_all[i], sat_own)
        np.testing.assert_array_equal(r_all[i], own.rate(s[i], pa[i], pb[i], phi[i]))
    assert not np.array_equal(r_all[sim == 0], FlowLaw(drives[1], 0.03).rate(s, pa, pb, phi)[sim == 0])


@pytest.mark.parametrize("controller", ["lqr", "lqr-observer", "lqr-nonlinear"])
def test_a_simulation_runs_as_a_batch_of_its_drive_alone(controller):
    # oracle: one-simulation runs at each supply; the batch varies it per simulation (same seed)
    scene = get_scene("tsiclon")
    batch = run(scene, controller=controller, nsim=2, seeds=np.array([0, 0]),
                vary={"drives.arm.supply_gauge_pa": np.array([6e5, 5e5])})
    assert batch.error is None, batch.error
    for i, supply in enumerate([6e5, 5e5]):
        one = run(scene, controller=controller, seed=0, overrides={"drives.arm.supply_gauge_pa": supply})
        assert one.error is None, one.error
        np.testing.assert_array_equal(batch.position[:, i], one.position[:, 0])
        np.testing.assert_array_equal(batch.air_nl[i], one.air_nl[0])
    assert not np.array_equal(batch.position[:, 0], batch.position[:, 1])  # the supply matters


@pytest.mark.parametrize("cls", [ArmLQR, ArmNonlinearLQR])
def test_equal_drives_share_a_design(cls):
    # per target and drive; drives that differ only in what no design reads (dry friction) share one
    cfg = SCENE.default_config()
    model = SCENE.model(cfg)
    d6 = cfg["drives"]["arm"]
    d5 = d6.replace(supply_gauge_pa=5e5)
    rough = d6.replace(friction=dataclasses.replace(d6.friction, scale=1.3))
    drives = [d6, d5, d6, rough, d5]
    sim = Simulation(model, [[d] for d in drives], nsim=len(drives), nthread=1, seeds=np.zeros(len(drives), np.int64))
    io = AxisIO(sim, "arm", "arm", cfg["encoder"], cfg["pressure_sensor"], np.zeros(len(drives)), channel=0)
    ctl = cls(cfg["lqr"], io, SCENE.control_period_s)
    target = np.array([MOVE_RAD, MOVE_RAD, MOVE_RAD, MOVE_RAD, 0.5 * MOVE_RAD])
    ctl.reset(np.zeros(len(drives)), target)
    assert len(ctl._designs) == 3  # (30 degrees, 6 bar), (30 degrees, 5 bar), (15 degrees, 5 bar)
    np.testing.assert_array_equal(ctl.K[0], ctl.K[2])
    np.testing.assert_array_equal(ctl.K[0], ctl.K[3])
    assert not np.array_equal(ctl.K[0], ctl.K[1]) and not np.array_equal(ctl.K[1], ctl.K[4])
