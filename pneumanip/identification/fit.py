"""Identification: fit a drive's parameters to a recorded move, by replaying its commands.

The recording is the ``--trace`` CSV format (``t_s``, ``<axis>``, ``<axis>_cmd`` and, where
recorded, ``<drive>_p_a_pa``, ``<drive>_p_b_pa``; SI units; any sample rate). Its commands are
replayed open loop on the scene (``--controller replay``) from its first position and
pressures, and the parameters named are fitted by weighted least squares on the position and
the two pressures::

    min_theta  sum_i ((x_sim(t_i) - x_i) / sigma_x)^2 + ((p_sim(t_i) - p_i) / sigma_p)^2

and, where the record has them and the drive the parts that make them, the flows into and out of
A (its flow sensor's l/min, ``sigma_q``) and the reservoir's pressure (``sigma_p``). ``sigma`` the
sensors' noise (the encoder's quantisation, the pressure and flow sensors' noise and step).
scipy's trust-region least squares does it, with the Jacobian by forward differences:
all its columns are the simulations of one MuJoCo batch, so an iteration costs one batch
(``mujoco.sysid`` fits MuJoCo model parameters; the pneumatic ones live in pneumanip's own
layer, outside the MjModel, so it would not see them). Parameters are fitted as
``log(p / p_initial)`` (positive, scale-free); a Coulomb force fitted with its breakaway as
their ratio through a logistic, so Coulomb never exceeds breakaway. Standard errors come from
the Jacobian and the residuals at the optimum, widened over the residuals' correlation length
(:func:`~pneumanip.identification.uncertainty.covariance`): a real record never fits exactly, and
what the model cannot fit is correlated in time. Above the sensors' noise each error is the larger of that and the
spread of the fits with one block of the record left out (:data:`BLOCKS`): a model error biases the values, and the
bias differs along the record. A parameter the record does not see, or one the
fit pushed to the edge of its range, has no standard error (inf) and is named; pairs of
parameters correlated above 0.95 are named too: the data cannot tell them apart.

The fitted model is deterministic: the per-run friction draw (``run_scale_sigma``,
``map_amplitude``) is off, so the mean friction is what is fitted. The search stops where it has
settled within the standard errors (:data:`SETTLED`) or by scipy's tolerances, whichever comes first; a long
record is fitted on its first seconds first (:data:`HEAD_S`), and a fit may start from another (``start``).
A search from the file's values that ends above the sensors' noise is followed by a second with the channels
weighted alike at its start, and the smaller cost wins (:data:`ABOVE_NOISE`).

This module is over 400 lines because the fit's parts share one set-up (the record, the channels it holds:
position, pressures, flows, supply; the codec of the parameters, the caches of simulations and of the last
Jacobian): the simulation, the search, the standard errors and the report.
"""

import dataclasses
import hashlib
import math
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from pneumanip.actuators.air import P_ATM
from pneumanip.episode.loop import run
from pneumanip.errors import ConfigError, FitFailed
from pneumanip.identification.record import Data
from pneumanip.identification.uncertainty import block_jackknife, covariance, normal_inverse
from pneumanip.params.config import get_path
from pneumanip.scenes.base import Scene

CORRELATED = 0.95
UNDETERMINED = 0.1
"""A parameter whose standard error exceeds this fraction of its value is reported as undetermined."""
UNSEEN = 0.1
"""A parameter with a component above this in a direction the Jacobian does not see is reported as unseen."""
AT_BOUND = 1e-3
"""A positive parameter fitted below this fraction of its initial value (a Coulomb fraction of breakaway
within this of 0 or 1) has run into its bound."""
REJECTED = 1e6
"""The weighted residual of every sample of a trial the model cannot run (out of range, diverged)."""
STEP = 1e-2
"""Forward-difference step in theta: 1 % of a parameter (stick-slip makes smaller steps noisy)."""
P_SCALE = 1e3
"""theta's unit for the start pressures, Pa."""
FIT_DEFAULTS = ("valve.nominal_flow_lpm", "valve.leakage_lpm", "friction.static_n", "friction.coulomb_n",
                "friction.viscous_n_s_m", "thermo.heat_transfer_w_m2_k", "cylinder.dead_volume_a_m3",
                "cylinder.dead_volume_b_m3")
"""The default fit, below ``drives.<drive>.``: valve capacity and leakage, static, Coulomb and viscous
friction, heat coefficient, dead volumes; and the moved mass (``payload_kg``) where the scene lets
it vary per simulation."""


