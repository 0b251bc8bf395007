"""An identification run's excitation: valve commands that show the drive's parameters, safely.

Like the identification run of an industrial servo-pneumatic controller (Festo's CMAX, say),
the axis is moved through a short open-loop sequence before anything is positioned. From the
middle of the stroke, valve closed between segments:

1. pulses of four openings (25, 50, 100 % and a short full one), each followed by its
   mirror image and then the other way round (+ - - +), so the carriage returns near where it
   started; a 0.7 s hold after each, valve closed: the acceleration shows the valve's
   capacity against the moved mass, the stops and the trapped air's spring show friction;
2. two slow creeping segments just past the dead band, one each way: the carriage sticks and
   slips, breakaway against Coulomb friction;
3. a 2 s hold with the valve closed: leakage and heat exchange move the trapped pressures.

On an axis whose load the closed centre does not balance (a rod cylinder's unequal areas, a
load held against gravity) the segments that are not pulses hold the valve at its balancing
command instead (:func:`balance`): the command whose steady chamber pressures, set by the
valve's flow law alone (the piston at rest), balance the load. And on an axis where a pulse of
the gantry's length would carry the carriage farther than :data:`REACH` of the stroke (a short
stroke, a light carriage), or where the two directions move it unequally, each pulse's and
each creep's length is chosen per direction on the nominal plant (one batch of candidates,
:func:`_design`) so both directions move it the same, at most :data:`REACH`. The gantry's X axis
(rodless, horizontal, 1.2 m) keeps the design unchanged.

The excitation is checked before it is written: replayed on the nominal plant and on every
default fit parameter at x0.5 and x1.5 (one at a time, all in one batch), the carriage must
stay inside the stroke with a margin (:func:`check`). Its length, about 15 s, is what the
fit test needs to recover every default parameter within 5 % (tests/identification/test_identification.py).
"""

import dataclasses

import mujoco
import numpy as np

from pneumanip._roots import brentq
from pneumanip.actuators.air import P_ATM
from pneumanip.actuators.friction import coulomb_within_breakaway
from pneumanip.actuators.orifice import iso_psi
from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.episode.loop import run
from pneumanip.errors import ConfigError
from pneumanip.scenes.base import Scene

PULSES = ((0.25, 0.20), (0.5, 0.10), (1.0, 0.06))
"""(opening, seconds) of the pulse segments."""
CREEP = (0.06, 1.2)
"""Opening just past the dead band and how long, each way."""
HOLD_S, START_HOLD_S, FINAL_HOLD_S = 0.7, 0.3, 2.0
MARGIN = 0.05
"""Fraction of the stroke the carriage must stay away from either end."""
REACH, CREEP_REACH = 0.16, 0.2
"""Fractions of the axis' range one pulse, one creep of the reference may carry the nominal carriage (its
peak excursion from the start, the hold after it included) for its length to be kept: on the gantry,
whose x0.5/x1.5 plants stay inside the margins, its largest pulse carries it 0.148 of its 1.2 m and its
creep 0.19. A segment made shorter is sized to carry it at most ``REACH`` (a creep too: the lift's x1.5
valve capacity leaves the margin after creeps of 0.2)."""
SHORTEST = 1.0 / 16
"""A segment is shortened at most to this fraction of its length (a full-opening pulse: 3.75 ms, two
of the spool's time constants): an axis that needs shorter pulses is refused."""
NCANDIDATE = 9
"""Candidate lengths per segment and direction, from the full length down to :data:`SHORTEST` (a factor
sqrt(2) apart), simulated together on the nominal plant."""


@dataclasses.dataclass(frozen=True)
class Excitation:
    """Commands of one axis: ``t`` ``(nrow,)`` s and ``commands`` ``(nrow,)`` (DAC codes or -1/0/1), from ``start``.

    ``initial_gauge_pa``: the chamber gauge pressures (A, B) the rest command holds the load with
    (:func:`balance`), the state the axis starts from; None where the closed centre balances it.
    """

    axis: str
    start: float
    t: np.ndarray
    commands: np.ndarray
    initial_gauge_pa: tuple[float, float] | None = None
    rest: float = 0.0

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] + FINAL_HOLD_S)

    def write(self, path: str, provenance: list[str] = ()) -> None:
        """The replay file (``t_s,<axis>``), with ``#`` lines saying how it was made."""
        with open(path, "w") as f:
            for line in provenance:
                f.write(f"# {line}\n")
            f.write(f"# start {self.axis}={self.start!r}, duration {self.duration_s:g} s\n")
            if self.initial_gauge_pa is not None:
                f.write(f"# rest command {int(self.rest)} (the valve's balancing command): start from rest there, "
                        f"chamber gauge pressures {self.initial_gauge_pa[0]:.0f}, {self.initial_gauge_pa[1]:.0f} Pa\n")
            f.write(f"t_s,{self.axis}\n")
            for t, c in zip(self.t, self.commands, strict=True):
                f.write(f"{t:.3f},{int(c)}\n")


