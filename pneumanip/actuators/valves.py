"""Directional control valves: the seed's proportional 5/3 and on/off valves.

Every valve is a spool with opening ``s`` in ``[-1, 1]``: ``s > 0`` connects
supply to port A and port B to exhaust, ``s < 0`` the reverse. Each metering
edge is an ISO 6358 restriction whose conductance is linear in the opening,
the seed's eq. (21) ``S = k_v u``, plus a leakage at null::

    C_PA = C_max max(s, 0) + C_leak      C_AE = C_max max(-s, 0) + C_leak
    C_PB = C_max max(-s, 0) + C_leak     C_BE = C_max max(s, 0) + C_leak

**Proportional valve** (Martonair SQPB1898 of the seed, section 3.1). The
command is a 12-bit DAC code; the driver turns it into a current and sums a
50 Hz dither; the solenoid's hysteresis is a play of width ``h``; the spool
follows the current's zone value with a first-order lag ``tau``::

    i      = code i_fs / (2^bits - 1) + a_d sin(2 pi f_d t)
    i_eff  = play_h(i)                      (backlash of width h, mA)
    s_ref  = zone(i_eff)                    (the seed's five zones)
    tau ds/dt = s_ref - s

zone: 0-300 mA fully open A (s = 1), 300-500 mA linear in A, 500-600 mA
closed, 600-800 mA linear in B, above 800 mA fully open B (s = -1).

In the layer the command (and so the code) holds over a MuJoCo step; the play
sees the dithered current at the step's start and middle, and the zone value
of the latter is the spool's goal over the step, under which the lag is
integrated exactly: the ports see the lag's exact mean over each chamber
substep (:mod:`pneumanip.actuators.layer`).

**On/off valve** (5/2 or 5/3 solenoid valve): the command is -1, 0 or 1 (a
5/2 valve has no 0); the spool target changes a switching delay after the
command and the spool then follows with a short lag.
"""

import dataclasses
import math

import numpy as np

from pneumanip.actuators.air import P_ATM
from pneumanip.actuators.orifice import (
    R_LAMINAR,
    REFERENCE_DENSITY,
    leak_conductance,
    sonic_conductance_from_nominal_flow,
)
from pneumanip.params import checks as v

PROPORTIONAL = 0
ON_OFF = 1