def default_fit(scene: Scene, axis: str) -> list[str]:
    """The documented default parameter set for ``axis``' drive (:data:`FIT_DEFAULTS`), those its drive has (an
    on/off valve has no leakage)."""
    drive = scene.axis(axis).drive
    tree = scene.tree()
    paths = [f"drives.{drive}.{p}" for p in FIT_DEFAULTS if _has(tree, f"drives.{drive}.{p}")]
    if "payload_kg" in scene.per_sim_paths:
        paths.append("payload_kg")
    return paths


def _has(tree: dict, path: str) -> bool:
    try:
        get_path(tree, path)
    except ConfigError:
        return False
    return True


class _Codec:
    """theta <-> parameter values: logs of ratios to the initial values; Coulomb as a fraction of breakaway."""

    def __init__(self, paths: list[str], initial: np.ndarray):
        self.paths, self.p0 = paths, initial
        self.ratio = {}
        for k, p in enumerate(paths):
            if p.endswith("friction.coulomb_n") and p.replace("coulomb_n", "static_n") in paths:
                self.ratio[k] = paths.index(p.replace("coulomb_n", "static_n"))
        self.lin = [k for k in range(len(paths)) if initial[k] == 0.0 and k not in self.ratio]

    def encode(self, values: np.ndarray) -> np.ndarray:
        th = np.zeros(len(values))
        for k, v in enumerate(values):
            if k in self.ratio:
                f = np.clip(v / values[self.ratio[k]], 1e-6, 1 - 1e-6)
                th[k] = math.log(f / (1 - f))
            elif k in self.lin:
                th[k] = v
            else:
                th[k] = math.log(v / self.p0[k])
        return th

    def at_bound(self, th: np.ndarray) -> np.ndarray:
        """``(npar,)`` ``"lower"``/``"upper"`` where ``th`` has run into the edge of its parameter's range (a
        positive one within :data:`AT_BOUND` of zero, a Coulomb fraction within it of 0 or 1), else ``""``."""
        out = np.full(th.size, "", dtype=object)
        for k, v in enumerate(th):
            if k in self.ratio:
                f = 1.0 / (1.0 + math.exp(-v))
                out[k] = "lower" if f < AT_BOUND else "upper" if f > 1.0 - AT_BOUND else ""
            elif k not in self.lin and v < math.log(AT_BOUND):
                out[k] = "lower"
        return out

    def decode(self, th: np.ndarray) -> np.ndarray:
        th = np.atleast_2d(th)
        out = np.empty_like(th)
        for k in range(th.shape[1]):
            if k not in self.ratio:
                out[:, k] = th[:, k] if k in self.lin else self.p0[k] * np.exp(th[:, k])
        for k, s in self.ratio.items():
            out[:, k] = out[:, s] / (1.0 + np.exp(-th[:, k]))
        return out


@dataclasses.dataclass
class Fit:
    """What :func:`identify` found (see ``as_dict`` for the report's fields)."""

    scene: str
    axis: str
    n_samples: int
    paths: list[str]
    value: np.ndarray
    std: np.ndarray
    initial: np.ndarray
    rms_position_m: float
    rms_pressure_pa: float | None
    rms_position_initial_m: float
    unidentifiable: list[list[str]]
    undetermined: list[str]
    correlation: np.ndarray
    evaluations: int
    wall_s: float
    at_bound: dict = dataclasses.field(default_factory=dict)  # path -> "lower"/"upper": a limit, std inf
    unseen: list = dataclasses.field(default_factory=list)  # the Jacobian is blind to them: std inf
    correlation_samples: int = 1  # the residuals' correlation length, over which the errors are widened
    rms_flow_lpm: float | None = None  # the flows into and out of A, where fitted
    rms_supply_pa: float | None = None  # the reservoir's pressure, where fitted
    simulated: dict = dataclasses.field(default_factory=dict)
    simulated_s: float = 0.0  # the seconds of record the simulations covered (a head's simulation covers the head)
    theta: np.ndarray | None = None  # (nth,) the search's coordinates at the solution (start pressures last)
    jacobian: np.ndarray | None = None  # (nres, nth) the weighted residuals' Jacobian there
    key: str = ""  # the record, overrides, commands and channels the Jacobian belongs to
    rms_sigmas: float = 0.0  # the weighted residuals' RMS: in the sensors' standard deviations (ABOVE_NOISE)
    searches: int = 1  # the searches from the file's values: 2 where a balanced one followed (ABOVE_NOISE)
    balanced: bool = False  # the fit is the balanced search's
    model_error: list = dataclasses.field(default_factory=list)  # their errors are the record's blocks' spread (BLOCKS)
    std_sandwich: np.ndarray | None = None  # (npar,) the sandwich's errors alone (std where model_error is empty)

    def as_dict(self) -> dict:
        return {"scene": self.scene, "axis": self.axis, "n_samples": self.n_samples,
                "params": {p: {"value": float(v), "std": float(s) if math.isfinite(s) else None, "initial": float(i)}
                           for p, v, s, i in zip(self.paths, self.value, self.std, self.initial, strict=True)},
                "rms": {"position_m": self.rms_position_m, "pressure_pa": self.rms_pressure_pa,
                        "position_initial_m": self.rms_position_initial_m, "flow_lpm": self.rms_flow_lpm,
                        "supply_pa": self.rms_supply_pa},
                "unidentifiable": self.unidentifiable, "undetermined": self.undetermined,
                "at_bound": self.at_bound, "unseen": self.unseen, "correlation_samples": self.correlation_samples,
                "rms_sigmas": self.rms_sigmas, "evaluations": self.evaluations, "searches": self.searches,
                "balanced": self.balanced, "model_error": self.model_error, "simulated_s": self.simulated_s,
                "wall_s": self.wall_s}