def load_force(scene: Scene, axis: str, start: float, config: dict) -> float:
    """The external force on the piston at rest at ``start``, N: ``-qfrc_bias`` (gravity) at the axis' joint
    from MuJoCo's model, through the actuator's gear."""
    a = scene.axis(axis)
    drive = config["drives"][a.drive]
    m = scene.model(config)
    d = mujoco.MjData(m)
    j = m.joint(a.joint)
    d.qpos[j.qposadr[0]] = start
    mujoco.mj_forward(m, d)
    gear = float(m.actuator(drive.actuator).gear[0])
    return -float(d.qfrc_bias[j.dofadr[0]]) / gear


def _dither_mean(valve, current_ma: float) -> tuple[float, float]:
    """Mean openings (towards A, towards B) over a dither period at the steady ``current_ma``: the
    dithered current through the hysteresis play, then the zones (the layer's valve, section 3.)."""
    n = 400
    t = np.arange(3 * n) / n
    cur = current_ma + valve.dither_amplitude_ma * np.sin(2 * np.pi * t)
    half, play = 0.5 * valve.hysteresis_ma, current_ma
    out = np.empty_like(cur)
    for k, c in enumerate(cur):
        play = c - half if c > play + half else (c + half if c < play - half else play)
        out[k] = play
    s = valve.opening(out[-n:])
    return float(np.maximum(s, 0.0).mean()), float(np.maximum(-s, 0.0).mean())


def balance(drive, load_n: float) -> tuple[float, tuple[float, float]]:
    """The balancing command: the current (mA) whose steady chamber pressures hold ``load_n``, and those
    pressures (gauge, Pa).

    With the piston at rest each chamber settles where the supply's flow in equals the flow out to
    the exhaust, through the valve's edges (ISO 6358, the dither's mean opening, the null leakage)::

        C_PA(i) q(p_s, p_A) = C_AE(i) q(p_A, p_e)      (and so for B)
        F(i) = A_A (p_A - p_atm) - A_B (p_B - p_atm) + load_n = 0

    Raises:
      ConfigError: no current in the valve's linear zones balances the load.
    """
    v, c = drive.valve, drive.cylinder
    ps, pe, b, m, rl = drive.supply_pa, drive.exhaust_pa, v.critical_ratio, v.subsonic_index, v.laminar_ratio

    def unit(pu, pd):
        return pu * iso_psi.py_func(pd / pu, b, m, rl)[0]

    def steady(cin, cout):
        return brentq(lambda p: cin * unit(ps, p) - cout * unit(p, pe), pe * (1 + 1e-12), ps * (1 - 1e-12),
                      xtol=1e-3)

    def pressures(i):
        sa, sb = _dither_mean(v, i)
        C, L = v.conductance, v.leak_conductance
        return steady(C * sa + L, C * sb + L), steady(C * sb + L, C * sa + L)

    def force(i):
        pa, pb = pressures(i)
        return c.count * (c.area_a * (pa - P_ATM) - c.area_b * (pb - P_ATM)) + load_n

    z1, z2, z3, z4 = v.zones_ma
    lo, hi = (z1, v.null_ma) if force(v.null_ma) < 0 else (v.null_ma, z4)  # below null: towards A (+)
    if force(lo) * force(hi) > 0:
        raise ConfigError(f"drive {drive.name!r}: no valve command holds the load of {load_n:.4g} N at rest "
                          f"(the full supply gives {force(z1) - load_n:.4g} .. {force(z4) - load_n:.4g} N); "
                          "a larger bore or a higher supply pressure (supply_gauge_pa) is needed")
    i = brentq(force, lo, hi, xtol=1e-4)
    pa, pb = pressures(i)
    return i, (pa - P_ATM, pb - P_ATM)


def _segments(valve, rest, lengths, scale_s):
    """The rows ``(t, command)`` of the excitation with per-segment ``lengths[(name, sign)]`` (s)."""
    def code(s):
        return float(valve.code(valve.current_for_opening(s)))

    rows, t = [], 0.0

    def seg(c, d):
        nonlocal t
        rows.append((round(t, 3), c))
        t += d * scale_s

    seg(rest, START_HOLD_S)
    for k, (s, _) in enumerate(PULSES):
        for sign in (1, -1, -1, 1):
            seg(code(sign * s), lengths[(k, sign)])
            seg(rest, HOLD_S)
    for sign in (1, -1):
        seg(code(sign * CREEP[0]), lengths[("creep", sign)])
        seg(rest, 0.5)
    return rows


