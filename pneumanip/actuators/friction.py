"""Seal and guide friction of a pneumatic drive.

The friction force opposes motion with the Stribeck envelope::

    F_f(v, x) = s_run m(x) [F_c + (F_s - F_c) exp(-(v/v_s)^2)] sign(v) + B v

``F_s`` breakaway (static), ``F_c`` Coulomb, ``v_s`` Stribeck velocity, ``B``
viscous coefficient; ``s_run`` a per-run random scale and ``m(x)`` a smooth
random map along the stroke (both seeded), the seed's "friction has a
stochastic character".

How it reaches MuJoCo: the dry part is written every step into the joint's
(or tendon's) ``frictionloss``, a constraint that MuJoCo solves implicitly,
so a carriage at rest truly sticks until the net force exceeds ``F_s`` and
slides at exactly the envelope's value otherwise. A force law ``-F sign(v)``
would need a regularisation (``tanh(v/eps)``) that makes the carriage creep at
rest and is stiff at a 1 ms step. The viscous part ``B v`` is a plain force
added to the drive's. The envelope is written before MuJoCo builds the step's
constraints (see :mod:`pneumanip.sim.simulation`), from the velocity at the step's start
(extrapolated from MuJoCo's ``qvel``, which is the velocity of the step just
taken, half a step earlier). The constraint opposes the velocity at the step's
end over all of the step; when the velocity is about to cross zero inside the
step (a reversal), the layer corrects that impulse in the drive's force to
the crossing (:mod:`pneumanip.actuators.layer`).

``model="lugre"`` replaces the frictionloss constraint by the LuGre force law
(Canudas de Wit et al. 1995) on the same envelope ``g(v)``, with bristle
deflection ``z``::

    dz/dt = v - sigma0 |v| z / g(v)        F = sigma0 z + sigma1 dz/dt + B v

integrated exactly over each step at the step's velocity. It models
pre-sliding displacement and frictional lag, works with any transmission,
and is explicit: it needs ``sqrt(sigma0 / M) dt`` well below 1 for the moved
mass ``M``.
"""

import dataclasses

import numpy as np

from pneumanip.params import checks as v

NMAP = 16
"""Knots of the friction map along the stroke."""
_MODES = np.arange(1, 4)
"""The map's modes along the stroke: 1, 2 and 3 half waves."""
_MODE_ARGS = np.pi * _MODES[:, None] * np.linspace(0.0, 1.0, NMAP)[None, :]
"""Each mode's phase along the map's points, before its random phase."""


def coulomb_above_breakaway(static_n, coulomb_n) -> np.ndarray:
    """Indices where a pair of dry-friction values breaks the pair's rule ``0 <= F_c <= F_s`` at its top: the
    sliding force above the breakaway. Arrays (a sweep's runs, an excitation's cases) or numbers; a
    :class:`Friction` checks its own pair the same way."""
    static, coulomb = np.broadcast_arrays(np.asarray(static_n, float), np.asarray(coulomb_n, float))
    return np.flatnonzero(coulomb > static)


def coulomb_within_breakaway(static_n, coulomb_n) -> np.ndarray:
    """``coulomb_n`` held to the pair's rule: at most the breakaway ``static_n`` (each pair)."""
    return np.minimum(np.asarray(coulomb_n, float), np.asarray(static_n, float))