def identify(scene: Scene, data: Data, paths: list[str] | None = None, *, overrides: dict | None = None,
             use_pressures: bool = True, max_evaluations: int = 30, commands: str | None = None,
             start: Fit | None = None, balanced: str = "auto") -> Fit:
    """Fit ``paths`` (default :func:`default_fit`) so the scene replaying ``data``'s commands reproduces it.

    Args:
      overrides: the plant to start from (``--set``/``--params``), besides the fitted parameters.
      use_pressures: fit the recorded pressures too (when the data have them).
      max_evaluations: residual evaluations of each search, the head's and the whole record's (each Jacobian
        is one batch on top).
      commands: the commands file the rig was sent (``--commands``), replayed at its own instants; without
        it, the record's sampled command column, whose changes are known to the sample instants only.
      start: a fit of the same parameters to start from (warm): its values; its Jacobian for the first step where
        the record has as many samples and channels (another record of the same excitation, say); and where it was
        fitted to this record with the same overrides, commands and channels, its start pressures too, and the
        search settles on its Jacobian: a fit already settled costs one simulation. A warm fit skips the head
        (:data:`HEAD_S`).
      balanced: a second search from the file's values, its first stage with every channel weighted to the same
        share of the cost (:func:`_stages`), the fit the one of the two with the smaller cost: ``"auto"`` where the
        first ends above the sensors' noise (:data:`ABOVE_NOISE`), ``"always"``, or ``"off"``. Without ``start``,
        and where the record has more channels than the position.
    """
    if balanced not in BALANCED:
        raise ConfigError(f"balanced: {balanced!r} (allowed: {', '.join(BALANCED)})")
    wall0 = time.perf_counter()
    paths = list(paths or default_fit(scene, data.axis))
    if len(set(paths)) != len(paths):
        raise ConfigError(f"--fit names a parameter twice: {paths}")
    if start is not None and list(start.paths) != paths:
        raise ConfigError(f"start: a fit of {list(start.paths)}; this fit is of {paths} (allowed: a fit of the same "
                          "parameters, in the same order)")
    key = _key(data, paths, overrides, commands, use_pressures)
    drive = data.drive
    if commands is None:  # the record's own command column, on its clock from 0
        import tempfile

        tmp = tempfile.TemporaryDirectory(prefix="pneumanip-identify-")
        commands = str(Path(tmp.name) / "commands.csv")
        data.write_commands(commands)
    base = {**(overrides or {}), "replay.commands": commands,
            f"drives.{drive}.friction.run_scale_sigma": 0.0, f"drives.{drive}.friction.map_amplitude": 0.0}
    p_start = None
    if data.p is not None:  # the start's pressures: fitted too (nuisance), from the first samples' trend
        p_start = _start_pressures(data)
        base[f"drives.{drive}.initial_gauge_pa"] = [float(p_start[0] - P_ATM), float(p_start[1] - P_ATM)]
    cfg = scene.configure(base)  # every value valid before anything runs
    for p in paths:
        scene.check_path_varies(cfg, p)
        if not isinstance(get_path(cfg, p), (int, float)) or isinstance(get_path(cfg, p), bool):
            raise ConfigError(f"--fit {p}: only numeric parameters can be fitted")
    use_p = use_pressures and data.p is not None
    the_drive = cfg["drives"][drive]
    fsens = the_drive.flow_sensor_a
    use_f = data.flow is not None and fsens.enabled
    use_s = data.supply is not None and the_drive.reservoir.enabled
    nres = data.t.size * (1 + 2 * use_p + 2 * use_f + use_s)
    if nres <= len(paths):
        raise ConfigError(f"--data {data.path}: {data.t.size} samples cannot fit {len(paths)} parameters")
    initial = np.array([float(get_path(cfg, p)) for p in paths])
    codec = _Codec(paths, initial)
    npar = len(paths)
    enc, ps = cfg.get("encoder"), cfg.get("pressure_sensor")
    sig_x = max(enc.resolution_m / math.sqrt(12), enc.noise_m) if enc else 1e-5
    sig_p = max(ps.resolution_pa / math.sqrt(12), ps.noise_pa) if ps else 500.0
    sig_f = max(fsens.resolution_lpm / math.sqrt(12), fsens.noise_lpm)
    tau_path = f"drives.{drive}.flow_sensor_a.time_constant_s"
    part = data  # the head of the record the search fits (:func:`_stages`), the whole at its end
    k_axis = [a.name for a in scene.axes].index(data.axis)
    evaluations = [0, 0.0]  # simulations, and the seconds of record they simulated
    others = [d for d in cfg["drives"] if d != drive]  # they may sleep; the fitted drive's channels are read each step

    def simulate(values: np.ndarray, start=None) -> tuple[np.ndarray, ...]:
        """``(x, p, flow, supply)`` at the data's times for each row of ``values`` and of ``start`` pressures (one
        batch): ``(n, nt)``, ``(n, nt, 2)``, ``(n, nt, 2)`` l/min into and out of A, ``(n, nt)`` gauge Pa."""
        values = np.atleast_2d(values)
        n = values.shape[0]
        rec = _Pressures(drive, None if start is None else np.broadcast_to(start, (n, 2)))
        try:
            r = run(scene, controller="replay", starts={data.axis: float(part.x[0])},
                    duration_s=float(part.t[-1]) + 1e-9, nsim=n, seeds=np.zeros(n, np.int64), overrides=base,
                    vary={p: values[:, k] for k, p in enumerate(paths)}, recorder=rec, sleep=others)
        except ConfigError as exc:  # a trial value outside its parameter's range
            raise _Rejected(str(exc)) from None
        evaluations[0] += n
        evaluations[1] += n * float(part.t[-1])
        if r.error:
            at = dict(zip(paths, values[r.failed_sim], strict=True))
            raise _Rejected(f"the model diverged at {at}: {r.error}")
        x = np.stack([np.interp(part.t, r.t, r.position[:, i, k_axis]) for i in range(n)])  # (n, nt)
        pr = np.empty((n, part.t.size, 2))
        fl = np.empty((n, part.t.size, 2))
        sp = np.empty((n, part.t.size))
        tau = values[:, paths.index(tau_path)] if tau_path in paths else np.full(n, fsens.time_constant_s)
        q = rec.flows(fsens, tau, r.t) if fsens.enabled else np.zeros((r.t.size, n, 2))
        t_state = rec.state_times(r.t)
        for i in range(n):
            for c in range(2):
                pr[i, :, c] = np.interp(part.t, t_state, rec.p[: r.t.size, i, c])
                fl[i, :, c] = np.interp(part.t, t_state, q[: r.t.size, i, c]) if fsens.enabled else 0.0
            sp[i] = np.interp(part.t, t_state, rec.supply[: r.t.size, i]) - P_ATM
        return x, pr, fl, sp

    weight = np.ones(1 + use_p + use_f + use_s)  # each channel's factor on its sensor's weight (:func:`_stages`)

    def channels(x, p, f, s) -> list[np.ndarray]:
        """The sensor-weighted residuals of ``n`` simulations, channel by channel: ``(n, nt)`` the position's, then
        ``(n, 2 nt)`` the pressures', ``(n, 2 nt)`` the flows', ``(n, nt)`` the supply's, those fitted."""
        parts = [(x - part.x) / sig_x]
        if use_p:
            parts.append(((p - part.p) / sig_p).reshape(x.shape[0], -1))
        if use_f:
            parts.append(((f - part.flow) / sig_f).reshape(x.shape[0], -1))
        if use_s:
            parts.append((s - part.supply) / sig_p)
        return parts

    def residual(x, p, f, s):
        """``(n, nres)`` weighted residuals of ``n`` simulations (each channel times its ``weight``)."""
        return np.concatenate([w * c for w, c in zip(weight, channels(x, p, f, s), strict=True)], axis=1)

    singles: dict[bytes, tuple] = {}  # theta -> its simulation (x, p), or the _Rejected it raised: the last few

    def single(th):
        """``(x, p)`` of the one simulation at ``th`` (``(1, nt)``, ``(1, nt, 2)``); raises _Rejected."""
        key = th.tobytes()
        if key not in singles:
            try:
                singles[key] = simulate(*split(th))
            except _Rejected as exc:
                singles[key] = exc
            while len(singles) > 3:
                del singles[next(iter(singles))]
        if isinstance(singles[key], _Rejected):
            raise singles[key]
        return singles[key]

    def split(th):
        """theta -> (values (m, npar), start pressures (m, 2) or None)."""
        th = np.atleast_2d(th)
        start = None if p_start is None else p_start + P_SCALE * th[:, npar:]
        return codec.decode(th[:, :npar]), start

    edge: dict[int, str] = {}  # theta index -> "upper"/"lower": a difference step there left the valid range

    def fun(th):
        try:
            return residual(*single(th))[0]
        except _Rejected:  # a step the search must not take: costlier than any the model can run
            return np.full(part.t.size * nres // data.t.size, REJECTED)

    last_jac: dict[bytes, tuple] = {}  # the last Jacobian, its theta and cost, by its theta

    def jac(th):
        if th.tobytes() in last_jac:
            return last_jac[th.tobytes()][0]
        before = next(iter(last_jac.values()), None)
        last_jac.clear()
        J, r = columns(th), fun(th)
        last_jac[th.tobytes()] = J, th.copy(), float(r @ r)
        # settled within the errors: the step ahead, or near the minimum (under 1 % of the cost off) the step taken
        step = th - before[1] if before is not None and r @ r > 0.99 * before[2] else None
        if _settled(J, r, part.t.size, step):
            raise _Settled(th)
        return J

    def columns(th):
        r0 = fun(th)
        try:
            sims = simulate(*split(th[None, :] + STEP * np.eye(len(th))))
            edge.clear()
            return (residual(*sims) - r0[None, :]).T / STEP
        except _Rejected:  # at the edge of a parameter's range: step the other way there, column by column
            pass
        edge.clear()
        J = np.zeros((nres, len(th)))
        for k in range(len(th)):
            for sign in (1.0, -1.0):
                try:
                    J[:, k] = (residual(*simulate(*split(th + sign * STEP * np.eye(len(th))[k])))[0] - r0) / (
                        sign * STEP)
                    break
                except _Rejected:
                    edge[k] = "upper" if sign > 0 else "lower"
        return J

    th0 = np.concatenate([codec.encode(initial), np.zeros(0 if p_start is None else 2)])
    warm = start is not None and start.key == key and start.jacobian is not None
    seeded = start is not None and start.jacobian is not None and start.jacobian.shape == (nres, th0.size)
    if warm:  # its solution as it was, the start pressures with it
        th0 = start.theta.copy()
    elif start is not None:  # its values
        th0[:npar] = codec.encode(np.asarray(start.value, float))
    try:
        x_ini, p_ini, f_ini, s_ini = single(th0)
        r_init = residual(x_ini, p_ini, f_ini, s_ini)[0]
    except _Rejected as exc:
        raise FitFailed(f"identify: the starting model cannot replay {data.path}: {exc}") from None

    def search(th: np.ndarray, stages: list[tuple[int, bool]]) -> np.ndarray:
        """theta where the searches of ``stages`` (:func:`_stages`) in turn end, from ``th``; the whole record last."""
        nonlocal part
        for k, alike in stages:
            if k != part.t.size:
                part = _head(data, k)
                singles.clear()
            weight[:] = 1.0
            if alike:  # every channel's share of the cost where this search starts the same (:func:`_stages`)
                c = np.array([float(np.sum(r ** 2)) for r in channels(*single(th))])
                if c.min() > 0:
                    weight[:] = np.sqrt(c.min() / c)
            last_jac.clear()
            if seeded:  # the start's Jacobian: the first step's, and on its own record settled there already
                r0 = fun(th)
                last_jac[th.tobytes()] = start.jacobian, th.copy(), float(r0 @ r0)
                if warm and _settled(start.jacobian, r0, part.t.size, None):
                    return th
            try:
                th = least_squares(fun, th, jac=jac, method="trf", x_scale=1.0, max_nfev=max_evaluations, xtol=1e-6,
                                   ftol=1e-8).x
            except _Settled as settled:
                th = settled.th
        return th

    th = search(th0, _stages(data.t, False, start is None))
    r_fit = fun(th)
    searches, won = 1, False
    if balanced != "off" and start is None and weight.size > 1 and (
            balanced == "always" or float(r_fit @ r_fit) > (ABOVE_NOISE ** 2) * r_fit.size):
        th_b = search(th0, _stages(data.t, True, True))  # above the sensors' noise: a second search, balanced
        r_b = fun(th_b)
        searches = 2
        if float(r_b @ r_b) < float(r_fit @ r_fit):
            th, r_fit, won = th_b, r_b, True
    values, start = split(th)
    value = values[0]
    J = last_jac[th.tobytes()][0] if th.tobytes() in last_jac else columns(th)  # the last search's, at its solution
    cov_all, unseen, lag = covariance(J, r_fit, data.t.size)
    cov_th = cov_all[:npar, :npar]  # marginal: the start pressures integrated out
    D = np.empty((npar, npar))  # d value / d theta, numerically (no simulation)
    for k in range(npar):
        e = np.zeros(npar)
        e[k] = 1e-6
        D[:, k] = (codec.decode(th[:npar] + e)[0] - codec.decode(th[:npar] - e)[0]) / 2e-6
    cov = D @ cov_th @ D.T
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    rms_sigmas = float(np.sqrt(r_fit @ r_fit / r_fit.size))
    model_error = np.zeros(npar, bool)
    if rms_sigmas > ABOVE_NOISE and data.t.size >= 2 * BLOCKS:  # the model cannot fit: the blocks' spread too
        cov_jk = D @ block_jackknife(J, r_fit, data.t.size, BLOCKS)[:npar, :npar] @ D.T
        std_jk = np.sqrt(np.maximum(np.diag(cov_jk), 0.0))
        model_error = std_jk > std
    sandwich = std.copy()  # the correlations are the sandwich's: the blocks' spread sets the errors' size alone
    if model_error.any():
        std = np.maximum(std, std_jk)
    bound = codec.at_bound(th[:npar])
    for k, side in edge.items():
        if k < npar and not bound[k]:
            bound[k] = side
    blind = np.zeros(npar, bool)
    if unseen.size:  # a parameter in a direction the record does not see: no error bar can be given
        blind = np.abs(unseen[:, :npar]).max(axis=0) > UNSEEN
    std[blind | (bound != "")] = np.inf
    sandwich[blind | (bound != "")] = np.inf
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sandwich, sandwich)
    pairs = [[paths[i], paths[j]] for i in range(len(paths)) for j in range(i + 1, len(paths))
             if np.isfinite(corr[i, j]) and abs(corr[i, j]) > CORRELATED]
    x_fit, p_fit, f_fit, s_fit = single(th)
    return Fit(scene.name, data.axis, int(data.t.size), paths, value, std, initial,
               rms_position_m=float(np.sqrt(np.mean((x_fit[0] - data.x) ** 2))),
               rms_pressure_pa=float(np.sqrt(np.mean((p_fit[0] - data.p) ** 2))) if data.p is not None else None,
               rms_position_initial_m=float(np.sqrt(np.mean((x_ini[0] - data.x) ** 2))),
               rms_flow_lpm=float(np.sqrt(np.mean((f_fit[0] - data.flow) ** 2))) if use_f else None,
               rms_supply_pa=float(np.sqrt(np.mean((s_fit[0] - data.supply) ** 2))) if use_s else None,
               unidentifiable=pairs, correlation=corr,
               undetermined=[p for p, v, sd in zip(paths, value, std, strict=True)
                             if sd > UNDETERMINED * abs(v)], evaluations=evaluations[0],
               at_bound={p: b for p, b in zip(paths, bound, strict=True) if b},
               unseen=[p for p, b in zip(paths, blind, strict=True) if b], correlation_samples=lag,
               wall_s=time.perf_counter() - wall0, simulated_s=evaluations[1], theta=th, jacobian=J, key=key,
               searches=searches, balanced=won, rms_sigmas=rms_sigmas,
               model_error=[p for p, m, sd in zip(paths, model_error, std, strict=True) if m and np.isfinite(sd)],
               std_sandwich=sandwich,
               simulated={"t": data.t, "x_fit": x_fit[0], "x_initial": x_ini[0], "p_fit": p_fit[0],
                          "p_initial": p_ini[0], "flow_fit": f_fit[0], "flow_initial": f_ini[0],
                          "supply_fit": s_fit[0], "initial_residual": float(r_init @ r_init)})