def _design(scene, axis, start, cfg, rest, p0, scale_s):
    """Each segment's length per direction (module docstring), and whether they are the reference's.

    Every (segment, direction, candidate length) is one simulation of one batch on the nominal plant:
    from rest at ``start`` (chamber gauge pressures ``p0``), the segment, then a hold at ``rest``. Its
    reach is the peak excursion from ``start``."""
    from pneumanip.params.config import set_paths

    a = scene.axis(axis)
    valve = cfg["drives"][a.drive].valve
    ref = {**{(k, sg): d for k, (_, d) in enumerate(PULSES) for sg in (1, -1)},
           **{("creep", sg): CREEP[1] for sg in (1, -1)}}
    opening = {**{(k, sg): sg * s for k, (s, _) in enumerate(PULSES) for sg in (1, -1)},
               **{("creep", sg): sg * CREEP[0] for sg in (1, -1)}}
    factors = np.sqrt(2.0) ** -np.arange(NCANDIDATE)
    cases = [(key, f) for key in ref for f in factors]
    if p0 is not None:
        cfg = set_paths(cfg, {f"drives.{a.drive}.initial_gauge_pa": p0})
    nsim = len(cases)
    sim = scene.build([cfg] * nsim, seeds=np.zeros(nsim, np.int64))
    qi, j = sim.qpos_index(a.joint), sim.layer.index(a.drive)
    qpos = np.array(sim.qpos)
    qpos[:, qi] = start
    sim.reset(qpos)
    seg = np.array([valve.code(valve.current_for_opening(opening[k])) for k, _ in cases], float)
    dur = np.array([ref[k] * f * scale_s for k, f in cases])
    hold = HOLD_S * scale_s
    every = max(1, int(round(scene.control_period_s / sim.dt)))
    period = sim.dt * every
    t_end = START_HOLD_S * scale_s + dur.max() + hold
    peak = np.zeros(nsim)
    for n in range(int(np.ceil(t_end / period))):
        t = n * period - START_HOLD_S * scale_s
        sim.layer.cmd[:, j] = np.where((t >= 0) & (t < dur - 1e-9), seg, rest)
        sim.step(every)
        peak = np.maximum(peak, np.abs(sim.qpos[:, qi] - start) * ((t >= 0) & (t < dur + hold)))
    lengths, reference = {}, rest == float(valve.code(valve.null_ma))
    for k in ref:
        lengths[k] = ref[k]
    for key in list(dict.fromkeys(k[0] for k in ref)):
        pk = {sg: peak[[i for i, (k, _) in enumerate(cases) if k == (key, sg)]] for sg in (1, -1)}
        reach = (CREEP_REACH if key == "creep" else REACH) * (a.hi - a.lo)
        if reference and max(pk[1][0], pk[-1][0]) <= reach:
            continue  # the reference length fits both ways, and the load is balanced at the closed centre
        reference = False
        reach = REACH * (a.hi - a.lo)
        want = min(reach, pk[1][0], pk[-1][0])
        for sg in (1, -1):
            p = np.maximum.accumulate(pk[sg][::-1])  # reach against length, increasing
            if p[0] > want:
                raise ConfigError(
                    f"the excitation cannot stay inside {a.lo:g} .. {a.hi:g} {a.unit}: even "
                    f"{SHORTEST:g} of the {'creep' if key == 'creep' else f'{PULSES[key][0]:g} opening pulse'} "
                    f"({ref[(key, sg)] * SHORTEST * scale_s * 1e3:.3g} ms) carries the carriage "
                    f"{p[0]:.3g} {a.unit} {'forwards' if sg > 0 else 'backwards'} (at most {reach:.3g}): "
                    "a longer stroke, more moved mass or a smaller valve (drives.*.valve.nominal_flow_lpm) is needed")
            lengths[(key, sg)] = ref[(key, sg)] * float(np.exp(np.interp(np.log(want), np.log(np.maximum(p, 1e-12)),
                                                                        np.log(factors[::-1]))))
    # the reference keeps its lengths unchanged (its pulses do not leave REACH and its load is balanced at null)
    return lengths, reference