@dataclasses.dataclass(frozen=True)
class Friction:
    """Stribeck friction with seeded variation.

    Attributes:
      static_n: breakaway force F_s, N.
      coulomb_n: sliding force F_c <= F_s, N.
      stribeck_velocity_m_s: v_s, m/s; assumed 0.01 by default, the order measured on
        pneumatic lip seals (millimetres to centimetres per second).
      viscous_n_s_m: B, N s/m.
      run_scale_sigma: standard deviation of the per-run scale's log; 0 for none.
      map_amplitude: relative amplitude of the map along the stroke; 0 for none.
      scale: multiplier on the dry friction (breakaway and Coulomb) of every run, on top of the
        per-run draw; 1 for the values above (a scene's ``friction_scale`` sets it).
      solref_time_s: time constant of MuJoCo's friction constraint on the drive's joint or tendon
        (its ``solreffriction``, damping ratio 1), s; 0 (the default) for two timesteps, the
        smallest MuJoCo's solver accepts. The constraint acts like a velocity servo with this
        time constant: MuJoCo's default 0.02 s lets it push along the motion for about 10 ms
        before each reversal (measured: benchmarks/friction_reversal.py); at two steps it stops
        the carriage within the step and never does positive work (tests/actuators/test_friction.py).
      stiction_impedance: MuJoCo's impedance d of that constraint (``solimpfriction`` d0 = d_width
        = d); 0.9999, MuJoCo's largest. The soft constraint lets a carriage held by a net force F
        creep at ``v = (F/M) (1 - d)/d tau/2`` (tau the time constant): at 0.9999 and 2 ms a 46 kg
        carriage held at 95 % of breakaway creeps 0.07 um/s, at MuJoCo's 0.9 and 20 ms 77 um/s.
      model: "stribeck" (MuJoCo's implicit frictionloss) or "lugre" (force law).
      lugre_stiffness_n_m: sigma0; assumed 1e5 N/m, the order identified on
        pneumatic cylinder seals (pre-sliding of a few tenths of a mm at breakaway).
      lugre_damping_n_s_m: sigma1; assumed 2 sqrt(sigma0 x 1 kg), small damping of the bristles.
    """

    static_n: float = 0.0
    coulomb_n: float = 0.0
    stribeck_velocity_m_s: float = 0.01
    viscous_n_s_m: float = 0.0
    run_scale_sigma: float = 0.0
    map_amplitude: float = 0.0
    scale: float = 1.0
    solref_time_s: float = 0.0
    stiction_impedance: float = 0.9999
    model: str = "stribeck"
    lugre_stiffness_n_m: float = 1e5
    lugre_damping_n_s_m: float = 630.0

    def __post_init__(self):
        name = type(self).__name__
        v.one_of(name, "model", self.model, ("stribeck", "lugre"))
        v.positive(name, "lugre_stiffness_n_m", self.lugre_stiffness_n_m)
        v.nonnegative(name, "lugre_damping_n_s_m", self.lugre_damping_n_s_m)
        v.nonnegative(name, "static_n", self.static_n)
        v.in_range(name, "coulomb_n", self.coulomb_n, 0.0, self.static_n)
        v.positive(name, "stribeck_velocity_m_s", self.stribeck_velocity_m_s)
        v.nonnegative(name, "viscous_n_s_m", self.viscous_n_s_m)
        v.in_range(name, "run_scale_sigma", self.run_scale_sigma, 0.0, 1.0)
        v.in_range(name, "map_amplitude", self.map_amplitude, 0.0, 0.9)
        v.nonnegative(name, "scale", self.scale)
        v.in_range(name, "solref_time_s", self.solref_time_s, 0.0, 1.0)
        v.in_range(name, "stiction_impedance", self.stiction_impedance, 0.9, 0.9999)

    def envelope(self, velocity):
        """Dry friction magnitude ``F_c + (F_s - F_c) exp(-(v/v_s)^2)`` (N), no variation."""
        u = np.asarray(velocity, dtype=float) / self.stribeck_velocity_m_s
        return self.coulomb_n + (self.static_n - self.coulomb_n) * np.exp(-u * u)

    def sample(self, rng: np.random.Generator) -> tuple[float, np.ndarray]:
        """Draw a run's scale and its map along the stroke, ``(s_run, m[NMAP])``."""
        scale, modes = self.draw(rng)
        return scale, stroke_maps(np.array([self.map_amplitude]), modes[None])[0]

    def draw(self, rng: np.random.Generator) -> tuple[float, np.ndarray]:
        """A run's random numbers, in the order :meth:`sample` takes them: its scale, and its map's modes
        ``(2, 3)`` (each mode's normal amplitude draw and its phase; zeros without a map), for
        :func:`stroke_maps`."""
        sigma, modes = self.run_scale_sigma, np.zeros((2, _MODES.size))
        if self.map_amplitude == 0.0:
            return (float(np.exp(rng.normal(0.0, sigma))) if sigma else 1.0), modes
        # the scale's normal and the modes' in one draw: rng.normal(0, s) is 0 + s z of the same z, in order
        z = rng.standard_normal(_MODES.size + (1 if sigma else 0))
        scale = float(np.exp(0.0 + sigma * z[0])) if sigma else 1.0
        modes[0] = z[-_MODES.size:]
        modes[1] = rng.uniform(0.0, 2 * np.pi, _MODES.size)
        return scale, modes


RUN_KEY = 0x5EED
"""What follows a simulation's seed in the entropy of its friction draws' generator, ``default_rng([seed,
RUN_KEY])``."""

# numpy's SeedSequence (Melissa O'Neill's seed_seq_fe, a pool of four 32-bit words) and PCG64's seeding, for
# run_generators below
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R, _MASK32 = 0xCA01F9DD, 0x4973F715, 0xFFFFFFFF
_PCG_MULT, _MASK128 = 0x2360ED051FC65DA44385DF649FCCF645, (1 << 128) - 1


def _pools(entropy: np.ndarray) -> list[np.ndarray]:
    """SeedSequence's pool of each row of ``entropy`` (``(n, k)`` uint32 words, ``k <= 4``): four ``(n,)`` uint32."""
    h = _INIT_A

    def hashmix(value):
        nonlocal h
        value = value ^ np.uint32(h)
        h = (h * _MULT_A) & _MASK32
        value = value * np.uint32(h)
        return value ^ (value >> np.uint32(16))

    def mix(x, y):
        r = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
        return r ^ (r >> np.uint32(16))

    zero = np.zeros(entropy.shape[0], np.uint32)
    pool = [hashmix(entropy[:, i] if i < entropy.shape[1] else zero) for i in range(4)]
    for src in range(4):
        for dst in range(4):
            if src != dst:
                pool[dst] = mix(pool[dst], hashmix(pool[src]))
    return pool