SETTLED = 0.2
"""The search stops once near the minimum (under 1 % of the cost to gain) the Gauss-Newton step its Jacobian
predicts, or the accepted step that ended there, moves every parameter by less than this fraction of its standard
error (the standard errors of that Jacobian): what further steps could change is well inside them. The step ahead
costs no simulation; on the gantry's 20 s excitation it ends the search on the whole record one step and one
Jacobian earlier (49 to 36 whole-record simulations)."""


def _settled(J: np.ndarray, r: np.ndarray, nt: int, step: np.ndarray | None) -> bool:
    """Whether ``step`` ``(nth,)`` in theta (the accepted step that ended at ``J``, ``r``; None for none), or the
    Gauss-Newton step ``J``, ``r`` predict where it would take off under 1 % of the cost, is below :data:`SETTLED`
    of every theta's standard error there (far from the optimum the errors, scaled by the residuals, are wide)."""
    cov, unseen, _ = covariance(J, r, nt)
    if unseen.size:
        return False
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    ahead = -normal_inverse(J)[0] @ (J.T @ r)
    near = float((r + J @ ahead) @ (r + J @ ahead)) > 0.99 * float(r @ r)  # it would take off under 1 % of the cost
    return bool(near and np.all(np.abs(ahead) < SETTLED * std)
                or step is not None and np.all(np.abs(step) < SETTLED * std))