@dataclasses.dataclass(frozen=True)
class ProportionalValve:
    """A current-driven proportional 5/3 closed-centre valve with the seed's zones.

    Attributes:
      nominal_flow_lpm: standard nominal flow qnN per path, l/min, in the ``rating_reference``
        state; 350 (+-10 %) from the Festo MPYE-5-1/8-LF catalogue (2025/03), the 1/8
        proportional valve Festo's sizing pairs with 25-32 mm bores (the seed does not give
        the Martonair's; the HF variant gives 700).
      rating_reference: the reference state of ``nominal_flow_lpm``: "DIN 1343" (0 degC,
        1.01325 bar; the MPYE catalogue: "standardised to DIN 1343") or "ANR" (ISO 8778,
        20 degC, 1 bar, 65 % RH, the ISO 6358 reference: SMC's data sheets). Read as ANR, a
        DIN 1343 rating gives a conductance 9 % low.
      critical_ratio: ISO 6358 b; 0.23, the Festo MPYE-5-1/4-420-B data sheet (part 161980,
        2025: b 0.23, C 6.25 l/(s bar)); the 1/8's is not published: assumed the same family.
      subsonic_index: ISO 6358 m; 0.5, the standard's default.
      laminar_ratio: pressure ratio above which the flow is laminar (see
        :mod:`.orifice`); in ``[critical_ratio, 1)``.
      leakage_lpm: leakage at null, l/min (DIN 1343): the supply's flow with both working ports
        blocked; 20, the MPYE-5-1/8-LF's "max. normal leakage" (Festo operating instructions
        8206934, 2024, Tab. 5), which gives no supply pressure: assumed at the rating's 6 bar.
        Every edge gets the conductance that makes it (:func:`~.orifice.leak_conductance`).
      spool_time_constant_s: 1.7 ms, a first-order lag whose -3 dB frequency is the MPYE's
        limit frequency, 95 Hz for the G1/8 valves at maximum stroke (catalogue 2025/03):
        1 / (2 pi 95 Hz).
      hysteresis_ma: solenoid hysteresis; assumed 20 mA, 2 % of the span.
      zones_ma: the seed's zone edges 300, 500, 600, 800 mA.
      full_scale_ma: current at the top DAC code; assumed 1000 mA (the seed's
        last zone is "above 800 mA").
      dac_bits: 12, the seed.
      dither_amplitude_ma: assumed 15 mA, 1.5 times half the hysteresis: enough
        for the dither to sweep the play out, small beside the 200 mA zones.
      dither_hz: 50 Hz, the seed.
    """

    nominal_flow_lpm: float = 350.0
    rating_reference: str = "DIN 1343"
    critical_ratio: float = 0.23
    subsonic_index: float = 0.5
    laminar_ratio: float = R_LAMINAR
    leakage_lpm: float = 20.0
    spool_time_constant_s: float = 1.0 / (2 * math.pi * 95.0)
    hysteresis_ma: float = 20.0
    zones_ma: tuple[float, float, float, float] = (300.0, 500.0, 600.0, 800.0)
    full_scale_ma: float = 1000.0
    dac_bits: int = 12
    dither_amplitude_ma: float = 15.0
    dither_hz: float = 50.0

    kind = PROPORTIONAL

    def __post_init__(self):
        name = type(self).__name__
        v.in_range(name, "nominal_flow_lpm", self.nominal_flow_lpm, 0.0, 1e5, lo_open=True)
        v.in_range(name, "critical_ratio", self.critical_ratio, 0.0, 1.0, lo_open=True, hi_open=True)
        v.in_range(name, "subsonic_index", self.subsonic_index, 0.0, 1.0, lo_open=True)
        v.in_range(name, "laminar_ratio", self.laminar_ratio, self.critical_ratio, 1.0, hi_open=True)
        v.one_of(name, "rating_reference", self.rating_reference, tuple(REFERENCE_DENSITY))
        v.in_range(name, "leakage_lpm", self.leakage_lpm, 0.0, self.nominal_flow_lpm)
        v.in_range(name, "spool_time_constant_s", self.spool_time_constant_s, 0.0, 1.0, lo_open=True)
        v.nonnegative(name, "hysteresis_ma", self.hysteresis_ma)
        v.nonnegative(name, "dither_amplitude_ma", self.dither_amplitude_ma)
        v.nonnegative(name, "dither_hz", self.dither_hz)
        z = tuple(float(v.finite(name, "zones_ma", x)) for x in self.zones_ma)
        if len(z) != 4 or not (0.0 <= z[0] < z[1] <= z[2] < z[3]):
            raise v.ConfigError(
                f"{name}.zones_ma must be 4 increasing currents >= 0 (a < b <= c < d), got {self.zones_ma!r}"
            )
        v.in_range(name, "full_scale_ma", self.full_scale_ma, z[3], 1e4, lo_open=True)
        if not isinstance(self.dac_bits, int) or not 1 <= self.dac_bits <= 24:
            raise v.ConfigError(f"{name}.dac_bits must be an integer in [1, 24], got {self.dac_bits!r}")

    @property
    def conductance(self) -> float:
        """Sonic conductance of one fully open edge, m^3/(s Pa)."""
        return sonic_conductance_from_nominal_flow(
            self.nominal_flow_lpm, self.critical_ratio, self.subsonic_index, reference=self.rating_reference
        )

    @property
    def leak_conductance(self) -> float:
        """Sonic conductance of every edge at null, m^3/(s Pa), from ``leakage_lpm`` at 6 bar."""
        return leak_conductance(self.leakage_lpm, 6e5 + P_ATM, self.critical_ratio, self.subsonic_index,
                                self.laminar_ratio)

    @property
    def levels(self) -> int:
        """The top DAC code, ``2^bits - 1``."""
        return 2**self.dac_bits - 1

    @property
    def null_ma(self) -> float:
        """Centre of the closed zone, mA."""
        return 0.5 * (self.zones_ma[1] + self.zones_ma[2])

    def code(self, current_ma):
        """DAC code nearest to ``current_ma``, clipped to the DAC's range."""
        c = np.rint(np.asarray(current_ma, dtype=float) / self.full_scale_ma * self.levels)
        return np.clip(c, 0, self.levels)

    def current_of_code(self, code):
        """Current (mA) the driver makes of ``code``, before dither."""
        return np.asarray(code, dtype=float) * self.full_scale_ma / self.levels

    def current_at(self, code, t: float):
        """Current (mA) the driver makes of ``code`` at time ``t`` (s), the dither included."""
        return self.current_of_code(code) + self.dither_amplitude_ma * np.sin(2.0 * np.pi * self.dither_hz * t)

    def opening(self, current_ma):
        """Spool opening in ``[-1, 1]`` the zones give for a steady ``current_ma``."""
        return zone_opening(np.asarray(current_ma, dtype=float), *self.zones_ma)

    def current_for_opening(self, s):
        """Current (mA) inside the linear zones giving opening ``s`` in [-1, 1]."""
        s = np.clip(np.asarray(s, dtype=float), -1.0, 1.0)
        z1, z2, z3, z4 = self.zones_ma
        return np.where(s > 0, z2 - s * (z2 - z1), np.where(s < 0, z3 - s * (z4 - z3), self.null_ma))