def _pcg64_states(seeds: np.ndarray) -> list[dict]:
    """``np.random.default_rng([seed, RUN_KEY]).bit_generator.state`` of each of ``seeds`` (``(n,)`` int64 >= 0),
    worked out for all at once: SeedSequence's entropy words (a seed's 32-bit words, low first, then
    :data:`RUN_KEY`'s), its pool, the four 64-bit words it generates, and PCG64's seeding from them."""
    states: list[dict | None] = [None] * seeds.size
    wide = seeds >= 1 << 32
    for rows in (np.flatnonzero(~wide), np.flatnonzero(wide)):
        if not rows.size:
            continue
        s = seeds[rows].astype(np.uint64)
        words = [s & np.uint64(_MASK32), s >> np.uint64(32)] if wide[rows[0]] else [s]
        entropy = np.stack([*(w.astype(np.uint32) for w in words), np.full(rows.size, RUN_KEY, np.uint32)], axis=1)
        pool, h, out = _pools(entropy), _INIT_B, []
        for k in range(8):  # generate_state(4, uint64): eight 32-bit words, paired low first
            value = pool[k % 4] ^ np.uint32(h)
            h = (h * _MULT_B) & _MASK32
            value = value * np.uint32(h)
            out.append((value ^ (value >> np.uint32(16))).astype(np.uint64))
        w64 = [(out[2 * k] | (out[2 * k + 1] << np.uint64(32))).tolist() for k in range(4)]
        for n, row in enumerate(rows.tolist()):
            seed, inc = (w64[0][n] << 64) | w64[1][n], (((w64[2][n] << 64) | w64[3][n]) << 1 | 1) & _MASK128
            state = ((inc + seed) * _PCG_MULT + inc) & _MASK128  # PCG's srandom: a step from 0, the seed added, a step
            states[row] = {"bit_generator": "PCG64", "state": {"state": state, "inc": inc}, "has_uint32": 0,
                           "uinteger": 0}
    return states


def run_generators(seeds):
    """Each simulation's generator of its friction draws, in turn: ``np.random.default_rng([seed, RUN_KEY])`` of
    each of ``seeds``, as one generator whose state is set for each seed before it is yielded (draw from it before
    taking the next). The states are worked out for all seeds at once (numpy makes one generator in about 25 us);
    where the first differs from numpy's own (a numpy whose seeding differs), every generator is numpy's."""
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
    if not seeds.size:
        return
    states = _pcg64_states(seeds)
    rng = np.random.default_rng([int(seeds[0]), RUN_KEY])
    if rng.bit_generator.state != states[0]:
        for seed in seeds.tolist():
            yield np.random.default_rng([seed, RUN_KEY])
        return
    for state in states:
        rng.bit_generator.state = state
        yield rng


def stroke_maps(amplitude: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """The friction maps along the stroke ``(n, NMAP)`` of ``n`` runs: a few smooth modes, random phases (seals and
    tube wear), scaled to the map amplitudes ``(n,)``; ``modes`` ``(n, 2, 3)`` as :meth:`Friction.draw` gives them.
    A run of amplitude 0 has ones."""
    amp = modes[:, 0] / _MODES
    shape = (amp[:, :, None] * np.sin(_MODE_ARGS + modes[:, 1, :, None])).sum(1)
    shape /= np.maximum(np.abs(shape).max(1), 1e-12)[:, None]
    return 1.0 + amplitude[:, None] * shape


def origa_p210_friction(**overrides) -> Friction:
    """Friction of the seed's X axis.

    static_n: 3.5 kgf = 34.3 N, the seed's medium static friction.
    coulomb_n: assumed 0.7 F_s = 24 N, the usual sliding-to-breakaway ratio
      of lip seals (Stribeck curves measured on pneumatic cylinders).
    stribeck_velocity_m_s: assumed 0.01 m/s, same sources' order.
    viscous_n_s_m: assumed 60 N s/m, which with F_c gives about 40 N at 0.3 m/s.
    run_scale_sigma: assumed 0.1, and map_amplitude 0.15: spread between runs
      and along the stroke of the order measured on rodless cylinders.
    """
    base = dict(
        static_n=3.5 * 9.80665,
        coulomb_n=0.7 * 3.5 * 9.80665,
        stribeck_velocity_m_s=0.01,
        viscous_n_s_m=60.0,
        run_scale_sigma=0.1,
        map_amplitude=0.15,
    )
    base.update(overrides)
    return Friction(**base)