class _Settled(Exception):
    """The search has settled at ``th`` (:data:`SETTLED`)."""

    def __init__(self, th: np.ndarray):
        super().__init__()
        self.th = th


class _Rejected(Exception):
    """A trial the model cannot run: a value outside its parameter's range, or a simulation that diverged."""


def _key(data: Data, paths: list[str], overrides: dict | None, commands: str | None, use_pressures: bool) -> str:
    """What a fit's Jacobian belongs to: the record's columns, the parameters, the overrides, the commands file's
    text and whether pressures are fitted (:func:`identify`'s ``start``)."""
    h = hashlib.sha256()
    for a in (data.t, data.x, data.p, data.cmd, data.flow, data.supply):
        h.update(b"-" if a is None else np.ascontiguousarray(a, float).tobytes())
    h.update(repr((paths, sorted((overrides or {}).items(), key=str), use_pressures)).encode())
    h.update(b"-" if commands is None else Path(commands).read_bytes())
    return h.hexdigest()


HEAD_S = 2.5
"""A record longer than twice this is fitted first on its first ``HEAD_S`` seconds, then on the whole from where that
search settled: far from the optimum the head's Jacobians point the way at a fraction of the whole record's
simulations, and the search on the whole record decides the parameters and their errors. Its length: on the
gantry's 20 s excitation (benchmarks/bench_identify.py, one pulse each way at a quarter opening in its first 2.5 s)
heads of 2.5, 3.5 and 5 s cost 49, 54 and 61 whole-record simulations (the search settling on the step taken alone),
two heads (5 and 10 s) 85, against 122 without one; the values agreed within 0.04 standard errors."""


