"""Sensors as the controller sees them: an incremental encoder, pressure sensors and flow sensors.

Encoder (the seed's X axis: 20 um accuracy, section 3.1)::

    counts = floor((x + n_e) / resolution)      position = counts * resolution

Pressure sensor::

    p_meas = round((p + n_p) / resolution) * resolution

with ``n_e, n_p`` zero-mean Gaussian noise of the stated standard deviation.
Noise is a counter-based hash of (simulation seed, sample, channel), so each
simulation's noise is the same whether it runs alone or in a batch.
"""

import dataclasses
import math

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.actuators.orifice import REFERENCE_DENSITY
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class Encoder:
    """Incremental encoder.

    Attributes:
      resolution_m: one count; 20 um, the seed's encoder (section 3.1).
      noise_m: standard deviation of the position noise before quantisation;
        assumed 0 (an optical encoder's error is its quantisation).
    """

    resolution_m: float = 20e-6
    noise_m: float = 0.0

    def __post_init__(self):  # kept as floats: compiled code is compiled for the number types it is first given
        object.__setattr__(self, "resolution_m", v.in_range("Encoder", "resolution_m", self.resolution_m, 0.0, 0.1,
                                                            lo_open=True))
        object.__setattr__(self, "noise_m", v.nonnegative("Encoder", "noise_m", self.noise_m))


@dataclasses.dataclass(frozen=True)
class PressureSensor:
    """Piezoresistive pressure sensor with an ADC.

    Attributes:
      resolution_pa: one ADC step; assumed 10 bar / 4096 = 244 Pa (a 0-10 bar
        sensor such as Festo SPTW on a 12-bit input).
      noise_pa: standard deviation; assumed 500 Pa (0.05 % of 10 bar FS).
    """

    resolution_pa: float = 1e6 / 4096
    noise_pa: float = 500.0

    def __post_init__(self):  # kept as floats, as the encoder's
        object.__setattr__(self, "resolution_pa", v.positive("PressureSensor", "resolution_pa", self.resolution_pa))
        object.__setattr__(self, "noise_pa", v.nonnegative("PressureSensor", "noise_pa", self.noise_pa))


@njit(cache=True)
def quantise(x, step):
    """``x`` rounded to whole multiples of ``step`` (an encoder's counts, an ADC's steps); scalar or array."""
    return np.floor(x / step + 0.5) * step


@njit(cache=True)
def _splitmix(z):
    z = (z + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = ((z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = ((z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, any_layout=True)  # called from Python only (a controller's sample): compiled ahead
def gaussian(seeds, counter, channel, out):
    """Fill ``out (nsim x nchan)`` with N(0, 1) samples for ``(seed_i, counter, channel + c)``."""
    for i in range(out.shape[0]):
        for c in range(out.shape[1]):
            key = _splitmix(np.uint64(seeds[i]) * np.uint64(1000003) + np.uint64(counter))
            key = _splitmix(key ^ np.uint64(channel + c + 1) * np.uint64(0x632BE59BD9B4E019))
            k2 = _splitmix(key)
            u1 = ((key >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)
            u2 = (k2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
            out[i, c] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@dataclasses.dataclass(frozen=True)
class FlowSensor:
    """A flow sensor in the line to port A, reading normal l/min.

    It reads the mass flow through the port over each sample as a volume flow in its reference state,
    ``q = 60000 mdot / rho_ref``, through a first-order lag ``tau dy/dt = q - y`` (a thermal sensor's
    response), the flow into A and the flow out of A as two channels (each the positive part, as two
    one-way sensors give them).

    Attributes:
      enabled: False for none (the default).
      reference: the reference state of its l/min: "ANR" (ISO 8778: 20 degC, 1 bar, 65 % RH; 1.185
        kg/m^3) or "DIN 1343" (0 degC, 1.01325 bar; 1.292 kg/m^3). Assumed ANR: the Festo SFAB's
        data sheet, which would say, is not in the thesis' repository.
      resolution_lpm: one step; 0.153 l/min, the step of the thesis' records (Festo SFAB-50U).
      noise_lpm: standard deviation; assumed 0 (the records' noise is of the order of one step).
      time_constant_s: the lag ``tau``; 0 (none) by default: the SFAB's response time is not in the
        thesis' repository.
    """

    enabled: bool = False
    reference: str = "ANR"
    resolution_lpm: float = 0.153
    noise_lpm: float = 0.0
    time_constant_s: float = 0.0

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise v.ConfigError(f"FlowSensor.enabled must be true or false, got {self.enabled!r}")
        v.one_of("FlowSensor", "reference", self.reference, tuple(REFERENCE_DENSITY))
        v.positive("FlowSensor", "resolution_lpm", self.resolution_lpm)
        v.nonnegative("FlowSensor", "noise_lpm", self.noise_lpm)
        v.in_range("FlowSensor", "time_constant_s", self.time_constant_s, 0.0, 10.0)

    def lpm(self, mass_flow_kg_s):
        """Mass flow (kg/s) as this sensor's l/min."""
        return np.asarray(mass_flow_kg_s, dtype=float) * 60e3 / REFERENCE_DENSITY[self.reference]