@dataclasses.dataclass(frozen=True)
class OnOffValve:
    """A solenoid 5/2 or 5/3 valve for point-to-point axes.

    Attributes:
      nominal_flow_lpm: 500 l/min, the Festo VUVG-L14 (M7) data sheet, a
        common small 5/3 valve.
      rating_reference: "DIN 1343", Festo's reference for its standard nominal flow rates
        ("Einsatzbedingungen und Normen in der Pneumatik", 2015, p. 7); "ANR" for ISO 8778.
      critical_ratio: assumed 0.3 (the 0.2-0.3 that data sheets of such spool valves give).
      subsonic_index: 0.5, ISO 6358's default.
      laminar_ratio: as for the proportional valve.
      positions: 3 for a 5/3 closed-centre valve, 2 for a 5/2.
      switching_delay_s: 10 ms, the VUVG's switching time order; any delay, not only whole steps (the
        step it runs out in sees the spool's goal averaged over the step).
      spool_time_constant_s: assumed 2 ms for the spool travel once it moves.
      leakage_fraction: assumed 0.001 (a soft-seal spool valve barely leaks).
    """

    nominal_flow_lpm: float = 500.0
    rating_reference: str = "DIN 1343"
    critical_ratio: float = 0.3
    subsonic_index: float = 0.5
    laminar_ratio: float = R_LAMINAR
    positions: int = 3
    switching_delay_s: float = 0.010
    spool_time_constant_s: float = 0.002
    leakage_fraction: float = 0.001

    kind = ON_OFF

    def __post_init__(self):
        name = type(self).__name__
        v.in_range(name, "nominal_flow_lpm", self.nominal_flow_lpm, 0.0, 1e5, lo_open=True)
        v.in_range(name, "critical_ratio", self.critical_ratio, 0.0, 1.0, lo_open=True, hi_open=True)
        v.in_range(name, "subsonic_index", self.subsonic_index, 0.0, 1.0, lo_open=True)
        v.in_range(name, "laminar_ratio", self.laminar_ratio, self.critical_ratio, 1.0, hi_open=True)
        v.one_of(name, "positions", self.positions, (2, 3))
        v.in_range(name, "switching_delay_s", self.switching_delay_s, 0.0, 1.0)
        v.in_range(name, "spool_time_constant_s", self.spool_time_constant_s, 0.0, 1.0, lo_open=True)
        v.in_range(name, "leakage_fraction", self.leakage_fraction, 0.0, 1.0)
        v.one_of(name, "rating_reference", self.rating_reference, tuple(REFERENCE_DENSITY))

    @property
    def conductance(self) -> float:
        """Sonic conductance of one fully open edge, m^3/(s Pa)."""
        return sonic_conductance_from_nominal_flow(
            self.nominal_flow_lpm, self.critical_ratio, self.subsonic_index, reference=self.rating_reference
        )

    @property
    def leak_conductance(self) -> float:
        """Sonic conductance of every closed edge, m^3/(s Pa): ``leakage_fraction`` of the open one."""
        return self.conductance * self.leakage_fraction


def zone_opening(i, z1, z2, z3, z4):
    """The seed's five zones: spool opening in [-1, 1] for a current ``i`` (mA)."""
    i = np.asarray(i, dtype=float)
    a = np.clip((z2 - i) / (z2 - z1), 0.0, 1.0)
    b = np.clip((i - z3) / (z4 - z3), 0.0, 1.0)
    return a - b