BALANCED = ("auto", "always", "off")
""":func:`identify`'s ``balanced``: when it runs a second, balanced search."""
BLOCKS = 10
"""A fit that ends above the sensors' noise (:data:`ABOVE_NOISE`) reports as each parameter's error the larger of the
sandwich's and the spread of the fits with one of this many contiguous blocks of the record left out in turn
(:func:`~pneumanip.identification.uncertainty.block_jackknife`): what the model cannot fit differs along the record.
On the gantry's excitation with its friction map along the stroke on and fitted without it
(benchmarks/honest_uncertainty.py) the truth lies at most 3.15, 2.33, 1.79, 2.05, 2.50, 2.66 and 2.30 errors away with
4, 6, 8, 10, 12, 16 and 20 blocks (4.18 with the sandwich alone); fewer blocks make a noisier spread."""
ABOVE_NOISE = 3.0
"""A search from the file's values whose weighted residual RMS ends above this many of the sensors' standard deviations
is followed by a second, balanced one (:func:`_stages`), and the fit is the one of the two with the smaller cost. At
the sensors' noise no other minimum can fit much better; above it the search may sit in a neighbouring minimum, or the
model cannot fit the record (a real cylinder's), and then the second search is paid for too. The gantry's 20 s
excitation (benchmarks/bench_identify.py) ends at 0.97 of them (5.1 um, 505 Pa) and runs one search; the 1.66 s record
of tests/controllers/test_commissioning.py at 35 in its neighbouring minimum (162 simulations, then 352 balanced);
the DSNU stand's run 1 (examples/dsnu-stand) at 268 (348 simulations, then 167 balanced, kept at 264: 1.17 mm,
3.45 l/min, 19.5 kPa against 1.18 mm, 3.40 l/min, 19.3 kPa)."""