def excitation(scene: Scene, axis: str, *, scale_s: float = 1.0, overrides: dict | None = None) -> Excitation:
    """The excitation of ``axis`` (module docstring); ``scale_s`` stretches every segment in time."""
    a = scene.axis(axis)
    cfg = scene.configure(overrides)
    drive = cfg["drives"][a.drive]
    valve = drive.valve
    start = 0.5 * (a.lo + a.hi)
    if valve.kind != PROPORTIONAL:
        rest = 0.0 if valve.positions == 3 else -1.0
        rows, t = [(0.0, rest)], START_HOLD_S * scale_s
        for sign in (1, -1, -1, 1):
            rows += [(round(t, 3), float(sign)), (round(t + 0.06 * scale_s, 3), rest)]
            t += (0.06 + HOLD_S) * scale_s
        return Excitation(axis, start, np.array([r[0] for r in rows]), np.array([r[1] for r in rows]), rest=rest)
    load = load_force(scene, axis, start, cfg)
    null = float(valve.code(valve.null_ma))
    if abs(load) < 1e-6 and drive.cylinder.area_a == drive.cylinder.area_b:  # balanced at the closed centre
        rest, p0 = null, None
    else:
        i, p0 = balance(drive, load)
        rest = float(valve.code(i))
    lengths, _ = _design(scene, axis, start, cfg, rest, p0, scale_s)
    rows = _segments(valve, rest, lengths, scale_s)
    return Excitation(axis, start, np.array([r[0] for r in rows]), np.array([r[1] for r in rows]), p0, rest)


def check(scene: Scene, exc: Excitation, path: str, fit_paths: list[str], *, overrides: dict | None = None) -> dict:
    """Replay ``path`` (the written excitation) on the nominal plant and every fit parameter at x0.5 and x1.5.

    Every run starts from rest at ``exc.start`` with ``exc.initial_gauge_pa`` in the chambers.
    Returns ``{"runs", "min", "max", "lo", "hi"}``: the axis' extremes over all of them and the
    allowed range (the stroke less :data:`MARGIN` at each end).

    Raises:
      ConfigError: the carriage would leave that range in one of them (naming which).
    """
    a = scene.axis(exc.axis)
    if exc.initial_gauge_pa is not None:
        overrides = {**(overrides or {}), f"drives.{a.drive}.initial_gauge_pa": tuple(exc.initial_gauge_pa)}
    cfg = scene.configure(overrides)
    from pneumanip.params.config import get_path

    cases = [("nominal", {})]
    for p in fit_paths:
        v0 = float(get_path(cfg, p))
        for f in (0.5, 1.5):
            cases.append((f"{p} x{f:g}", {p: v0 * f}))
    paths = sorted({p for _, c in cases for p in c})
    vary = {p: np.array([c.get(p, float(get_path(cfg, p))) for _, c in cases]) for p in paths}
    if "drives." + a.drive + ".friction.coulomb_n" in vary and "drives." + a.drive + ".friction.static_n" in vary:
        s, c = vary["drives." + a.drive + ".friction.static_n"], vary["drives." + a.drive + ".friction.coulomb_n"]
        vary["drives." + a.drive + ".friction.coulomb_n"] = coulomb_within_breakaway(s, c)
    r = run(scene, controller="replay", starts={exc.axis: exc.start}, duration_s=exc.duration_s, nsim=len(cases),
            seeds=np.zeros(len(cases), np.int64), vary=vary,
            overrides={**(overrides or {}), "replay.commands": path})
    k = [x.name for x in r.axes].index(exc.axis)
    x = r.position[:, :, k]
    span = a.hi - a.lo
    lo, hi = a.lo + MARGIN * span, a.hi - MARGIN * span
    if r.error:
        raise ConfigError(f"the excitation fails on {cases[r.failed_sim][0]}: {r.error}")
    bad = [(cases[i][0], float(x[:, i].min()), float(x[:, i].max())) for i in range(len(cases))
           if x[:, i].min() < lo or x[:, i].max() > hi]
    if bad:
        name, mn, mx = bad[0]
        raise ConfigError(f"the excitation would leave [{lo:g}, {hi:g}] {a.unit} on {name} ({mn:g} .. {mx:g}); "
                          + ("shorten it (--scale)" if exc.initial_gauge_pa is None else
                             "its plants differ too much for one open-loop sequence: fit fewer parameters "
                             "(--fit) or set the ones known better (--set) closer to the rig's"))
    return {"runs": len(cases), "min": float(x.min()), "max": float(x.max()), "lo": lo, "hi": hi}


__all__ = ["Excitation", "balance", "check", "excitation", "load_force"]