def _stages(t: np.ndarray, balanced: bool, cold: bool) -> list[tuple[int, bool]]:
    """The searches in turn, ``(samples, balanced)``: from the file's values (``cold``) the head (:data:`HEAD_S`)
    first, or, ``balanced``, the head or the whole record with every channel weighted to the same share of the cost
    where it starts; the whole record at the sensors' weights last.

    Far from the optimum the position's residual is by far the largest at the sensors' weights (an encoder's
    micrometres against a pressure sensor's hundreds of pascals) and the least smooth: a stick-slip stop that comes a
    little earlier or later, or a creep that starts or not, moves every later sample, so a search led by it can follow
    the stops into a neighbouring minimum. The pressures change smoothly with the parameters; balanced, they lead.
    """
    n = t.size
    if not cold:
        return [(n, False)]
    head = int(np.searchsorted(t, HEAD_S)) if t[-1] > 2 * HEAD_S else n
    first = [(head, True)] if balanced else [(head, False)] if head < n else []
    return first + [(n, False)]


def _head(data: Data, k: int) -> Data:
    """``data``'s first ``k`` samples."""
    cut = {f: getattr(data, f)[:k] for f in ("t", "x", "p", "cmd", "flow", "supply") if getattr(data, f) is not None}
    return dataclasses.replace(data, **cut)


def _start_pressures(data: Data) -> np.ndarray:
    """``(2,)`` the pressures at the first sample: the intercept of a line through the first 0.1 s of
    samples (the noise averaged, a leak's drift kept)."""
    k = max(2, int(np.searchsorted(data.t, data.t[0] + 0.1)))
    t = data.t[:k] - data.t[0]
    return np.array([np.polyfit(t, data.p[:k, c], 1)[1] if k > 2 else data.p[0, c] for c in range(2)])


class _Pressures:
    """A recorder that starts each simulation from its own chamber pressures (``start``, ``(nsim, 2)``
    absolute, or None for the tree's) and keeps one drive's pressures at every control instant,
    ``p`` ``(nt, nsim, 2)``, the mass that has entered A, ``m_a`` ``(nt, nsim)``, and the reservoir's pressure,
    ``supply`` ``(nt, nsim)`` (all three at :meth:`state_times`: the layer's state is a step behind ``t``),
    from C where the run's periods are compiled (``native_log``). The layer sets the chambers' air from the
    pressures at the first step."""

    def __init__(self, drive: str, start):
        self.drive, self.start_p = drive, start

    def start(self, *, sim, **_):
        if self.start_p is not None:
            sim.layer.set_state("p_a_pa", self.start_p[:, 0], self.drive)
            sim.layer.set_state("p_b_pa", self.start_p[:, 1], self.drive)
        d = sim.layer.drives[sim.layer.index(self.drive)]
        self.cells = CELLS if d.reservoir.enabled else CELLS[:3]  # without one the supply is the drive's own
        self.supply_pa, self.dt = d.supply_pa, sim.dt
        self.rows, self.logged, self.n = [self._row(sim)], None, 0

    def _row(self, sim) -> np.ndarray:
        return np.stack([sim.layer.state(name, self.drive) for name in self.cells], axis=-1)  # (nsim, ncell)

    def log(self, *, sim, **_):
        self.n += 1
        if self.logged is None:
            self.rows.append(self._row(sim))
        else:
            self.logged[self.n] = self._row(sim)

    def native_log(self, sim, rows: int):
        """``(extra, xlog)`` for :class:`~pneumanip.sim.periods.Periods`: the cells into ``logged``."""
        self.logged = np.zeros((sim.nsim, rows, len(self.cells))).transpose(1, 0, 2)  # a simulation's rows together
        self.logged[: len(self.rows)] = self.rows
        cells = [sim.layer.state(name, self.drive) for name in self.cells]
        return [(c.ctypes.data, c.strides[0]) for c in cells], self.logged

    def close(self):
        if self.logged is None:
            self.logged = np.array(self.rows)
        self.p, self.m_a = self.logged[..., :2], self.logged[..., 2]
        self.supply = self.logged[..., 3] if len(self.cells) > 3 else np.full(self.logged.shape[:2], self.supply_pa)

    def state_times(self, t: np.ndarray) -> np.ndarray:
        """The times of ``m_a`` and ``supply`` at the control instants ``t``: after a step the layer's state is
        at the step's start."""
        return np.concatenate([t[:1], t[1:] - self.dt])

    def flows(self, sensor, tau: np.ndarray, t: np.ndarray) -> np.ndarray:
        """``(nt, nsim, 2)`` what ``sensor`` reads into and out of A at the control instants ``t``: the mean flow
        over the period up to each, through its lag ``tau`` (``(nsim,)`` s), as the trace writes it."""
        m_a = self.m_a[: t.size]
        q = np.zeros(m_a.shape)
        dt = np.diff(self.state_times(t))[:, None]
        q[1:] = sensor.lpm(np.diff(m_a, axis=0) / np.where(dt > 0, dt, np.inf))
        y = np.zeros_like(q)
        gain = np.where(tau > 0, -np.expm1(-dt / np.where(tau > 0, tau, 1.0)), 1.0) if len(dt) else 1.0
        for k in range(1, len(q)):
            y[k] = y[k - 1] + gain[k - 1] * (q[k] - y[k - 1])
        return np.stack([np.maximum(y, 0.0), np.maximum(-y, 0.0)], axis=-1)


CELLS = ("p_a_pa", "p_b_pa", "inflow_a_kg", "reservoir_pa")
"""The layer's state :class:`_Pressures` keeps of its drive (the reservoir's where the drive has one)."""


__all__ = ["FIT_DEFAULTS", "Fit", "default_fit", "identify"]
